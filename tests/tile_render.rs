//! A streamed terrain on the GPU: it draws the tile set's full-resolution surface (not the coarse
//! level the CPU holds), shades a map that fits exactly as the in-memory path does, and neither
//! waits (the window) nor panics when nothing, or too little, has loaded.

use heritage_lod::bench::image_error::flip_mean;
use heritage_lod::camera::Camera;
use heritage_lod::render::gpu::Gpu;
use heritage_lod::render::headless::Headless;
use heritage_lod::render::terrain_pass::TerrainDebugView;
use heritage_lod::render::RenderOptions;
use heritage_lod::scene::world_source::{streamed_terrain, HeldLevel};
use heritage_lod::terrain::heightmap::Heightmap;
use heritage_lod::terrain::tiles::stream::StreamBudget;
use heritage_lod::terrain::Terrain;
use heritage_lod::visibility::{Techniques, Visibility};

mod common;

use common::tile_sets::{jacksboro_set, low_camera, TILE_BYTES};

/// A RAM budget of `ram_bytes`, two loaders, the default GPU budget.
fn budget(ram_bytes: u64) -> StreamBudget {
    StreamBudget {
        ram_bytes,
        loaders: 2,
        ..StreamBudget::default()
    }
}

/// The tile set in `dir` streamed with the CPU holding its 257² level, 64 MiB of tiles.
fn held_at_257(dir: &std::path::Path) -> Terrain {
    streamed_terrain(
        &dir.to_string_lossy(),
        HeldLevel::Within(257 * 257),
        &budget(64 << 20),
    )
    .expect("the tile set streams")
}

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
    let streamed = held_at_257(dir.path());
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
    eprintln!("shaded FLIP: streamed {flip:.4}, the held level drawn {coarse_flip:.4}");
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
    let streamed = streamed_terrain(
        &dir.path().to_string_lossy(),
        HeldLevel::Within(1 << 24),
        &budget(64 << 20),
    )
    .unwrap();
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
    let streamed = held_at_257(dir.path());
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
    let tight = streamed_terrain(
        &dir.path().to_string_lossy(),
        HeldLevel::Within(257 * 257),
        &budget(6 * TILE_BYTES),
    )
    .unwrap();
    let (image, list) = render(&gpu, &tight, &mut Visibility::default(), &camera, &shaded);
    let streaming = list.stats.streaming.unwrap();
    assert!(streaming.error_px > 0.0 && streaming.waiting_nodes > 0);
    assert!(streaming.cache.resident <= 6);
    assert!(!list.terrain.nodes.is_empty());
    let sky = *image.get_pixel(0, 0);
    let ground = image.pixels().filter(|p| **p != sky).count();
    assert!(ground > image.pixels().len() / 4, "the ancestors are drawn");

    // Room for six tiles on the GPU (a slot: heights and normals, 8 bytes a sample) and plenty of
    // RAM: the GPU budget binds the cache too, ancestors are drawn, nothing panics. (Which six
    // tiles fit depends on the order the loaders deliver them, so the image is not compared.)
    let gpu_tight = StreamBudget {
        gpu_bytes: 6 * TILE_BYTES * 2,
        ..budget(64 << 20)
    };
    let gpu_bound = streamed_terrain(
        &dir.path().to_string_lossy(),
        HeldLevel::Within(257 * 257),
        &gpu_tight,
    )
    .unwrap();
    let (gpu_image, list) = render(
        &gpu,
        &gpu_bound,
        &mut Visibility::default(),
        &camera,
        &shaded,
    );
    let streaming = list.stats.streaming.unwrap();
    assert_eq!(streaming.cache.budget_bytes, 6 * TILE_BYTES);
    assert!(streaming.cache.resident <= 6 && streaming.waiting_nodes > 0);
    assert!(streaming.error_px > 0.0 && !list.terrain.nodes.is_empty());
    let ground = gpu_image.pixels().filter(|p| **p != sky).count();
    assert!(
        ground > gpu_image.pixels().len() / 4,
        "the ancestors are drawn"
    );
}

