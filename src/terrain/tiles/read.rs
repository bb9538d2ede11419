//! Opening a finished tile set, from a folder or an `http(s)://` base URL: its index, its pyramid
//! (from `nodes.bin`, before any tile is read) and one tile at a time.

use std::path::Path;

use anyhow::Result;

use super::fetch::{is_url, DirFetch, Fetch, HttpFetch, HttpOptions};
use super::index::{self, TileSetIndex};
use super::tile_grid::TileData;
use super::{tile_tiff, TileId, TileLayout};
use crate::terrain::pyramid::{GridFrame, NodeId, Pyramid};

/// A tile set, wherever it lives.
pub struct TileSet {
    /// The folder or base URL, as given.
    pub location: String,
    pub index: TileSetIndex,
    pub layout: TileLayout,
    pub pyramid: Pyramid,
    fetch: Box<dyn Fetch>,
}

impl std::fmt::Debug for TileSet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TileSet")
            .field("location", &self.location)
            .field("index", &self.index)
            .finish_non_exhaustive()
    }
}

impl TileSet {
    /// Opens a set in a folder.
    pub fn open(dir: &Path) -> Result<Self> {
        Self::open_with(
            Box::new(DirFetch(dir.to_path_buf())),
            &dir.display().to_string(),
        )
    }

    /// Opens a folder, or a base URL with the default HTTP patience.
    pub fn open_location(location: &str) -> Result<Self> {
        if is_url(location) {
            Self::open_url(location, HttpOptions::default())
        } else {
            Self::open(Path::new(location))
        }
    }

    /// Opens a set below an `http(s)://` base URL.
    pub fn open_url(base: &str, options: HttpOptions) -> Result<Self> {
        Self::open_with(Box::new(HttpFetch::new(base, options)), base)
    }

    /// Opens a set through `fetch`, refusing an unfinished or foreign set with what to do about it.
    fn open_with(fetch: Box<dyn Fetch>, location: &str) -> Result<Self> {
        let Some(bytes) = fetch.fetch(index::INDEX_FILE)? else {
            if fetch.fetch(index::PARTIAL_FILE)?.is_some() {
                anyhow::bail!(
                    "{location}: an unfinished tile set (the `tile` run that writes it stopped); run it again to resume"
                );
            }
            anyhow::bail!(
                "{location}: no {} here; not a tile set (make one with `heritage-lod tile DEM --out DIR`)",
                index::INDEX_FILE
            );
        };
        let index_name = fetch.name(index::INDEX_FILE);
        let index: TileSetIndex = index::parse_json(&bytes, &index_name)?;
        let known = index::OLDEST_VERSION..=index::VERSION;
        if index.params.format != index::FORMAT || !known.contains(&index.params.version) {
            anyhow::bail!(
                "{index_name}: format \"{}\" version {}; this program reads \"{}\" versions {} to {}",
                index.params.format,
                index.params.version,
                index::FORMAT,
                index::OLDEST_VERSION,
                index::VERSION
            );
        }
        let layout = index.params.layout();
        if layout.tile_cells != index.params.tile_cells || !is_padded_side(index.params.side) {
            anyhow::bail!(
                "{index_name}: side {} with {}-cell tiles is not a (2^n+1)² grid cut into power-of-two tiles",
                index.params.side,
                index.params.tile_cells
            );
        }
        let nodes_name = fetch.name(index::NODES_FILE);
        let Some(nodes) = fetch.fetch(index::NODES_FILE)? else {
            anyhow::bail!("{nodes_name}: missing (the index names it)");
        };
        let pyramid = index::parse_nodes(&nodes, &nodes_name, &index.params, index.nodes)?;
        Ok(Self {
            location: location.to_string(),
            index,
            layout,
            pyramid,
            fetch,
        })
    }

    /// Where the set's full-resolution grid lies in the world.
    pub fn frame(&self) -> GridFrame {
        let p = &self.index.params;
        GridFrame {
            origin_m: glam::DVec3::from(p.origin_m),
            spacing_m: glam::DVec2::from(p.spacing_m),
        }
    }

    /// Bytes a loaded tile holds in RAM: its samples and apron ([`TileData::bytes`]).
    pub fn tile_ram_bytes(&self) -> u64 {
        let stored = u64::from(self.layout.tile_cells + 1 + 2 * self.index.params.apron());
        stored * stored * std::mem::size_of::<f32>() as u64
    }

    /// Whether a tile holds any data (a wholly null tile has no file).
    pub fn has_data(&self, id: TileId) -> bool {
        !self
            .pyramid
            .bounds(NodeId {
                depth: id.level,
                x: id.x,
                z: id.y,
            })
            .is_empty()
    }

    /// A tile's `(tile_cells + 1)²` samples, row-major, NaN for null; `None` for a wholly null tile.
    /// A tile with data whose file is missing is an error naming it.
    pub fn read_tile(&self, id: TileId) -> Result<Option<Vec<f32>>> {
        Ok(self.read_tile_with_apron(id)?.map(|t| t.samples))
    }

    /// A tile's samples and, where the set stores one, its apron.
    pub fn read_tile_with_apron(&self, id: TileId) -> Result<Option<TileData>> {
        if !self.has_data(id) {
            return Ok(None);
        }
        let rel = index::tile_rel(id);
        let name = self.fetch.name(&rel);
        let Some(bytes) = self.fetch.fetch(&rel)? else {
            anyhow::bail!("{name}: missing (the index says this tile holds data)");
        };
        let side = self.layout.tile_cells + 1;
        let apron = self.index.params.apron();
        let grid = tile_tiff::decode(bytes, &name, side + 2 * apron)?;
        Ok(Some(if apron == 0 {
            TileData {
                samples: grid,
                apron: None,
            }
        } else {
            TileData::from_grid_with_apron(&grid, side)
        }))
    }
}

fn is_padded_side(side: u32) -> bool {
    side >= 2 && (side - 1).is_power_of_two()
}
