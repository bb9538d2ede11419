// Sun and sky of the geometry passes (bind group 2): terrain shadows from the lit-height map of
// src/terrain/sun_shadow.rs, and the sky table that fog fades to. Prepended after common.wgsl to
// terrain.wgsl and mesh.wgsl.

// Twin of `SunShadowUniform` (src/render/gpu_data.rs).
struct SunShadow {
    // x, z of lit-height texel (0, 0) relative to the camera (m).
    grid_origin_rel_m: vec2<f32>,
    grid_texel_m: f32,
    // 1 when terrain shadows are on.
    terrain_shadows: u32,
    // Lit-height texels per side.
    grid_side: f32,
    penumbra_half_width_m: f32,
    // Object shadow cascades: light clip space from camera-relative world.
    cascades: array<mat4x4<f32>, 2>,
    // Where each window starts in its toroidal map, as a fraction of it: cascade 0 in xy, 1 in zw.
    cascade_uv_offset: vec4<f32>,
    // Texel size (m) of cascades 0 and 1.
    cascade_texel_m: vec2<f32>,
    // View distance (m) where the cascades end.
    cascade_far_m: f32,
    // 1 when object shadows are on.
    object_shadows: u32,
};

@group(2) @binding(0) var<uniform> sun_shadow: SunShadow;
@group(2) @binding(1) var lit_heights: texture_2d<f32>;
@group(2) @binding(2) var sky_lut: texture_2d<f32>;
@group(2) @binding(3) var sky_sampler: sampler;
// Off for scenes without trees or buildings: the pipeline is then built without the object-shadow
// code, which a CPU rasteriser would otherwise run under masks even when the flag below is 0.
override OBJECT_SHADOWS: bool = true;

@group(2) @binding(4) var object_shadow_map: texture_depth_2d_array;
@group(2) @binding(5) var object_shadow_sampler: sampler_comparison;
// Nearest, clamped: `lit_heights` is read by gathers (one fetch of a 2×2 quad, where four loads
// cost four on a CPU rasteriser).
@group(2) @binding(6) var lit_heights_sampler: sampler;

// The sky's radiance in unit direction `dir` (at the horizon for rays below it).
fn sky_inscatter(dir: vec3<f32>) -> vec3<f32> {
    return textureSampleLevel(sky_lut, sky_sampler, sky_lut_uv(dir, frame.sun_dir), 0.0).rgb;
}

// What a geometry pass writes: the light that needs no AO (sun, and fog in front of the surface), and
// the sky term still to be multiplied by the AO visibility V (eq. 3), already attenuated by the fog.
// The composite pass (composite.wgsl) adds them: colour + ambient · V.
struct Shaded {
    @location(0) color: vec4<f32>,
    @location(1) ambient: vec4<f32>,
};

// Splits `mix(fog, direct + ambient · V, t)` into its V-free and V-scaled parts. The fog's colour is
// the sky's in the same direction (at the horizon for rays below it): aerial perspective, so far
// terrain fades into the sky behind it.
fn shaded(direct: vec3<f32>, ambient: vec3<f32>, rel_pos_m: vec3<f32>) -> Shaded {
    return shaded_towards(direct, ambient, rel_pos_m, sky_inscatter(view_direction(rel_pos_m)));
}

// The unit direction from the camera to camera-relative point `rel` (up at the camera itself).
fn view_direction(rel: vec3<f32>) -> vec3<f32> {
    return select(vec3<f32>(0.0, 1.0, 0.0), normalize(rel), dot(rel, rel) > 1.0e-12);
}

// [`shaded`] with the sky's colour in the point's direction given (`inscatter`).
fn shaded_towards(direct: vec3<f32>, ambient: vec3<f32>, rel_pos_m: vec3<f32>, inscatter: vec3<f32>) -> Shaded {
    let t = fog_transmittance(rel_pos_m);
    var out: Shaded;
    out.color = vec4<f32>(mix(inscatter, direct, t), 1.0);
    out.ambient = vec4<f32>(ambient * t, 1.0);
    return out;
}


