//! The AO pass on lavapipe: what it shows on synthetic terrains, the movers' depth Dd in eq. 7, its
//! error against the ray-marched reference on the bundled DEM, and determinism. No adapter is a
//! failure, not a skip.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use glam::{DVec2, DVec3};
use heritage_lod::bench::ao_error::{
    ao_error_table, gpu_visibility, reference_pixels, render_ao_view, table_cameras,
};
use heritage_lod::camera::Camera;
use heritage_lod::render::gpu::Gpu;
use heritage_lod::render::headless::Headless;
use heritage_lod::render::terrain_pass::TerrainDebugView;
use heritage_lod::render::RenderOptions;
use heritage_lod::scene::{bundled_scene_path, load_scene, Scene};
use heritage_lod::settings::{AoQuality, AoSettings};
use heritage_lod::terrain::heightmap::{Heightmap, HeightmapSpec};
use heritage_lod::terrain::Terrain;
use heritage_lod::visibility::{Techniques, Visibility};

fn gpu() -> Gpu {
    Gpu::headless().unwrap_or_else(|e| panic!("GPU tests need an adapter: {e}"))
}

fn terrain(side: u32, spacing_m: f64, height: impl Fn(u32, u32) -> f32) -> Terrain {
    let samples: Vec<f32> = (0..side * side)
        .map(|i| height(i % side, i / side))
        .collect();
    let spec = HeightmapSpec {
        spacing_m: DVec2::splat(spacing_m),
        ..Default::default()
    };
    let hm = Heightmap::from_samples(
        std::path::Path::new("synthetic"),
        side,
        side,
        &samples,
        &spec,
    )
    .unwrap();
    Terrain::new(hm, "synthetic")
}

fn ao_view(gpu: &Gpu, terrain: &Terrain, camera: &Camera, ao: AoSettings) -> image::RgbaImage {
    let mut headless = Headless::new(gpu, terrain).unwrap();
    let scene = heritage_lod::scene::Scene::terrain_only(terrain.clone());
    render_ao_view(gpu, &mut headless, &scene, camera, ao).unwrap()
}

/// Visibility at the pixels of the image that show terrain.
fn visibilities(image: &image::RgbaImage) -> Vec<f64> {
    (0..image.height())
        .flat_map(|y| (0..image.width()).map(move |x| (x, y)))
        .filter_map(|(x, y)| gpu_visibility(image, x, y))
        .collect()
}

#[test]
fn a_flat_plane_is_unoccluded_everywhere() {
    let gpu = gpu();
    let flat = terrain(257, 1.0, |_, _| 10.0);
    let camera = Camera::new(DVec3::new(128.0, 14.0, 200.0), 0.0, -25.0, (320, 180));
    for quality in AoQuality::PRESETS {
        let ao = AoSettings {
            quality,
            ..AoSettings::default()
        };
        let v = visibilities(&ao_view(&gpu, &flat, &camera, ao));
        assert!(v.len() > 20_000, "{quality:?}: the plane covers the view");
        let min = v.iter().copied().fold(1.0, f64::min);
        assert!(
            min > 0.97,
            "{quality:?}: a flat plane occludes nothing, min V {min}"
        );
    }
}

#[test]
fn a_pit_is_darker_at_its_bottom_than_at_its_rim() {
    let gpu = gpu();
    // A 6 m deep, 8 m wide square pit in a flat plain, seen from above.
    let pit = terrain(257, 1.0, |x, z| {
        if x.abs_diff(128) <= 4 && z.abs_diff(128) <= 4 {
            4.0
        } else {
            10.0
        }
    });
    let camera = Camera::new(DVec3::new(128.0, 40.0, 128.001), 0.0, -89.0, (256, 256));
    let image = ao_view(&gpu, &pit, &camera, AoSettings::default());
    let centre = gpu_visibility(&image, 128, 128).unwrap();
    // The plain well outside the pit (about 20 m from its centre).
    let rim = gpu_visibility(&image, 128, 20).unwrap();
    assert!(rim > 0.97, "the plain is open: {rim}");
    assert!(
        centre < rim - 0.2,
        "pit bottom {centre} should be much darker than the plain {rim}"
    );
}

