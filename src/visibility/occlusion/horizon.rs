//! Terrain occlusion as an occlusion horizon around the camera.
//!
//! The terrain's part of `D_static` is kept as a horizon rather than rasterised: a conservative
//! (inner-coverage) rasteriser leaves a crack along every shared edge of a heightfield mesh, and the
//! cracks let nearly every distant box through. The horizon has no cracks by construction.
//!
//! Around the camera, azimuth is cut into `BINS` wedges and distance into rings growing by a few
//! percent. For each wedge cell the *lowest* terrain height is read (over the cell's box, grown by
//! how far the drawn LOD triangles there reach for their samples), and turned into the lowest slope
//! `(h − eye_y) / r` any ray could have while staying above it. `H(bin, k)` is the largest such slope
//! over the rings nearer than ring k. A box whose highest slope is below `H` over all its bins at its
//! nearest distance is hidden: each ray to it passes below the drawn surface at some nearer distance,
//! and since the camera is above the surface and the surface is continuous over the data, the ray
//! met the surface first.

use glam::{DVec2, DVec3};
use rayon::prelude::*;

use super::bounds::HeightBounds;
use crate::camera::Camera;
use crate::terrain::pyramid::Pyramid;
use crate::terrain::select::Selection;

/// The azimuth range (centre, half-width; radians, x towards +x, angle towards +z) a camera's view
/// covers, or `None` when it sees all azimuths (it looks up or down far enough to include the
/// vertical).
pub fn view_azimuths(camera: &Camera) -> Option<(f64, f64)> {
    let half_y = f64::from(camera.fov_y_rad) * 0.5;
    let pitch = f64::from(camera.pitch_rad);
    if pitch.abs() + half_y >= 1.45 {
        return None;
    }
    let tan_y = half_y.tan();
    let tan_x = tan_y * f64::from(camera.aspect());
    let q = camera.orientation();
    let f = q * glam::Vec3::NEG_Z;
    let centre = f64::from(f.z).atan2(f64::from(f.x));
    let mut half: f64 = 0.0;
    for (sx, sy) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)] {
        let d = q * glam::Vec3::new((sx * tan_x) as f32, (sy * tan_y) as f32, -1.0);
        let a = f64::from(d.z).atan2(f64::from(d.x));
        let diff = (a - centre + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        half = half.max(diff.abs());
    }
    (half < std::f64::consts::FRAC_PI_2 * 1.9).then_some((centre, half))
}

/// Azimuth wedges around the camera.
pub const BINS: usize = 512;
/// Ring depth as a fraction of its distance.
const RING_GROWTH: f64 = 0.04;
/// Side of the reach grid (cells over the map).
const REACH_GRID: u32 = 64;

/// The horizon for one camera and terrain selection.
#[derive(Clone, Debug, Default)]
pub struct Horizon {
    eye_m: DVec3,
    /// Ring boundaries, horizontal metres from the eye.
    radii: Vec<f64>,
    /// `slopes[bin * rings + k]`: largest lowest-slope of the terrain nearer than `radii[k]`.
    slopes: Vec<f64>,
}

/// How far (samples) the drawn triangles over each part of the map reach for their samples: a node's
/// stride, times 2^k where a neighbour is k levels coarser (stitching pulls edge vertices onto it).
struct ReachGrid {
    cell: u32,
    reach: Vec<u32>,
}

impl ReachGrid {
    fn build(pyramid: &Pyramid, selection: &Selection) -> Self {
        let cell = (pyramid.side() - 1).div_ceil(REACH_GRID).max(1);
        let mut reach = vec![0u32; (REACH_GRID * REACH_GRID) as usize];
        for n in &selection.nodes {
            let r = n.sample_reach(pyramid);
            let (x0, z0) = pyramid.origin_sample(n.id);
            let size = pyramid.node_size(n.id.depth);
            for gz in z0 / cell..=((z0 + size) / cell).min(REACH_GRID - 1) {
                for gx in x0 / cell..=((x0 + size) / cell).min(REACH_GRID - 1) {
                    let slot = &mut reach[(gz * REACH_GRID + gx) as usize];
                    *slot = (*slot).max(r);
                }
            }
        }
        Self { cell, reach }
    }

