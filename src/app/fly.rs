//! Fly-camera control as pure functions of input state and elapsed time (testable without a window).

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
    /// Metres per second. Default 150: a low flight over a landscape.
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

/// Scroll changes speed by factors of 1.25 per notch, kept between 1 mm/s and 100 km/s.
pub fn scroll_speed(settings: &mut FlySettings, notches: f32) {
    settings.speed_mps = (settings.speed_mps * 1.25f32.powf(notches)).clamp(1e-3, 1e5);
}

/// Eye height above the ground in walk mode, metres: a standing adult.
pub const WALK_EYE_HEIGHT_M: f64 = 1.7;
/// Walking speed, metres per second (Shift still multiplies it).
pub const WALK_SPEED_MPS: f32 = 1.6;

/// The height of the ground under (x, z) for walking: a building floor when inside one of the
/// scene's rooms (the room's floor, from the cell's volume), else the terrain surface. `None` off the
/// terrain's data.
pub fn walk_ground_m(scene: &crate::scene::Scene, position_m: glam::DVec3) -> Option<f64> {
    if let Some(cpg) = &scene.objects.cpg {
        // A room counts if the eye would be within it: floor below, ceiling above the eye height.
        for cell in cpg.cells.iter().skip(1) {
            for (lo, hi) in &cell.boxes {
                let inside = position_m.x >= lo.x
                    && position_m.x <= hi.x
                    && position_m.z >= lo.z
                    && position_m.z <= hi.z
                    && position_m.y >= lo.y - 0.5
                    && position_m.y <= hi.y + 0.5;
                if inside {
                    return Some(lo.y);
                }
            }
        }
    }
    scene
        .terrain
        .heightmap
        .height_at_world(position_m.x, position_m.z)
}

/// Walk mode: moves on the horizontal plane (W goes where the camera looks, levelled), then puts the
/// eye [`WALK_EYE_HEIGHT_M`] above the ground there. Off the data the eye keeps its height.
pub fn walk_update(
    camera: &mut Camera,
    input: &FlyInput,
    settings: &FlySettings,
    dt_s: f32,
    scene: &crate::scene::Scene,
) {
    let flat = FlyInput { up: 0.0, ..*input };
    let walking = FlySettings {
        speed_mps: WALK_SPEED_MPS,
        ..*settings
    };
    let before_y = camera.position_m.y;
    update(camera, &flat, &walking, dt_s);
    camera.position_m.y = before_y;
    if let Some(ground) = walk_ground_m(scene, camera.position_m) {
        camera.position_m.y = ground + WALK_EYE_HEIGHT_M;
    }
}
