//! Shadow stamps: a tree's shadow-map footprint captured once per sun, so a shadow band draws one
//! quad per tree instead of its mesh. For each of [`STAMP_BUCKETS`] turns of the tree about its
//! yaw axis, level 0 is drawn along the sun into a [`STAMP_TEXELS`]² map of its nearest depth;
//! an instance stamps the map of the turn nearest its own yaw into the shadow map, each texel at
//! its captured depth. The stamp is centred on the yaw axis, so only the turn between the bucket
//! and the instance moves anything: a point at distance `r` from the axis by at most
//! `2 r sin(π / 2B)`, and the stamp's texels resample by at most one more texel. That bound is the
//! stamp's error, compared with a cascade's filter footprint like a mesh level's.

use super::Mesh;

/// Turns of the tree captured: the nearest is at most half a step (1.4°) from any yaw.
pub const STAMP_BUCKETS: u32 = 128;
/// Texels of a stamp's side.
pub const STAMP_TEXELS: u32 = 128;

/// Where a model's stamp sits, model units: a square of half side `half_extent` in the light
/// plane around the yaw axis's point at height `centre_y`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StampFrame {
    pub centre_y: f32,
    /// The farthest vertex from `(0, centre_y, 0)`: no turn or sun takes one off the stamp.
    pub half_extent: f32,
    /// The farthest vertex from the yaw axis.
    pub axis_radius: f32,
}

impl StampFrame {
    /// The frame around `mesh` (its level 0); `None` for a mesh with no vertices.
    pub fn of(mesh: &Mesh) -> Option<Self> {
        let (lo, hi) = mesh
            .vertices
            .iter()
            .fold((f32::MAX, f32::MIN), |(lo, hi), v| {
                (lo.min(v.position[1]), hi.max(v.position[1]))
            });
        if lo > hi {
            return None;
        }
        let centre_y = 0.5 * (lo + hi);
        let (half_extent, axis_radius) =
            mesh.vertices.iter().fold((0.0f32, 0.0f32), |(h, r), v| {
                let [x, y, z] = v.position;
                let axis = x.hypot(z);
                (h.max(axis.hypot(y - centre_y)), r.max(axis))
            });
        Some(Self {
            centre_y,
            half_extent: half_extent.max(1e-3),
            axis_radius,
        })
    }

    /// The stamp's error in model units: the largest move of a point between its instance's yaw
    /// and the nearest captured turn, plus one stamp texel of resampling.
    pub fn error(&self) -> f32 {
        let half_step = std::f32::consts::PI / STAMP_BUCKETS as f32;
        2.0 * self.axis_radius * (0.5 * half_step).sin() + self.texel()
    }

    /// A stamp texel's side, model units.
    pub fn texel(&self) -> f32 {
        2.0 * self.half_extent / STAMP_TEXELS as f32
    }
}

/// The captured turn nearest `yaw_rad`.
pub fn bucket(yaw_rad: f32) -> u32 {
    let step = std::f32::consts::TAU / STAMP_BUCKETS as f32;
    ((yaw_rad / step).round() as i64).rem_euclid(i64::from(STAMP_BUCKETS)) as u32
}

/// The yaw of captured turn `bucket`.
pub fn bucket_yaw(bucket: u32) -> f32 {
    std::f32::consts::TAU * bucket as f32 / STAMP_BUCKETS as f32
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Vertex;

    fn turned(p: [f32; 3], yaw: f32) -> [f32; 3] {
        // As the mesh shader's `turn`.
        let (s, c) = yaw.sin_cos();
        [c * p[0] + s * p[2], p[1], -s * p[0] + c * p[2]]
    }

    #[test]
    fn every_point_moves_within_the_bound_between_a_yaw_and_its_bucket() {
        let mut rng = crate::rng::Rng::new(7);
        let vertices: Vec<Vertex> = (0..500)
            .map(|_| Vertex {
                position: [
                    rng.range(-6.0, 6.0),
                    rng.range(0.0, 15.0),
                    rng.range(-6.0, 6.0),
                ],
                ..Vertex::default()
            })
            .collect();
        let mesh = Mesh {
            vertices,
            ..Mesh::default()
        };
        let frame = StampFrame::of(&mesh).unwrap();
        let turn_bound = frame.error() - frame.texel();
        let mut worst = 0.0f32;
        for k in 0..2000 {
            let yaw = -7.0 + 14.0 * k as f32 / 2000.0;
            let near = bucket_yaw(bucket(yaw));
            for v in &mesh.vertices {
                let (a, b) = (turned(v.position, yaw), turned(v.position, near));
                let moved = ((a[0] - b[0]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
                worst = worst.max(moved);
                assert!(
                    moved <= turn_bound + 1e-4,
                    "yaw {yaw}: {moved} > {turn_bound}"
                );
            }
        }
        // No turn takes a vertex off the stamp: its distance from the centre bounds every axis.
        let offset = [0.0, frame.centre_y, 0.0];
        for v in &mesh.vertices {
            let d: f32 = (0..3).map(|i| (v.position[i] - offset[i]).powi(2)).sum();
            assert!(d.sqrt() <= frame.half_extent + 1e-4);
        }
        assert!(
            worst > 0.5 * turn_bound,
            "the bound is not loose: {worst} of {turn_bound}"
        );
    }

    #[test]
    fn buckets_wrap_and_round_to_the_nearest_turn() {
        let step = std::f32::consts::TAU / STAMP_BUCKETS as f32;
        assert_eq!(bucket(0.0), 0);
        assert_eq!(bucket(0.4 * step), 0);
        assert_eq!(bucket(0.6 * step), 1);
        assert_eq!(bucket(-0.6 * step), STAMP_BUCKETS - 1);
        assert_eq!(bucket(std::f32::consts::TAU), 0);
        assert!((bucket_yaw(1) - step).abs() < 1e-6);
    }
}
