//! The lowest and highest terrain over a box of grid samples, as the horizon and the camera-above
//! test ask for them: from the held heightmap's cell pyramid, or, for a streamed terrain, from its
//! full-resolution tiles in RAM where one holds the box, else from its tile set's node bounds
//! (measured on the full-resolution surface). Node boxes may be coarser than the box asked about;
//! their minima are then lower and their maxima higher, so the answers stay conservative.

use std::collections::HashMap;

use glam::{DVec2, DVec3};

use super::cells::CellPyramid;
use crate::terrain::heightmap::Heightmap;
use crate::terrain::pyramid::{NodeId, Pyramid};
use crate::terrain::tiles::cache::TileSamples;
use crate::terrain::tiles::read::TileSet;
use crate::terrain::tiles::stream::StreamedTerrain;

/// Where a terrain's samples lie and how many hold data.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridExtent {
    pub spacing_m: DVec2,
    pub origin_m: DVec3,
    /// Columns and rows of data.
    pub data_size: (u32, u32),
}

impl GridExtent {
    pub fn of_heightmap(hm: &Heightmap) -> Self {
        Self {
            spacing_m: hm.spacing_m(),
            origin_m: hm.origin_m(),
            data_size: hm.data_size(),
        }
    }

    pub fn of_tile_set(set: &TileSet) -> Self {
        let p = &set.index.params;
        Self {
            spacing_m: DVec2::from(p.spacing_m),
            origin_m: DVec3::from(p.origin_m),
            data_size: (p.data_size[0], p.data_size[1]),
        }
    }

    /// The data's size in metres.
    pub fn data_extent_m(&self) -> DVec2 {
        DVec2::new(
            f64::from(self.data_size.0.saturating_sub(1)),
            f64::from(self.data_size.1.saturating_sub(1)),
        ) * self.spacing_m
    }
}

/// Conservative height bounds over boxes of grid samples `[x0, x1] × [z0, z1]` (inclusive);
/// `None` where the box touches a null.
pub trait HeightBounds: Sync {
    fn grid(&self) -> GridExtent;
    fn min_over(&self, x0: u32, z0: u32, x1: u32, z1: u32) -> Option<f32>;
    fn max_over(&self, x0: u32, z0: u32, x1: u32, z1: u32) -> Option<f32>;
}

/// A heightmap held whole, through its cell pyramid.
pub struct HeldBounds<'a> {
    pub cells: &'a CellPyramid,
    pub heightmap: &'a Heightmap,
}

impl HeightBounds for HeldBounds<'_> {
    fn grid(&self) -> GridExtent {
        GridExtent::of_heightmap(self.heightmap)
    }
    fn min_over(&self, x0: u32, z0: u32, x1: u32, z1: u32) -> Option<f32> {
        self.cells.min_over(self.heightmap, x0, z0, x1, z1)
    }
    fn max_over(&self, x0: u32, z0: u32, x1: u32, z1: u32) -> Option<f32> {
        self.cells.max_over(self.heightmap, x0, z0, x1, z1)
    }
}

/// A streamed terrain: exact over a box inside one finest-level tile in RAM (taken when the bounds
/// are made), else from its set's node bounds — the nodes of the deepest level whose node spans the
/// box's longer side, at most 3 × 3 of them. Only for a set without nulls inside its data (a
/// wholly null node, the padding, still answers `None`).
pub struct StreamBounds<'a> {
    pyramid: &'a Pyramid,
    grid: GridExtent,
    tile_cells: u32,
    /// The finest level's tiles in RAM, by (x, y).
    finest: HashMap<(u32, u32), TileSamples>,
}

impl<'a> StreamBounds<'a> {
    pub fn new(stream: &'a StreamedTerrain) -> Self {
        let layout = &stream.set.layout;
        let finest_level = layout.levels() - 1;
        let finest = stream
            .cache
            .resident()
            .into_iter()
            .filter(|id| id.level == finest_level)
            .filter_map(|id| Some(((id.x, id.y), stream.cache.get(id)?)))
            .filter(|(_, samples)| !samples.is_empty())
            .collect();
        Self {
            pyramid: &stream.set.pyramid,
            grid: GridExtent::of_tile_set(&stream.set),
            tile_cells: layout.tile_cells,
            finest,
        }
    }

    /// `keep` of the samples over the box when one finest tile in RAM holds it all.
    fn over_one_tile(
        &self,
        (x0, z0, x1, z1): (u32, u32, u32, u32),
        keep: impl Fn(f32, f32) -> f32,
    ) -> Option<Option<f32>> {
        let n = self.tile_cells;
        let (tx, tz) = (x0 / n, z0 / n);
        if x1 > (tx + 1) * n || z1 > (tz + 1) * n {
            return None;
        }
        let samples = self.finest.get(&(tx, tz))?;
        let side = (n + 1) as usize;
        let mut out: Option<f32> = None;
        for z in z0..=z1 {
            for x in x0..=x1 {
                let v = samples[(z - tz * n) as usize * side + (x - tx * n) as usize];
                if !v.is_finite() {
                    return Some(None);
                }
                out = Some(out.map_or(v, |o| keep(o, v)));
            }
        }
        Some(out)
    }

    /// `pick` of the bounds of every node over the box, folded by `keep`.
    fn over_nodes(
        &self,
        (x0, z0, x1, z1): (u32, u32, u32, u32),
        pick: impl Fn(&crate::terrain::pyramid::NodeBounds) -> f32,
        keep: impl Fn(f32, f32) -> f32,
    ) -> Option<f32> {
        let p = self.pyramid;
        let span = (x1 - x0).max(z1 - z0).max(1);
        let mut depth = p.leaf_depth();
        while depth > 0 && p.node_size(depth) < span {
            depth -= 1;
        }
        let size = p.node_size(depth);
        let last = (1u32 << depth) - 1;
        let mut out: Option<f32> = None;
        for z in (z0 / size).min(last)..=(z1 / size).min(last) {
            for x in (x0 / size).min(last)..=(x1 / size).min(last) {
                let b = p.bounds(NodeId { depth, x, z });
                if b.is_empty() {
                    return None;
                }
                let v = pick(b);
                out = Some(out.map_or(v, |o| keep(o, v)));
            }
        }
        out
    }
}

impl HeightBounds for StreamBounds<'_> {
    fn grid(&self) -> GridExtent {
        self.grid
    }
    fn min_over(&self, x0: u32, z0: u32, x1: u32, z1: u32) -> Option<f32> {
        let b = (x0, z0, x1, z1);
        self.over_one_tile(b, f32::min)
            .unwrap_or_else(|| self.over_nodes(b, |n| n.min_m, f32::min))
    }
    fn max_over(&self, x0: u32, z0: u32, x1: u32, z1: u32) -> Option<f32> {
        let b = (x0, z0, x1, z1);
        self.over_one_tile(b, f32::max)
            .unwrap_or_else(|| self.over_nodes(b, |n| n.max_m, f32::max))
    }
}
