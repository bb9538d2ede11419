// The overlay's cached layer (egui's premultiplied colours, drawn once into a transparent texture
// while the panel does not change) blended over the frame: the pass is scissored to the panel's
// rectangle, and the blend state does `src + (1 − src.a) · dst`, as egui's own pass would.

@group(0) @binding(0) var layer: texture_2d<f32>;

@vertex
fn vs_fullscreen(@builtin(vertex_index) index: u32) -> @builtin(position) vec4<f32> {
    let uv = vec2<f32>(f32((index << 1u) & 2u), f32(index & 2u));
    return vec4<f32>(uv * 2.0 - 1.0, 0.0, 1.0);
}

@fragment
fn fs_layer(@builtin(position) frag: vec4<f32>) -> @location(0) vec4<f32> {
    return textureLoad(layer, vec2<i32>(floor(frag.xy)), 0);
}
