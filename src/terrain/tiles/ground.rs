//! The ground of a tile set at full resolution, read tile by tile on demand: what objects are set on
//! when the level held whole is coarser than the surface drawn (a tree on the held level would float
//! or sink by that level's error).

use std::collections::HashMap;

use anyhow::Result;

use super::read::TileSet;
use super::tile_grid::{bilinear_in_tile, tile_over};
use super::TileId;
use crate::terrain::pyramid::GridFrame;

/// Finest-level tiles kept between queries (objects come in clusters: a forest, a site).
const KEPT_TILES: usize = 64;

/// A tile set's finest surface, for placing objects.
pub struct FinestGround<'a> {
    set: &'a TileSet,
    frame: GridFrame,
    tiles: HashMap<TileId, Option<Vec<f32>>>,
}

impl<'a> FinestGround<'a> {
    pub fn new(set: &'a TileSet) -> Self {
        Self {
            set,
            frame: set.frame(),
            tiles: HashMap::new(),
        }
    }

    /// The full-resolution ground under world (x, z), bilinear; `None` off the data or at a null.
    /// A tile that cannot be read is an error naming it.
    pub fn height_at(&mut self, x_m: f64, z_m: f64) -> Result<Option<f64>> {
        let layout = &self.set.layout;
        let g = self.frame.grid_point(x_m, z_m);
        let finest = layout.levels() - 1;
        let Some(id) = tile_over(layout, finest, g) else {
            return Ok(None);
        };
        if !self.tiles.contains_key(&id) {
            if self.tiles.len() >= KEPT_TILES {
                self.tiles.clear();
            }
            self.tiles.insert(id, self.set.read_tile(id)?);
        }
        Ok(self.tiles[&id]
            .as_deref()
            .and_then(|samples| bilinear_in_tile(layout, id, samples, g)))
    }
}
