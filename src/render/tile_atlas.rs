//! The GPU side of a streamed terrain: a fixed number of slots (texture-array layers) holding
//! tiles' heights and normals, and the page table through which the terrain shader finds a
//! sample's tile (see [`crate::terrain::tiles::pages`]).
//!
//! The atlas may grow to a slot for every tile the RAM cache can hold (the cache's budget is
//! lowered where the GPU tile budget or the adapter's array layers allow fewer), so every node the selection finds drawable (its
//! tile in RAM) has its tile on the GPU that frame and a full atlas never refuses one. A tile gets
//! a slot the first frame a drawn node needs it, taking the least recently used slot before the
//! arrays grow, and gives it back once the cache evicts it: the arrays hold about one frame's
//! working set, not the cache.

use std::collections::HashMap;

use super::gpu::Gpu;
use super::gpu_data::gpu_heights;
use super::texture_array::array_layer_count;
use super::tile_slots::{write_layer, TileSlots};
use crate::terrain::heightmap::Heightmap;
use crate::terrain::select::Selection;
use crate::terrain::tiles::pages::{PageTable, MAX_SLOTS};
use crate::terrain::tiles::stream::StreamedTerrain;
use crate::terrain::tiles::tile_grid::{TileData, TileGrid};
use crate::terrain::tiles::TileId;

/// What the atlas holds and has done, for the overlay and the bench.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct AtlasStats {
    pub slots: u32,
    pub used: u32,
    /// Tiles uploaded since the atlas was made.
    pub uploads: u64,
    /// Tiles uploaded by the last [`TileAtlas::sync`].
    pub uploads_last_frame: u32,
}

impl AtlasStats {
    /// "tile atlas: 120 of 496 slots, 3 uploaded this frame (431 in all)".
    pub fn describe(&self) -> String {
        format!(
            "tile atlas: {} of {} slots, {} uploaded this frame ({} in all)",
            self.used, self.slots, self.uploads_last_frame, self.uploads
        )
    }
}

/// What the terrain shader needs to find tiles and the level held whole.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TileParams {
    pub tile_cells_log2: u32,
    pub finest_level: u32,
    /// Pages (finest-level tiles) per side.
    pub page_side: u32,
    /// The level the CPU holds whole: log2 of its stride, and its samples per side.
    pub proxy_stride_log2: u32,
    pub proxy_side: u32,
}

pub struct TileAtlas {
    pub params: TileParams,
    /// The packed normals of the level the CPU holds whole, where no finer tile is loaded.
    pub proxy_normals_view: wgpu::TextureView,
    pub slots: TileSlots,
    /// Slots the atlas may grow to: as many tiles as the cache holds.
    most_slots: u32,
    pages: wgpu::Texture,
    pub pages_view: wgpu::TextureView,
    /// Each tile on the GPU: its slot and the last frame a drawn node read it.
    slot_of: HashMap<TileId, (u32, u64)>,
    frame: u64,
    free: Vec<u32>,
    pages_dirty: bool,
    /// Bumped whenever what the shader reads changes (uploads, page table).
    version: u64,
    /// Bumped when the arrays are replaced by larger ones (the bind group must follow).
    generation: u64,
    stats: AtlasStats,
}

impl TileAtlas {
    /// Slots for every tile `stream`'s cache can hold, up to the adapter's array layers; `proxy` is
    /// the level of the set the CPU holds whole.
    pub fn new(gpu: &Gpu, stream: &StreamedTerrain, proxy: &Heightmap) -> Self {
        let layout = &stream.set.layout;
        let proxy_stride = (proxy.spacing_m().x / stream.set.index.params.spacing_m[0]).round();
        let params = TileParams {
            tile_cells_log2: layout.tile_cells.trailing_zeros(),
            finest_level: layout.levels() - 1,
            page_side: layout.tiles_per_side(layout.levels() - 1),
            proxy_stride_log2: (proxy_stride.max(1.0) as u32).ilog2(),
            proxy_side: proxy.side(),
        };
        let proxy_normals =
            super::texture_upload::normals_texture(gpu, "TileAtlas::proxy_normals", proxy);
        let tile_side = layout.tile_cells + 1;
        let tile_bytes = stream.set.tile_ram_bytes();
        // A slot holds a tile's heights (R32Float) and normals (Rgba8Snorm).
        let slot_bytes = u64::from(tile_side).pow(2) * 8;
        let ram_tiles = stream.cache.stats().budget_bytes / tile_bytes;
        let gpu_tiles = stream.gpu_budget_bytes / slot_bytes;
        let capacity = ram_tiles.min(gpu_tiles);
        let max_layers = gpu.device.limits().max_texture_array_layers;
        let most = max_layers.min(MAX_SLOTS);
        let slots = capacity.clamp(1, u64::from(most)) as u32;
        // A layer count GL takes for an array (see `array_layer_count`), within the adapter's.
        let slots = if array_layer_count(slots) > most {
            slots - 1
        } else {
            slots
        };
        if u64::from(slots) < ram_tiles {
            let why = if u64::from(slots) < gpu_tiles {
                "this adapter's array layers"
            } else {
                "the GPU tile budget"
            };
            log::info!("tile atlas: {slots} slots ({why}); the tile cache holds as many");
            stream
                .cache
                .limit_budget_bytes(u64::from(slots) * tile_bytes);
        }
        let page_side = params.page_side;
        let pages = gpu
            .device
            .create_texture(&super::texture_upload::sampled_square(
                "TileAtlas::pages",
                page_side,
                wgpu::TextureFormat::R32Uint,
            ));
        let slot_arrays = TileSlots::new(gpu, tile_side, slots);
        Self {
            params,
            proxy_normals_view: proxy_normals.create_view(&Default::default()),
            free: (0..slot_arrays.slots).rev().collect(),
            slots: slot_arrays,
            most_slots: slots,
            pages_view: pages.create_view(&Default::default()),
            pages,
            slot_of: HashMap::new(),
            frame: 0,
            pages_dirty: true,
            version: 0,
            generation: 0,
            stats: AtlasStats {
                slots,
                ..AtlasStats::default()
            },
        }
    }

