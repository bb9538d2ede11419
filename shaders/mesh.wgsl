// Mesh pass: trees, buildings and movers. One instanced draw per (model, LOD level); materials live in
// the vertices (base colour, texture layer, alpha mode), textures in one array per model.
// `common.wgsl` is prepended (Frame, fog, dither).

// Twin of `ModelUniform` (src/render/gpu_data.rs).
struct ModelUniform {
    // The impostor cards' centre (model metres) and views per side of their grid (0: none).
    impostor_centre: vec3<f32>,
    impostor_views: u32,
    // The first atlas layer of the views (colour; normals in the layer after each), and views
    // per side of a layer.
    impostor_layer: u32,
    impostor_views_per_layer_side: u32,
    // The gutter around each view in its slot, as a fraction of the slot's side.
    impostor_inset: f32,
    // Per view, its card about the centre in the view's (right, up): right lo, hi, up lo, hi.
    impostor_rects: array<vec4<f32>, 576>,
};

@group(1) @binding(0) var<uniform> model: ModelUniform;
@group(1) @binding(1) var textures: texture_2d_array<f32>;
@group(1) @binding(2) var texture_sampler: sampler;
// Billboard clouds' colour and normal layers (mesh/cloud_bake.rs), named by BAKED_NORMALS materials,
// then the impostor's views (render/impostor_capture.rs).
@group(1) @binding(3) var atlas: texture_2d_array<f32>;
// On only in the pipelines of levels that read the atlas (cloud levels; src/render/mesh_pass.rs
// `reads_atlas`) and of impostor cards: every other level is built without the atlas reads, which a
// CPU rasteriser would otherwise run under masks for every fragment — two filtered array fetches
// of a lit leaf, one of a cut-out. Every
// read of `atlas` sits in an `if (BILLBOARD_CLOUDS)` of its own (src/render/override_guard_check.rs).
override BILLBOARD_CLOUDS: bool = true;

struct VertexIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) uv: vec2<f32>,
    @location(3) color: vec4<f32>,
    @location(4) material: u32,
};

struct InstanceIn {
    // Model origin relative to the camera (metres), and uniform scale.
    @location(5) rel_pos_scale: vec4<f32>,
    // cos(yaw), sin(yaw), fade range [lo, hi) of the dither threshold this draw covers.
    @location(6) rotation_fade: vec4<f32>,
};

struct VsOut {
    // Invariant: the depth pre-pass and the colour pass after it must compute bit-identical depths.
    @builtin(position) @invariant clip: vec4<f32>,
    @location(0) rel_pos_m: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) uv: vec2<f32>,
    @location(3) color: vec4<f32>,
    @location(4) @interpolate(flat) material: u32,
    @location(5) @interpolate(flat) fade: vec2<f32>,
    // cos(yaw), sin(yaw) of the instance: turns a baked model-space normal.
    @location(6) @interpolate(flat) yaw: vec2<f32>,
};

const ALPHA_OPAQUE: u32 = 0u;
const ALPHA_MASK: u32 = 1u;
const ALPHA_DITHER: u32 = 2u;
const FOLIAGE_NORMALS: u32 = 262144u; // 1 << 18
// The layer is an atlas layer, and the atlas layer after it holds model-space normals.
const BAKED_NORMALS: u32 = 524288u; // 1 << 19

// Turns a model-space vector by the instance's yaw (rotation about +y, as glam's from_rotation_y).
fn turn(v: vec3<f32>, c: f32, s: f32) -> vec3<f32> {
    return vec3<f32>(c * v.x + s * v.z, v.y, -s * v.x + c * v.z);
}

@vertex
fn vs_main(v: VertexIn, inst: InstanceIn) -> VsOut {
    let c = inst.rotation_fade.x;
    let s = inst.rotation_fade.y;
    let rel = inst.rel_pos_scale.xyz + turn(v.position * inst.rel_pos_scale.w, c, s);
    var out: VsOut;
    out.clip = frame.clip_from_world_rel * vec4<f32>(rel, 1.0);
    out.rel_pos_m = rel;
    out.normal = turn(v.normal, c, s);
    out.uv = v.uv;
    out.color = v.color;
    out.material = v.material;
    out.fade = inst.rotation_fade.zw;
    out.yaw = vec2<f32>(c, s);
    return out;
}

