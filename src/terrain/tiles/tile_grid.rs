//! One loaded tile as a grid of samples: what its normals are computed from.

use glam::DVec2;

use super::{TileId, TileLayout};
use crate::terrain::normals::{normal_at, pack_normal};
use crate::terrain::pyramid::SampleGrid;
use glam::DVec2 as GridPoint;

/// A loaded tile: its `(tile_cells + 1)²` samples (row-major, NaN for null; empty for a tile
/// without data) and, in sets of version 2 on, the ring of samples just outside them (the
/// neighbours' next row and column, NaN off the map), so its normals are not one-sided at its
/// border. Derefs to the samples.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TileData {
    pub samples: Vec<f32>,
    pub apron: Option<Apron>,
}

/// The ring around a `side × side` tile: the rows above and below (`side + 2` each, corners
/// included) and the columns left and right (`side` each).
#[derive(Clone, Debug, PartialEq)]
pub struct Apron {
    pub above: Vec<f32>,
    pub below: Vec<f32>,
    pub left: Vec<f32>,
    pub right: Vec<f32>,
}

impl TileData {
    /// Splits a `(side + 2)²` grid read with its apron.
    pub fn from_grid_with_apron(grid: &[f32], side: u32) -> Self {
        let (n, w) = (side as usize, side as usize + 2);
        let row = |z: usize| &grid[z * w..(z + 1) * w];
        let samples = (1..=n)
            .flat_map(|z| row(z)[1..=n].iter().copied())
            .collect();
        let column = |x: usize| (1..=n).map(|z| row(z)[x]).collect();
        Self {
            samples,
            apron: Some(Apron {
                above: row(0).to_vec(),
                below: row(n + 1).to_vec(),
                left: column(0),
                right: column(n + 1),
            }),
        }
    }

    /// Bytes held (what the cache's budget counts).
    pub fn bytes(&self) -> u64 {
        let ring = self.apron.as_ref().map_or(0, |a| {
            a.above.len() + a.below.len() + a.left.len() + a.right.len()
        });
        ((self.samples.len() + ring) * std::mem::size_of::<f32>()) as u64
    }
}

impl std::ops::Deref for TileData {
    type Target = [f32];
    fn deref(&self) -> &[f32] {
        &self.samples
    }
}

/// A tile's samples `spacing_m` apart (the map's spacing × the level's stride), indexed with its
/// apron where it has one: sample (x, z) of the grid is the tile's (x − 1, z − 1).
pub struct TileGrid<'a> {
    pub tile: &'a TileData,
    pub side: u32,
    pub spacing_m: DVec2,
}

impl<'a> TileGrid<'a> {
    pub fn new(layout: &TileLayout, id: TileId, map_spacing_m: DVec2, tile: &'a TileData) -> Self {
        Self {
            tile,
            side: layout.tile_cells + 1,
            spacing_m: map_spacing_m * f64::from(layout.stride(id.level)),
        }
    }

    /// Grid coordinates of the tile's first sample (1 with an apron).
    fn first(&self) -> u32 {
        u32::from(self.tile.apron.is_some())
    }

    /// The tile's normals packed as the in-memory path's (`Rgba8Snorm`) but with w = 0 (the
    /// concavity comes from the level held whole): central differences across the tile's border
    /// where it has an apron (then equal to the whole level's normals), one-sided there otherwise.
    pub fn packed_normals(&self) -> Vec<[i8; 4]> {
        use rayon::prelude::*;
        let first = self.first();
        (0..self.side * self.side)
            .into_par_iter()
            .map(|i| {
                let (x, z) = (i % self.side + first, i / self.side + first);
                pack_normal(normal_at(self, x, z), 0.0)
            })
            .collect()
    }
}

impl SampleGrid for TileGrid<'_> {
    fn get(&self, x: u32, z: u32) -> Option<f32> {
        let n = self.side as usize;
        let h = match &self.tile.apron {
            None if x < self.side && z < self.side => {
                self.tile.samples[z as usize * n + x as usize]
            }
            None => return None,
            Some(a) => {
                let (x, z) = (x as usize, z as usize);
                match (x, z) {
                    (_, 0) => *a.above.get(x)?,
                    (_, z) if z == n + 1 => *a.below.get(x)?,
                    (0, z) => *a.left.get(z - 1)?,
                    (x, z) if x == n + 1 => *a.right.get(z - 1)?,
                    (x, z) if x <= n && z <= n => self.tile.samples[(z - 1) * n + x - 1],
                    _ => return None,
                }
            }
        };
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
