//! A tile set selected as it streams: a node is drawable when the tile holding its samples is in
//! the cache; what a frame lacks is requested, most urgent first (the largest error waiting, then
//! the nearest), and the frame reports the error drawing ancestors costs.

use std::path::Path;
use std::sync::Arc;

use anyhow::Result;

use super::cache::{CacheStats, TileCache, TileSamples};
use super::read::TileSet;
use super::tile_grid::{bilinear_in_tile, tile_over};
use super::TileId;
use crate::camera::Camera;
use crate::frustum::Frustum;
use crate::terrain::pyramid::{GridFrame, NodeId};
use crate::terrain::select::{select_drawable, SelectParams, Selection};

/// RAM for a streamed terrain's tiles unless told otherwise (the GPU atlas holds as many).
pub const DEFAULT_TILE_BUDGET_BYTES: u64 = 128 << 20;

/// GPU memory for a streamed terrain's tile atlas unless told otherwise (a slot is a tile's heights
/// and normals, 8 bytes a sample: 528 KiB for 257², so 256 MiB holds as many tiles as 128 MiB of RAM).
pub const DEFAULT_GPU_TILE_BUDGET_BYTES: u64 = 256 << 20;

/// The byte budgets and loader threads of a streamed terrain.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StreamBudget {
    /// Tiles' samples in RAM.
    pub ram_bytes: u64,
    /// The GPU tile atlas (the smaller of the two budgets, in tiles, binds both).
    pub gpu_bytes: u64,
    pub loaders: usize,
}

impl Default for StreamBudget {
    fn default() -> Self {
        Self {
            ram_bytes: DEFAULT_TILE_BUDGET_BYTES,
            gpu_bytes: DEFAULT_GPU_TILE_BUDGET_BYTES,
            loaders: DEFAULT_LOADERS,
        }
    }
}

/// Loader threads reading tiles (more than cores: they mostly wait on disk or network).
pub const DEFAULT_LOADERS: usize = 4;

/// What streaming cost a frame and where the cache stands, for the overlay, `render` and the bench.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StreamingStats {
    /// Extra screen-space error of drawing loaded ancestors for nodes still waiting, pixels.
    pub error_px: f32,
    /// Nodes drawn by an ancestor while their tile loads (or failed).
    pub waiting_nodes: u32,
    pub cache: CacheStats,
}

impl StreamingStats {
    /// "streaming: +0.00 px (0 nodes waiting); tiles 120 in RAM (30.2 of 128 MiB), 3 loading,
    /// 10 queued, 0 failed, 431 loaded".
    pub fn describe(&self) -> String {
        let c = &self.cache;
        let mib = |b: u64| b as f64 / f64::from(1u32 << 20);
        format!(
            "streaming: +{:.2} px ({} node{} waiting); tiles {} in RAM ({:.1} of {:.0} MiB), {} loading, {} queued, {} failed, {} loaded",
            self.error_px,
            self.waiting_nodes,
            if self.waiting_nodes == 1 { "" } else { "s" },
            c.resident,
            mib(c.bytes),
            mib(c.budget_bytes),
            c.in_flight,
            c.queued,
            c.failed,
            c.loaded
        )
    }
}

/// A tile set and the cache streaming it.
pub struct StreamedTerrain {
    pub set: Arc<TileSet>,
    pub cache: TileCache,
    pub frame: GridFrame,
    /// Bytes the GPU tile atlas may grow to.
    pub gpu_budget_bytes: u64,
}

impl std::fmt::Debug for StreamedTerrain {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StreamedTerrain")
            .field("location", &self.set.location)
            .field("cache", &self.cache.stats())
            .finish()
    }
}

impl StreamedTerrain {
    /// Opens a tile set with a cache of `budget_bytes` read by `threads` loaders.
    pub fn open(dir: &Path, budget_bytes: u64, threads: usize) -> Result<Self> {
        Ok(Self::new(
            Arc::new(TileSet::open(dir)?),
            budget_bytes,
            threads,
        ))
    }

    pub fn new(set: Arc<TileSet>, budget_bytes: u64, threads: usize) -> Self {
        let frame = set.frame();
        let cache = TileCache::new(set.clone(), budget_bytes, threads);
        Self {
            set,
            cache,
            frame,
            gpu_budget_bytes: DEFAULT_GPU_TILE_BUDGET_BYTES,
        }
    }

