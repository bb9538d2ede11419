// egui's meshes (src/render/egui_painter.rs): each vertex's colour (sRGB-encoded, premultiplied
// alpha) times its texture's texel, blended premultiplied over the target. No branches and no
// dithering: egui-wgpu's own shader tests uniforms for dithering and for a manual bilinear filter
// with integer wrapping, and on lavapipe those branches made a panel redraw about 2.4 times slower
// (README, "Overlay"). Self-contained.

// The screen's size in egui points.
struct Screen {
    size_points: vec2<f32>,
    unused: vec2<f32>,
};

@group(0) @binding(0) var<uniform> screen: Screen;
// An egui texture (the font atlas or an image), its texels sRGB-encoded and premultiplied, stored
// as plain Rgba8Unorm so that sampling returns them as encoded.
@group(1) @binding(0) var egui_texture: texture_2d<f32>;
@group(1) @binding(1) var egui_sampler: sampler;

struct PaintVs {
    @builtin(position) position: vec4<f32>,
    @location(0) uv: vec2<f32>,
    // sRGB-encoded, premultiplied.
    @location(1) colour: vec4<f32>,
};

@vertex
fn vs_paint(@location(0) pos: vec2<f32>, @location(1) uv: vec2<f32>, @location(2) colour: u32) -> PaintVs {
    var out: PaintVs;
    out.position = vec4<f32>(2.0 * pos.x / screen.size_points.x - 1.0, 1.0 - 2.0 * pos.y / screen.size_points.y, 0.0, 1.0);
    out.uv = uv;
    // Colour32 is r, g, b, a in byte order: the first byte is the low one.
    out.colour = unpack4x8unorm(colour);
    return out;
}

fn painted(in: PaintVs) -> vec4<f32> {
    return in.colour * textureSample(egui_texture, egui_sampler, in.uv);
}

// Targets that store what they are given (Rgba8Unorm, or a linear view of an sRGB surface): egui's
// colours as they are, blended in sRGB space as egui intends.
@fragment
fn fs_encoded_target(in: PaintVs) -> @location(0) vec4<f32> {
    return painted(in);
}

// sRGB targets, which encode what they are given: decoded first, so that they store egui's colours.
@fragment
fn fs_srgb_target(in: PaintVs) -> @location(0) vec4<f32> {
    let c = painted(in);
    let low = c.rgb / 12.92;
    let high = pow((c.rgb + 0.055) / 1.055, vec3<f32>(2.4));
    return vec4<f32>(select(high, low, c.rgb < vec3<f32>(0.04045)), c.a);
}
