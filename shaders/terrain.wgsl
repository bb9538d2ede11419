// Terrain pass: every selected quadtree node draws the same (P+1)² grid patch, instanced.
// Positions are rebuilt from integer sample coordinates relative to a per-frame anchor sample near the
// camera, so neighbouring nodes compute bit-identical positions for shared vertices (no cracks) and large
// world coordinates never enter f32 (no shimmer). `common.wgsl` is prepended (Frame, fog, dither).
//
// Shading is deferred: the patches are drawn depth-only (`fs_depth`), then one full-screen pass
// (`vs_resolve`, `fs_resolve`) shades each terrain pixel once from that depth, before the trees and
// buildings are drawn over it. A CPU rasteriser shades whole 4×4 blocks of every small triangle it
// touches, and the terrain's triangles are a few pixels each, so shading them as drawn cost several
// times the pixels. `fs_main` shades as drawn, for the LOD-colour and wireframe views.

// Twin of `TerrainUniform` (src/render/gpu_data.rs).
struct TerrainUniform {
    // Camera-relative world position from clip space (the inverse of frame.clip_from_world_rel).
    world_rel_from_clip: mat4x4<f32>,
    // World position of the anchor sample at height 0, minus the camera position (metres).
    anchor_offset_m: vec3<f32>,
    // 1 / samples per side.
    inv_side: f32,
    // Grid coordinates (x, z) of the anchor sample.
    anchor_sample: vec2<i32>,
    // x, z sample spacing (m).
    spacing_m: vec2<f32>,
    // Cells per side of the patch P.
    patch_cells: u32,
    // 0 shaded, 1 LOD level colours.
    debug_view: u32,
    // Samples per side of the map.
    side: u32,
    // 1 when imagery is draped.
    imagery_on: u32,
    // Lowest and highest height of the map (m), for elevation tinting.
    height_range_m: vec2<f32>,
    // Local metres (from sample (0, 0)) of the imagery's north-west corner, and 1 / its size.
    imagery_min_m: vec2<f32>,
    imagery_inv_size_m: vec2<f32>,
    // The imagery's size in texels, each array layer's, and image texels per tile step.
    imagery_texels: vec2<f32>,
    imagery_tile_texels: vec2<f32>,
    imagery_content_texels: vec2<f32>,
    // Texels of neighbour border around each tile's content.
    imagery_border_texels: f32,
    // Tiles across and down (layer = row × across + column).
    imagery_tiles_x: u32,
    imagery_tiles_y: u32,
    // Streamed terrain only: log2 of a tile's cells, the finest level, pages per side, and log2 of
    // the stride of the level held whole (whose normals serve where no finer tile is loaded; its
    // samples per side are 1 / inv_side).
    tile_cells_log2: u32,
    finest_level: u32,
    page_side: u32,
    proxy_stride_log2: u32,
};

@group(1) @binding(0) var<uniform> terrain: TerrainUniform;
// Bindings 1–3 (and 6), `load_height` and `packed_normal` come from where the heights live:
// `terrain_grid.wgsl` (one texture) or `terrain_tiles.wgsl` (a streamed tile atlas), appended.
@group(1) @binding(4) var imagery: texture_2d_array<f32>;
@group(1) @binding(5) var imagery_sampler: sampler;
// Off for terrains without imagery (every bundled scene): the pipelines are then built without the
// imagery code, which a CPU rasteriser runs under masks even where `imagery_on` is 0 — in the
// deferred shading that is four neighbour reconstructions and a filtered array fetch per pixel.
// Every read of `imagery` sits in an `if (IMAGERY)` of its own (a unit test checks:
// src/render/override_guard_check.rs).
override IMAGERY: bool = true;

// Null samples are stored as -3e38: WGSL implementations may assume floats are never NaN.
const NULL_BELOW: f32 = -1.0e38;

struct NodeInstance {
    @location(0) origin_sample: vec2<i32>,
    // x = stride in samples between vertices, y = quadtree depth.
    @location(1) stride_depth: vec2<u32>,
    // Snap factor per edge (west, east, north, south), in this node's vertices; 1 = no stitching.
    @location(2) snap: vec4<u32>,
    // Finite height for null vertices (their triangles are discarded anyway).
    @location(3) fallback_height_m: f32,
};

