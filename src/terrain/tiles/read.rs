//! Opening a finished tile set: its index, its pyramid (from `nodes.bin`, before any tile is read)
//! and one tile at a time.

use std::path::{Path, PathBuf};

use anyhow::Result;

use super::index::{self, TileSetIndex};
use super::{tile_tiff, TileId, TileLayout};
use crate::terrain::pyramid::{NodeId, Pyramid};

/// A tile set on disk.
#[derive(Debug)]
pub struct TileSet {
    pub dir: PathBuf,
    pub index: TileSetIndex,
    pub layout: TileLayout,
    pub pyramid: Pyramid,
}

impl TileSet {
    /// Opens `dir`, refusing an unfinished or foreign set with what to do about it.
    pub fn open(dir: &Path) -> Result<Self> {
        let index_path = dir.join(index::INDEX_FILE);
        if !index_path.exists() {
            if dir.join(index::PARTIAL_FILE).exists() {
                anyhow::bail!(
                    "{}: an unfinished tile set (the `tile` run that writes it stopped); run it again to resume",
                    dir.display()
                );
            }
            anyhow::bail!(
                "{}: no {} here; not a tile set (make one with `heritage-lod tile DEM --out {}`)",
                dir.display(),
                index::INDEX_FILE,
                dir.display()
            );
        }
        let index: TileSetIndex = index::read_json(&index_path)?;
        if index.params.format != index::FORMAT || index.params.version != index::VERSION {
            anyhow::bail!(
                "{}: format \"{}\" version {}; this program reads \"{}\" version {}",
                index_path.display(),
                index.params.format,
                index.params.version,
                index::FORMAT,
                index::VERSION
            );
        }
        let layout = index.params.layout();
        if layout.tile_cells != index.params.tile_cells || !is_padded_side(index.params.side) {
            anyhow::bail!(
                "{}: side {} with {}-cell tiles is not a (2^n+1)² grid cut into power-of-two tiles",
                index_path.display(),
                index.params.side,
                index.params.tile_cells
            );
        }
        let pyramid = index::read_nodes(&dir.join(index::NODES_FILE), &index.params, index.nodes)?;
        Ok(Self {
            dir: dir.to_path_buf(),
            index,
            layout,
            pyramid,
        })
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
    pub fn read_tile(&self, id: TileId) -> Result<Option<Vec<f32>>> {
        if !self.has_data(id) {
            return Ok(None);
        }
        let path = index::tile_path(&self.dir, id);
        tile_tiff::read(&path, self.layout.tile_cells + 1).map(Some)
    }
}

fn is_padded_side(side: u32) -> bool {
    side >= 2 && (side - 1).is_power_of_two()
}
