// Shared by every pass; prepended to each shader file by the shader registry (src/render/shaders.rs).

struct Frame {
    clip_from_world_rel: mat4x4<f32>,
    // Unit vector towards the sun; w unused.
    sun_dir: vec4<f32>,
    // Sun irradiance (rgb) on a surface facing it.
    sun_irradiance: vec4<f32>,
    // Constant sky radiance L_i (rgb) for the ambient term.
    sky_radiance: vec4<f32>,
    // Fog colour (rgb), w = fog density at height 0, per metre.
    fog_color: vec4<f32>,
    // x = height falloff per metre, y = camera height (m), z = exposure, w unused.
    fog_params: vec4<f32>,
    // width, height, 1/width, 1/height (pixels).
    viewport: vec4<f32>,
    // x = near plane (m), yzw unused.
    depth_params: vec4<f32>,
};

@group(0) @binding(0) var<uniform> frame: Frame;

// What a geometry pass writes: the light that needs no AO (sun, and fog in front of the surface), and
// the sky term still to be multiplied by the AO visibility V (eq. 3), already attenuated by the fog.
// The composite pass (composite.wgsl) adds them: colour + ambient · V.
struct Shaded {
    @location(0) color: vec4<f32>,
    @location(1) ambient: vec4<f32>,
};

// Splits `mix(fog, direct + ambient · V, t)` into its V-free and V-scaled parts.
fn shaded(direct: vec3<f32>, ambient: vec3<f32>, rel_pos_m: vec3<f32>) -> Shaded {
    let t = fog_transmittance(rel_pos_m);
    var out: Shaded;
    out.color = vec4<f32>(mix(frame.fog_color.rgb, direct, t), 1.0);
    out.ambient = vec4<f32>(ambient * t, 1.0);
    return out;
}

// Exponential height fog: transmittance along the ray from the camera to a camera-relative point.
fn fog_transmittance(rel: vec3<f32>) -> f32 {
    let density = frame.fog_color.w;
    let falloff = frame.fog_params.x;
    let distance = length(rel);
    let dy = rel.y * falloff;
    var integral = 1.0;
    if (abs(dy) > 1.0e-4) {
        integral = (1.0 - exp(-dy)) / dy;
    }
    let optical_depth = density * exp(-falloff * frame.fog_params.y) * integral * distance;
    return exp(-max(optical_depth, 0.0));
}

// Interleaved gradient noise (Jimenez 2014) in [0, 1): a stable per-pixel threshold for screen-door
// transparency and LOD cross-fades. Two draws of one pixel see the same value, so complementary
// ranges cover every pixel exactly once.
fn dither(pixel: vec2<f32>) -> f32 {
    return fract(52.9829189 * fract(dot(floor(pixel), vec2<f32>(0.06711056, 0.00583715))));
}
