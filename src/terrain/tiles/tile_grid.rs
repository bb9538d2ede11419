//! One loaded tile as a grid of samples: what its normals are computed from.

use glam::DVec2;

use super::{TileId, TileLayout};
use crate::terrain::normals::{normal_at, pack_normal};
use crate::terrain::pyramid::SampleGrid;
use glam::DVec2 as GridPoint;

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

/// The tile of `level` over grid point `g` (full-resolution samples); `None` off the grid.
pub fn tile_over(layout: &TileLayout, level: u32, g: GridPoint) -> Option<TileId> {
    let last = f64::from(layout.side - 1);
    if !(0.0..=last).contains(&g.x) || !(0.0..=last).contains(&g.y) {
        return None;
    }
    let span = f64::from(layout.tile_cells) * f64::from(layout.stride(level));
    let most = layout.tiles_per_side(level) - 1;
    Some(TileId {
        level,
        x: ((g.x / span) as u32).min(most),
        y: ((g.y / span) as u32).min(most),
    })
}

/// Bilinear height at grid point `g` (full-resolution samples) from tile `id`'s samples; `None`
/// where a corner is null.
pub fn bilinear_in_tile(
    layout: &TileLayout,
    id: TileId,
    samples: &[f32],
    g: GridPoint,
) -> Option<f64> {
    let side = layout.tile_cells + 1;
    let stride = f64::from(layout.stride(id.level));
    let (ox, oz) = layout.origin_sample(id);
    let lx = ((g.x - f64::from(ox)) / stride).clamp(0.0, f64::from(side - 1));
    let lz = ((g.y - f64::from(oz)) / stride).clamp(0.0, f64::from(side - 1));
    let (x0, z0) = ((lx as u32).min(side - 2), (lz as u32).min(side - 2));
    let (fx, fz) = (lx - f64::from(x0), lz - f64::from(z0));
    let h = |x: u32, z: u32| {
        let v = *samples.get((z * side + x) as usize)?;
        v.is_finite().then_some(f64::from(v))
    };
    let (a, b) = (h(x0, z0)?, h(x0 + 1, z0)?);
    let (c, d) = (h(x0, z0 + 1)?, h(x0 + 1, z0 + 1)?);
    Some((a * (1.0 - fx) + b * fx) * (1.0 - fz) + (c * (1.0 - fx) + d * fx) * fz)
}
