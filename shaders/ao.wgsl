// Ambient-occlusion visibility (the V of the paper's eq. 3) from the scene depth min(Ds, Dd) (eq. 7:
// the movers are drawn, depth-tested, into a copy of Ds, so the depth read here is that minimum),
// horizon-based as in GTAO (Jimenez et al. 2016): per screen-space slice, the two horizon angles found
// within `radius` metres bound the visible arc, and the arc's cosine-weighted integral (against the
// normal projected into the slice) is the slice's visibility. Averaged over slices this estimates
// (1/π)∫Ω+ V cosθ dω within the radius. A second entry point is the depth-aware blur.
// Self-contained (does not include common.wgsl).

// Twin of `AoUniform` (src/render/gpu_data.rs).
struct AoUniform {
    // P00 = 1/(aspect·tan(fov/2)), P11 = 1/tan(fov/2).
    p00: f32,
    p11: f32,
    near_m: f32,
    radius_m: f32,
    // Full-resolution size (px).
    screen_px: vec2<f32>,
    // Full-resolution pixels per AO texel (1, 2 or 4).
    pixels_per_texel: f32,
    // Noise offset (frames).
    noise_offset: f32,
    slices: u32,
    steps_per_side: u32,
    max_radius_px: u32,
    // 1: points in a cell take the baked indoor sky light into account.
    sky_light_on: u32,
};

@group(0) @binding(0) var<uniform> ao: AoUniform;
// Bound as a plain float texture, not `texture_depth_2d`: GLSL cannot `textureLoad` a depth texture,
// and wgpu accepts a depth view for an unfilterable-float binding on every backend.
@group(0) @binding(1) var scene_depth_texture: texture_2d<f32>;

// Indoor sky light (src/scene/sky_light.rs): probe grids over the buildings' cells, each probe the
// sky visibility of the six hemispheres around ±x, ±y, ±z. Twins of `SkyVolumeGpu` and
// `SkyLightUniform` (src/render/gpu_data.rs).
struct SkyVolume {
    grid_from_view: mat4x4<f32>,
    dims: vec3<u32>,
    z_offset: u32,
};

struct SkyLightUniform {
    volumes: array<SkyVolume, 4>,
    count: u32,
};

@group(0) @binding(2) var<uniform> sky_light: SkyLightUniform;
// The probes, volumes stacked along z (src/render/ao_pass.rs): faces +x, −x, +y, −y; then +z, −z and
// "usable" (in a cell, not inside a solid). Faces are stored times usable, so the filtered faces over
// the filtered usable are the trilinear mean over the usable probes alone.
@group(0) @binding(4) var sky_faces: texture_3d<f32>;
@group(0) @binding(5) var sky_faces_z: texture_3d<f32>;
@group(0) @binding(6) var sky_sampler: sampler;

// Sky visibility from the probes at view-space point `p` with unit normal `n` (trilinear over the
// usable probes around p pushed 0.6 spacings along n, into the room); negative outside every cell.
// The CPU twin is `SkyVolume::visibility_at`.
fn indoor_visibility(p: vec3<f32>, n: vec3<f32>) -> f32 {
    for (var v = 0u; v < min(opaque(sky_light.count, p.z), 4u); v++) {
        let volume = sky_light.volumes[v];
        let gn = normalize((volume.grid_from_view * vec4<f32>(n, 0.0)).xyz);
        let q = (volume.grid_from_view * vec4<f32>(p, 1.0)).xyz + gn * 0.6;
        let top = vec3<f32>(volume.dims) - 1.0;
        if (any(q < vec3<f32>(0.0)) || any(q > top)) {
            continue;
        }
        let atlas = vec3<f32>(textureDimensions(sky_faces));
        let uvw = (q + vec3<f32>(0.5, 0.5, 0.5 + f32(volume.z_offset))) / atlas;
        let a = textureSampleLevel(sky_faces, sky_sampler, uvw, 0.0);
        let b = textureSampleLevel(sky_faces_z, sky_sampler, uvw, 0.0);
        if (b.z < 1.0e-3) {
            continue;
        }
        let x = select(a.y, a.x, gn.x >= 0.0);
        let y = select(a.w, a.z, gn.y >= 0.0);
        let z = select(b.y, b.x, gn.z >= 0.0);
        let n2 = gn * gn;
        return (n2.x * x + n2.y * y + n2.z * z) / b.z;
    }
    return -1.0;
}