struct VsOut {
    // Invariant: the first and second pass draw nodes with different pipelines, whose depths the
    // deferred shading must find bit for bit the same.
    @invariant @builtin(position) clip: vec4<f32>,
    @location(0) rel_pos_m: vec3<f32>,
    // 0 at non-null vertices, 1 at null ones: any fragment with a positive value touches a null.
    @location(2) null_weight: f32,
    @location(3) @interpolate(flat) depth: u32,
    // Map-local ground position (m from sample (0, 0)): imagery and the ground material are
    // fixed to the ground, so they never swim as nodes change level, and stay precise far from
    // the world origin.
    @location(4) ground_m: vec2<f32>,
};

@vertex
fn vs_main(@builtin(vertex_index) vertex_index: u32, node: NodeInstance) -> VsOut {
    let p = terrain.patch_cells;
    let i = vertex_index % (p + 1u);
    let j = vertex_index / (p + 1u);
    let stride = i32(node.stride_depth.x);
    var g = node.origin_sample + vec2<i32>(i32(i), i32(j)) * stride;

    // Seams: a vertex on an edge whose neighbour is coarser moves onto the neighbour's edge.
    // West/east edges run along z, north/south along x.
    var factor = 1u;
    var axis = 0;
    // The neighbour's side: one sample across this edge, towards it (x, z).
    var across = vec2<i32>(0);
    if (i == 0u && node.snap.x > 1u) {
        factor = node.snap.x;
        axis = 1;
        across = vec2<i32>(-1, 0);
    } else if (i == p && node.snap.y > 1u) {
        factor = node.snap.y;
        axis = 1;
    } else if (j == 0u && node.snap.z > 1u) {
        factor = node.snap.z;
        across = vec2<i32>(0, -1);
    } else if (j == p && node.snap.w > 1u) {
        factor = node.snap.w;
    }
    // A streamed terrain reads each sample from the tile over a point (`probe`) of a node that
    // draws it, less than a sample away: a sample on an edge is also in the neighbours' tiles,
    // which may be coarser and not hold it. (East and south edges need no step: a point on a
    // boundary belongs to the cell beyond it.)
    let last_in_node = node.origin_sample + vec2<i32>(i32(p) * stride - 1);
    // The height is `mix(h(a), h(b), t)`: one sample (b = a, t = 0) except on a T-junction. Every
    // vertex reads exactly two samples, chosen by the branches: a CPU rasteriser runs both sides
    // of a branch under masks, so loads inside them were paid by every vertex (four per vertex).
    var a = g;
    var probe_a = clamp(g, node.origin_sample, last_in_node);
    var b = a;
    var probe_b = probe_a;
    var t = 0.0;
    if (factor > 1u) {
        let coarse = i32(factor) * stride;
        let along = g[axis];
        let g0 = (along / coarse) * coarse;
        a[axis] = g0;
        if (factor <= p) {
            // Collapse onto the neighbour's vertex below: shared edges then have identical vertices.
            g = a;
            probe_a = clamp(a, node.origin_sample, last_in_node);
            b = a;
            probe_b = probe_a;
        } else {
            // The neighbour's cell is wider than this node: lie on its edge line (a T-junction),
            // reading its two vertices from inside that cell.
            b = a;
            b[axis] = g0 + coarse;
            probe_a = a + across;
            probe_b = b + across;
            probe_b[axis] = g0 + coarse - 1;
            t = f32(along - g0) / f32(coarse);
        }
    }
    let ha = load_height(a, probe_a);
    let hb = load_height(b, probe_b);
    let h = select(select(mix(ha, hb, t), ha, t == 0.0), -3.0e38, ha < NULL_BELOW || hb < NULL_BELOW);

    var out: VsOut;
    out.null_weight = select(0.0, 1.0, h < NULL_BELOW);
    let height = select(h, node.fallback_height_m, h < NULL_BELOW);
    let d = vec2<f32>(g - terrain.anchor_sample) * terrain.spacing_m;
    let rel = terrain.anchor_offset_m + vec3<f32>(d.x, height, d.y);
    out.clip = frame.clip_from_world_rel * vec4<f32>(rel, 1.0);
    out.rel_pos_m = rel;
    out.depth = node.stride_depth.y;
    out.ground_m = vec2<f32>(g) * terrain.spacing_m;
    return out;
}

