// Shared by every geometry pass; prepended to each shader file by the shader registry
// (src/render/shaders.rs), after sky.wgsl.

struct Frame {
    clip_from_world_rel: mat4x4<f32>,
    // Unit vector towards the sun; w unused.
    sun_dir: vec4<f32>,
    // Sun irradiance (rgb) on a surface facing it.
    sun_irradiance: vec4<f32>,
    // Constant sky radiance L_i (rgb) for the ambient term.
    sky_radiance: vec4<f32>,
    // rgb unused (fog fades to the sky's colour, `sky_radiance`), w = fog density at height 0, per metre.
    fog_color: vec4<f32>,
    // x = height falloff per metre, y = camera height (m), z = exposure, w unused.
    fog_params: vec4<f32>,
    // width, height, 1/width, 1/height (pixels).
    viewport: vec4<f32>,
    // x = near plane (m), yzw unused.
    depth_params: vec4<f32>,
};

@group(0) @binding(0) var<uniform> frame: Frame;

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
