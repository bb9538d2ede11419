// Shadow stamps (shadow_stamps.rs, mesh/shadow_stamp.rs): a tree drawn into a shadow cascade as
// one light-facing quad through its stamp, the nearest depth of its level 0 along the sun as
// captured for the turn nearest its yaw (fs_stamp_capture in mesh.wgsl). Each texel is written at
// its captured depth, so the cascade holds what level 0 would have written, resampled, but without
// the mesh casters' slope-scaled bias (frag_depth bypasses it); the receivers' normal offset is
// what keeps the crowns from shadowing themselves.

struct FrameHead {
    clip_from_world_rel: mat4x4<f32>,
};
@group(0) @binding(0) var<uniform> frame: FrameHead;

// right.w: the stamp's half side; down.w: its centre's height above the model origin (model
// units); forward: away from the sun. World axes of the light frame.
struct Stamp {
    right: vec4<f32>,
    down: vec4<f32>,
    forward: vec4<f32>,
};
@group(1) @binding(0) var<uniform> stamp: Stamp;
// One layer per captured turn: the bits of the depth 0..1 over the stamp's ±half side along
// `forward`; EMPTY: none.
@group(1) @binding(1) var stamps: texture_2d_array<u32>;
const EMPTY: u32 = 0xffffffffu;

// Must match STAMP_BUCKETS and STAMP_TEXELS (mesh/shadow_stamp.rs).
const BUCKETS: i32 = 128;
const TEXELS: f32 = 128.0;

struct InstanceIn {
    @location(5) rel_pos_scale: vec4<f32>,
    @location(6) rotation_fade: vec4<f32>,
};

struct StampOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) uv: vec2<f32>,
    @location(1) @interpolate(flat) bucket: i32,
    // Depth per metre along `forward` and the stamp's half side, metres.
    @location(2) @interpolate(flat) depth_per_m: f32,
    @location(3) @interpolate(flat) half_m: f32,
};

@vertex
fn vs_stamp(@builtin(vertex_index) index: u32, inst: InstanceIn) -> StampOut {
    // A triangle strip over the square: (0,0), (1,0), (0,1), (1,1).
    let corner = vec2<f32>(f32(index & 1u), f32((index >> 1u) & 1u));
    let scale = inst.rel_pos_scale.w;
    let half_m = stamp.right.w * scale;
    let centre = inst.rel_pos_scale.xyz + vec3<f32>(0.0, stamp.down.w * scale, 0.0);
    let at = corner * 2.0 - 1.0;
    let p = centre + (stamp.right.xyz * at.x + stamp.down.xyz * at.y) * half_m;
    var out: StampOut;
    out.clip = frame.clip_from_world_rel * vec4<f32>(p, 1.0);
    out.uv = corner;
    let yaw = atan2(inst.rotation_fade.y, inst.rotation_fade.x);
    let step = 6.283185307179586 / f32(BUCKETS);
    out.bucket = ((i32(round(yaw / step)) % BUCKETS) + BUCKETS) % BUCKETS;
    out.depth_per_m = (frame.clip_from_world_rel * vec4<f32>(stamp.forward.xyz, 0.0)).z;
    out.half_m = half_m;
    return out;
}

@fragment
fn fs_stamp(in: StampOut) -> @builtin(frag_depth) f32 {
    let texel = clamp(vec2<i32>(in.uv * TEXELS), vec2<i32>(0), vec2<i32>(i32(TEXELS) - 1));
    let bits = textureLoad(stamps, texel, in.bucket, 0).r;
    if (bits == EMPTY) {
        discard;
    }
    let depth = bitcast<f32>(bits);
    // The quad faces the sun, so its own depth is the stamp centre's.
    return in.clip.z + (depth * 2.0 - 1.0) * in.half_m * in.depth_per_m;
}
