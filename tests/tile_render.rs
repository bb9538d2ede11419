//! A streamed terrain on the GPU: it draws the tile set's full-resolution surface (not the coarse
//! level the CPU holds), shades a map that fits exactly as the in-memory path does, and neither
//! waits (the window) nor panics when nothing, or too little, has loaded.

use heritage_lod::bench::image_error::flip_mean;
use heritage_lod::camera::Camera;
use heritage_lod::render::gpu::Gpu;
use heritage_lod::render::headless::Headless;
use heritage_lod::render::terrain_pass::TerrainDebugView;
use heritage_lod::render::RenderOptions;
use heritage_lod::scene::world_source::streamed_terrain;
use heritage_lod::terrain::heightmap::Heightmap;
use heritage_lod::terrain::Terrain;
use heritage_lod::visibility::{Techniques, Visibility};

mod common;

use common::tile_sets::{jacksboro_set, low_camera, TILE_BYTES};

fn gpu() -> Gpu {
    Gpu::headless().unwrap_or_else(|e| panic!("GPU tests need an adapter: {e}"))
}

fn options(debug_view: TerrainDebugView) -> RenderOptions {
    RenderOptions {
        debug_view,
        ..RenderOptions::default()
    }
}

/// One frame of `terrain` from `camera` through `visibility`.
fn render(
    gpu: &Gpu,
    terrain: &Terrain,
    visibility: &mut Visibility,
    camera: &Camera,
    options: &RenderOptions,
) -> (image::RgbaImage, heritage_lod::visibility::DrawList) {
    render_with(
        gpu,
        terrain,
        visibility,
        camera,
        options,
        &Techniques::default(),
    )
}

fn render_with(
    gpu: &Gpu,
    terrain: &Terrain,
    visibility: &mut Visibility,
    camera: &Camera,
    options: &RenderOptions,
    techniques: &Techniques,
) -> (image::RgbaImage, heritage_lod::visibility::DrawList) {
    let mut headless = Headless::new(gpu, terrain).expect("renderer");
    let list = visibility.build(terrain, &Default::default(), camera, techniques, 0.0);
    let (image, _) = headless
        .render_image(gpu, terrain, camera, &list, options)
        .expect("frame");
    (image, list)
}

/// One frame of `terrain` from `camera`, waiting for its tiles.
fn image(
    gpu: &Gpu,
    terrain: &Terrain,
    camera: &Camera,
    options: &RenderOptions,
) -> image::RgbaImage {
    render(gpu, terrain, &mut Visibility::default(), camera, options).0
}

fn in_memory(map: &Heightmap) -> Terrain {
    Terrain::new(map.clone(), "in memory")
}

#[test]
fn the_streamed_surface_is_the_full_resolution_one_whatever_level_the_cpu_holds() {
    let dir = tempfile::tempdir().unwrap();
    let map = jacksboro_set(dir.path());
    let camera = low_camera(&map);
    let gpu = gpu();
    // The CPU holds level 2 of 0–4 (257², stride 4); the tiles carry the 1025² surface.
    let streamed = streamed_terrain(&dir.path().to_string_lossy(), 257 * 257, 64 << 20, 2).unwrap();
    assert_eq!(streamed.heightmap.side(), 257);
    let reference = in_memory(&map);
    // AO alone comes from depth only: equal images mean equal geometry, pixel for pixel.
    let ao = options(TerrainDebugView::AmbientOcclusion);
    let want = image(&gpu, &reference, &camera, &ao);
    let (got, list) = render(&gpu, &streamed, &mut Visibility::default(), &camera, &ao);
    let streaming = list.stats.streaming.expect("streaming stats");
    assert_eq!(streaming.waiting_nodes, 0, "render waits for every tile");
    assert_eq!(streaming.error_px, 0.0);
    assert!(
        want == got,
        "the streamed surface differs from the 1025² one"
    );
    // Shaded, the normals where no finer tile is loaded and the concavity come from the 257² level:
    // closer to the reference than drawing that level, though not equal.
    let shaded = options(TerrainDebugView::Shaded);
    let want = image(&gpu, &reference, &camera, &shaded);
    let got = image(&gpu, &streamed, &camera, &shaded);
    let flip = flip_mean(&want, &got);
    let coarse = Terrain::new(streamed.heightmap.clone(), "257² level");
    let coarse_image = image(&gpu, &coarse, &camera, &shaded);
    let coarse_flip = flip_mean(&want, &coarse_image);
    // Measured: 0.055 against 0.109 (the concavity's 25 m scale is one 117 m sample of this level).
    assert!(
        flip < 0.7 * coarse_flip,
        "streamed FLIP {flip:.4} against drawing the held level, {coarse_flip:.4}"
    );
}

