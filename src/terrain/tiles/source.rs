//! Where a tile set's samples come from, a band of rows at a time: a loaded heightmap, or the
//! up-sampling of a small DEM computed on demand (so the full grid never exists in memory).

use glam::{DVec2, DVec3};
use rayon::prelude::*;

use crate::terrain::detail::DetailSampler;
use crate::terrain::heightmap::{padded_side, Heightmap};
use crate::terrain::pyramid::SampleGrid;

/// A grid that can give any row of its real data.
pub trait HeightRows: Sync {
    /// Columns and rows of real data (the padded grid around it is null).
    fn data_size(&self) -> (u32, u32);
    fn spacing_m(&self) -> DVec2;
    /// World position of sample (0, 0) at height 0.
    fn origin_m(&self) -> DVec3;
    /// What the data is, for the index and the report.
    fn describe(&self) -> String;
    /// Row `z` of the real data, NaN for null; `out` has the data's width.
    fn read_row(&self, z: u32, out: &mut [f32]);

    /// An error a `read_row` met (a source that reads files); the run stops before writing more.
    fn check(&self) -> anyhow::Result<()> {
        Ok(())
    }

    /// Whether rows may be read in parallel (a source decoding a file in chunks reads in order, so
    /// that each chunk is decoded once).
    fn parallel_rows(&self) -> bool {
        true
    }

    /// Side of the padded `2^n + 1` grid.
    fn side(&self) -> u32 {
        let (w, h) = self.data_size();
        padded_side(w, h) as u32
    }
}

impl HeightRows for Heightmap {
    fn data_size(&self) -> (u32, u32) {
        Heightmap::data_size(self)
    }
    fn spacing_m(&self) -> DVec2 {
        Heightmap::spacing_m(self)
    }
    fn origin_m(&self) -> DVec3 {
        Heightmap::origin_m(self)
    }
    fn describe(&self) -> String {
        self.summary()
    }
    fn read_row(&self, z: u32, out: &mut [f32]) {
        let side = self.side() as usize;
        let start = z as usize * side;
        out.copy_from_slice(&self.raw_heights()[start..start + out.len()]);
    }
}

impl HeightRows for DetailSampler<'_> {
    fn data_size(&self) -> (u32, u32) {
        DetailSampler::data_size(self)
    }
    fn spacing_m(&self) -> DVec2 {
        DetailSampler::spacing_m(self)
    }
    fn origin_m(&self) -> DVec3 {
        self.source().origin_m()
    }
    fn describe(&self) -> String {
        format!(
            "{}; {}",
            self.source().summary(),
            DetailSampler::describe(self)
        )
    }
    fn read_row(&self, z: u32, out: &mut [f32]) {
        for (x, h) in out.iter_mut().enumerate() {
            *h = self.sample(x as u32, z);
        }
    }
}

/// Rows `first_row ..= first_row + rows` of the padded grid (the last one shared with the next
/// band), every column of it.
pub struct Band {
    pub first_row: u32,
    /// Rows held beyond the first (the band's height in cells).
    pub rows: u32,
    side: u32,
    spacing_m: DVec2,
    heights: Vec<f32>,
}

impl Band {
    /// Reads a band from `source` (rows in parallel); rows past the data, and columns past it, are
    /// null.
    pub fn read(source: &impl HeightRows, first_row: u32, rows: u32) -> Self {
        let side = source.side();
        let (width, height) = source.data_size();
        let mut heights = vec![f32::NAN; (rows as usize + 1) * side as usize];
        let read = |(i, row): (usize, &mut [f32])| {
            let z = first_row + i as u32;
            if z < height {
                source.read_row(z, &mut row[..width as usize]);
            }
        };
        if source.parallel_rows() {
            heights
                .par_chunks_mut(side as usize)
                .enumerate()
                .for_each(read);
        } else {
            heights.chunks_mut(side as usize).enumerate().for_each(read);
        }
        Self {
            first_row,
            rows,
            side,
            spacing_m: source.spacing_m(),
            heights,
        }
    }

    /// Row `z` (absolute) of the padded grid, NaN for null.
    pub fn row(&self, z: u32) -> &[f32] {
        let side = self.side as usize;
        let start = (z - self.first_row) as usize * side;
        &self.heights[start..start + side]
    }

    /// Whether every sample is null (the padding below the data).
    pub fn is_null(&self) -> bool {
        self.heights.iter().all(|h| !h.is_finite())
    }
}

impl SampleGrid for Band {
    fn get(&self, x: u32, z: u32) -> Option<f32> {
        if x >= self.side || z < self.first_row || z > self.first_row + self.rows {
            return None;
        }
        let h = self.heights[(z - self.first_row) as usize * self.side as usize + x as usize];
        h.is_finite().then_some(h)
    }
    fn spacing_m(&self) -> DVec2 {
        self.spacing_m
    }
}
