// Heights and normals of a streamed terrain: tiles in slots of two texture arrays, found through a
// page table holding, for every tile position of the finest level, the finest tile on the GPU over
// it (appended to terrain.wgsl). Every tile holding a sample holds the same value.
//
// Normals come from the level the CPU holds whole (`proxy_normals`, as the in-memory path's
// texture) unless a finer tile is loaded there; the concavity always does (it is a landform-scale
// quantity, 25 m across, and a tile's own would be one-sided near its border). So a map that fits
// shades exactly as the in-memory path shades it.

@group(1) @binding(1) var heights: texture_2d_array<f32>;
@group(1) @binding(2) var normals: texture_2d_array<f32>;
@group(1) @binding(3) var normal_sampler: sampler;
@group(1) @binding(6) var pages: texture_2d<u32>;
@group(1) @binding(7) var proxy_normals: texture_2d<f32>;

// No tile over a page.
const NO_TILE: u32 = 0xffffffffu;

struct TileAt {
    slot: i32,
    // log2 of the tile's stride (samples between its samples).
    stride_log2: u32,
    // Grid coordinates of its first sample.
    origin: vec2<i32>,
    found: bool,
};

// The finest resident tile over grid point `probe`.
fn tile_at(probe: vec2<i32>) -> TileAt {
    let last = i32(terrain.page_side) - 1;
    let page = clamp(probe >> vec2<u32>(terrain.tile_cells_log2), vec2<i32>(0), vec2<i32>(last));
    let entry = textureLoad(pages, page, 0).r;
    var t: TileAt;
    t.found = entry != NO_TILE;
    t.slot = i32(entry & 0xffffu);
    t.stride_log2 = terrain.finest_level - min(entry >> 16u, terrain.finest_level);
    let span = vec2<u32>(t.stride_log2 + terrain.tile_cells_log2);
    t.origin = ((page << vec2<u32>(terrain.tile_cells_log2)) >> span) << span;
    return t;
}

fn load_height(g: vec2<i32>, probe: vec2<i32>) -> f32 {
    let last = i32(terrain.side) - 1;
    let t = tile_at(clamp(probe, vec2<i32>(0), vec2<i32>(last)));
    let n = i32(1u << terrain.tile_cells_log2);
    let local = (clamp(g, vec2<i32>(0), vec2<i32>(last)) - t.origin) >> vec2<u32>(t.stride_log2);
    return textureLoad(heights, clamp(local, vec2<i32>(0), vec2<i32>(n)), t.slot, 0).r;
}

fn packed_normal(ground_m: vec2<f32>) -> vec4<f32> {
    let s = ground_m / terrain.spacing_m;
    let proxy_uv = (s / f32(1u << terrain.proxy_stride_log2) + 0.5) * terrain.inv_side;
    let proxy = textureSampleLevel(proxy_normals, normal_sampler, proxy_uv, 0.0);
    let last = i32(terrain.side) - 1;
    let t = tile_at(clamp(vec2<i32>(floor(s)), vec2<i32>(0), vec2<i32>(last)));
    let local = (s - vec2<f32>(t.origin)) / f32(1u << t.stride_log2);
    let texels = f32((1u << terrain.tile_cells_log2) + 1u);
    // Sampled whether used or not: the sampler needs uniform control flow on some backends.
    let tile = textureSampleLevel(normals, normal_sampler, (local + 0.5) / texels, t.slot, 0.0);
    if (t.found && t.stride_log2 < terrain.proxy_stride_log2) {
        return vec4<f32>(tile.xyz, proxy.w);
    }
    return proxy;
}