// The impostor's view for a direction from the model towards the eye (model space): the grid point
// of the hemi-octahedral square nearest it, after a direction below the horizon is put on it. Twin
// of `view_for` (src/mesh/impostor_views.rs), whose error bound assumes this very rule.
fn impostor_view(d: vec3<f32>) -> u32 {
    var h = vec3<f32>(d.x, max(d.y, 0.0), d.z);
    if (dot(h, h) < 1.0e-12) {
        h = vec3<f32>(1.0, 0.0, 0.0);
    }
    h = normalize(h);
    let s = abs(h.x) + abs(h.y) + abs(h.z);
    let x = h.x / s;
    let z = h.z / s;
    let last = f32(model.impostor_views - 1u);
    let ij = clamp(round((vec2<f32>(x + z, x - z) * 0.5 + 0.5) * last), vec2<f32>(0.0), vec2<f32>(last));
    return u32(ij.x) + u32(ij.y) * model.impostor_views;
}

// The direction a view was captured from (twin of `view_direction`).
fn impostor_view_direction(view: u32) -> vec3<f32> {
    let last = f32(model.impostor_views - 1u);
    let uv = vec2<f32>(f32(view % model.impostor_views), f32(view / model.impostor_views)) / last * 2.0 - 1.0;
    let x = (uv.x + uv.y) * 0.5;
    let z = (uv.x - uv.y) * 0.5;
    return normalize(vec3<f32>(x, 1.0 - abs(x) - abs(z), z));
}

// A view's card per instance: the rectangle its capture framed, through the cards' centre, facing
// the view's direction, textured with that view's colour and baked model-space normals.
@vertex
fn vs_impostor(@builtin(vertex_index) index: u32, inst: InstanceIn) -> VsOut {
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(0.0, 0.0), vec2<f32>(1.0, 0.0), vec2<f32>(1.0, 1.0),
        vec2<f32>(0.0, 0.0), vec2<f32>(1.0, 1.0), vec2<f32>(0.0, 1.0),
    );
    let corner = corners[index % 6u];
    let c = inst.rotation_fade.x;
    let s = inst.rotation_fade.y;
    let scale = inst.rel_pos_scale.w;
    // The eye is at the origin of camera-relative space; turned back by the yaw into model space.
    let centre = inst.rel_pos_scale.xyz + turn(model.impostor_centre * scale, c, s);
    let view = impostor_view(turn(-centre, c, -s));
    let d = impostor_view_direction(view);
    // The view's screen axes (twin of `view_basis`).
    var right = vec3<f32>(1.0, 0.0, 0.0);
    if (abs(d.y) <= 0.9999) {
        right = normalize(cross(vec3<f32>(0.0, 1.0, 0.0), d));
    }
    let up = cross(d, right);
    let rect = model.impostor_rects[view];
    let p = model.impostor_centre + right * mix(rect.x, rect.y, corner.x) + up * mix(rect.z, rect.w, corner.y);
    let rel = inst.rel_pos_scale.xyz + turn(p * scale, c, s);
    var out: VsOut;
    out.clip = frame.clip_from_world_rel * vec4<f32>(rel, 1.0);
    out.rel_pos_m = rel;
    out.normal = turn(d, c, s);
    // The view's slot (twin of `view_slot`): its colour layer, and its place in it.
    let per_side = model.impostor_views_per_layer_side;
    let per_layer = per_side * per_side;
    let in_layer = view % per_layer;
    let slot = vec2<f32>(f32(in_layer % per_side), f32(in_layer / per_side));
    let inset = model.impostor_inset;
    out.uv = (slot + inset + vec2<f32>(corner.x, 1.0 - corner.y) * (1.0 - 2.0 * inset)) / f32(per_side);
    out.color = vec4<f32>(1.0);
    let layer = model.impostor_layer + 2u * (view / per_layer);
    out.material = (layer + 1u) | (ALPHA_MASK << 16u) | BAKED_NORMALS;
    out.fade = inst.rotation_fade.zw;
    out.yaw = vec2<f32>(c, s);
    return out;
}

// Base colour with alpha, and whether this fragment is cut away (LOD cross-fade dither, alpha mask or
// dithered blend).
struct Surface {
    base: vec4<f32>,
    cut: bool,
};

fn surface(in: VsOut) -> Surface {
    // Sampled unconditionally: implicit-derivative sampling must stay in uniform control flow (an
    // atlas material's layer names an atlas layer; the array index is clamped, the texel unused).
    let layer = in.material & 0xffffu;
    let texel = textureSample(textures, texture_sampler, in.uv, max(layer, 1u) - 1u);
    let g = uv_gradients(in);
    var colour = select(vec4<f32>(1.0), texel, layer > 0u);
    if (BILLBOARD_CLOUDS) {
        if ((in.material & BAKED_NORMALS) != 0u) {
            colour = textureSampleGrad(atlas, texture_sampler, in.uv, layer - 1u, g.dx, g.dy);
        }
    }
    var out: Surface;
    out.base = in.color * colour;
    let threshold = dither(in.clip.xy);
    let alpha_mode = (in.material >> 16u) & 3u;
    out.cut = threshold < in.fade.x || threshold >= in.fade.y
        || (alpha_mode == ALPHA_MASK && out.base.a < 0.5)
        || (alpha_mode == ALPHA_DITHER && out.base.a <= threshold);
    return out;
}

