//! Fly-camera control as pure functions of input state and elapsed time (testable without a window):
//! turning and free movement. What the camera may not pass through is `motion`'s.

use glam::Vec2;

use crate::camera::Camera;

/// Pitch stays this far short of ±90°, so "forward" keeps a heading.
pub const PITCH_LIMIT_DEG: f32 = 89.0;

/// Held movement keys and mouse motion since the last update.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FlyInput {
    /// +1 forward (W), −1 back (S).
    pub forward: f32,
    /// +1 right (D), −1 left (A).
    pub right: f32,
    /// +1 up (E), −1 down (Q).
    pub up: f32,
    /// Shift held: move `FAST_FACTOR` times faster.
    pub fast: bool,
    /// Mouse motion while looking, pixels (x right, y down).
    pub look_px: Vec2,
}

/// Speed and sensitivity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlySettings {
    /// Metres per second (the viewer sets it each frame from `motion::Motion`).
    pub speed_mps: f32,
    /// Radians per pixel of mouse motion. Default 0.003: a 500-pixel sweep turns about 86°.
    pub look_rad_per_px: f32,
}

/// Shift multiplies the speed by this.
pub const FAST_FACTOR: f32 = 8.0;

impl Default for FlySettings {
    fn default() -> Self {
        Self {
            speed_mps: 150.0,
            look_rad_per_px: 0.003,
        }
    }
}

/// Advances the camera by `dt_s` seconds of input.
pub fn update(camera: &mut Camera, input: &FlyInput, settings: &FlySettings, dt_s: f32) {
    camera.yaw_rad = (camera.yaw_rad + input.look_px.x * settings.look_rad_per_px)
        .rem_euclid(std::f32::consts::TAU);
    let limit = PITCH_LIMIT_DEG.to_radians();
    camera.pitch_rad =
        (camera.pitch_rad - input.look_px.y * settings.look_rad_per_px).clamp(-limit, limit);
    let speed = settings.speed_mps * if input.fast { FAST_FACTOR } else { 1.0 };
    let step =
        camera.forward() * input.forward + camera.right() * input.right + glam::Vec3::Y * input.up;
    camera.position_m += (step * speed * dt_s.max(0.0)).as_dvec3();
}