fn lod_colour(depth: u32) -> vec3<f32> {
    // Ten colours, so a terrain's levels (seven for 4097² in 64-cell patches) never share one.
    let palette = array<vec3<f32>, 10>(
        vec3<f32>(0.9, 0.2, 0.2), vec3<f32>(0.9, 0.6, 0.1), vec3<f32>(0.8, 0.9, 0.2),
        vec3<f32>(0.2, 0.8, 0.3), vec3<f32>(0.2, 0.6, 0.9), vec3<f32>(0.6, 0.3, 0.9),
        vec3<f32>(0.9, 0.9, 0.9), vec3<f32>(0.1, 0.9, 0.9), vec3<f32>(0.9, 0.3, 0.7),
        vec3<f32>(0.5, 0.3, 0.1));
    return palette[depth % 10u];
}

// Value noise in [0, 1] on a unit lattice (integer hash, so it is the same on every backend).
fn hash2(p: vec2<i32>) -> f32 {
    var h = u32(p.x) * 374761393u + u32(p.y) * 668265263u;
    h = (h ^ (h >> 13u)) * 1274126177u;
    return f32(h ^ (h >> 16u)) / 4294967295.0;
}

fn value_noise(p: vec2<f32>) -> f32 {
    let i = vec2<i32>(floor(p));
    let f = fract(p);
    let u = f * f * (3.0 - 2.0 * f);
    let a = hash2(i);
    let b = hash2(i + vec2<i32>(1, 0));
    let c = hash2(i + vec2<i32>(0, 1));
    let d = hash2(i + vec2<i32>(1, 1));
    return mix(mix(a, b, u.x), mix(c, d, u.x), u.y);
}

// The ground without imagery: grass and soil varying at field scale (≈ 90 m and 23 m), lusher in
// gullies and drier on ridges (concavity, baked into the normal texture's w), rock on steep faces
// (the threshold itself varies so rock edges are ragged), drier grass high up, and a metre-scale
// mottle that fades out by 150 m, before it could alias.
fn albedo(n: vec3<f32>, concavity: f32, height_m: f32, ground_m: vec2<f32>, distance_m: f32) -> vec3<f32> {
    let range = max(terrain.height_range_m.y - terrain.height_range_m.x, 1.0);
    let elevation = clamp((height_m - terrain.height_range_m.x) / range, 0.0, 1.0);
    let macro_n = 0.6 * value_noise(ground_m * (1.0 / 90.0)) + 0.4 * value_noise(ground_m * (1.0 / 23.0));
    let lush = vec3<f32>(0.13, 0.22, 0.06);
    let dry = vec3<f32>(0.30, 0.29, 0.14);
    let soil = vec3<f32>(0.27, 0.21, 0.14);
    var ground = mix(lush, dry, clamp(elevation * 0.8 + (macro_n - 0.5) * 0.7, 0.0, 1.0));
    ground = mix(ground, soil, smoothstep(0.62, 0.8, macro_n) * 0.6);
    // Gullies and hollows (concavity > 0) hold water: lusher; ridges and knolls are drier.
    ground = mix(ground, lush * 0.85, smoothstep(0.15, 0.6, concavity) * 0.7);
    ground = mix(ground, dry, smoothstep(0.15, 0.6, -concavity) * 0.5);
    let rock = vec3<f32>(0.34, 0.31, 0.28) * (0.85 + 0.3 * value_noise(ground_m * (1.0 / 7.0)));
    let slope = 1.0 - n.y;
    // Rock where steep, and a little sooner on ridges, where soil is thin.
    let steep = smoothstep(0.16, 0.40, slope + (macro_n - 0.5) * 0.12 + max(-concavity, 0.0) * 0.08);
    var base = mix(ground, rock, steep);
    let fine = value_noise(ground_m * (1.0 / 1.3)) - 0.5;
    base = base * (1.0 + 0.35 * fine * (1.0 - smoothstep(40.0, 150.0, distance_m)));
    return base;
}

// The imagery's coordinates (0..1 over the image) at map-local ground position `ground_m`.
fn imagery_uv(ground_m: vec2<f32>) -> vec2<f32> {
    return (ground_m - terrain.imagery_min_m) * terrain.imagery_inv_size_m;
}

// The imagery at `uv` (0..1 over the image), whose change across one pixel is `duv_dx`, `duv_dy`:
// its tile's layer, with gradients taken from the continuous image coordinates so mip selection
// does not jump at tile edges.
fn sample_imagery(uv: vec2<f32>, duv_dx: vec2<f32>, duv_dy: vec2<f32>) -> vec4<f32> {
    let p = uv * terrain.imagery_texels;
    let dx = duv_dx * terrain.imagery_texels / terrain.imagery_tile_texels;
    let dy = duv_dy * terrain.imagery_texels / terrain.imagery_tile_texels;
    let last = vec2<i32>(i32(terrain.imagery_tiles_x), i32(terrain.imagery_tiles_y)) - 1;
    let tile = clamp(vec2<i32>(floor(p / terrain.imagery_content_texels)), vec2<i32>(0), last);
    let local = p - vec2<f32>(tile) * terrain.imagery_content_texels + terrain.imagery_border_texels;
    let layer = tile.y * i32(terrain.imagery_tiles_x) + tile.x;
    return textureSampleGrad(imagery, imagery_sampler, local / terrain.imagery_tile_texels, layer, dx, dy);
}

