//! The pyramid's node bounds measured a band of rows at a time, with the same answers as
//! [`Pyramid::build_with_patch`] over the whole grid (the tests compare them node by node).

use rayon::prelude::*;

use super::source::Band;
use crate::terrain::pyramid::{cell_error_m, height_range, NodeId, Pyramid};

/// Rows a band spans: a multiple of every node's row span at every depth, so each coarse cell and
/// each leaf lies wholly inside one band (all sizes are powers of two), and at least 256 rows so
/// small maps are not cut into slivers.
pub fn band_rows(pyramid: &Pyramid) -> u32 {
    pyramid
        .stride(0)
        .max(pyramid.patch_cells())
        .max(256)
        .min(pyramid.side() - 1)
}

/// Adds one band's measurements: the height range of every leaf in it and, at every depth, the
/// error of every coarse cell in it. [`Pyramid::finish_from_leaves`] completes the rest once all
/// bands are in.
pub fn measure_band(pyramid: &mut Pyramid, band: &Band) {
    measure_leaves(pyramid, band);
    let tasks: Vec<(u32, u32)> = (0..pyramid.leaf_depth())
        .flat_map(|depth| {
            let stride = pyramid.stride(depth);
            let first = band.first_row / stride;
            (first..first + band.rows / stride).map(move |cz| (depth, cz))
        })
        .collect();
    let rows: Vec<(u32, u32, Vec<f32>)> = tasks
        .into_par_iter()
        .map(|(depth, cz)| (depth, cz, cell_row_errors(pyramid, band, depth, cz)))
        .collect();
    let patch = pyramid.patch_cells();
    for (depth, cz, errors) in rows {
        for (x, error) in errors.into_iter().enumerate() {
            let id = NodeId {
                depth,
                x: x as u32,
                z: cz / patch,
            };
            let node = pyramid.bounds_mut(id);
            node.error_m = node.error_m.max(error);
        }
    }
}

/// The largest cell error per node along one row of coarse cells at `depth`.
fn cell_row_errors(pyramid: &Pyramid, band: &Band, depth: u32, cz: u32) -> Vec<f32> {
    let stride = pyramid.stride(depth);
    let patch = pyramid.patch_cells();
    let nodes = 1u32 << depth;
    (0..nodes)
        .map(|nx| {
            (0..patch)
                .map(|i| {
                    let x0 = (nx * patch + i) * stride;
                    cell_error_m(band, (x0, cz * stride), stride)
                })
                .fold(0.0f32, f32::max)
        })
        .collect()
}

/// Height ranges of the leaves in the band, their shared edges included.
fn measure_leaves(pyramid: &mut Pyramid, band: &Band) {
    let depth = pyramid.leaf_depth();
    let size = pyramid.node_size(depth);
    let first = band.first_row / size;
    let nodes = 1u32 << depth;
    let ranges: Vec<(u32, Vec<(f32, f32)>)> = (first..first + band.rows / size)
        .into_par_iter()
        .map(|nz| {
            let row = (0..nodes)
                .map(|nx| height_range(band, (nx * size, nz * size), size))
                .collect();
            (nz, row)
        })
        .collect();
    for (z, row) in ranges {
        for (x, (lo, hi)) in row.into_iter().enumerate() {
            let id = NodeId {
                depth,
                x: x as u32,
                z,
            };
            let node = pyramid.bounds_mut(id);
            node.min_m = lo;
            node.max_m = hi;
        }
    }
}
