//! The quadtree LOD pyramid over a (2^n+1)² heightmap: per node, its height bounds and the geometric
//! error of the surface it draws.
//!
//! Every node draws the same `patch_cells × patch_cells` grid patch; a node at depth `d` samples the
//! heightmap every `stride = 2^(leaf_depth - d)` samples. Each grid quad is split along the diagonal from
//! its (0,0) to its (1,1) corner, exactly as the GPU patch is (see `render::terrain_pass`), so the error
//! measured here is the error of what is drawn.
//!
//! Error of a node, metres: the largest vertical distance between a full-resolution sample it covers and
//! its drawn surface. Where null samples make the coarse surface cover more or less ground than the full
//! resolution does (the edge of real data), the error is the size of that coarse cell
//! (`hypot(stride·dx, stride·dz, local relief)`), which bounds how far the silhouette can move.
//! Errors are made monotone (a parent is at least as large as each child), so the selection can stop
//! at the first node that is good enough.

use glam::DVec3;
use rayon::prelude::*;

use super::heightmap::Heightmap;

/// Default cells per patch side. 32 keeps the node count small (4097² → 21,845 nodes, so selection stays
/// far under 0.5 ms) while each instance still carries 2,048 triangles, which amortises per-instance cost.
pub const DEFAULT_PATCH_CELLS: u32 = 32;

/// Cells per patch side of an in-memory terrain drawn by a CPU rasteriser (chosen by
/// `Gpu::terrain_patch_cells`): its cost is per triangle, and 8-cell patches draw fewer of them at
/// the same τ (4097² → 349,525 nodes; the selection about 0.5 ms a frame on one core, flying over
/// Shennongjia, against 0.07 ms with 32 cells).
pub const CPU_RASTERISER_PATCH_CELLS: u32 = 8;

/// Where a node sits in the quadtree.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct NodeId {
    /// 0 is the root.
    pub depth: u32,
    pub x: u32,
    pub z: u32,
}

/// What the pyramid stores per node.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NodeBounds {
    /// Lowest and highest non-null height covered, metres; `min_m > max_m` when every sample is null.
    pub min_m: f32,
    pub max_m: f32,
    /// Geometric error of the surface this node draws, metres (0 at leaves).
    pub error_m: f32,
}

impl NodeBounds {
    /// True when the node covers no non-null sample and so draws nothing.
    pub fn is_empty(&self) -> bool {
        self.min_m > self.max_m
    }
}

/// The pyramid: a complete quadtree stored level by level.
#[derive(Clone, Debug)]
pub struct Pyramid {
    side: u32,
    patch_cells: u32,
    leaf_depth: u32,
    level_offsets: Vec<usize>,
    nodes: Vec<NodeBounds>,
}

impl Pyramid {
    /// Builds the pyramid with [`DEFAULT_PATCH_CELLS`] (fewer for maps smaller than one patch).
    pub fn build(heightmap: &Heightmap) -> Self {
        Self::build_with_patch(heightmap, DEFAULT_PATCH_CELLS)
    }

    /// Builds the pyramid; `patch_cells` must be a power of two and is capped at the map's cell count.
    pub fn build_with_patch(heightmap: &Heightmap, patch_cells: u32) -> Self {
        let mut pyramid = Self::empty(heightmap.side(), patch_cells);
        let leaf_depth = pyramid.leaf_depth;
        for depth in 0..=leaf_depth {
            let n = 1u32 << depth;
            let start = pyramid.level_offsets[depth as usize];
            let level: Vec<NodeBounds> = (0..n * n)
                .into_par_iter()
                .map(|i| {
                    pyramid.measure_node(
                        heightmap,
                        NodeId {
                            depth,
                            x: i % n,
                            z: i / n,
                        },
                    )
                })
                .collect();
            pyramid.nodes[start..start + level.len()].copy_from_slice(&level);
        }
        pyramid.make_errors_monotone();
        pyramid
    }

    /// The patch size a `side²` grid's pyramid draws when `patch_cells` is asked for: rounded up to
    /// a power of two and capped at the map's cell count.
    pub fn patch_cells_for(side: u32, patch_cells: u32) -> u32 {
        patch_cells.max(1).next_power_of_two().min(side - 1)
    }

    /// The layout of a `side²` grid's pyramid with every node empty (bounds not yet measured):
    /// `patch_cells` is rounded up to a power of two and capped at the map's cell count.
    pub fn empty(side: u32, patch_cells: u32) -> Self {
        let cells = side - 1;
        let patch_cells = Self::patch_cells_for(side, patch_cells);
        let leaf_depth = (cells / patch_cells).trailing_zeros();
        let mut level_offsets = Vec::with_capacity(leaf_depth as usize + 2);
        let mut total = 0usize;
        for depth in 0..=leaf_depth {
            level_offsets.push(total);
            total += 1usize << (2 * depth);
        }
        level_offsets.push(total);
        Self {
            side,
            patch_cells,
            leaf_depth,
            level_offsets,
            nodes: vec![
                NodeBounds {
                    min_m: f32::INFINITY,
                    max_m: f32::NEG_INFINITY,
                    error_m: 0.0,
                };
                total
            ],
        }
    }