// What the lighting needs of the ground at a point: its normal and base colour.
struct Ground {
    n: vec3<f32>,
    base: vec3<f32>,
};

// The ground at camera-relative point `rel` over map-local position `ground_m`; `photo` is the
// imagery there (unused without imagery).
fn ground_at(rel: vec3<f32>, ground_m: vec2<f32>, photo: vec4<f32>) -> Ground {
    let packed = packed_normal(ground_m);
    var g: Ground;
    g.n = normalize(packed.xyz);
    let height_m = rel.y + frame.camera_height_m;
    g.base = albedo(g.n, packed.w, height_m, ground_m, length(rel));
    let uv = imagery_uv(ground_m);
    let inside = all(uv >= vec2<f32>(0.0)) && all(uv <= vec2<f32>(1.0));
    if (IMAGERY) {
        if (opaque(terrain.imagery_on, rel.y) == 1u && inside) {
            g.base = mix(g.base, photo.rgb, photo.a);
        }
    }
    return g;
}

// Sun and sky on the ground at `rel`, fogged towards `inscatter` (the sky's colour in its direction).
fn light_ground(g: Ground, rel: vec3<f32>, inscatter: vec3<f32>) -> Shaded {
    let l = frame.sun_dir;
    let sun = frame.sun_irradiance * max(dot(g.n, l), 0.0) * terrain_sun_visibility(rel)
        * object_sun_visibility(rel, g.n);
    // Eq. 3: constant sky radiance L_i times the cosine-weighted visible part of the hemisphere. The
    // composite multiplies in V, the AO pass's near-field visibility (within its radius);
    // (0.5 + 0.5 n.y) is the far field, the part of the hemisphere above the horizon plane.
    let sky = frame.sky_radiance * 3.14159265 * (0.5 + 0.5 * g.n.y);
    let k = g.base / 3.14159265 * frame.exposure;
    return shaded_towards(k * sun, k * sky, rel, inscatter);
}

// Shaded as drawn: the LOD-colour and wireframe views.
@fragment
fn fs_main(in: VsOut) -> Shaded {
    // Derivatives before the discard: they need uniform control flow.
    let uv = imagery_uv(in.ground_m);
    let duv_dx = dpdx(uv);
    let duv_dy = dpdy(uv);
    var photo = vec4<f32>(0.0);
    if (IMAGERY) {
        photo = sample_imagery(uv, duv_dx, duv_dy);
    }
    if (in.null_weight > 0.0) {
        discard;
    }
    var g = ground_at(in.rel_pos_m, in.ground_m, photo);
    if (opaque(terrain.debug_view, in.clip.w) == 1u) {
        g.base = lod_colour(in.depth) * 0.6;
    }
    return light_ground(g, in.rel_pos_m, sky_inscatter(view_direction(in.rel_pos_m)));
}

// Depth only: the deferred pass shades what this leaves in front.
@fragment
fn fs_depth(in: VsOut) {
    if (in.null_weight > 0.0) {
        discard;
    }
}

// The same for the second pass's nodes (those the frame-depth test could not hide), marking the
// pixels they win for `fs_resolve_marked`.
@fragment
fn fs_depth_marked(in: VsOut) -> @location(0) vec4<f32> {
    if (in.null_weight > 0.0) {
        discard;
    }
    return vec4<f32>(1.0);
}

// The static layer's depth after `fs_depth`, as a plain float texture (GLSL cannot `textureLoad` a
// depth texture).
@group(3) @binding(0) var scene_depth: texture_2d<f32>;
// 1 where the second pass's nodes won the depth test (`fs_depth_marked`), else 0.
@group(3) @binding(1) var second_pass_mark: texture_2d<f32>;

// The resolve pass covers the screen with the sky grid (sky.wgsl) so the sky's colour, which the
// fog fades to, is read per vertex, as the composite reads the sky.