// 1 where a camera-relative point sees the sun past the terrain, 0 in the terrain's shadow, with a
// penumbra of the map's resolution.
fn terrain_sun_visibility(rel: vec3<f32>) -> f32 {
    if (opaque(sun_shadow.terrain_shadows, rel.y) == 0u) {
        return 1.0;
    }
    let g = (rel.xz - sun_shadow.grid_origin_rel_m) / sun_shadow.grid_texel_m;
    let last = sun_shadow.grid_side - 1.0;
    if (any(g < vec2<f32>(0.0)) || any(g > vec2<f32>(last))) {
        return 1.0;
    }
    let g0 = min(floor(g), vec2<f32>(last - 1.0));
    let f = g - g0;
    // The quad whose corner is texel g0's far corner: x = (0, 1), y = (1, 1), z = (1, 0), w = (0, 0).
    let q = textureGather(0, lit_heights, lit_heights_sampler, (g0 + 1.0) / sun_shadow.grid_side);
    let lit_height = mix(mix(q.w, q.z, f.x), mix(q.x, q.y, f.x), f.y);
    let height = rel.y + frame.camera_height_m;
    let soft = sun_shadow.penumbra_half_width_m;
    return smoothstep(-soft, soft, height - lit_height);
}

// Lit fraction of cascade `i`'s map at a camera-relative point: four filtered comparisons half a texel
// apart (each a bilinear 2×2 compare), so 16 texels in a 3×3-texel footprint. The map is toroidal
// (its sampler repeats): the window starts at the cascade's offset and wraps around.
fn cascade_visibility(i: i32, rel: vec3<f32>) -> f32 {
    let p = sun_shadow.cascades[i] * vec4<f32>(rel, 1.0);
    let offset = select(sun_shadow.cascade_uv_offset.zw, sun_shadow.cascade_uv_offset.xy, i == 0);
    let uv = vec2<f32>(p.x * 0.5 + 0.5, 0.5 - p.y * 0.5) + offset;
    let texel = 1.0 / f32(textureDimensions(object_shadow_map).x);
    var lit = 0.0;
    for (var k = 0; k < 4; k++) {
        let o = vec2<f32>(f32(k & 1) - 0.5, f32(k >> 1u) - 0.5) * texel;
        lit += textureSampleCompareLevel(object_shadow_map, object_shadow_sampler, uv + o, i, p.z);
    }
    return lit * 0.25;
}

// Whether cascade `i` covers a camera-relative point (inside its map, a filter's width from the edge).
fn in_cascade(i: i32, rel: vec3<f32>) -> bool {
    let p = sun_shadow.cascades[i] * vec4<f32>(rel, 1.0);
    return all(abs(p.xy) < vec2<f32>(0.99)) && p.z >= 0.0 && p.z <= 1.0;
}

// 1 where a camera-relative point with unit normal `n` sees the sun past the trees and buildings,
// 0 in their shadow: the finest cascade that covers it, offset along the normal by a texel and a
// half against self-shadowing, faded out over the last tenth of the range.
fn object_sun_visibility(rel: vec3<f32>, n: vec3<f32>) -> f32 {
    if (!OBJECT_SHADOWS || opaque(sun_shadow.object_shadows, rel.y) == 0u) {
        return 1.0;
    }
    let far = sun_shadow.cascade_far_m;
    let distance = length(rel);
    if (distance >= far) {
        return 1.0;
    }
    var v = 1.0;
    let near_offset = rel + n * (1.5 * sun_shadow.cascade_texel_m.x);
    let far_offset = rel + n * (1.5 * sun_shadow.cascade_texel_m.y);
    // One lookup into the cascade chosen, not one per cascade in an if/else: a CPU rasteriser runs
    // both sides of a branch under masks, which paid for eight filtered compares per pixel.
    let near = in_cascade(0, near_offset);
    if (near || in_cascade(1, far_offset)) {
        v = cascade_visibility(select(1, 0, near), select(far_offset, near_offset, near));
    }
    return mix(v, 1.0, smoothstep(0.9 * far, far, distance));
}