// Shadow casters (object_shadow.rs): depth only, with the same cut-outs as the colour pass, so
// alpha-tested leaves cast dappled shadows.
@fragment
fn fs_shadow(in: VsOut) {
    if (surface(in).cut) {
        discard;
    }
}

// Shadow stamps (shadow_stamps.rs): the casters' cut-outs, each fragment's depth kept as the bits
// of an integer colour (the nearest wins the depth test; GL renders no float colour), so the stamp
// pass can read it as a texture.
@fragment
fn fs_stamp_capture(in: VsOut) -> @location(0) vec4<u32> {
    if (surface(in).cut) {
        discard;
    }
    return vec4<u32>(bitcast<u32>(in.clip.z), 0u, 0u, 1u);
}

// Shadow cache (object_shadow.rs): a full-screen triangle on the far plane, scissored to the texels
// about to be redrawn, clears them (a render pass can only clear its whole attachment).
@vertex
fn vs_far_plane(@builtin(vertex_index) index: u32) -> @builtin(position) vec4<f32> {
    let uv = vec2<f32>(f32((index << 1u) & 2u), f32(index & 2u));
    return vec4<f32>(uv * 2.0 - 1.0, 1.0, 1.0);
}

// Impostor capture (impostor_capture.rs): unlit base colour (alpha = coverage), and the normal the
// lit pass would use, model space, stored as sRGB-encoded (n + 1) / 2 like the clouds' normals.
struct Captured {
    @location(0) colour: vec4<f32>,
    @location(1) normal: vec4<f32>,
};

@fragment
fn fs_capture(in: VsOut, @builtin(front_facing) front: bool) -> Captured {
    let s = surface(in);
    if (s.cut) {
        discard;
    }
    var n = normalize(in.normal);
    if (!front && (in.material & FOLIAGE_NORMALS) == 0u) {
        n = -n;
    }
    return Captured(vec4<f32>(s.base.rgb, 1.0), vec4<f32>(n * 0.5 + 0.5, 1.0));
}

// The texture coordinates' screen gradients, taken where control flow is uniform so a baked normal
// can be sampled in a branch.
struct UvGradients {
    dx: vec2<f32>,
    dy: vec2<f32>,
};

fn uv_gradients(in: VsOut) -> UvGradients {
    return UvGradients(dpdx(in.uv), dpdy(in.uv));
}

// Lit colour of a surface that was not cut away.
fn lit(in: VsOut, front: bool, base: vec4<f32>, g: UvGradients) -> Shaded {
    var n = normalize(in.normal);
    if (!front && (in.material & FOLIAGE_NORMALS) == 0u) {
        n = -n;
    }
    if (BILLBOARD_CLOUDS) {
        if ((in.material & BAKED_NORMALS) != 0u) {
            // Stored as sRGB-encoded (n + 1) / 2, so the sampler's decode gives it back.
            let packed = textureSampleGrad(atlas, texture_sampler, in.uv, in.material & 0xffffu, g.dx, g.dy);
            n = normalize(turn(packed.xyz * 2.0 - 1.0, in.yaw.x, in.yaw.y));
        }
    }
    let l = frame.sun_dir;
    let sun = frame.sun_irradiance * max(dot(n, l), 0.0) * terrain_sun_visibility(in.rel_pos_m)
        * object_sun_visibility(in.rel_pos_m, n);
    // Eq. 3 (V multiplied in by the composite); the far field is the sky from above plus a dim bounce
    // from the ground below (so ceilings and undersides are not black).
    let sky = frame.sky_radiance * 3.14159265 * (0.5 + 0.5 * n.y + 0.3 * (0.5 - 0.5 * n.y));
    let k = base.rgb / 3.14159265 * frame.exposure;
    return shaded(k * sun, k * sky, in.rel_pos_m);
}

// Wireframe view: one pass that tests, cuts and writes depth itself.
@fragment
fn fs_main(in: VsOut, @builtin(front_facing) front: bool) -> Shaded {
    let g = uv_gradients(in);
    let s = surface(in);
    if (s.cut) {
        discard;
    }
    return lit(in, front, s.base, g);
}

// The fill passes run after a depth pre-pass (`fs_shadow`, which does the cutting) and test depth
// for equality, so only the one visible fragment per pixel gets here. No `discard`: that would make
// the rasteriser shade every fragment before testing its depth (late Z).
@fragment
fn fs_main_prepassed(in: VsOut, @builtin(front_facing) front: bool) -> Shaded {
    return lit(in, front, surface(in).base, uv_gradients(in));
}