    /// A pyramid from stored node bounds (a tile set's index), in [`Pyramid::nodes`] order; `None`
    /// when their count does not fit the layout.
    pub fn from_nodes(side: u32, patch_cells: u32, nodes: Vec<NodeBounds>) -> Option<Self> {
        let mut pyramid = Self::empty(side, patch_cells);
        (pyramid.patch_cells == patch_cells && pyramid.nodes.len() == nodes.len()).then(|| {
            pyramid.nodes = nodes;
            pyramid
        })
    }

    /// Every node's bounds, level by level from the root, row-major within a level.
    pub fn nodes(&self) -> &[NodeBounds] {
        &self.nodes
    }

    /// Mutable bounds of one node, for building a pyramid a band at a time.
    pub(crate) fn bounds_mut(&mut self, id: NodeId) -> &mut NodeBounds {
        let i = self.index(id);
        &mut self.nodes[i]
    }

    /// Completes bounds measured at the leaves (heights) and per node (errors): each parent's
    /// height range becomes its children's union (the samples they cover are exactly its own,
    /// shared edges included) and errors are made monotone.
    pub(crate) fn finish_from_leaves(&mut self) {
        for depth in (0..self.leaf_depth).rev() {
            let n = 1u32 << depth;
            for z in 0..n {
                for x in 0..n {
                    let id = NodeId { depth, x, z };
                    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
                    for c in self.children(id) {
                        lo = lo.min(self.bounds(c).min_m);
                        hi = hi.max(self.bounds(c).max_m);
                    }
                    let node = self.bounds_mut(id);
                    node.min_m = lo;
                    node.max_m = hi;
                }
            }
        }
        self.make_errors_monotone();
    }

    pub fn side(&self) -> u32 {
        self.side
    }
    pub fn patch_cells(&self) -> u32 {
        self.patch_cells
    }
    /// Depth of the leaves (the root is depth 0).
    pub fn leaf_depth(&self) -> u32 {
        self.leaf_depth
    }
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }
    /// Flat index of a node, for per-node arrays.
    pub fn index(&self, id: NodeId) -> usize {
        self.level_offsets[id.depth as usize]
            + (id.z as usize) * (1usize << id.depth)
            + id.x as usize
    }
    pub fn bounds(&self, id: NodeId) -> &NodeBounds {
        &self.nodes[self.index(id)]
    }
    /// Samples between drawn vertices at this depth.
    pub fn stride(&self, depth: u32) -> u32 {
        1 << (self.leaf_depth - depth)
    }
    /// Cells along a node side at this depth, in full-resolution samples.
    pub fn node_size(&self, depth: u32) -> u32 {
        self.patch_cells * self.stride(depth)
    }
    /// Grid coordinates of the node's first sample.
    pub fn origin_sample(&self, id: NodeId) -> (u32, u32) {
        let size = self.node_size(id.depth);
        (id.x * size, id.z * size)
    }
    /// The four children of a non-leaf node.
    pub fn children(&self, id: NodeId) -> [NodeId; 4] {
        let (d, x, z) = (id.depth + 1, id.x * 2, id.z * 2);
        [
            NodeId { depth: d, x, z },
            NodeId {
                depth: d,
                x: x + 1,
                z,
            },
            NodeId {
                depth: d,
                x,
                z: z + 1,
            },
            NodeId {
                depth: d,
                x: x + 1,
                z: z + 1,
            },
        ]
    }
    /// World-space box of a node (min, max); `None` when it covers only null samples.
    pub fn world_aabb(&self, heightmap: &impl GridPlacement, id: NodeId) -> Option<(DVec3, DVec3)> {
        let b = self.bounds(id);
        if b.is_empty() {
            return None;
        }
        let (x0, z0) = self.origin_sample(id);
        let size = f64::from(self.node_size(id.depth));
        let lo = heightmap.world_position(f64::from(x0), f64::from(z0), f64::from(b.min_m));
        let hi = heightmap.world_position(
            f64::from(x0) + size,
            f64::from(z0) + size,
            f64::from(b.max_m),
        );
        Some((lo, hi))
    }

    fn measure_node(&self, heightmap: &Heightmap, id: NodeId) -> NodeBounds {
        let (x0, z0) = self.origin_sample(id);
        let size = self.node_size(id.depth);
        let stride = self.stride(id.depth);
        let (min_m, max_m) = height_range(heightmap, (x0, z0), size);
        let mut error_m = 0.0f32;
        if stride > 1 && min_m <= max_m {
            for cz in 0..self.patch_cells {
                for cx in 0..self.patch_cells {
                    let cell_error =
                        cell_error_m(heightmap, (x0 + cx * stride, z0 + cz * stride), stride);
                    error_m = error_m.max(cell_error);
                }
            }
        }
        NodeBounds {
            min_m,
            max_m,
            error_m,
        }
    }

    fn make_errors_monotone(&mut self) {
        for depth in (0..self.leaf_depth).rev() {
            let n = 1u32 << depth;
            for z in 0..n {
                for x in 0..n {
                    let id = NodeId { depth, x, z };
                    let child_max = self
                        .children(id)
                        .iter()
                        .map(|c| self.bounds(*c).error_m)
                        .fold(0.0f32, f32::max);
                    let i = self.index(id);
                    self.nodes[i].error_m = self.nodes[i].error_m.max(child_max);
                }
            }
        }
    }
}

