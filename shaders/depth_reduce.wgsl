// The frame-depth test's read-back (src/render/depth_reduce.rs): each texel of `fs_reduce` is the farthest depth
// (the smallest reversed-Z) of a 4 × 4 block of the static layer's depth, so the CPU copies a
// sixteenth of it and starts its farthest-depth pyramid two levels up. Exact: a minimum of the
// stored values, which pass through unchanged. Blocks at the right and bottom edges that reach past
// the image read its last column or row again (the sampler clamps), which lies in the block.

// A depth view bound as unfilterable float (GLSL cannot `textureLoad` a depth texture).
@group(0) @binding(0) var depth_texture: texture_2d<f32>;
// Clamp to edge; a gather does not filter.
@group(0) @binding(1) var clamp_sampler: sampler;

@vertex
fn vs_fullscreen(@builtin(vertex_index) index: u32) -> @builtin(position) vec4<f32> {
    let uv = vec2<f32>(f32((index << 1u) & 2u), f32(index & 2u));
    return vec4<f32>(uv * 2.0 - 1.0, 0.0, 1.0);
}

// A partial reduction's cells: CELL_TEXELS × CELL_TEXELS texels of the target each (the last row
// and column reach past it), 6 vertices a cell, row by row from the top. Their edges lie on
// texel edges, so a texel is drawn exactly when its cell is. Matches `CELL_TEXELS` in
// depth_reduce.rs.
const CELL_TEXELS: u32 = 8u;

@vertex
fn vs_cells(@builtin(vertex_index) index: u32) -> @builtin(position) vec4<f32> {
    // The target is the depth's size in 4 × 4 blocks, rounded up.
    let target_size = (textureDimensions(depth_texture) + vec2<u32>(3u)) / 4u;
    let across = (target_size.x + CELL_TEXELS - 1u) / CELL_TEXELS;
    let cell = index / 6u;
    var corners = array<vec2<u32>, 6>(
        vec2<u32>(0u, 0u), vec2<u32>(1u, 0u), vec2<u32>(0u, 1u),
        vec2<u32>(0u, 1u), vec2<u32>(1u, 0u), vec2<u32>(1u, 1u),
    );
    let texel = (vec2<u32>(cell % across, cell / across) + corners[index % 6u]) * CELL_TEXELS;
    let ndc = vec2<f32>(texel) / vec2<f32>(target_size) * 2.0 - 1.0;
    return vec4<f32>(ndc.x, -ndc.y, 0.0, 1.0);
}

// The target is R32Uint holding the float's bits: exact, and renderable on GL, where R32Float
// is not.
fn depth_bits(depth: f32) -> vec4<u32> {
    return vec4<u32>(bitcast<u32>(depth), 0u, 0u, 0u);
}

@fragment
fn fs_reduce(@builtin(position) frag: vec4<f32>) -> @location(0) vec4<u32> {
    let size = vec2<f32>(textureDimensions(depth_texture));
    let origin = floor(frag.xy) * 4.0;
    // Four gathers of 2 × 2 (on a CPU rasteriser a gather costs what one texel load does): a
    // gather at a texel corner returns the four texels around it.
    let a = textureGather(0, depth_texture, clamp_sampler, (origin + vec2<f32>(1.0, 1.0)) / size);
    let b = textureGather(0, depth_texture, clamp_sampler, (origin + vec2<f32>(3.0, 1.0)) / size);
    let c = textureGather(0, depth_texture, clamp_sampler, (origin + vec2<f32>(1.0, 3.0)) / size);
    let d = textureGather(0, depth_texture, clamp_sampler, (origin + vec2<f32>(3.0, 3.0)) / size);
    let m = min(min(a, b), min(c, d));
    return depth_bits(min(min(m.x, m.y), min(m.z, m.w)));
}

// The depth unchanged, one texel a pixel: how it is read back whole where depth textures cannot be
// copied (GL), for diagnostics and tests.
@fragment
fn fs_copy(@builtin(position) frag: vec4<f32>) -> @location(0) vec4<u32> {
    return depth_bits(textureLoad(depth_texture, vec2<i32>(floor(frag.xy)), 0).r);
}
