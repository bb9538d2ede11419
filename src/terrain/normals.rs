//! Surface normals from the full-resolution heightmap, so lighting keeps its detail at coarse LOD levels.
//! Null samples never contribute: a difference uses only non-null neighbours.

use glam::Vec3;

use super::heightmap::Heightmap;
use super::pyramid::SampleGrid;

/// Unit normal at grid sample (x, z) by central differences (one-sided at nulls and edges);
/// straight up where no neighbour in a direction exists.
pub fn normal_at(heightmap: &impl SampleGrid, x: u32, z: u32) -> Vec3 {
    let Some(h) = heightmap.get(x, z) else {
        return Vec3::Y;
    };
    let spacing = heightmap.spacing_m().as_vec2();
    let slope = |minus: Option<f32>, plus: Option<f32>, step: f32| match (minus, plus) {
        (Some(a), Some(b)) => (b - a) / (2.0 * step),
        (Some(a), None) => (h - a) / step,
        (None, Some(b)) => (b - h) / step,
        (None, None) => 0.0,
    };
    let west = x.checked_sub(1).and_then(|xm| heightmap.get(xm, z));
    let north = z.checked_sub(1).and_then(|zm| heightmap.get(x, zm));
    let dh_dx = slope(west, heightmap.get(x + 1, z), spacing.x);
    let dh_dz = slope(north, heightmap.get(x, z + 1), spacing.y);
    Vec3::new(-dh_dx, 1.0, -dh_dz).normalize()
}

/// The distance over which [`concavity_at`] compares heights: landform scale (gullies, ridges),
/// not sample noise.
pub const CONCAVITY_RADIUS_M: f64 = 25.0;

/// How far the ground at (x, z) lies below the mean of the non-null samples
/// [`CONCAVITY_RADIUS_M`] away along ±x and ±z, per metre of that distance: positive in gullies
/// and hollows, negative on ridges and knolls, 0 on a plane (and where no neighbour exists).
pub fn concavity_at(heightmap: &impl SampleGrid, x: u32, z: u32) -> f32 {
    let Some(h) = heightmap.get(x, z) else {
        return 0.0;
    };
    let spacing = heightmap.spacing_m();
    let step = |s: f64| ((CONCAVITY_RADIUS_M / s).round() as u32).max(1);
    let (sx, sz) = (step(spacing.x), step(spacing.y));
    let around = [
        x.checked_sub(sx)
            .and_then(|xm| heightmap.get(xm, z))
            .map(|v| (v, sx as f64 * spacing.x)),
        heightmap.get(x + sx, z).map(|v| (v, sx as f64 * spacing.x)),
        z.checked_sub(sz)
            .and_then(|zm| heightmap.get(x, zm))
            .map(|v| (v, sz as f64 * spacing.y)),
        heightmap.get(x, z + sz).map(|v| (v, sz as f64 * spacing.y)),
    ];
    let (mut sum, mut n) = (0.0f64, 0u32);
    for (v, d) in around.into_iter().flatten() {
        sum += f64::from(v - h) / d;
        n += 1;
    }
    if n == 0 {
        0.0
    } else {
        (sum / f64::from(n)) as f32
    }
}

/// All normals, row-major, packed as `Rgba8Snorm` texels; w is the concavity ×4 (clamped to ±1),
/// for the ground material.
pub fn packed_normals(heightmap: &Heightmap) -> Vec<[i8; 4]> {
    packed_normal_rows(heightmap, 0..heightmap.side())
}

/// [`packed_normals`] of rows `rows` only (a texture is filled a band at a time, never holding
/// the whole grid's normals).
pub fn packed_normal_rows(heightmap: &Heightmap, rows: std::ops::Range<u32>) -> Vec<[i8; 4]> {
    use rayon::prelude::*;
    let side = heightmap.side();
    (rows.start * side..rows.end * side)
        .into_par_iter()
        .map(|i| {
            let (x, z) = (i % side, i / side);
            pack_normal(normal_at(heightmap, x, z), concavity_at(heightmap, x, z))
        })
        .collect()
}

/// A normal and a concavity as one `Rgba8Snorm` texel (w = concavity ×4, clamped to ±1).
pub fn pack_normal(n: Vec3, concavity: f32) -> [i8; 4] {
    let q = |v: f32| (v.clamp(-1.0, 1.0) * 127.0).round() as i8;
    [q(n.x), q(n.y), q(n.z), q(4.0 * concavity)]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::heightmap::test_map;

    #[test]
    fn concavity_is_positive_in_a_valley_negative_on_a_ridge_zero_on_a_slope() {
        // A V-shaped valley along z at x = 32 (1 m spacing), then a ridge, then a plane.
        let valley = test_map(65, |x, _| (x as f32 - 32.0).abs());
        // Rising 1 m per m on both sides across, flat along: (1 + 1 + 0 + 0) / 4.
        assert!((concavity_at(&valley, 32, 32) - 0.5).abs() < 1e-6);
        let ridge = test_map(65, |x, _| -(x as f32 - 32.0).abs());
        assert!((concavity_at(&ridge, 32, 32) + 0.5).abs() < 1e-6);
        let plane = test_map(65, |x, z| 0.3 * x as f32 + 0.1 * z as f32);
        assert!(concavity_at(&plane, 32, 32).abs() < 1e-6);
    }
}