// The AO result for a surface point: the screen-space estimate, or inside a cell the smaller of it
// and the probes' sky visibility (screen-space AO keeps the contact shadows; the probes close the
// room's walls and ceiling it cannot see).
fn with_indoor(v_screen: f32, p: vec3<f32>, n: vec3<f32>) -> f32 {
    if (opaque(ao.sky_light_on, p.z) == 0u) {
        return v_screen;
    }
    let v_indoor = indoor_visibility(p, n);
    return select(v_screen, min(v_screen, v_indoor), v_indoor >= 0.0);
}

const PI: f32 = 3.14159265;
const HALF_PI: f32 = 1.5707963;
// Stored view distances are clamped here (Rg16Float holds up to 65504).
const FAR_M: f32 = 60000.0;

@vertex
fn vs_fullscreen(@builtin(vertex_index) index: u32) -> @builtin(position) vec4<f32> {
    let uv = vec2<f32>(f32((index << 1u) & 2u), f32(index & 2u));
    return vec4<f32>(uv * 2.0 - 1.0, 0.0, 1.0);
}

// Reversed-Z depth of min(Ds, Dd) at a pixel (clamped to the screen); 0 is the sky.
fn scene_depth(pixel: vec2<i32>) -> f32 {
    let size = vec2<i32>(textureDimensions(scene_depth_texture));
    return textureLoad(scene_depth_texture, clamp(pixel, vec2<i32>(0), size - 1), 0).r;
}

// View-space position (camera looks down -z) of a pixel's centre; sky reads as very far.
fn view_position(pixel: vec2<i32>) -> vec3<f32> {
    let d = scene_depth(pixel);
    let z = min(ao.near_m / max(d, 1.0e-30), 1.0e9);
    let ndc = vec2<f32>(
        (f32(pixel.x) + 0.5) / ao.screen_px.x * 2.0 - 1.0,
        1.0 - (f32(pixel.y) + 0.5) / ao.screen_px.y * 2.0,
    );
    return vec3<f32>(ndc.x * z / ao.p00, ndc.y * z / ao.p11, -z);
}

// Normal from depth: on each axis the neighbour nearer in depth, so silhouettes do not bend normals.
fn view_normal(pixel: vec2<i32>, p: vec3<f32>) -> vec3<f32> {
    let l = view_position(pixel - vec2<i32>(1, 0));
    let r = view_position(pixel + vec2<i32>(1, 0));
    let u = view_position(pixel - vec2<i32>(0, 1));
    let d = view_position(pixel + vec2<i32>(0, 1));
    let dx = select(p - l, r - p, abs(r.z - p.z) < abs(p.z - l.z));
    let dy = select(p - u, d - p, abs(d.z - p.z) < abs(p.z - u.z));
    var n = normalize(cross(dy, dx));
    if (dot(n, -p) < 0.0) {
        n = -n;
    }
    return n;
}

// Interleaved gradient noise (Jimenez 2014) in [0, 1).
fn ign(pixel: vec2<f32>) -> f32 {
    return fract(52.9829189 * fract(dot(pixel, vec2<f32>(0.06711056, 0.00583715))));
}

