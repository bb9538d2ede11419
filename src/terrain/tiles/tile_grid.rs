//! One loaded tile as a grid of samples: what its normals are computed from.

use glam::DVec2;

use super::{TileId, TileLayout};
use crate::terrain::normals::{normal_at, pack_normal};
use crate::terrain::pyramid::SampleGrid;

/// A tile's `side × side` samples (NaN = null), `spacing_m` apart (the map's spacing × the level's
/// stride).
pub struct TileGrid<'a> {
    pub samples: &'a [f32],
    pub side: u32,
    pub spacing_m: DVec2,
}

impl<'a> TileGrid<'a> {
    pub fn new(layout: &TileLayout, id: TileId, map_spacing_m: DVec2, samples: &'a [f32]) -> Self {
        Self {
            samples,
            side: layout.tile_cells + 1,
            spacing_m: map_spacing_m * f64::from(layout.stride(id.level)),
        }
    }

    /// The tile's normals packed as the in-memory path's (`Rgba8Snorm`) but with w = 0 (the
    /// concavity comes from the level held whole), from its own samples: one-sided at its border.
    pub fn packed_normals(&self) -> Vec<[i8; 4]> {
        use rayon::prelude::*;
        (0..self.side * self.side)
            .into_par_iter()
            .map(|i| pack_normal(normal_at(self, i % self.side, i / self.side), 0.0))
            .collect()
    }
}

impl SampleGrid for TileGrid<'_> {
    fn get(&self, x: u32, z: u32) -> Option<f32> {
        if x >= self.side || z >= self.side {
            return None;
        }
        let h = self.samples[z as usize * self.side as usize + x as usize];
        h.is_finite().then_some(h)
    }
    fn spacing_m(&self) -> DVec2 {
        self.spacing_m
    }
}
