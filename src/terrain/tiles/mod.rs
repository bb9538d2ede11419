//! A terrain as a tiled pyramid on disk, for maps larger than memory (`heritage-lod tile`).
//!
//! Level `z` of a tile set (0 the coarsest) cuts the padded `(2^n+1)²` grid into `2^z × 2^z` tiles
//! of `tile_cells + 1` samples a side (one sample of overlap with each neighbour), every
//! `stride(z)`-th sample; the finest level has stride 1. Tile `(z, x, y)` covers exactly the ground of
//! pyramid node `(depth z, x, y)`, at `tile_cells / patch_cells` times the node's own resolution, so
//! a loaded tile serves its node and the next few depths below it.
//!
//! On disk (`DIR/{z}/{x}/{y}.tif`, an XYZ layout): each tile is a one-band float32 GeoTIFF
//! (Deflate; NaN for null, declared in `GDAL_NODATA`; pixel scale and tie point in the map's metres),
//! so GDAL, QGIS and this program read any tile as a DEM of its own. Tiles wholly null are not
//! written. `nodes.bin` holds every pyramid node's height range and geometric error (the selection
//! runs over it before any tile is read); `tileset.json` says what the set is and is written last,
//! so a set without it is an unfinished run (`tileset.partial.json` says which, for resuming).

mod assemble;
pub mod cache;
pub mod fetch;
pub mod ground;
pub mod index;
mod measure;
pub mod pages;
pub mod read;
pub mod source;
pub mod stream;
pub mod tile_grid;
mod tile_tiff;
pub mod windowed;
pub mod write;

/// Where a tile sits: level (0 coarsest) and column/row within it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct TileId {
    pub level: u32,
    pub x: u32,
    pub y: u32,
}

/// The shape of a tile set over a padded `side²` grid.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TileLayout {
    /// Side of the padded grid, `2^n + 1`.
    pub side: u32,
    /// Cells per tile side (a power of two); a tile has `tile_cells + 1` samples a side.
    pub tile_cells: u32,
}

/// Cells per tile side unless asked otherwise: 257² samples, 258 KiB a tile before compression.
pub const DEFAULT_TILE_CELLS: u32 = 256;

impl TileLayout {
    /// The layout for a grid; `tile_cells` is rounded up to a power of two and capped at the grid.
    pub fn new(side: u32, tile_cells: u32) -> Self {
        let cells = side.saturating_sub(1).max(1);
        Self {
            side,
            tile_cells: tile_cells.max(1).next_power_of_two().min(cells),
        }
    }

    /// Number of levels (the finest, stride 1, is `levels() - 1`).
    pub fn levels(&self) -> u32 {
        ((self.side - 1) / self.tile_cells).trailing_zeros() + 1
    }

    /// Tiles along a side at `level`.
    pub fn tiles_per_side(&self, level: u32) -> u32 {
        1 << level
    }

    /// Full-resolution samples between a tile's samples at `level`.
    pub fn stride(&self, level: u32) -> u32 {
        (self.side - 1) / (self.tile_cells << level)
    }

    /// Grid coordinates of a tile's first sample.
    pub fn origin_sample(&self, id: TileId) -> (u32, u32) {
        let size = self.tile_cells * self.stride(id.level);
        (id.x * size, id.y * size)
    }

    /// Every tile of a level, row-major.
    pub fn tiles(&self, level: u32) -> impl Iterator<Item = TileId> {
        let n = self.tiles_per_side(level);
        (0..n * n).map(move |i| TileId {
            level,
            x: i % n,
            y: i / n,
        })
    }

    /// The level whose tiles hold the samples pyramid depth `depth` draws (`patch_cells` per node):
    /// the coarsest level at least as fine as that depth.
    pub fn level_for_depth(&self, depth: u32, patch_cells: u32) -> u32 {
        let finer = (self.tile_cells / patch_cells.max(1))
            .max(1)
            .trailing_zeros();
        depth.saturating_sub(finer).min(self.levels() - 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_strides_and_origins() {
        let layout = TileLayout::new(32769, 256);
        assert_eq!(layout.levels(), 8);
        assert_eq!(layout.stride(0), 128);
        assert_eq!(layout.stride(7), 1);
        assert_eq!(layout.tiles_per_side(7), 128);
        let id = TileId {
            level: 7,
            x: 3,
            y: 5,
        };
        assert_eq!(layout.origin_sample(id), (768, 1280));
        // Node depth 10 (stride 1 with 32-cell patches) draws from the finest level; depths 0..=3
        // from level 0.
        assert_eq!(layout.level_for_depth(10, 32), 7);
        assert_eq!(layout.level_for_depth(3, 32), 0);
        assert_eq!(layout.level_for_depth(0, 32), 0);
        // A grid smaller than a tile is one tile.
        let small = TileLayout::new(65, 256);
        assert_eq!((small.tile_cells, small.levels()), (64, 1));
    }
}