#[test]
fn terrain_occlusion_over_a_streamed_terrain_culls_behind_hills_and_changes_no_pixel() {
    let dir = tempfile::tempdir().unwrap();
    let map = jacksboro_set(dir.path());
    let gpu = gpu();
    let streamed = held_at_257(dir.path());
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

/// Every bundled scene (the CPU holds sets up to 4097² whole), with its terrain read from a tile
/// set of the scene's own final samples (`[terrain] tiles`; a levelled building site is tiled levelled, and the building
/// keeps its height): the same trees and buildings, every pixel the in-memory scene's, and portal
/// and occlusion culling (eq. 7 and the frame-depth test) over the streamed terrain change none.
#[test]
fn the_bundled_scenes_on_tile_sets_draw_as_in_memory_and_cull_exactly() {
    use heritage_lod::scene::{bundled_scene_path, load_scene, Scene};
    use heritage_lod::terrain::tiles::write::{write_tileset, TileOptions};

    let gpu = gpu();
    let dir = tempfile::tempdir().unwrap();
    let plain = Techniques::default();
    let culling = Techniques {
        occlusion: true,
        frame_depth: true,
        ..plain
    };
    let size = (320, 180);
    let options = RenderOptions::default();
    let mut culled_total = 0;
    for name in heritage_lod::scene::BUNDLED_SCENES {
        let path = bundled_scene_path(name);
        let held = load_scene(&path).expect("the bundled scene");
        let set = dir.path().join(name);
        write_tileset(&held.terrain.heightmap, &set, &TileOptions::default()).expect("tiles");
        let file = dir.path().join(format!("{name}-tiled.toml"));
        std::fs::write(&file, on_tiles(&path, &set, &held)).unwrap();
        let streamed = load_scene(&file).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(
            streamed.terrain.stream.is_some(),
            "{name}: drawn from the tile set"
        );
        let (a, b) = (&streamed.objects, &held.objects);
        assert_eq!(a.trees.len(), b.trees.len(), "{name}");
        for (x, y) in a.trees.iter().zip(&b.trees) {
            assert_eq!(x.position_m, y.position_m, "{name}: a tree moved");
        }
        for (x, y) in a.buildings.iter().zip(&b.buildings) {
            assert_eq!(x.instance.position_m, y.instance.position_m, "{name}");
        }
        let camera_path = held.camera_path.as_ref().unwrap();
        for i in 0..2 {
            let t = camera_path.keys[0].t_s + camera_path.duration_s() * f64::from(i) * 0.5;
            let camera = camera_path.camera_at(t, size);
            let frame = |scene: &Scene, techniques: &Techniques| {
                let mut headless = Headless::for_scene(&gpu, scene).unwrap();
                let list = Visibility::default().build_for_scene(scene, &camera, techniques, t);
                let culled = list.stats.occlusion.terrain_culled
                    + list.stats.occlusion.instances_culled
                    + list.stats.portal_terrain_culled
                    + list.stats.instances.portal_culled;
                let (image, _) = headless
                    .render_image(&gpu, &scene.terrain, &camera, &list, &options)
                    .unwrap();
                (image, culled)
            };
            let (in_memory, _) = frame(&held, &plain);
            let (streamed_plain, _) = frame(&streamed, &plain);
            let (streamed_culled, culled) = frame(&streamed, &culling);
            culled_total += culled;
            let differing = |a: &image::RgbaImage, b: &image::RgbaImage| {
                a.pixels().zip(b.pixels()).filter(|(p, q)| p != q).count()
            };
            assert_eq!(
                differing(&in_memory, &streamed_plain),
                0,
                "{name}, t = {t:.1}: the streamed scene differs from the in-memory one"
            );
            assert_eq!(
                differing(&streamed_plain, &streamed_culled),
                0,
                "{name}, t = {t:.1}: culling over the streamed terrain changed pixels"
            );
        }
    }
    assert!(culled_total > 0, "nothing was culled over the tile sets");
}

/// The scene file at `path` with its terrain read from the tile set `set` (paths made absolute,
/// building sites not levelled again but placed at the height they were).
fn on_tiles(
    path: &std::path::Path,
    set: &std::path::Path,
    held: &heritage_lod::scene::Scene,
) -> String {
    let base = path.parent().expect("a scene file in a folder");
    let text = std::fs::read_to_string(path).expect("the scene file");
    let mut file: toml::Table = text.parse().expect("TOML");
    let absolute = |v: &mut toml::Value| {
        if let Some(p) = v.as_str() {
            *v = toml::Value::String(base.join(p).display().to_string());
        }
    };
    if let Some(p) = file.get_mut("camera_path") {
        absolute(p);
    }
    // Each [[building]]'s origin, in file order (a building split by cells places every part at
    // its origin).
    let mut placed: Vec<glam::DVec3> = held
        .objects
        .buildings
        .iter()
        .map(|b| b.instance.position_m)
        .collect();
    placed.dedup();
    let mut origins = placed.into_iter();
    let terrain = file["terrain"].as_table_mut().expect("[terrain]");
    for key in [
        "heightmap",
        "upsample",
        "vertical_scale",
        "vertical_offset_m",
        "spacing_m",
        "origin_m",
    ] {
        terrain.remove(key);
    }
    terrain.insert("tiles".into(), set.display().to_string().into());
    if let Some(p) = terrain.get_mut("imagery") {
        absolute(p);
    }
    for table in ["forest", "building"] {
        let Some(items) = file.get_mut(table).and_then(|v| v.as_array_mut()) else {
            continue;
        };
        for item in items {
            let item = item.as_table_mut().expect("a table");
            for key in ["model", "portals", "cells"] {
                if let Some(p) = item.get_mut(key) {
                    absolute(p);
                }
            }
            if let Some(chain) = item.get_mut("lod_chain").and_then(|v| v.as_array_mut()) {
                chain.iter_mut().for_each(absolute);
            }
            if table == "building" {
                item.insert("level_site".into(), false.into());
                let y = origins
                    .next()
                    .expect("a placed building per [[building]]")
                    .y;
                item.insert("height_m".into(), y.into());
                item.remove("site_margin_m");
            }
        }
    }
    toml::to_string(&file).expect("serialises")
}