/// Lowest and highest non-null height of the `(size + 1)²` samples from (x0, z0), edges included
/// (`INFINITY, NEG_INFINITY` when all are null).
pub(crate) fn height_range(grid: &impl SampleGrid, (x0, z0): (u32, u32), size: u32) -> (f32, f32) {
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    for z in z0..=z0 + size {
        for x in x0..=x0 + size {
            if let Some(h) = grid.get(x, z) {
                lo = lo.min(h);
                hi = hi.max(h);
            }
        }
    }
    (lo, hi)
}

/// Height of the drawn surface at (u, v) ∈ [0,1]² inside a quad split along its (0,0)–(1,1) diagonal.
pub fn quad_surface_height(h00: f32, h10: f32, h01: f32, h11: f32, u: f32, v: f32) -> f32 {
    if u >= v {
        h00 + u * (h10 - h00) + v * (h11 - h10)
    } else {
        h00 + v * (h01 - h00) + u * (h11 - h01)
    }
}

/// Where a grid's samples lie in the world: all a node's box needs (a loaded heightmap, or a tile
/// set's [`GridFrame`] whose samples are on disk).
pub trait GridPlacement {
    /// World position of grid coordinate (x, z) at height `h` metres.
    fn world_position(&self, x: f64, z: f64, h: f64) -> DVec3;
}

impl GridPlacement for Heightmap {
    fn world_position(&self, x: f64, z: f64, h: f64) -> DVec3 {
        Heightmap::world_position(self, x, z, h)
    }
}

/// A grid's placement alone: sample (0, 0) at `origin_m`, `spacing_m` apart along x and z.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridFrame {
    pub origin_m: DVec3,
    pub spacing_m: glam::DVec2,
}

impl GridFrame {
    /// World (x, z) in grid samples (fractional).
    pub fn grid_point(&self, x_m: f64, z_m: f64) -> glam::DVec2 {
        glam::DVec2::new(
            (x_m - self.origin_m.x) / self.spacing_m.x,
            (z_m - self.origin_m.z) / self.spacing_m.y,
        )
    }
}

impl GridPlacement for GridFrame {
    fn world_position(&self, x: f64, z: f64, h: f64) -> DVec3 {
        self.origin_m + DVec3::new(x * self.spacing_m.x, h, z * self.spacing_m.y)
    }
}

/// The samples a pyramid is measured on: a whole heightmap, or one band of rows of a grid too large
/// to hold (`terrain::tiles`). Both give the same answers for the samples they hold.
pub trait SampleGrid: Sync {
    /// Height at grid sample (x, z), `None` for null or outside the grid.
    fn get(&self, x: u32, z: u32) -> Option<f32>;
    fn spacing_m(&self) -> glam::DVec2;
}

impl SampleGrid for Heightmap {
    fn get(&self, x: u32, z: u32) -> Option<f32> {
        Heightmap::get(self, x, z)
    }
    fn spacing_m(&self) -> glam::DVec2 {
        Heightmap::spacing_m(self)
    }
}

/// Error of one coarse cell of `stride × stride` full-resolution cells whose first sample is (x0, z0).
pub(crate) fn cell_error_m(heightmap: &impl SampleGrid, (x0, z0): (u32, u32), stride: u32) -> f32 {
    let corners = [
        heightmap.get(x0, z0),
        heightmap.get(x0 + stride, z0),
        heightmap.get(x0, z0 + stride),
        heightmap.get(x0 + stride, z0 + stride),
    ];
    let inv = 1.0 / stride as f32;
    let (mut any_null, mut any_valid) = (false, false);
    let (mut lo, mut hi, mut vertical) = (f32::INFINITY, f32::NEG_INFINITY, 0.0f32);
    for j in 0..=stride {
        for i in 0..=stride {
            let Some(h) = heightmap.get(x0 + i, z0 + j) else {
                any_null = true;
                continue;
            };
            any_valid = true;
            lo = lo.min(h);
            hi = hi.max(h);
            if let [Some(a), Some(b), Some(c), Some(d)] = corners {
                let drawn = quad_surface_height(a, b, c, d, i as f32 * inv, j as f32 * inv);
                vertical = vertical.max((h - drawn).abs());
            }
        }
    }
    if !any_valid {
        0.0
    } else if any_null {
        let spacing = heightmap.spacing_m();
        let s = f64::from(stride);
        let (dx, dz, dy) = (s * spacing.x, s * spacing.y, f64::from(hi - lo));
        (dx * dx + dz * dz + dy * dy).sqrt() as f32
    } else {
        vertical
    }
}
