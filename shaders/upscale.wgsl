// Upscales the composited frame, drawn at a render scale below 1, to the window: bilinear
// (`fs_upscale_bilinear`, one tap: what a CPU rasteriser gets, src/render/upscale.rs) or Catmull-Rom
// (bicubic, sharper than bilinear and without its blur) in five bilinear taps: the four middle
// weights of each axis folded into one tap at their weighted centre, and the four corner taps,
// whose weights are small, left out and the rest renormalised (as temporal upsamplers do; nine
// taps cost 30-40 ms at 1280x720 on lavapipe). The source is sRGB, so the hardware decodes before
// filtering and the filter works in linear light.

@group(0) @binding(0) var source: texture_2d<f32>;
@group(0) @binding(1) var source_sampler: sampler;

struct UpscaleVs {
    @builtin(position) position: vec4<f32>,
    @location(0) uv: vec2<f32>,
};

@vertex
fn vs_fullscreen(@builtin(vertex_index) index: u32) -> UpscaleVs {
    let uv = vec2<f32>(f32((index << 1u) & 2u), f32(index & 2u));
    var out: UpscaleVs;
    out.position = vec4<f32>(uv * 2.0 - 1.0, 0.0, 1.0);
    out.uv = vec2<f32>(uv.x, 1.0 - uv.y);
    return out;
}

fn tap(uv: vec2<f32>) -> vec3<f32> {
    return textureSampleLevel(source, source_sampler, uv, 0.0).rgb;
}

@fragment
fn fs_upscale_bilinear(in: UpscaleVs) -> @location(0) vec4<f32> {
    return vec4<f32>(tap(in.uv), 1.0);
}

@fragment
fn fs_upscale(in: UpscaleVs) -> @location(0) vec4<f32> {
    let size = vec2<f32>(textureDimensions(source));
    let p = in.uv * size;
    let centre1 = floor(p - 0.5) + 0.5;
    let f = p - centre1;
    // Catmull-Rom weights of the four texels around p on each axis.
    let w0 = f * (-0.5 + f * (1.0 - 0.5 * f));
    let w1 = 1.0 + f * f * (-2.5 + 1.5 * f);
    let w2 = f * (0.5 + f * (2.0 - 1.5 * f));
    let w3 = f * f * (-0.5 + 0.5 * f);
    let w12 = w1 + w2;
    let t0 = (centre1 - 1.0) / size;
    let t12 = (centre1 + w2 / w12) / size;
    let t3 = (centre1 + 2.0) / size;
    let cross = vec4<f32>(w12.x * w0.y, w0.x * w12.y, w12.x * w12.y, w3.x * w12.y);
    let below = w12.x * w3.y;
    var c = tap(vec2<f32>(t12.x, t0.y)) * cross.x;
    c += tap(vec2<f32>(t0.x, t12.y)) * cross.y;
    c += tap(vec2<f32>(t12.x, t12.y)) * cross.z;
    c += tap(vec2<f32>(t3.x, t12.y)) * cross.w;
    c += tap(vec2<f32>(t12.x, t3.y)) * below;
    c /= cross.x + cross.y + cross.z + cross.w + below;
    // The negative lobes can overshoot below 0 at hard edges.
    return vec4<f32>(max(c, vec3<f32>(0.0)), 1.0);
}