    /// Opened under `budget`'s RAM, GPU and loader counts.
    pub fn with_budget(set: Arc<TileSet>, budget: &StreamBudget) -> Self {
        Self {
            gpu_budget_bytes: budget.gpu_bytes,
            ..Self::new(set, budget.ram_bytes, budget.loaders)
        }
    }

    /// The tile holding the samples `node` draws.
    pub fn tile_of(&self, node: NodeId) -> TileId {
        let level = self
            .set
            .layout
            .level_for_depth(node.depth, self.set.pyramid.patch_cells());
        let shift = node.depth - level;
        TileId {
            level,
            x: node.x >> shift,
            y: node.z >> shift,
        }
    }

    /// One frame's selection over what is loaded; requests what it lacks and marks what it draws as
    /// this frame's (never evicted before the next frame). Never waits.
    pub fn select(&self, camera: &Camera, params: &SelectParams) -> Selection {
        self.cache.begin_frame();
        self.select_in_frame(camera, params)
    }

    /// [`StreamedTerrain::select`] within the current frame: what earlier selections of this frame
    /// used stays pinned.
    fn select_in_frame(&self, camera: &Camera, params: &SelectParams) -> Selection {
        let frustum =
            Frustum::from_clip_from_world_rel(camera.clip_from_world_rel(), camera.position_m);
        let drawable = |node: NodeId| self.cache.is_resident(self.tile_of(node));
        let selection = select_drawable(
            &self.set.pyramid,
            &self.frame,
            (camera, &frustum),
            params,
            &drawable,
        );
        for node in &selection.nodes {
            self.cache.get(self.tile_of(node.id));
        }
        let mut waiting = selection.waiting.clone();
        waiting.sort_by(|a, b| {
            b.error_px
                .total_cmp(&a.error_px)
                .then(a.distance_m.total_cmp(&b.distance_m))
        });
        let wanted: Vec<TileId> = waiting.iter().map(|w| self.tile_of(w.id)).collect();
        self.cache.request(&wanted);
        selection
    }

    /// The selection once everything it needs is loaded (`render`: its output is final). Stops
    /// early, with the streaming error reported, when none of the tiles a frame waits for can
    /// arrive (each failed, or did not fit the budget). All its rounds are one frame, so no round
    /// evicts what an earlier one loaded: each round adds a tile or ends the loop.
    pub fn select_complete(&self, camera: &Camera, params: &SelectParams) -> Selection {
        self.cache.begin_frame();
        loop {
            let selection = self.select_in_frame(camera, params);
            if selection.waiting.is_empty() {
                return selection;
            }
            self.cache.wait_idle();
            let arrived = selection
                .waiting
                .iter()
                .any(|w| self.cache.is_resident(self.tile_of(w.id)));
            if !arrived {
                return selection;
            }
        }
    }

    /// What `selection` (one of this stream's) cost, and the cache now.
    pub fn stats(&self, selection: &Selection) -> StreamingStats {
        StreamingStats {
            error_px: selection.streaming_error_px,
            waiting_nodes: selection.waiting.len() as u32,
            cache: self.cache.stats(),
        }
    }

    /// The ground under world (x, z) from the finest tile in RAM over it (bilinear between its
    /// samples); `None` off the data, where it is null, or where no tile over it is loaded.
    pub fn height_at(&self, x_m: f64, z_m: f64) -> Option<f64> {
        let layout = &self.set.layout;
        let g = self.frame.grid_point(x_m, z_m);
        (0..layout.levels()).rev().find_map(|level| {
            let id = tile_over(layout, level, g)?;
            let samples = self.cache.get(id)?;
            Some(bilinear_in_tile(layout, id, &samples, g))
        })?
    }

    /// The samples a drawn node reads: its tile's, with the node's first sample and the step
    /// between its samples in tile samples.
    pub fn node_samples(&self, node: NodeId) -> Option<(TileSamples, (u32, u32), u32)> {
        let tile = self.tile_of(node);
        let samples = self.cache.get(tile)?;
        let layout = &self.set.layout;
        let pyramid = &self.set.pyramid;
        let (nx, nz) = pyramid.origin_sample(node);
        let (tx, tz) = layout.origin_sample(tile);
        let tile_stride = layout.stride(tile.level);
        let first = ((nx - tx) / tile_stride, (nz - tz) / tile_stride);
        Some((samples, first, pyramid.stride(node.depth) / tile_stride))
    }
}