/// The movers scene with its movers removed (the same terrain, models and time).
fn without_movers(scene: &Scene) -> Scene {
    let mut copy = scene.clone();
    copy.objects.movers.clear();
    copy
}

fn scene_ao_view(gpu: &Gpu, scene: &Scene, camera: &Camera, t_s: f64) -> image::RgbaImage {
    let mut headless = Headless::for_scene(gpu, scene).unwrap();
    let list = Visibility::default().build_for_scene(scene, camera, &Techniques::default(), t_s);
    let options = RenderOptions {
        debug_view: TerrainDebugView::AmbientOcclusion,
        ..RenderOptions::default()
    };
    headless
        .render_image(gpu, &scene.terrain, camera, &list, &options)
        .unwrap()
        .0
}

#[test]
fn an_occluder_only_in_dd_darkens_the_ground_and_removing_it_restores_ds_only_ao() {
    let gpu = gpu();
    let scene = load_scene(&bundled_scene_path("movers")).unwrap();
    let t_s = 5.0;
    // The largest mover (a cart) at t_s, seen from 12 m above and 14 m south of it.
    let movers = scene.objects.mover_instances(t_s, &scene.terrain.heightmap);
    let cart = movers
        .iter()
        .max_by(|a, b| a.sphere_radius_m.total_cmp(&b.sphere_radius_m))
        .unwrap();
    let eye = cart.position_m + DVec3::new(0.0, 12.0, 14.0);
    let camera = Camera::new(eye, 0.0, -40.0, (320, 180));
    let with_mover = scene_ao_view(&gpu, &scene, &camera, t_s);
    let bare = without_movers(&scene);
    let ds_only = scene_ao_view(&gpu, &bare, &camera, t_s);
    let darker = with_mover
        .enumerate_pixels()
        .filter(|(x, y, _)| {
            let (a, b) = (
                gpu_visibility(&with_mover, *x, *y),
                gpu_visibility(&ds_only, *x, *y),
            );
            matches!((a, b), (Some(a), Some(b)) if a < b - 0.1)
        })
        .count();
    assert!(
        darker > 200,
        "the cart in Dd darkens the view: {darker} pixels"
    );
    // Later the cart has driven on (carts run at 3 m/s): the same view is Ds-only again, exactly.
    let later = t_s + 40.0;
    let moved = scene_ao_view(&gpu, &scene, &camera, later);
    let moved_bare = scene_ao_view(&gpu, &bare, &camera, later);
    assert_eq!(
        moved.as_raw(),
        moved_bare.as_raw(),
        "with the mover gone, AO is Ds-only"
    );
}

#[test]
fn ao_renders_are_deterministic_with_fixed_noise() {
    let gpu = gpu();
    let scene = load_scene(&bundled_scene_path("forest")).unwrap();
    let camera = scene
        .camera_path
        .as_ref()
        .unwrap()
        .camera_at(3.0, (320, 180));
    let a = scene_ao_view(&gpu, &scene, &camera, 0.0);
    let b = scene_ao_view(&gpu, &scene, &camera, 0.0);
    assert_eq!(a.as_raw(), b.as_raw());
    // And not trivially white: the trees occlude.
    let v = visibilities(&a);
    let dark = v.iter().filter(|v| **v < 0.8).count();
    assert!(dark > 100, "trees occlude: {dark} pixels below V = 0.8");
}

