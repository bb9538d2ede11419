//! Extreme cameras over a full scene, with every culling stage on: nothing panics, no statistic is NaN,
//! the selection stays within τ, and the frame renders.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use glam::DVec3;
use heritage_lod::camera::Camera;
use heritage_lod::render::gpu::Gpu;
use heritage_lod::render::headless::Headless;
use heritage_lod::render::RenderOptions;
use heritage_lod::scene::{bundled_scene_path, load_scene};
use heritage_lod::visibility::{Techniques, Visibility};

#[test]
fn extreme_cameras_cull_and_render_without_nan_or_panic() {
    let scene = load_scene(&bundled_scene_path("house")).unwrap();
    let gpu = Gpu::headless().unwrap_or_else(|e| panic!("GPU tests need an adapter: {e}"));
    let mut headless = Headless::for_scene(&gpu, &scene).unwrap();
    let hm = &scene.terrain.heightmap;
    let house = scene.objects.buildings[0].instance.position_m;
    let ground = hm.height_at_world(house.x + 30.0, house.z + 30.0).unwrap();
    let at = |dy: f64| DVec3::new(house.x + 30.0, ground + dy, house.z + 30.0);
    let mut cases: Vec<(&str, Camera)> = vec![
        (
            "inside the terrain",
            Camera::new(at(-50.0), 0.0, 0.0, (160, 90)),
        ),
        (
            "far below it",
            Camera::new(at(-20_000.0), 0.0, 30.0, (160, 90)),
        ),
        (
            "a metre above it",
            Camera::new(at(1.0), 45.0, -5.0, (160, 90)),
        ),
        (
            "100 km above it",
            Camera::new(at(100_000.0), 0.0, -89.0, (160, 90)),
        ),
        (
            "straight down",
            Camera::new(at(300.0), 0.0, -90.0, (160, 90)),
        ),
        ("straight up", Camera::new(at(3.0), 0.0, 90.0, (160, 90))),
        ("1x1 viewport", Camera::new(at(20.0), 0.0, -10.0, (1, 1))),
        ("0x0 viewport", Camera::new(at(20.0), 0.0, -10.0, (0, 0))),
        (
            "in the hall, straight up",
            Camera::new(house + DVec3::new(3.0, 1.7, -5.0), 0.0, 90.0, (160, 90)),
        ),
    ];
    for (name, fov) in [("1° field of view", 1.0f32), ("170° field of view", 170.0)] {
        let mut c = Camera::new(at(20.0), 200.0, -10.0, (160, 90));
        c.fov_y_rad = fov.to_radians();
        cases.push((name, c));
    }
    let mut near = Camera::new(house + DVec3::new(-0.5, 1.5, -5.0), 90.0, 0.0, (160, 90));
    near.near_m = 0.001;
    cases.push(("1 mm near plane at the front door", near));

    let techniques = Techniques {
        portal: true,
        occlusion: true,
        ..Techniques::default()
    };
    let mut visibility = Visibility::default();
    for (name, camera) in cases {
        let list = visibility.build_for_scene(&scene, &camera, &techniques, 3.0);
        let s = &list.stats;
        for (what, v) in [
            ("max error", f64::from(s.max_error_px)),
            ("total ms", s.total_ms),
            (
                "impostor error",
                f64::from(s.instances.impostor_max_error_px),
            ),
        ] {
            assert!(v.is_finite(), "{name}: {what} is {v}");
        }
        assert!(
            s.max_error_px <= techniques.tau_px * 1.001,
            "{name}: error {} px",
            s.max_error_px
        );
        let (image, _) = headless
            .render_image(
                &gpu,
                &scene.terrain,
                &camera,
                &list,
                &RenderOptions::default(),
            )
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(image.width() >= 1 && image.height() >= 1, "{name}");
    }
}