    fn over(&self, x0: u32, z0: u32, x1: u32, z1: u32) -> u32 {
        let mut r = 0;
        for gz in z0 / self.cell..=(z1 / self.cell).min(REACH_GRID - 1) {
            for gx in x0 / self.cell..=(x1 / self.cell).min(REACH_GRID - 1) {
                r = r.max(self.reach[(gz * REACH_GRID + gx) as usize]);
            }
        }
        r
    }
}

/// The samples `floor(lo) ..= ceil(hi)` (grid units), or `None` when that leaves `0 ..= last`.
/// Integer conversions instead of `floor`/`ceil`, which are library calls on baseline x86-64 and
/// were a fifth of the horizon's cost.
fn sample_range(lo: f64, hi: f64, last: u32) -> Option<(u32, u32)> {
    // floor(lo) < 0 ⇔ lo < 0, and ceil(hi) > last ⇔ hi > last (last is whole); NaN fails both.
    if !(lo >= 0.0 && hi <= f64::from(last)) {
        return None;
    }
    let truncated = hi as u32;
    let ceil = if f64::from(truncated) < hi {
        truncated + 1
    } else {
        truncated
    };
    Some((lo as u32, ceil))
}

impl Horizon {
    /// Builds the horizon for an eye over the terrain (the caller checks the eye is above the drawn
    /// surface and the map has no interior nulls).
    ///
    /// Only the wedges the view can see are built (`view_azimuths`: centre and half-width, radians,
    /// or `None` for all); the others stay at −∞ and hide nothing, so a wrong range costs culling,
    /// never correctness.
    pub fn build(
        eye_m: DVec3,
        bounds: &impl HeightBounds,
        pyramid: &Pyramid,
        selection: &Selection,
        view_azimuths: Option<(f64, f64)>,
    ) -> Self {
        let reach = ReachGrid::build(pyramid, selection);
        let grid = bounds.grid();
        let spacing = grid.spacing_m;
        let origin = grid.origin_m;
        let extent = grid.data_extent_m();
        let eye = DVec2::new(eye_m.x - origin.x, eye_m.z - origin.z);
        let far = [
            DVec2::ZERO,
            DVec2::new(extent.x, 0.0),
            DVec2::new(0.0, extent.y),
            extent,
        ]
        .iter()
        .map(|c| c.distance(eye))
        .fold(0.0, f64::max);
        let step = spacing.min_element();
        let mut radii = vec![0.5 * step];
        while *radii.last().unwrap_or(&far) < far {
            let r = radii[radii.len() - 1];
            radii.push(r + (r * RING_GROWTH).max(0.5 * step));
        }
        let rings = radii.len();
        let dphi = std::f64::consts::TAU / BINS as f64;
        let (w, h) = grid.data_size;
        let wanted = |b: usize| match view_azimuths {
            None => true,
            Some((centre, half)) => {
                let mid = (b as f64 + 0.5) * dphi;
                let d = (mid - centre + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                    - std::f64::consts::PI;
                d.abs() <= half + 2.0 * dphi
            }
        };
        let slopes: Vec<f64> = (0..BINS)
            .into_par_iter()
            .flat_map_iter(|b| {
                if !wanted(b) {
                    return vec![f64::NEG_INFINITY; rings];
                }
                let (a0, a1) = (b as f64 * dphi, (b + 1) as f64 * dphi);
                let (d0, d1) = (DVec2::from_angle(a0), DVec2::from_angle(a1));
                let mid = DVec2::from_angle(0.5 * (a0 + a1)) / (0.5 * dphi).cos();
                let mut best = f64::NEG_INFINITY;
                let mut row = Vec::with_capacity(rings);
                for k in 0..rings {
                    // Terrain strictly nearer than radii[k].
                    row.push(best);
                    if k + 1 == rings {
                        break;
                    }
                    let (r0, r1) = (radii[k], radii[k + 1]);
                    let pts = [
                        eye + d0 * r0,
                        eye + d1 * r0,
                        eye + d0 * r1,
                        eye + d1 * r1,
                        eye + mid * r1,
                    ];
                    let lo = pts
                        .iter()
                        .fold(DVec2::splat(f64::INFINITY), |a, p| a.min(*p));
                    let hi = pts
                        .iter()
                        .fold(DVec2::splat(f64::NEG_INFINITY), |a, p| a.max(*p));
                    let (Some((x0, x1)), Some((z0, z1))) = (
                        sample_range(lo.x / spacing.x, hi.x / spacing.x, w - 1),
                        sample_range(lo.y / spacing.y, hi.y / spacing.y, h - 1),
                    ) else {
                        continue; // reaches off the data: no surface to hide behind there
                    };
                    let grow = reach.over(x0, z0, x1, z1);
                    let (x0, z0) = (x0.saturating_sub(grow), z0.saturating_sub(grow));
                    let (x1, z1) = ((x1 + grow).min(w - 1), (z1 + grow).min(h - 1));
                    let Some(min) = bounds.min_over(x0, z0, x1, z1) else {
                        continue;
                    };
                    let dy = f64::from(min) + origin.y - eye_m.y;
                    let slope = if dy >= 0.0 { dy / r1 } else { dy / r0 };
                    best = best.max(slope);
                }
                row
            })
            .collect();
        Self {
            eye_m,
            radii,
            slopes,
        }
    }

    /// True when the box lies wholly below the horizon formed by nearer terrain.
    pub fn hides(&self, min_m: DVec3, max_m: DVec3) -> bool {
        let rings = self.radii.len();
        if rings == 0 {
            return false;
        }
        let eye = DVec2::new(self.eye_m.x, self.eye_m.z);
        let (lo, hi) = (DVec2::new(min_m.x, min_m.z), DVec2::new(max_m.x, max_m.z));
        let nearest = (lo - eye).max(eye - hi).max(DVec2::ZERO).length();
        if nearest <= 0.0 {
            return false; // the eye is over the box
        }
        let farthest = [lo, hi, DVec2::new(lo.x, hi.y), DVec2::new(hi.x, lo.y)]
            .iter()
            .map(|c| c.distance(eye))
            .fold(0.0, f64::max);
        let dy = max_m.y - self.eye_m.y;
        let box_slope = if dy >= 0.0 {
            dy / nearest
        } else {
            dy / farthest
        };
        // Ring k: the last boundary at or before the box's nearest distance.
        let k = self
            .radii
            .partition_point(|&r| r <= nearest)
            .saturating_sub(1);
        let (start, span) = azimuth_range(eye, lo, hi);
        let dphi = std::f64::consts::TAU / BINS as f64;
        let first = (start / dphi).floor() as i64;
        let last = ((start + span) / dphi).floor() as i64;
        for b in first..=last {
            let bin = b.rem_euclid(BINS as i64) as usize;
            if box_slope >= self.slopes[bin * rings + k] {
                return false;
            }
        }
        true
    }

    /// Horizontal distance beyond which the horizon hides a ray of direction `dir` (world), or
    /// `None` when it is never hidden. For the debug image of the terrain occluder.
    pub fn hidden_beyond_m(&self, dir: glam::Vec3) -> Option<f64> {
        let rings = self.radii.len();
        let flat = f64::from(dir.x).hypot(f64::from(dir.z));
        if rings == 0 || flat <= 1e-9 {
            return None;
        }
        let slope = f64::from(dir.y) / flat;
        let azimuth = f64::from(dir.z).atan2(f64::from(dir.x));
        let dphi = std::f64::consts::TAU / BINS as f64;
        let bin = ((azimuth / dphi).floor() as i64).rem_euclid(BINS as i64) as usize;
        let row = &self.slopes[bin * rings..(bin + 1) * rings];
        row.iter().position(|&h| slope < h).map(|k| self.radii[k])
    }
}
/// The azimuths (radians, x towards +x, angle towards +z) an xz box spans seen from `eye` outside
/// it: `(start, span)`, widened by a hair so rounding never narrows it. Only the two silhouette
/// corners, which the eye's side of the box names, need an angle.
fn azimuth_range(eye: DVec2, lo: DVec2, hi: DVec2) -> (f64, f64) {
    let side = |e: f64, lo: f64, hi: f64| {
        if e < lo {
            -1
        } else if e > hi {
            1
        } else {
            0
        }
    };
    let (sx, sz) = (side(eye.x, lo.x, hi.x), side(eye.y, lo.y, hi.y));
    let (a, b) = match (sx, sz) {
        (-1, 0) => (lo, DVec2::new(lo.x, hi.y)),
        (1, 0) => (DVec2::new(hi.x, lo.y), hi),
        (0, -1) => (lo, DVec2::new(hi.x, lo.y)),
        (0, 1) => (DVec2::new(lo.x, hi.y), hi),
        (-1, -1) | (1, 1) => (DVec2::new(lo.x, hi.y), DVec2::new(hi.x, lo.y)),
        _ => (lo, hi), // (−1, 1), (1, −1); (0, 0) is the eye over the box, excluded by the caller
    };
    let (a0, a1) = ((a - eye).to_angle(), (b - eye).to_angle());
    let d =
        (a1 - a0 + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    let start = if d >= 0.0 { a0 } else { a1 };
    (start - 1e-9, d.abs() + 2e-9)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The range by brute force: every corner's angle about the centre's.
    fn all_corners(eye: DVec2, lo: DVec2, hi: DVec2) -> (f64, f64) {
        let centre = ((lo + hi) * 0.5 - eye).to_angle();
        let (mut a_min, mut a_max) = (0.0f64, 0.0f64);
        for c in [lo, hi, DVec2::new(lo.x, hi.y), DVec2::new(hi.x, lo.y)] {
            let d = ((c - eye).to_angle() - centre + std::f64::consts::PI)
                .rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            a_min = a_min.min(d);
            a_max = a_max.max(d);
        }
        (centre + a_min, a_max - a_min)
    }

    #[test]
    fn the_silhouette_corners_span_what_all_four_corners_span() {
        let mut rng = crate::rng::Rng::new(11);
        let mut sides = std::collections::BTreeSet::new();
        for _ in 0..20_000 {
            let lo = DVec2::new(rng.range_f64(-50.0, 50.0), rng.range_f64(-50.0, 50.0));
            let hi = lo + DVec2::new(rng.range_f64(0.0, 30.0), rng.range_f64(0.0, 30.0));
            // Eyes all round, on the box's edge lines too.
            let mut eye = DVec2::new(rng.range_f64(-120.0, 120.0), rng.range_f64(-120.0, 120.0));
            if rng.range_f64(0.0, 1.0) < 0.1 {
                eye.x = lo.x;
            }
            let inside = eye.cmpge(lo).all() && eye.cmple(hi).all();
            if inside {
                continue;
            }
            sides.insert((
                (eye.x > hi.x) as i32 - (eye.x < lo.x) as i32,
                (eye.y > hi.y) as i32 - (eye.y < lo.y) as i32,
            ));
            let (start, span) = azimuth_range(eye, lo, hi);
            let (want_start, want_span) = all_corners(eye, lo, hi);
            assert!(span < std::f64::consts::PI + 1e-6);
            assert!(span >= want_span, "narrower: {span} < {want_span}");
            assert!(span - want_span < 1e-8, "wider than needed");
            let offset = (start - want_start + std::f64::consts::PI)
                .rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            assert!(offset <= 0.0 && offset > -1e-8, "starts {offset} off");
        }
        assert_eq!(sides.len(), 8, "every side of the box: {sides:?}");
    }
}