struct ResolveVs {
    @builtin(position) position: vec4<f32>,
    @location(0) ndc: vec2<f32>,
    @location(1) inscatter: vec3<f32>,
};

@vertex
fn vs_resolve(@builtin(vertex_index) index: u32) -> ResolveVs {
    var out: ResolveVs;
    out.ndc = sky_grid_ndc(index);
    out.position = vec4<f32>(out.ndc, 0.0, 1.0);
    // A point on the near plane (reversed-Z: depth 1) gives the direction through this vertex.
    out.inscatter = sky_inscatter(normalize(rel_at(out.ndc, 1.0)));
    return out;
}

// The camera-relative point at normalised device coordinates `ndc` and depth `depth`.
fn rel_at(ndc: vec2<f32>, depth: f32) -> vec3<f32> {
    let p = terrain.world_rel_from_clip * vec4<f32>(ndc, depth, 1.0);
    return p.xyz / p.w;
}

// Map-local ground position (m from sample (0, 0)) under camera-relative point `rel`.
fn ground_under(rel: vec3<f32>) -> vec2<f32> {
    return vec2<f32>(terrain.anchor_sample) * terrain.spacing_m + (rel.xz - terrain.anchor_offset_m.xz);
}

// Ground position at the pixel `offset` away, or a huge one where that pixel is sky.
fn neighbour_ground(pixel: vec2<i32>, offset: vec2<i32>, ndc: vec2<f32>, ndc_step: vec2<f32>) -> vec2<f32> {
    let last = vec2<i32>(textureDimensions(scene_depth)) - 1;
    let q = clamp(pixel + offset, vec2<i32>(0), last);
    let depth = textureLoad(scene_depth, q, 0).r;
    if (depth <= 0.0 || all(q == pixel)) {
        return vec2<f32>(1.0e30);
    }
    return ground_under(rel_at(ndc + vec2<f32>(q - pixel) * ndc_step, depth));
}

// The smaller of two one-sided differences: the side that stays on the same surface, so the
// imagery's mip level does not jump where a pixel's neighbour lies on another ridge or the sky.
fn one_sided(ahead: vec2<f32>, behind: vec2<f32>) -> vec2<f32> {
    return select(behind, ahead, dot(ahead, ahead) < dot(behind, behind));
}

// Deferred shading of every pixel the terrain's depth pass left in front (trees and buildings are
// drawn over it afterwards).
@fragment
fn fs_resolve(in: ResolveVs) -> Shaded {
    // The change of ndc across one pixel (constant over the screen).
    let ndc_step = vec2<f32>(dpdx(in.ndc.x), dpdy(in.ndc.y));
    return resolve(in, ndc_step);
}

// The second pass's shading: `fs_resolve` where the second pass's nodes are in front (the mark),
// nothing elsewhere (the first pass's trees there, and its terrain, are shaded already).
@fragment
fn fs_resolve_marked(in: ResolveVs) -> Shaded {
    let ndc_step = vec2<f32>(dpdx(in.ndc.x), dpdy(in.ndc.y));
    if (textureLoad(second_pass_mark, vec2<i32>(floor(in.position.xy)), 0).r == 0.0) {
        discard;
    }
    return resolve(in, ndc_step);
}

fn resolve(in: ResolveVs, ndc_step: vec2<f32>) -> Shaded {
    let pixel = vec2<i32>(floor(in.position.xy));
    // Only terrain pixels get here (depth > 0): the pipeline's depth test keeps the sky out.
    let depth = textureLoad(scene_depth, pixel, 0).r;
    let rel = rel_at(in.ndc, depth);
    let ground_m = ground_under(rel);
    var photo = vec4<f32>(0.0);
    if (IMAGERY) {
        if (opaque(terrain.imagery_on, rel.y) == 1u) {
            let dx = one_sided(neighbour_ground(pixel, vec2<i32>(1, 0), in.ndc, ndc_step) - ground_m,
                ground_m - neighbour_ground(pixel, vec2<i32>(-1, 0), in.ndc, ndc_step));
            let dy = one_sided(neighbour_ground(pixel, vec2<i32>(0, 1), in.ndc, ndc_step) - ground_m,
                ground_m - neighbour_ground(pixel, vec2<i32>(0, -1), in.ndc, ndc_step));
            let inv = terrain.imagery_inv_size_m;
            photo = sample_imagery(imagery_uv(ground_m), dx * inv, dy * inv);
        }
    }
    return light_ground(ground_at(rel, ground_m, photo), rel, in.inscatter);
}
