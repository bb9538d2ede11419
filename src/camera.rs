//! The camera as plain data: where it is (f64 world metres), where it looks, and its projection
//! (reversed-Z with an infinite far plane). Matrices are camera-relative: the camera sits at the origin
//! of "view-relative world" space, so large world coordinates never reach `f32`.

use glam::{DVec3, Mat4, Quat, Vec3};

/// Default vertical field of view, degrees: a natural lens for landscape views.
pub const DEFAULT_FOV_Y_DEG: f32 = 60.0;
/// Default near plane, metres: close enough to walk through a doorway, and with reversed-Z
/// depth precision does not suffer from a small near plane.
pub const DEFAULT_NEAR_M: f32 = 0.1;

/// A perspective camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub position_m: DVec3,
    /// Heading, radians: 0 looks north (−z), π/2 looks east (+x).
    pub yaw_rad: f32,
    /// Elevation, radians: positive looks up. ±π/2 (straight up/down) is valid.
    pub pitch_rad: f32,
    pub fov_y_rad: f32,
    pub near_m: f32,
    /// Viewport size in pixels (width, height).
    pub viewport_px: (u32, u32),
}

impl Camera {
    pub fn new(position_m: DVec3, yaw_deg: f32, pitch_deg: f32, viewport_px: (u32, u32)) -> Self {
        Self {
            position_m,
            yaw_rad: yaw_deg.to_radians(),
            pitch_rad: pitch_deg.to_radians(),
            fov_y_rad: DEFAULT_FOV_Y_DEG.to_radians(),
            near_m: DEFAULT_NEAR_M,
            viewport_px,
        }
    }

    /// Rotation from camera space (looking down −z, y up) to world space. A quaternion, so looking
    /// straight up or down has no degenerate look-at.
    pub fn orientation(&self) -> Quat {
        Quat::from_rotation_y(-self.yaw_rad) * Quat::from_rotation_x(self.pitch_rad)
    }

    /// Unit view direction in world space.
    pub fn forward(&self) -> Vec3 {
        self.orientation() * Vec3::NEG_Z
    }
    pub fn right(&self) -> Vec3 {
        self.orientation() * Vec3::X
    }

    pub fn aspect(&self) -> f32 {
        let (w, h) = self.viewport_px;
        w.max(1) as f32 / h.max(1) as f32
    }

    /// Rotation-only view matrix: view space from camera-relative world space.
    pub fn view_from_world_rel(&self) -> Mat4 {
        Mat4::from_quat(self.orientation().inverse())
    }

    /// Reversed-Z, infinite-far projection (depth 1 at the near plane, 0 at infinity).
    pub fn clip_from_view(&self) -> Mat4 {
        Mat4::perspective_infinite_reverse_rh(self.fov_y_rad, self.aspect(), self.near_m)
    }

    /// Clip space from camera-relative world space.
    pub fn clip_from_world_rel(&self) -> Mat4 {
        self.clip_from_view() * self.view_from_world_rel()
    }

    /// Pixels per unit of (size / distance): `viewport_height / (2·tan(fov_y/2))`.
    pub fn pixels_per_radian(&self) -> f32 {
        self.viewport_px.1 as f32 / (2.0 * (self.fov_y_rad * 0.5).tan())
    }
}
