// Terrain pass: every selected quadtree node draws the same (P+1)² grid patch, instanced.
// Positions are rebuilt from integer sample coordinates relative to a per-frame anchor sample near the
// camera, so neighbouring nodes compute bit-identical positions for shared vertices (no cracks) and large
// world coordinates never enter f32 (no shimmer). `common.wgsl` is prepended (Frame, fog, dither).

// Twin of `TerrainUniform` (src/render/gpu_data.rs).
struct TerrainUniform {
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
};

@group(1) @binding(0) var<uniform> terrain: TerrainUniform;
@group(1) @binding(1) var heights: texture_2d<f32>;
@group(1) @binding(2) var normals: texture_2d<f32>;
@group(1) @binding(3) var normal_sampler: sampler;
@group(1) @binding(4) var imagery: texture_2d_array<f32>;
@group(1) @binding(5) var imagery_sampler: sampler;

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
    @builtin(position) clip: vec4<f32>,
    @location(0) rel_pos_m: vec3<f32>,
    @location(1) normal_uv: vec2<f32>,
    // 0 at non-null vertices, 1 at null ones: any fragment with a positive value touches a null.
    @location(2) null_weight: f32,
    @location(3) @interpolate(flat) depth: u32,
    // Map-local ground position (m from sample (0, 0)): imagery and the ground material are
    // fixed to the ground, so they never swim as nodes change level, and stay precise far from
    // the world origin.
    @location(4) ground_m: vec2<f32>,
};

fn load_height(g: vec2<i32>) -> f32 {
    let last = i32(terrain.side) - 1;
    return textureLoad(heights, clamp(g, vec2<i32>(0), vec2<i32>(last)), 0).r;
}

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
    if (i == 0u && node.snap.x > 1u) {
        factor = node.snap.x;
        axis = 1;
    } else if (i == p && node.snap.y > 1u) {
        factor = node.snap.y;
        axis = 1;
    } else if (j == 0u && node.snap.z > 1u) {
        factor = node.snap.z;
    } else if (j == p && node.snap.w > 1u) {
        factor = node.snap.w;
    }
    var h = load_height(g);
    if (factor > 1u) {
        let coarse = i32(factor) * stride;
        let along = g[axis];
        let g0 = (along / coarse) * coarse;
        var a = g;
        a[axis] = g0;
        if (factor <= p) {
            // Collapse onto the neighbour's vertex below: shared edges then have identical vertices.
            g = a;
            h = load_height(g);
        } else {
            // The neighbour's cell is wider than this node: lie on its edge line (a T-junction).
            var b = a;
            b[axis] = g0 + coarse;
            let ha = load_height(a);
            let hb = load_height(b);
            let t = f32(along - g0) / f32(coarse);
            h = select(mix(ha, hb, t), -3.0e38, ha < NULL_BELOW || hb < NULL_BELOW);
        }
    }

    var out: VsOut;
    out.null_weight = select(0.0, 1.0, h < NULL_BELOW);
    let height = select(h, node.fallback_height_m, h < NULL_BELOW);
    let d = vec2<f32>(g - terrain.anchor_sample) * terrain.spacing_m;
    let rel = terrain.anchor_offset_m + vec3<f32>(d.x, height, d.y);
    out.clip = frame.clip_from_world_rel * vec4<f32>(rel, 1.0);
    out.rel_pos_m = rel;
    out.normal_uv = (vec2<f32>(g) + 0.5) * terrain.inv_side;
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

// The imagery at `uv` (0..1 over the image): its tile's layer, with gradients taken from the
// continuous image coordinates so mip selection does not jump at tile edges.
fn sample_imagery(uv: vec2<f32>) -> vec4<f32> {
    let p = uv * terrain.imagery_texels;
    let dx = dpdx(p) / terrain.imagery_tile_texels;
    let dy = dpdy(p) / terrain.imagery_tile_texels;
    let last = vec2<i32>(i32(terrain.imagery_tiles_x), i32(terrain.imagery_tiles_y)) - 1;
    let tile = clamp(vec2<i32>(floor(p / terrain.imagery_content_texels)), vec2<i32>(0), last);
    let local = p - vec2<f32>(tile) * terrain.imagery_content_texels + terrain.imagery_border_texels;
    let layer = tile.y * i32(terrain.imagery_tiles_x) + tile.x;
    return textureSampleGrad(imagery, imagery_sampler, local / terrain.imagery_tile_texels, layer, dx, dy);
}

@fragment
fn fs_main(in: VsOut) -> Shaded {
    let packed = textureSampleLevel(normals, normal_sampler, in.normal_uv, 0.0);
    let n = normalize(packed.xyz);
    // Sampled before the discard: derivatives need uniform control flow.
    let uv = (in.ground_m - terrain.imagery_min_m) * terrain.imagery_inv_size_m;
    let photo = sample_imagery(uv);
    if (in.null_weight > 0.0) {
        discard;
    }
    let height_m = in.rel_pos_m.y + frame.camera_height_m;
    var base = albedo(n, packed.w, height_m, in.ground_m, length(in.rel_pos_m));
    let inside = all(uv >= vec2<f32>(0.0)) && all(uv <= vec2<f32>(1.0));
    if (terrain.imagery_on == 1u && inside) {
        base = mix(base, photo.rgb, photo.a);
    }
    if (terrain.debug_view == 1u) {
        base = lod_colour(in.depth) * 0.6;
    }
    let l = frame.sun_dir;
    let sun = frame.sun_irradiance * max(dot(n, l), 0.0) * terrain_sun_visibility(in.rel_pos_m)
        * object_sun_visibility(in.rel_pos_m, n);
    // Eq. 3: constant sky radiance L_i times the cosine-weighted visible part of the hemisphere. The
    // composite multiplies in V, the AO pass's near-field visibility (within its radius);
    // (0.5 + 0.5 n.y) is the far field, the part of the hemisphere above the horizon plane.
    let sky = frame.sky_radiance * 3.14159265 * (0.5 + 0.5 * n.y);
    let k = base / 3.14159265 * frame.exposure;
    return shaded(k * sun, k * sky, in.rel_pos_m);
}
