//! Fly-camera control as pure functions (no window).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use glam::{DVec3, Vec2};
use heritage_lod::app::fly::{update, FlyInput, FlySettings, PITCH_LIMIT_DEG};
use heritage_lod::camera::Camera;

#[test]
fn w_moves_along_the_view_direction() {
    let mut cam = Camera::new(DVec3::ZERO, 90.0, -30.0, (100, 100));
    let dir = cam.forward();
    let input = FlyInput {
        forward: 1.0,
        ..FlyInput::default()
    };
    update(
        &mut cam,
        &input,
        &FlySettings {
            speed_mps: 10.0,
            ..FlySettings::default()
        },
        2.0,
    );
    let moved = cam.position_m.as_vec3();
    assert!(
        (moved - dir * 20.0).length() < 1e-4,
        "{moved} vs {}",
        dir * 20.0
    );
    assert!(
        dir.x > 0.8 && dir.y < -0.4,
        "yaw 90 looks east and pitch −30 down: {dir}"
    );
}

#[test]
fn mouse_turns_and_pitch_stops_short_of_vertical() {
    let mut cam = Camera::new(DVec3::ZERO, 0.0, 0.0, (100, 100));
    let settings = FlySettings::default();
    let input = FlyInput {
        look_px: Vec2::new(100.0, -100_000.0),
        ..FlyInput::default()
    };
    update(&mut cam, &input, &settings, 0.016);
    assert!((cam.yaw_rad - 0.3).abs() < 1e-6);
    assert!((cam.pitch_rad.to_degrees() - PITCH_LIMIT_DEG).abs() < 1e-4);
    let down = FlyInput {
        look_px: Vec2::new(0.0, 1e9),
        ..FlyInput::default()
    };
    update(&mut cam, &down, &settings, 0.016);
    assert!((cam.pitch_rad.to_degrees() + PITCH_LIMIT_DEG).abs() < 1e-4);
    assert!(cam.forward().is_finite());
}

#[test]
fn straight_up_and_down_views_have_finite_matrices() {
    for pitch in [90.0, -90.0] {
        let cam = Camera::new(DVec3::new(1e7, 5.0, -1e7), 33.0, pitch, (1, 1));
        assert!(cam.clip_from_world_rel().is_finite(), "pitch {pitch}");
        assert!((cam.forward().y - pitch.signum()).abs() < 1e-5);
    }
}