@fragment
fn fs_ao(@builtin(position) frag: vec4<f32>) -> @location(0) vec4<f32> {
    let scale = ao.pixels_per_texel;
    let pixel = vec2<i32>(floor(frag.xy)) * i32(scale);
    if (scene_depth(pixel) <= 0.0) {
        return vec4<f32>(1.0, FAR_M, 0.0, 0.0);
    }
    let p = view_position(pixel);
    let distance = -p.z;
    let n = view_normal(pixel, p);
    let v = normalize(-p);
    let radius = ao.radius_m;
    // Projected radius in pixels, capped so near surfaces do not sample the whole screen.
    let radius_px = min(radius * ao.p00 * 0.5 * ao.screen_px.x / distance, f32(ao.max_radius_px));
    if (radius_px < 1.0) {
        return vec4<f32>(with_indoor(1.0, p, n), min(distance, FAR_M), 0.0, 0.0);
    }
    let noise_pixel = floor(frag.xy) + vec2<f32>(ao.noise_offset * 5.588238, ao.noise_offset * 3.1);
    let rotation = ign(noise_pixel);
    let jitter = ign(noise_pixel.yx + vec2<f32>(17.0, 41.0));
    // Loop bounds too: lavapipe's inlining also looks at loop terminators.
    let slices = opaque(ao.slices, p.z);
    let steps = opaque(ao.steps_per_side, p.z);
    // Ratio estimator: the slices' visible integral over what the same slices would see unoccluded.
    // Both tend to their true values with many slices (the open one to 1); with few, the ratio is
    // exactly 1 on open ground instead of scattering around it.
    var visibility = 0.0;
    var open = 0.0;
    for (var s = 0u; s < slices; s++) {
        let phi = (f32(s) + rotation) / f32(slices) * PI;
        let omega = vec2<f32>(cos(phi), sin(phi));
        // Screen y runs down, view y up.
        let direction = vec3<f32>(omega.x, -omega.y, 0.0);
        let ortho = direction - dot(direction, v) * v;
        let axis = cross(direction, v);
        let projected = n - axis * dot(n, axis);
        let projected_len = length(projected);
        if (projected_len < 1.0e-4) {
            continue;
        }
        let cos_n = clamp(dot(projected, v) / projected_len, -1.0, 1.0);
        let angle_n = sign(dot(ortho, projected)) * acos(cos_n);
        var horizons = vec2<f32>(0.0);
        for (var side = 0; side < 2; side++) {
            let sgn = f32(side * 2 - 1);
            // Start at the tangent plane: nothing below it can occlude.
            let tangent_cos = cos(angle_n + sgn * HALF_PI);
            var horizon_cos = tangent_cos;
            for (var k = 0u; k < steps; k++) {
                let t = (f32(k) + jitter) / f32(steps);
                let offset = sgn * omega * max(t * radius_px, 1.0);
                let sample_pixel = vec2<i32>(floor(vec2<f32>(pixel) + 0.5 + offset));
                let q = view_position(sample_pixel);
                let delta = q - p;
                let len = length(delta);
                // Samples on (or within depth precision of) the tangent plane occlude nothing: without
                // this, reconstruction noise darkens flat ground seen at grazing angles.
                if (len < 1.0e-4 || dot(delta, n) < 0.01 * len + 2.0e-4 * distance) {
                    continue;
                }
                // Occluders count fully up to 0.8 of the radius and fade out by the radius (the
                // definition the reference integrates has a hard cut at the radius; the short fade
                // avoids a visible ring).
                let weight = clamp((radius - len) / (0.2 * radius), 0.0, 1.0);
                let c = mix(tangent_cos, dot(delta / len, v), weight);
                horizon_cos = max(horizon_cos, c);
            }
            horizons[side] = sgn * acos(clamp(horizon_cos, -1.0, 1.0));
        }
        let h0 = angle_n + max(horizons.x - angle_n, -HALF_PI);
        let h1 = angle_n + min(horizons.y - angle_n, HALF_PI);
        let sin_n = sin(angle_n);
        let arc = -cos(2.0 * h0 - angle_n) + cos_n + 2.0 * h0 * sin_n
            + -cos(2.0 * h1 - angle_n) + cos_n + 2.0 * h1 * sin_n;
        visibility += projected_len * 0.25 * arc;
        // The same integral with the horizons at the tangent plane (h = n ± π/2).
        open += projected_len * (cos_n + angle_n * sin_n);
    }
    visibility = select(1.0, clamp(visibility / open, 0.0, 1.0), open > 1.0e-4);
    return vec4<f32>(with_indoor(visibility, p, n), min(distance, FAR_M), 0.0, 0.0);
}

// Depth-aware 4×4 blur of the raw AO (the noise tiles 4×4): neighbours at a different distance (another
// surface) get no weight, so edges stay sharp.
@group(0) @binding(3) var ao_raw: texture_2d<f32>;

@fragment
fn fs_blur(@builtin(position) frag: vec4<f32>) -> @location(0) vec4<f32> {
    let centre = vec2<i32>(floor(frag.xy));
    let size = vec2<i32>(textureDimensions(ao_raw));
    let own = textureLoad(ao_raw, centre, 0).xy;
    var sum = 0.0;
    var total = 0.0;
    for (var j = -2; j < 2; j++) {
        for (var i = -2; i < 2; i++) {
            let c = clamp(centre + vec2<i32>(i, j), vec2<i32>(0), size - 1);
            let s = textureLoad(ao_raw, c, 0).xy;
            let w = max(1.0 - abs(s.y - own.y) / (0.05 * own.y + 0.1), 0.0);
            sum += s.x * w;
            total += w;
        }
    }
    let blurred = select(own.x, sum / total, total > 0.0);
    return vec4<f32>(blurred, own.y, 0.0, 0.0);
}
