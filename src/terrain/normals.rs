//! Surface normals from the full-resolution heightmap, so lighting keeps its detail at coarse LOD levels.
//! Null samples never contribute: a difference uses only non-null neighbours.

use glam::Vec3;

use super::heightmap::Heightmap;

/// Unit normal at grid sample (x, z) by central differences (one-sided at nulls and edges);
/// straight up where no neighbour in a direction exists.
pub fn normal_at(heightmap: &Heightmap, x: u32, z: u32) -> Vec3 {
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

/// All normals, row-major, packed as `Rgba8Snorm` texels (w = 0).
pub fn packed_normals(heightmap: &Heightmap) -> Vec<[i8; 4]> {
    use rayon::prelude::*;
    let side = heightmap.side();
    (0..side * side)
        .into_par_iter()
        .map(|i| {
            let n = normal_at(heightmap, i % side, i / side);
            let q = |v: f32| (v.clamp(-1.0, 1.0) * 127.0).round() as i8;
            [q(n.x), q(n.y), q(n.z), 0]
        })
        .collect()
}