#[test]
fn a_map_that_fits_streams_to_the_same_pixels_as_the_in_memory_path() {
    let dir = tempfile::tempdir().unwrap();
    let map = jacksboro_set(dir.path());
    let camera = low_camera(&map);
    let gpu = gpu();
    let streamed = streamed_terrain(&dir.path().to_string_lossy(), 1 << 24, 64 << 20, 2).unwrap();
    assert_eq!(
        streamed.heightmap.side(),
        1025,
        "the CPU holds the finest level"
    );
    let shaded = options(TerrainDebugView::Shaded);
    let want = image(&gpu, &in_memory(&map), &camera, &shaded);
    let got = image(&gpu, &streamed, &camera, &shaded);
    assert!(want == got, "FLIP {:.5}", flip_mean(&want, &got));
}

#[test]
fn the_window_never_waits_and_a_full_budget_draws_ancestors_without_panicking() {
    let dir = tempfile::tempdir().unwrap();
    let map = jacksboro_set(dir.path());
    let camera = low_camera(&map);
    let gpu = gpu();
    let shaded = options(TerrainDebugView::Shaded);
    let streamed = streamed_terrain(&dir.path().to_string_lossy(), 257 * 257, 64 << 20, 2).unwrap();
    let mut window = Visibility::never_waiting_for_tiles();
    let (_, first) = render(&gpu, &streamed, &mut window, &camera, &shaded);
    assert!(first.terrain.nodes.is_empty(), "nothing is loaded yet");
    assert_eq!(first.stats.streaming.unwrap().waiting_nodes, 1);
    // Frames go on drawing what has arrived until nothing waits.
    let stream = streamed.stream.clone().unwrap();
    let mut frames = 1;
    loop {
        stream.cache.wait_idle();
        let (_, list) = render(&gpu, &streamed, &mut window, &camera, &shaded);
        frames += 1;
        if list.stats.streaming.unwrap().waiting_nodes == 0 {
            break;
        }
        assert!(frames < 20, "converges in a few frames");
    }

    // Room for six tiles: the frame draws coarser ancestors and says what that costs.
    let tight =
        streamed_terrain(&dir.path().to_string_lossy(), 257 * 257, 6 * TILE_BYTES, 2).unwrap();
    let (image, list) = render(&gpu, &tight, &mut Visibility::default(), &camera, &shaded);
    let streaming = list.stats.streaming.unwrap();
    assert!(streaming.error_px > 0.0 && streaming.waiting_nodes > 0);
    assert!(streaming.cache.resident <= 6);
    assert!(!list.terrain.nodes.is_empty());
    let sky = *image.get_pixel(0, 0);
    let ground = image.pixels().filter(|p| **p != sky).count();
    assert!(ground > image.pixels().len() / 4, "the ancestors are drawn");
}

#[test]
fn terrain_occlusion_over_a_streamed_terrain_culls_behind_hills_and_changes_no_pixel() {
    let dir = tempfile::tempdir().unwrap();
    let map = jacksboro_set(dir.path());
    let gpu = gpu();
    let streamed = streamed_terrain(&dir.path().to_string_lossy(), 257 * 257, 64 << 20, 2).unwrap();
    let stream = streamed.stream.clone().unwrap();
    assert_eq!(
        stream.set.index.data_nulls,
        Some(0),
        "the set counted its nulls"
    );
    let shaded = options(TerrainDebugView::Shaded);
    let occluding = Techniques {
        occlusion: true,
        ..Techniques::default()
    };
    let mut culled_somewhere = false;
    // Low over the map, looking across it at several headings: hills hide what lies behind them.
    for yaw in [0.0, 90.0, 180.0, 270.0] {
        let low = low_camera(&map);
        let camera = Camera::new(low.position_m, yaw, -4.0, low.viewport_px);
        let plain = render(
            &gpu,
            &streamed,
            &mut Visibility::default(),
            &camera,
            &shaded,
        );
        let culled = render_with(
            &gpu,
            &streamed,
            &mut Visibility::default(),
            &camera,
            &shaded,
            &occluding,
        );
        let stats = culled.1.stats.occlusion;
        culled_somewhere |= stats.terrain_occluders_used && stats.terrain_culled > 0;
        assert!(plain.0 == culled.0, "yaw {yaw}: occlusion changed pixels");
    }
    assert!(culled_somewhere, "the horizon hid terrain somewhere");
}
