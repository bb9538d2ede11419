//! The GPU side of a streamed terrain: a fixed number of slots (texture-array layers) holding
//! tiles' heights and normals, and the page table through which the terrain shader finds a
//! sample's tile (see [`crate::terrain::tiles::pages`]).
//!
//! The atlas mirrors the RAM cache: it has a slot for every tile the cache can hold (the cache's
//! budget is lowered where the adapter has fewer layers), a tile gets a slot the first frame a
//! drawn node needs it, and gives it back once the cache evicts it. So every node the selection
//! finds drawable (its tile in RAM) has its tile on the GPU that frame, and a full atlas never
//! refuses one.

use std::collections::HashMap;

use super::gpu::Gpu;
use super::gpu_data::NULL_HEIGHT_SENTINEL;
use super::texture_array::array_layer_count;
use crate::terrain::heightmap::Heightmap;
use crate::terrain::normals::packed_normals;
use crate::terrain::select::Selection;
use crate::terrain::tiles::pages::{PageTable, MAX_SLOTS};
use crate::terrain::tiles::stream::StreamedTerrain;
use crate::terrain::tiles::tile_grid::TileGrid;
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
    heights: wgpu::Texture,
    normals: wgpu::Texture,
    pages: wgpu::Texture,
    pub heights_view: wgpu::TextureView,
    pub normals_view: wgpu::TextureView,
    pub pages_view: wgpu::TextureView,
    tile_side: u32,
    slot_of: HashMap<TileId, u32>,
    free: Vec<u32>,
    pages_dirty: bool,
    /// Bumped whenever what the shader reads changes (uploads, page table).
    version: u64,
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
        let proxy_normals = super::texture_upload::upload_texture(
            gpu,
            "TileAtlas::proxy_normals",
            proxy.side(),
            wgpu::TextureFormat::Rgba8Snorm,
            bytemuck::cast_slice(&packed_normals(proxy)),
        );
        let tile_side = layout.tile_cells + 1;
        let tile_bytes = u64::from(tile_side).pow(2) * 4;
        let capacity = stream.cache.stats().budget_bytes / tile_bytes;
        let max_layers = gpu.device.limits().max_texture_array_layers;
        let most = max_layers.min(MAX_SLOTS);
        let slots = capacity.clamp(1, u64::from(most)) as u32;
        // A layer count GL takes for an array (see `array_layer_count`), within the adapter's.
        let slots = if array_layer_count(slots) > most {
            slots - 1
        } else {
            slots
        };
        if u64::from(slots) < capacity {
            log::info!(
                "tile atlas: {slots} slots (this adapter's array layers); the tile cache holds as many"
            );
            stream
                .cache
                .limit_budget_bytes(u64::from(slots) * tile_bytes);
        }
        let array = |label: &str, format: wgpu::TextureFormat| {
            gpu.device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d {
                    width: tile_side,
                    height: tile_side,
                    depth_or_array_layers: array_layer_count(slots),
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
                view_formats: &[],
            })
        };
        let heights = array("TileAtlas::heights", wgpu::TextureFormat::R32Float);
        let normals = array("TileAtlas::normals", wgpu::TextureFormat::Rgba8Snorm);
        let page_side = params.page_side;
        let pages = gpu.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("TileAtlas::pages"),
            size: wgpu::Extent3d {
                width: page_side,
                height: page_side,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::R32Uint,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        });
        let array_view = |t: &wgpu::Texture| {
            t.create_view(&wgpu::TextureViewDescriptor {
                dimension: Some(wgpu::TextureViewDimension::D2Array),
                ..Default::default()
            })
        };
        Self {
            params,
            proxy_normals_view: proxy_normals.create_view(&Default::default()),
            heights_view: array_view(&heights),
            normals_view: array_view(&normals),
            pages_view: pages.create_view(&Default::default()),
            heights,
            normals,
            pages,
            tile_side,
            slot_of: HashMap::new(),
            free: (0..slots).rev().collect(),
            pages_dirty: true,
            version: 0,
            stats: AtlasStats {
                slots,
                ..AtlasStats::default()
            },
        }
    }

    /// Frees the slots of tiles the cache let go, uploads the tiles this frame's nodes draw from
    /// that are not here yet, and rewrites the page table if anything changed.
    pub fn sync(&mut self, gpu: &Gpu, stream: &StreamedTerrain, selection: &Selection) {
        let resident: std::collections::HashSet<TileId> =
            stream.cache.resident().into_iter().collect();
        let before = self.slot_of.len();
        let free = &mut self.free;
        self.slot_of.retain(|id, slot| {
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
            if self.slot_of.contains_key(&tile) {
                continue;
            }
            let Some(samples) = stream.cache.get(tile).filter(|s| !s.is_empty()) else {
                continue;
            };
            let Some(slot) = self.free.pop() else {
                log::warn!("tile atlas full: tile {tile:?} not uploaded");
                continue;
            };
            self.upload(gpu, stream, tile, slot, &samples);
            self.slot_of.insert(tile, slot);
            self.pages_dirty = true;
        }
        if self.pages_dirty {
            let table = PageTable::build(
                &stream.set.layout,
                self.slot_of.iter().map(|(id, slot)| (*id, *slot)),
            );
            write_layer(
                gpu,
                &self.pages,
                0,
                table.side,
                4,
                bytemuck::cast_slice(&table.entries),
            );
            self.pages_dirty = false;
            self.version += 1;
        }
        self.stats.used = self.slot_of.len() as u32;
    }

    fn upload(
        &mut self,
        gpu: &Gpu,
        stream: &StreamedTerrain,
        tile: TileId,
        slot: u32,
        samples: &[f32],
    ) {
        let spacing = glam::DVec2::from(stream.set.index.params.spacing_m);
        let normals = TileGrid::new(&stream.set.layout, tile, spacing, samples).packed_normals();
        let heights: Vec<f32> = samples
            .iter()
            .map(|h| {
                if h.is_finite() {
                    *h
                } else {
                    NULL_HEIGHT_SENTINEL
                }
            })
            .collect();
        let side = self.tile_side;
        write_layer(
            gpu,
            &self.heights,
            slot,
            side,
            4,
            bytemuck::cast_slice(&heights),
        );
        write_layer(
            gpu,
            &self.normals,
            slot,
            side,
            4,
            bytemuck::cast_slice(&normals),
        );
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

/// Writes a `side²` layer of `texel_bytes`-byte texels.
fn write_layer(
    gpu: &Gpu,
    texture: &wgpu::Texture,
    layer: u32,
    side: u32,
    texel_bytes: u32,
    data: &[u8],
) {
    gpu.queue.write_texture(
        wgpu::TexelCopyTextureInfo {
            texture,
            mip_level: 0,
            origin: wgpu::Origin3d {
                x: 0,
                y: 0,
                z: layer,
            },
            aspect: wgpu::TextureAspect::All,
        },
        data,
        wgpu::TexelCopyBufferLayout {
            offset: 0,
            bytes_per_row: Some(side * texel_bytes),
            rows_per_image: Some(side),
        },
        wgpu::Extent3d {
            width: side,
            height: side,
            depth_or_array_layers: 1,
        },
    );
}
