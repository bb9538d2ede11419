//! Minimum heights of the terrain over grid cells of every power-of-two size, for conservative
//! terrain occlusion: a height taken from here is never above the surface anywhere in the cell.

use crate::terrain::heightmap::Heightmap;

/// Samples per side of a level-0 cell.
pub const BASE_CELL: u32 = 4;

/// Min/max height and "no null sample" per cell, for cells of `BASE_CELL · 2^level` samples.
#[derive(Clone, Debug, Default)]
pub struct CellPyramid {
    levels: Vec<CellLevel>,
    /// Occluders are allowed at all (no interior nulls).
    pub usable: bool,
}

#[derive(Clone, Debug)]
struct CellLevel {
    cells: u32,
    min: Vec<f32>,
    max: Vec<f32>,
    full: Vec<bool>,
}

impl CellPyramid {
    pub fn build(hm: &Heightmap) -> Self {
        let side = hm.side();
        let (w, h) = hm.data_size();
        let padding = u64::from(side) * u64::from(side) - u64::from(w) * u64::from(h);
        let usable = hm.null_count() == padding && side > BASE_CELL;
        if side <= BASE_CELL {
            return Self::default();
        }
        let cells = (side - 1) / BASE_CELL;
        let mut level = CellLevel {
            cells,
            min: vec![f32::INFINITY; (cells * cells) as usize],
            max: vec![f32::NEG_INFINITY; (cells * cells) as usize],
            full: vec![true; (cells * cells) as usize],
        };
        for cz in 0..cells {
            for cx in 0..cells {
                let i = (cz * cells + cx) as usize;
                for z in cz * BASE_CELL..=(cz + 1) * BASE_CELL {
                    for x in cx * BASE_CELL..=(cx + 1) * BASE_CELL {
                        match hm.get(x, z) {
                            Some(v) => {
                                level.min[i] = level.min[i].min(v);
                                level.max[i] = level.max[i].max(v);
                            }
                            None => level.full[i] = false,
                        }
                    }
                }
            }
        }
        let mut levels = vec![level];
        while let Some(last) = levels.last() {
            if last.cells <= 1 {
                break;
            }
            let cells = last.cells / 2;
            let mut next = CellLevel {
                cells,
                min: vec![0.0; (cells * cells) as usize],
                max: vec![0.0; (cells * cells) as usize],
                full: vec![false; (cells * cells) as usize],
            };
            for cz in 0..cells {
                for cx in 0..cells {
                    let kids = [(0, 0), (1, 0), (0, 1), (1, 1)]
                        .map(|(dx, dz)| ((2 * cz + dz) * last.cells + 2 * cx + dx) as usize);
                    let i = (cz * cells + cx) as usize;
                    next.min[i] = kids
                        .iter()
                        .map(|&k| last.min[k])
                        .fold(f32::INFINITY, f32::min);
                    next.max[i] = kids
                        .iter()
                        .map(|&k| last.max[k])
                        .fold(f32::NEG_INFINITY, f32::max);
                    next.full[i] = kids.iter().all(|&k| last.full[k]);
                }
            }
            levels.push(next);
        }
        Self { levels, usable }
    }

    /// The coarsest level needed for a sample box to span at most 2×2 of its cells, and its cell size.
    fn covering_level(&self, x0: u32, z0: u32, x1: u32, z1: u32) -> (&CellLevel, u32) {
        let mut level = 0usize;
        let mut size = BASE_CELL;
        while level + 1 < self.levels.len()
            && ((x1 / size) - (x0 / size) > 1 || (z1 / size) - (z0 / size) > 1)
        {
            level += 1;
            size *= 2;
        }
        (&self.levels[level], size)
    }

    /// Lowest sample over the sample box `[x0, x1] × [z0, z1]` (inclusive), read from the level whose
    /// cells span it with at most 2×2 cells; `None` if any covering cell has a null.
    pub fn min_over(&self, hm: &Heightmap, x0: u32, z0: u32, x1: u32, z1: u32) -> Option<f32> {
        if x1 - x0 <= BASE_CELL && z1 - z0 <= BASE_CELL {
            let mut min = f32::INFINITY;
            for z in z0..=z1 {
                for x in x0..=x1 {
                    min = min.min(hm.get(x, z)?);
                }
            }
            return Some(min);
        }
        let (l, size) = self.covering_level(x0, z0, x1, z1);
        let mut min = f32::INFINITY;
        for cz in z0 / size..=(z1 / size).min(l.cells - 1) {
            for cx in x0 / size..=(x1 / size).min(l.cells - 1) {
                let i = (cz * l.cells + cx) as usize;
                if !l.full[i] {
                    return None;
                }
                min = min.min(l.min[i]);
            }
        }
        min.is_finite().then_some(min)
    }

    /// Highest sample over the sample box (inclusive): exact for small boxes, else the covering
    /// cells' maximum (never below the true one).
    pub fn max_over(&self, hm: &Heightmap, x0: u32, z0: u32, x1: u32, z1: u32) -> Option<f32> {
        if x1 - x0 <= 2 * BASE_CELL && z1 - z0 <= 2 * BASE_CELL {
            let mut max = f32::NEG_INFINITY;
            for z in z0..=z1 {
                for x in x0..=x1 {
                    max = max.max(hm.get(x, z)?);
                }
            }
            return Some(max);
        }
        let (l, size) = self.covering_level(x0, z0, x1, z1);
        let mut max = f32::NEG_INFINITY;
        for cz in z0 / size..=(z1 / size).min(l.cells - 1) {
            for cx in x0 / size..=(x1 / size).min(l.cells - 1) {
                max = max.max(l.max[(cz * l.cells + cx) as usize]);
            }
        }
        max.is_finite().then_some(max)
    }
}
