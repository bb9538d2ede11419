//! Terrain shadows from the sun as a "lit height" map: for each texel, the lowest height at which a
//! point above it sees the sun past the terrain, `L(p) = max_t (H(p + t·d) − t·tan e)` along the
//! horizontal sun direction `d` at elevation `e`. A surface point (terrain, tree or wall) at height y is
//! in the terrain's shadow when y < L. Exact for the heightmap at the map's texel size, independent of
//! the camera (no cascades, no shimmer), built once per sun direction in O(texels) by a sweep from the
//! sun side: `L(p) = max(H(p'), L(p')) − s·tan e` with `p' = p + s·d`, `s` two texels (so every texel
//! `p'` reads was finished before `p`), and the terrain half-way between.

use glam::{DVec2, Vec3};

use super::heightmap::Heightmap;

/// Height standing for "lit from any height" (no terrain towards the sun), finite so bilinear
/// interpolation stays finite.
pub const ALWAYS_LIT_M: f32 = -1.0e9;

/// The lit-height grid over the heightmap's extent.
#[derive(Clone, Debug, PartialEq)]
pub struct LitHeights {
    /// Texels per side.
    pub side: u32,
    /// World (x, z) of texel (0, 0).
    pub origin_m: DVec2,
    /// Distance between texels, metres.
    pub texel_m: f64,
    /// Row-major, `side²` heights in the heightmap's height space (world y minus its origin's y).
    pub heights: Vec<f32>,
    /// tan of the sun's elevation (for the shader's penumbra width).
    pub tan_elevation: f32,
}

/// Builds the map for `sun_dir` (towards the sun) with at most `max_side` texels per side.
pub fn lit_heights(hm: &Heightmap, sun_dir: Vec3, max_side: u32) -> LitHeights {
    let side = hm.side().clamp(2, max_side.max(2));
    let extent = (f64::from(hm.side() - 1) * hm.spacing_m()).max_element();
    let texel_m = extent / f64::from(side - 1);
    let origin = hm.origin_m();
    let origin_m = DVec2::new(origin.x, origin.z);
    let n = side as usize;
    let sun = sun_dir.normalize_or(Vec3::Y).as_dvec3();
    let horizontal = DVec2::new(sun.x, sun.z);
    let mut out = LitHeights {
        side,
        origin_m,
        texel_m,
        heights: vec![ALWAYS_LIT_M; n * n],
        tan_elevation: 0.0,
    };
    if sun.y <= 0.0 {
        // The sun is down: everything is in shadow.
        out.heights.fill(f32::MAX);
        return out;
    }
    if horizontal.length() < 1e-6 {
        return out; // overhead sun: the terrain shades nothing
    }
    let d = horizontal.normalize();
    let tan_e = sun.y / horizontal.length();
    out.tan_elevation = tan_e as f32;
    let terrain: Vec<f32> = (0..n * n)
        .map(|i| {
            let (x, z) = ((i % n) as f64, (i / n) as f64);
            hm.height_at_world(origin_m.x + x * texel_m, origin_m.y + z * texel_m)
                .map_or(ALWAYS_LIT_M, |h| (h - origin.y) as f32)
        })
        .collect();
    // Texels nearest the sun first.
    let mut order: Vec<u32> = (0..(n * n) as u32).collect();
    let toward_sun = |i: u32| {
        let (x, z) = (f64::from(i % side), f64::from(i / side));
        x * d.x + z * d.y
    };
    order.sort_by(|a, b| toward_sun(*b).total_cmp(&toward_sun(*a)));
    let step = 2.0;
    let drop = (step * texel_m * tan_e) as f32;
    for i in order {
        let (x, z) = (f64::from(i % side), f64::from(i / side));
        let (px, pz) = (x + step * d.x, z + step * d.y);
        if px < 0.0 || pz < 0.0 || px > f64::from(side - 1) || pz > f64::from(side - 1) {
            continue;
        }
        // The terrain half-way too, so a ridge one texel wide is not stepped over.
        let halfway = bilinear(&terrain, side, x + d.x, z + d.y) - 0.5 * drop;
        let h = bilinear(&terrain, side, px, pz);
        let l = bilinear(&out.heights, side, px, pz);
        out.heights[i as usize] = (h.max(l) - drop).max(halfway).max(ALWAYS_LIT_M);
    }
    out
}

fn bilinear(values: &[f32], side: u32, x: f64, z: f64) -> f32 {
    let (x0, z0) = (
        (x.floor() as u32).min(side - 2),
        (z.floor() as u32).min(side - 2),
    );
    let (fx, fz) = ((x - f64::from(x0)) as f32, (z - f64::from(z0)) as f32);
    let at = |x: u32, z: u32| values[(z * side + x) as usize];
    let top = at(x0, z0) * (1.0 - fx) + at(x0 + 1, z0) * fx;
    let bottom = at(x0, z0 + 1) * (1.0 - fx) + at(x0 + 1, z0 + 1) * fx;
    top * (1.0 - fz) + bottom * fz
}

impl LitHeights {
    /// Lit height at a world (x, z) (bilinear; outside the grid: always lit).
    pub fn at(&self, x_m: f64, z_m: f64) -> f32 {
        let gx = (x_m - self.origin_m.x) / self.texel_m;
        let gz = (z_m - self.origin_m.y) / self.texel_m;
        let last = f64::from(self.side - 1);
        if !(gx >= 0.0 && gz >= 0.0 && gx <= last && gz <= last) {
            return ALWAYS_LIT_M;
        }
        bilinear(&self.heights, self.side, gx, gz)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::terrain::heightmap::test_map as map;

    #[test]
    fn a_wall_casts_a_shadow_as_long_as_the_sun_is_low() {
        // A 10 m wall along x = 40 on flat ground; the sun in the +x direction at 45°.
        let hm = map(129, |x, _| if x == 40 { 10.0 } else { 0.0 });
        let lit = lit_heights(&hm, Vec3::new(1.0, 1.0, 0.0), 129);
        // West of the wall, the ground is shadowed up to about 10 m away, then lit.
        assert!(
            lit.at(35.0, 64.0) > 0.5,
            "5 m from the wall: {}",
            lit.at(35.0, 64.0)
        );
        assert!(
            lit.at(25.0, 64.0) < 0.0,
            "15 m from the wall: {}",
            lit.at(25.0, 64.0)
        );
        // The shadow's top falls 1 m per metre (tan 45°).
        let (a, b) = (lit.at(34.0, 64.0), lit.at(36.0, 64.0));
        assert!((b - a - 2.0).abs() < 0.6, "slope {a} → {b}");
        // East of the wall (on the sun side): lit.
        assert!(lit.at(50.0, 64.0) < 0.0);
    }

    #[test]
    fn flat_ground_and_an_overhead_sun_cast_no_shadow() {
        let hm = map(33, |_, _| 3.0);
        let low_sun = lit_heights(&hm, Vec3::new(1.0, 0.2, 0.3), 33);
        assert!(
            low_sun.heights.iter().all(|h| *h <= 3.0 - 0.0),
            "flat ground is lit"
        );
        let hill = map(33, |x, z| (x + z) as f32);
        let overhead = lit_heights(&hill, Vec3::Y, 33);
        assert!(overhead.heights.iter().all(|h| *h == ALWAYS_LIT_M));
    }
}