    /// Frees the slots of tiles the cache let go, uploads the tiles this frame's nodes draw from
    /// that are not here yet (into a free slot, else the least recently used one this frame does
    /// not read, else a new one), and rewrites the page table if anything changed. So the arrays
    /// grow only to the most tiles one frame has read.
    pub fn sync(&mut self, gpu: &Gpu, stream: &StreamedTerrain, selection: &Selection) {
        self.frame += 1;
        let resident: std::collections::HashSet<TileId> =
            stream.cache.resident().into_iter().collect();
        let before = self.slot_of.len();
        let free = &mut self.free;
        self.slot_of.retain(|id, (slot, _)| {
            let keep = resident.contains(id);
            if !keep {
                free.push(*slot);
            }
            keep
        });
        self.pages_dirty |= self.slot_of.len() != before;
        self.stats.uploads_last_frame = 0;
        for node in &selection.nodes {
            let tile = stream.tile_of(node.id);
            if let Some((_, used)) = self.slot_of.get_mut(&tile) {
                *used = self.frame;
                continue;
            }
            let Some(samples) = stream.cache.get(tile).filter(|s| !s.is_empty()) else {
                continue;
            };
            let Some(slot) = self.free_slot(gpu) else {
                log::warn!("tile atlas full: tile {tile:?} not uploaded");
                continue;
            };
            self.upload(gpu, stream, tile, slot, &samples);
            self.slot_of.insert(tile, (slot, self.frame));
            self.pages_dirty = true;
        }
        if self.pages_dirty {
            let table = PageTable::build(
                &stream.set.layout,
                self.slot_of.iter().map(|(id, (slot, _))| (*id, *slot)),
            );
            write_layer(
                gpu,
                &self.pages,
                0,
                table.side,
                bytemuck::cast_slice(&table.entries),
            );
            self.pages_dirty = false;
            self.version += 1;
        }
        self.stats.used = self.slot_of.len() as u32;
        self.stats.slots = self.slots.slots;
    }

    /// A free slot; else the least recently used one this frame has not read; else a new one.
    fn free_slot(&mut self, gpu: &Gpu) -> Option<u32> {
        if let Some(slot) = self.free.pop() {
            return Some(slot);
        }
        let oldest = self
            .slot_of
            .iter()
            .filter(|(_, (_, used))| *used < self.frame)
            .min_by_key(|(_, (_, used))| *used)
            .map(|(id, (slot, _))| (*id, *slot));
        if let Some((id, slot)) = oldest {
            self.slot_of.remove(&id);
            return Some(slot);
        }
        let bigger = self.slots.grown(gpu, self.most_slots)?;
        self.free.extend((self.slots.slots..bigger.slots).rev());
        self.slots = bigger;
        self.generation += 1;
        self.free.pop()
    }

    /// Changes whenever the arrays are replaced (the bind group must be made again).
    pub fn generation(&self) -> u64 {
        self.generation
    }

    fn upload(
        &mut self,
        gpu: &Gpu,
        stream: &StreamedTerrain,
        tile: TileId,
        slot: u32,
        samples: &TileData,
    ) {
        let spacing = glam::DVec2::from(stream.set.index.params.spacing_m);
        let normals = TileGrid::new(&stream.set.layout, tile, spacing, samples).packed_normals();
        let heights = gpu_heights(samples);
        self.slots.write(gpu, slot, &heights, &normals);
        self.stats.uploads += 1;
        self.stats.uploads_last_frame += 1;
    }

    /// Changes whenever what the shader reads changes.
    pub fn version(&self) -> u64 {
        self.version
    }

    pub fn stats(&self) -> AtlasStats {
        self.stats
    }
}
