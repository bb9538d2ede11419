//! A tile set's index: `tileset.json` (what the set is, written last), `nodes.bin` (every pyramid
//! node's bounds) and `tileset.partial.json` (what an unfinished run was making, for resuming).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};

use super::TileLayout;
use crate::terrain::pyramid::{NodeBounds, Pyramid};

/// The `format` field of every index this program writes.
pub const FORMAT: &str = "heritage-lod tile set";
/// The version of the layout described in `terrain::tiles`: 2 stores each tile with a one-sample
/// apron (its neighbours' next row and column); 1, without, is still read.
pub const VERSION: u32 = 2;

/// The oldest version this program reads.
pub const OLDEST_VERSION: u32 = 1;

pub const INDEX_FILE: &str = "tileset.json";
pub const PARTIAL_FILE: &str = "tileset.partial.json";
pub const NODES_FILE: &str = "nodes.bin";

/// What a tile set is made of: enough to check a resumed run makes the same set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TileSetParams {
    pub format: String,
    pub version: u32,
    /// What the samples are (the source's summary and how it was up-sampled).
    pub source: String,
    /// Columns and rows of real data inside the padded grid.
    pub data_size: [u32; 2],
    /// Side of the padded grid, `2^n + 1`.
    pub side: u32,
    pub tile_cells: u32,
    /// Cells per pyramid node side (the selection's patch).
    pub patch_cells: u32,
    /// Metres between samples (x, z).
    pub spacing_m: [f64; 2],
    /// World position of sample (0, 0) at height 0.
    pub origin_m: [f64; 3],
}

/// One level's summary in the index.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LevelSummary {
    pub level: u32,
    /// Full-resolution samples between a tile's samples.
    pub stride: u32,
    pub tiles_per_side: u32,
    /// Tiles holding any data (the rest are null padding and have no file).
    pub tiles_written: u32,
    /// The largest geometric error of drawing this level's samples, metres.
    pub max_error_m: f32,
}

/// `tileset.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TileSetIndex {
    #[serde(flatten)]
    pub params: TileSetParams,
    /// Lowest and highest height, metres.
    pub height_range_m: [f32; 2],
    pub levels: Vec<LevelSummary>,
    /// Node count in `nodes.bin` (12 bytes each: min, max, error as little-endian f32).
    pub nodes: usize,
    /// Null samples inside the data rectangle; `None` for a set written before they were counted.
    /// Terrain occlusion needs none: a hole would let a ray pass under the horizon.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub data_nulls: Option<u64>,
}

impl TileSetParams {
    /// Samples stored around each tile beyond its own (version 2 on: 1).
    pub fn apron(&self) -> u32 {
        u32::from(self.version >= 2)
    }

    pub fn layout(&self) -> TileLayout {
        TileLayout::new(self.side, self.tile_cells)
    }
}

/// A tile's file inside a set (`{z}/{x}/{y}.tif`, also its URL below a base).
pub fn tile_rel(id: super::TileId) -> String {
    format!("{}/{}/{}.tif", id.level, id.x, id.y)
}

/// Path of a tile's file in a set's folder.
pub fn tile_path(dir: &Path, id: super::TileId) -> PathBuf {
    dir.join(tile_rel(id))
}

/// Writes JSON through a temporary file.
pub fn write_json(path: &Path, value: &impl Serialize) -> Result<()> {
    let text = serde_json::to_string_pretty(value)?;
    write_atomically(path, text.as_bytes())
}

pub fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T> {
    let bytes = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    parse_json(&bytes, &path.display().to_string())
}

/// Parses an index file's bytes; `name` (its path or URL) goes into the error.
pub fn parse_json<T: for<'de> Deserialize<'de>>(bytes: &[u8], name: &str) -> Result<T> {
    serde_json::from_slice(bytes).with_context(|| format!("{name}: not a tile set index"))
}

/// Writes every node's bounds, in [`Pyramid::nodes`] order.
pub fn write_nodes(path: &Path, pyramid: &Pyramid) -> Result<()> {
    let mut bytes = Vec::with_capacity(pyramid.node_count() * 12);
    for n in pyramid.nodes() {
        for v in [n.min_m, n.max_m, n.error_m] {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
    }
    write_atomically(path, &bytes)
}

/// Turns `nodes.bin` (its bytes; `name` its path or URL) into a pyramid of the index's layout.
pub fn parse_nodes(
    bytes: &[u8],
    name: &str,
    params: &TileSetParams,
    count: usize,
) -> Result<Pyramid> {
    if bytes.len() != count * 12 {
        anyhow::bail!(
            "{name}: {} bytes, the index says {count} nodes ({} bytes)",
            bytes.len(),
            count * 12
        );
    }
    let value = |c: &[u8]| f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
    let nodes: Vec<NodeBounds> = bytes
        .chunks_exact(12)
        .map(|c| NodeBounds {
            min_m: value(&c[0..4]),
            max_m: value(&c[4..8]),
            error_m: value(&c[8..12]),
        })
        .collect();
    Pyramid::from_nodes(params.side, params.patch_cells, nodes).with_context(|| {
        format!(
            "{name}: {count} nodes do not make a pyramid over a {}² grid with {}-cell patches",
            params.side, params.patch_cells
        )
    })
}

/// Writes a file through a temporary one beside it (creating its folder), so a file that exists is
/// whole.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create", dir.display()))?;
    }
    let tmp = path.with_extension("partial-write");
    std::fs::write(&tmp, bytes).with_context(|| format!("{}: cannot write", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("{}: cannot write", path.display()))?;
    Ok(())
}
