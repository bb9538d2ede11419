// Terrain shadows from the sun (bind group 2 of the geometry passes): the lit-height map of
// src/terrain/sun_shadow.rs. Prepended after common.wgsl to terrain.wgsl and mesh.wgsl.

struct SunShadow {
    // x, z of texel (0, 0) relative to the camera (m); texel size (m); 1 when shadows are on.
    grid: vec4<f32>,
    // x = texels per side, y = penumbra half-width (m), zw unused.
    params: vec4<f32>,
};

@group(2) @binding(0) var<uniform> sun_shadow: SunShadow;
@group(2) @binding(1) var lit_heights: texture_2d<f32>;

// 1 where a camera-relative point sees the sun past the terrain, 0 in the terrain's shadow, with a
// penumbra of the map's resolution.
fn terrain_sun_visibility(rel: vec3<f32>) -> f32 {
    if (sun_shadow.grid.w == 0.0) {
        return 1.0;
    }
    let g = (rel.xz - sun_shadow.grid.xy) / sun_shadow.grid.z;
    let last = sun_shadow.params.x - 1.0;
    if (any(g < vec2<f32>(0.0)) || any(g > vec2<f32>(last))) {
        return 1.0;
    }
    let g0 = min(floor(g), vec2<f32>(last - 1.0));
    let f = g - g0;
    let c = vec2<i32>(g0);
    let l00 = textureLoad(lit_heights, c, 0).r;
    let l10 = textureLoad(lit_heights, c + vec2<i32>(1, 0), 0).r;
    let l01 = textureLoad(lit_heights, c + vec2<i32>(0, 1), 0).r;
    let l11 = textureLoad(lit_heights, c + vec2<i32>(1, 1), 0).r;
    let lit_height = mix(mix(l00, l10, f.x), mix(l01, l11, f.x), f.y);
    let height = rel.y + frame.fog_params.y;
    let soft = sun_shadow.params.y;
    return smoothstep(-soft, soft, height - lit_height);
}
