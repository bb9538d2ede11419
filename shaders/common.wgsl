// Shared by every geometry pass; prepended to each shader file by the shader registry
// (src/render/shaders.rs), after sky.wgsl.

// Twin of `FrameUniform` (src/render/gpu_data.rs; a test checks every field's offset).
struct Frame {
    clip_from_world_rel: mat4x4<f32>,
    // Unit vector towards the sun.
    sun_dir: vec3<f32>,
    // Multiplies the final radiance.
    exposure: f32,
    // Sun irradiance on a surface facing it.
    sun_irradiance: vec3<f32>,
    // Fog density at height 0, per metre (the fog fades to the sky's colour).
    fog_density_per_m: f32,
    // Constant sky radiance L_i for the ambient term.
    sky_radiance: vec3<f32>,
    // Fog height falloff, per metre.
    fog_falloff_per_m: f32,
    // Camera height above the map's origin (m).
    camera_height_m: f32,
};

@group(0) @binding(0) var<uniform> frame: Frame;

// Exponential height fog: transmittance along the ray from the camera to a camera-relative point.
fn fog_transmittance(rel: vec3<f32>) -> f32 {
    let density = frame.fog_density_per_m;
    let falloff = frame.fog_falloff_per_m;
    let distance = length(rel);
    let dy = rel.y * falloff;
    var integral = 1.0;
    if (abs(dy) > 1.0e-4) {
        integral = (1.0 - exp(-dy)) / dy;
    }
    let optical_depth = density * exp(-falloff * frame.camera_height_m) * integral * distance;
    return exp(-max(optical_depth, 0.0));
}

// Interleaved gradient noise (Jimenez 2014) in [0, 1): a stable per-pixel threshold for screen-door
// transparency and LOD cross-fades. Two draws of one pixel see the same value, so complementary
// ranges cover every pixel exactly once.
fn dither(pixel: vec2<f32>) -> f32 {
    return fract(52.9829189 * fract(dot(floor(pixel), vec2<f32>(0.06711056, 0.00583715))));
}
