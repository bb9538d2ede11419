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

/// The world moved 10⁶ m and 10⁷ m east and south (x and z; heights stay, as fog depends on them):
/// rendering is camera-relative (f64 on the CPU, small offsets on the GPU), so the same view of the
/// translated terrain must match the untranslated one to within a stated error.
#[test]
fn a_world_translated_far_from_the_origin_renders_the_same_image() {
    use heritage_lod::bench::image_error::pixel_error;
    use heritage_lod::terrain::Terrain;
    let scene = load_scene(&bundled_scene_path("real-dem")).unwrap();
    let gpu = Gpu::headless().unwrap_or_else(|e| panic!("GPU tests need an adapter: {e}"));
    let techniques = Techniques::default();
    let render = |offset_m: f64| {
        let mut map = scene.terrain.heightmap.clone();
        map.set_origin_m(map.origin_m() + DVec3::new(offset_m, 0.0, offset_m));
        let terrain = Terrain::new(map, "translated");
        let cameras = heritage_lod::bench::default_flight(&terrain, 5, (320, 180));
        let mut headless = Headless::new(&gpu, &terrain).unwrap();
        cameras
            .iter()
            .map(|camera| {
                let list = heritage_lod::visibility::build_draw_list(&terrain, camera, &techniques);
                assert!(list.stats.max_error_px.is_finite());
                let (image, _) = headless
                    .render_image(&gpu, &terrain, camera, &list, &RenderOptions::default())
                    .unwrap();
                (image, list.triangles())
            })
            .collect::<Vec<_>>()
    };
    let home = render(0.0);
    let lit = home[2]
        .0
        .pixels()
        .filter(|p| p.0[1] > 20 && p.0[1] < 250)
        .count();
    assert!(
        lit > 320 * 180 / 4,
        "the reference view shows terrain ({lit} lit pixels)"
    );
    // Measured: 6 of 57,600 pixels off by one level in one view, at 10⁶ and 10⁷ m alike (92.7 dB).
    for (offset, min_psnr_db) in [(1e6, 70.0), (1e7, 70.0)] {
        let far = render(offset);
        for (k, ((a, tris_a), (b, tris_b))) in home.iter().zip(&far).enumerate() {
            assert_eq!(tris_a, tris_b, "{offset} m, view {k}: the same selection");
            let e = pixel_error(a, b).unwrap();
            println!(
                "{offset:e} m, view {k}: PSNR {:.2} dB, {} pixels differ, {:.4} % visibly",
                e.psnr_db,
                e.differing_pixels,
                100.0 * e.visible_fraction
            );
            assert!(e.psnr_db >= min_psnr_db, "{offset} m, view {k}: {e:?}");
            assert_eq!(e.visible_fraction, 0.0, "{offset} m, view {k}: {e:?}");
        }
    }
}
