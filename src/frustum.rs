//! View-frustum planes and the one conservative box test every drawable kind shares.

use glam::{DVec3, Mat4, Vec3, Vec4};

/// A plane `normal · p + d = 0`; the inside is where it is ≥ 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    pub normal: Vec3,
    pub d: f32,
}

/// Where a box lies relative to the frustum.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Containment {
    Outside,
    Intersects,
    Inside,
}

/// Up to six planes in camera-relative world space (origin at the camera). A plane that degenerates,
/// like the far plane of an infinite projection, is left out.
#[derive(Clone, Debug, PartialEq)]
pub struct Frustum {
    pub planes: Vec<Plane>,
    /// Camera position, world metres; boxes are moved into camera-relative space before testing.
    pub eye_m: DVec3,
}

impl Frustum {
    /// Gribb–Hartmann extraction from a clip-from-camera-relative-world matrix (wgpu clip space,
    /// depth in [0, 1]).
    pub fn from_clip_from_world_rel(m: Mat4, eye_m: DVec3) -> Self {
        let rows = [m.row(0), m.row(1), m.row(2), m.row(3)];
        let candidates: [Vec4; 6] = [
            rows[3] + rows[0],
            rows[3] - rows[0],
            rows[3] + rows[1],
            rows[3] - rows[1],
            rows[2],
            rows[3] - rows[2],
        ];
        let planes = candidates
            .iter()
            .filter_map(|p| {
                let n = p.truncate();
                let len = n.length();
                (len > 1e-12 && len.is_finite()).then(|| Plane {
                    normal: n / len,
                    d: p.w / len,
                })
            })
            .collect();
        Self { planes, eye_m }
    }

    /// Conservative test of a world-space box: `Outside` only when the box lies wholly behind one plane.
    /// A small slack (1 mm plus 1e-6 of the box's distance) absorbs `f32` rounding so a box touching
    /// the view is never dropped.
    pub fn classify_aabb(&self, min_m: DVec3, max_m: DVec3) -> Containment {
        let lo = (min_m - self.eye_m).as_vec3();
        let hi = (max_m - self.eye_m).as_vec3();
        let slack = 1e-3 + 1e-6 * lo.abs().max(hi.abs()).max_element();
        let mut result = Containment::Inside;
        for p in &self.planes {
            let far_corner = Vec3::select(p.normal.cmpge(Vec3::ZERO), hi, lo);
            let near_corner = Vec3::select(p.normal.cmpge(Vec3::ZERO), lo, hi);
            if p.normal.dot(far_corner) + p.d < -slack {
                return Containment::Outside;
            }
            if p.normal.dot(near_corner) + p.d < slack {
                result = Containment::Intersects;
            }
        }
        result
    }
}

/// Distance from a point to a box, metres (0 inside).
pub fn distance_to_aabb(point: DVec3, min_m: DVec3, max_m: DVec3) -> f64 {
    (min_m - point).max(point - max_m).max(DVec3::ZERO).length()
}