/// Against the ray-marched reference on the bundled DEM (real DEM + synthetic detail), default
/// setting. Bound: 0.015 mean absolute error. The default measures about 0.005 at 1280×720 with 1024
/// reference rays (README); here 256 rays add about 0.01 of reference noise (σ of a Bernoulli
/// estimate at V ≈ 0.97), so the bound leaves room for that noise but not for a regression of the
/// estimator, its upsampling or its normals (before the ratio estimator it measured 0.018).
#[test]
fn default_ao_is_close_to_the_ray_marched_reference_on_the_bundled_dem() {
    let gpu = gpu();
    let scene = load_scene(&bundled_scene_path("terrain")).unwrap();
    let cameras = table_cameras(&scene, (640, 360), 3);
    let (reference, _) = reference_pixels(&scene.terrain, &cameras[1], 8.0, 256, 16, None);
    assert!(reference.len() > 300, "the view shows terrain");
    let rows = ao_error_table(&gpu, &scene, &cameras[1..2], 8.0, 256, 16, 1).unwrap();
    let default = rows
        .iter()
        .find(|r| r.quality == AoQuality::default())
        .unwrap();
    assert!(default.pixels > 300);
    assert!(
        default.mean_abs_error < 0.015,
        "mean abs error {} (p95 {})",
        default.mean_abs_error,
        default.p95_abs_error
    );
}

/// AO against the reference with meshes, on the temple's courtyard views (buildings are ray-cast;
/// pixels near trees are left out). Bound 0.03: measured 0.011 at 640×360 with 256 rays (README);
/// the reference's noise at 256 rays is about 0.01 where V is near 1.
#[test]
fn default_ao_is_close_to_the_reference_with_buildings_in_the_temple_scene() {
    let gpu = gpu();
    let scene = load_scene(&bundled_scene_path("temple")).unwrap();
    let cameras = table_cameras(&scene, (640, 360), 3);
    let rows = ao_error_table(&gpu, &scene, &cameras[1..2], 8.0, 256, 12, 1).unwrap();
    let default = rows
        .iter()
        .find(|r| r.quality == AoQuality::default())
        .unwrap();
    assert!(default.pixels > 100, "{} pixels compared", default.pixels);
    assert!(
        default.mean_abs_error < 0.03,
        "mean abs error {} (p95 {})",
        default.mean_abs_error,
        default.p95_abs_error
    );
}

/// Indoors, screen-space AO alone sees only the walls on screen near a pixel and lights a room as if
/// it had no ceiling; with the sky light baked through the house's doors and windows the AO comes
/// within the bound of the ray-cast reference (README: 0.049 mean abs error, bias +0.016,
/// over the path's four views from inside at 1280×720 with 512 rays; screen-space alone 0.71).
/// Bound 0.12 here (640×360, 256 rays: the reference's own noise at V ≈ 0.2 is about 0.025).
#[test]
fn indoor_ao_with_sky_light_through_the_portals_is_close_to_the_reference() {
    let gpu = gpu();
    let scene = load_scene(&bundled_scene_path("house")).unwrap();
    assert_eq!(
        scene.objects.sky_light.volumes.len(),
        1,
        "the house's cells"
    );
    let cameras = table_cameras(&scene, (640, 360), 3);
    assert!(heritage_lod::bench::ao_error::eye_in_a_cell(
        &scene,
        &cameras[1]
    ));
    let rows = ao_error_table(&gpu, &scene, &cameras[1..2], 8.0, 256, 12, 1).unwrap();
    let default = rows
        .iter()
        .find(|r| r.quality == AoQuality::default())
        .unwrap();
    assert!(default.pixels > 300, "{} pixels compared", default.pixels);
    assert!(
        default.mean_reference < 0.5,
        "an interior view: mean reference V {}",
        default.mean_reference
    );
    assert!(
        default.mean_abs_error < 0.12 && default.mean_bias.abs() < 0.06,
        "with sky light: mean abs error {}, bias {}",
        default.mean_abs_error,
        default.mean_bias
    );
    let (screen_only, bias) = default.screen_space_only.unwrap();
    assert!(
        screen_only > 0.3 && bias > 0.3,
        "screen-space AO alone is far too bright indoors: {screen_only}, bias {bias}"
    );
}
