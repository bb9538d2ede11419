// Heights and normals of a terrain held whole: one texture each (appended to terrain.wgsl).

@group(1) @binding(1) var heights: texture_2d<f32>;
@group(1) @binding(2) var normals: texture_2d<f32>;
@group(1) @binding(3) var normal_sampler: sampler;

// Height at grid sample `g` (the sentinel for null); `probe` matters only to a streamed terrain.
fn load_height(g: vec2<i32>, probe: vec2<i32>) -> f32 {
    let last = i32(terrain.side) - 1;
    return textureLoad(heights, clamp(g, vec2<i32>(0), vec2<i32>(last)), 0).r;
}

// The packed normal (xyz) and concavity (w) at map-local ground position `ground_m`, bilinear.
fn packed_normal(ground_m: vec2<f32>) -> vec4<f32> {
    let normal_uv = (ground_m / terrain.spacing_m + 0.5) * terrain.inv_side;
    return textureSampleLevel(normals, normal_sampler, normal_uv, 0.0);
}
