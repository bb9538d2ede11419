//! The sky behind the terrain and the aerial perspective in front of it, on the real adapter.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use heritage_lod::camera::Camera;
use heritage_lod::render::gpu::Gpu;
use heritage_lod::render::headless::Headless;
use heritage_lod::render::RenderOptions;
use heritage_lod::scene::{bundled_scene_path, load_scene, Scene};
use heritage_lod::visibility::{build_scene_draw_list, Techniques};

const MAGENTA: [f64; 4] = [1.0, 0.0, 1.0, 1.0];

fn mean(pixels: &[[f32; 3]]) -> [f32; 3] {
    let n = pixels.len().max(1) as f32;
    let mut m = [0.0; 3];
    for p in pixels {
        for c in 0..3 {
            m[c] += p[c] / n;
        }
    }
    m
}

/// The adapter, a bundled scene and its start camera at `size`.
fn start_view(name: &str, size: (u32, u32)) -> (Gpu, Scene, Camera) {
    let gpu = Gpu::headless().unwrap_or_else(|e| panic!("GPU tests need an adapter: {e}"));
    let scene = load_scene(&bundled_scene_path(name)).unwrap();
    let key = scene.start_camera.expect("bundled scenes have a camera");
    let camera = Camera::new(key.position_m, key.yaw_deg, key.pitch_deg, size);
    (gpu, scene, camera)
}

fn distance(a: [f32; 3], b: [f32; 3]) -> f32 {
    (0..3).map(|c| (a[c] - b[c]).powi(2)).sum::<f32>().sqrt()
}

#[test]
fn the_sky_is_blue_overhead_pale_at_the_horizon_and_far_terrain_fades_into_it() {
    let size = (320, 180);
    let (gpu, scene, camera) = start_view("terrain", size);
    let list = build_scene_draw_list(&scene, &camera, &Techniques::default(), 0.0);
    let mut headless = Headless::for_scene(&gpu, &scene).unwrap();
    let mut render = |options: &RenderOptions| {
        headless
            .render_image(&gpu, &scene.terrain, &camera, &list, options)
            .unwrap()
            .0
    };
    let options = RenderOptions::default();
    let sky_image = render(&options);
    // The same frame with a clear colour instead of the sky marks which pixels are sky.
    let mask = render(&RenderOptions {
        clear_color: Some(MAGENTA),
        ..options
    });
    let no_fog = render(&RenderOptions {
        lighting: heritage_lod::settings::Lighting {
            fog_density_per_m: 0.0,
            ..options.lighting
        },
        ..options
    });
    let is_sky = |x: u32, y: u32| mask.get_pixel(x, y).0 == [255, 0, 255, 255];
    let rgb = |img: &image::RgbaImage, x: u32, y: u32| {
        let p = img.get_pixel(x, y).0;
        [f32::from(p[0]), f32::from(p[1]), f32::from(p[2])]
    };
    // Per column: the sky's top pixel, the sky's lowest pixel (at the horizon), the terrain's first
    // pixel below it (far) and the bottom pixel (near).
    let (mut top, mut horizon, mut far, mut near, mut far_clear) =
        (vec![], vec![], vec![], vec![], vec![]);
    for x in (0..size.0).step_by(4) {
        let Some(last_sky) = (0..size.1).take_while(|&y| is_sky(x, y)).last() else {
            continue;
        };
        if last_sky < 20 || last_sky + 3 >= size.1 {
            continue;
        }
        top.push(rgb(&sky_image, x, 0));
        horizon.push(rgb(&sky_image, x, last_sky));
        far.push(rgb(&sky_image, x, last_sky + 2));
        far_clear.push(rgb(&no_fog, x, last_sky + 2));
        near.push(rgb(&sky_image, x, size.1 - 1));
    }
    assert!(
        top.len() > 40,
        "the view must show sky above terrain: {} columns",
        top.len()
    );
    let (top, horizon) = (mean(&top), mean(&horizon));
    let blueness = |c: [f32; 3]| c[2] - c[0];
    assert!(blueness(top) > 60.0, "overhead {top:?} should be blue");
    assert!(
        blueness(horizon) < blueness(top) && horizon[0] > top[0],
        "the horizon {horizon:?} should be paler than overhead {top:?}"
    );
    let (far, near, far_clear) = (mean(&far), mean(&near), mean(&far_clear));
    assert!(
        distance(far, horizon) < distance(near, horizon),
        "far terrain {far:?} should be nearer the horizon sky {horizon:?} than near terrain {near:?}"
    );
    assert!(
        distance(far, horizon) + 5.0 < distance(far_clear, horizon),
        "the fog should pull far terrain {far:?} towards the sky {horizon:?} (without fog {far_clear:?})"
    );
}

#[test]
fn trees_and_buildings_cast_shadows_that_only_darken() {
    let size = (320, 180);
    let (gpu, scene, camera) = start_view("house", size);
    let with = build_scene_draw_list(&scene, &camera, &Techniques::default(), 0.0);
    let view = with.shadows.as_ref().expect("the house scene has casters");
    assert!(
        !view
            .casters
            .in_rect(&view.frame, 0, view.windows[0], true)
            .is_empty(),
        "the near cascade has casters"
    );
    let mut without = with.clone();
    without.shadows = None;
    let mut headless = Headless::for_scene(&gpu, &scene).unwrap();
    let options = RenderOptions::default();
    let mut render = |list| {
        headless
            .render_image(&gpu, &scene.terrain, &camera, list, &options)
            .unwrap()
            .0
    };
    let shadowed = render(&with);
    let plain = render(&without);
    let (mut darker, mut brighter) = (0usize, 0usize);
    for (s, p) in shadowed.pixels().zip(plain.pixels()) {
        let ls: u32 = s.0[..3].iter().map(|&c| u32::from(c)).sum();
        let lp: u32 = p.0[..3].iter().map(|&c| u32::from(c)).sum();
        if ls * 100 < lp * 85 {
            darker += 1;
        }
        if ls > lp + 6 {
            brighter += 1;
        }
    }
    let total = (size.0 * size.1) as usize;
    assert!(
        darker > total / 50,
        "object shadows darkened only {darker} of {total} pixels"
    );
    assert!(
        brighter < total / 1000,
        "{brighter} pixels got brighter with shadows added"
    );
}
