// Copies the static layer (colour, ambient, depth Ds) into the movers' layer as the first draw of
// the movers' pass, where the device cannot `copy_texture_to_texture` a depth texture (GL: its copy
// reads through a framebuffer, and a depth texture is no colour attachment); elsewhere texture
// copies do it, cheaper. The values
// pass through unchanged: 16-bit floats into the same format, Ds written as `frag_depth` into the
// same Depth32Float.

@group(0) @binding(0) var static_color: texture_2d<f32>;
@group(0) @binding(1) var static_ambient: texture_2d<f32>;
// A depth view bound as unfilterable float (GLSL cannot `textureLoad` a depth texture).
@group(0) @binding(2) var static_depth: texture_2d<f32>;

@vertex
fn vs_fullscreen(@builtin(vertex_index) index: u32) -> @builtin(position) vec4<f32> {
    let uv = vec2<f32>(f32((index << 1u) & 2u), f32(index & 2u));
    return vec4<f32>(uv * 2.0 - 1.0, 0.0, 1.0);
}

struct LayerTexel {
    @location(0) color: vec4<f32>,
    @location(1) ambient: vec4<f32>,
    @builtin(frag_depth) depth: f32,
};

@fragment
fn fs_copy(@builtin(position) frag: vec4<f32>) -> LayerTexel {
    let pixel = vec2<i32>(floor(frag.xy));
    var out: LayerTexel;
    out.color = textureLoad(static_color, pixel, 0);
    out.ambient = textureLoad(static_ambient, pixel, 0);
    out.depth = textureLoad(static_depth, pixel, 0).r;
    return out;
}
