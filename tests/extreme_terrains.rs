//! Extreme terrains (issue 8): ocean floor to Everest in one map, a one-sample spike, a cliff between
//! neighbours, tiny and huge spacings, 1×1 to 3×3 maps. The pyramid's bounds and errors stay exact
//! and finite, the selection stays within τ from cameras above, beside and below, and a frame
//! renders with finite statistics.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{all_nodes, check_invariants, synthetic};
use glam::DVec3;
use heritage_lod::camera::Camera;
use heritage_lod::render::gpu::Gpu;
use heritage_lod::render::headless::Headless;
use heritage_lod::render::RenderOptions;
use heritage_lod::terrain::heightmap::Heightmap;
use heritage_lod::terrain::pyramid::Pyramid;
use heritage_lod::terrain::Terrain;
use heritage_lod::visibility::{build_draw_list, Techniques};

/// The maps under test: name, map.
fn maps() -> Vec<(&'static str, Heightmap)> {
    vec![
        (
            "-11,000 m to +8,850 m",
            synthetic(129, 129, 30.0, |x, z| {
                -11_000.0 + 19_850.0 * ((x + z) as f32 / 256.0)
            }),
        ),
        ("flat", synthetic(65, 65, 10.0, |_, _| 120.0)),
        (
            "a 5,000 m spike",
            synthetic(65, 65, 10.0, |x, z| {
                if (x, z) == (20, 41) {
                    5_100.0
                } else {
                    100.0
                }
            }),
        ),
        (
            "a 2,000 m cliff",
            synthetic(65, 65, 10.0, |x, _| if x < 33 { 0.0 } else { 2_000.0 }),
        ),
        ("0.01 m spacing", synthetic(65, 65, 0.01, common::rugged)),
        (
            "1,000 m spacing",
            synthetic(65, 65, 1_000.0, common::rugged),
        ),
        ("1×1", synthetic(1, 1, 10.0, |_, _| 50.0)),
        ("2×2", synthetic(2, 2, 10.0, |x, z| (x * 10 + z) as f32)),
        ("3×3", synthetic(3, 3, 10.0, |x, z| (x * z) as f32 * 100.0)),
    ]
}

/// Cameras around a map: high above its centre looking down, at its edge looking across, a metre
/// over its lowest point, under it looking up, and inside its highest point.
fn cameras(map: &Heightmap) -> Vec<Camera> {
    let extent = map.data_extent_m();
    let (lo, hi) = map.height_range_m();
    let (lo, hi) = (f64::from(lo), f64::from(hi));
    let centre = map.origin_m() + DVec3::new(extent.x / 2.0, 0.0, extent.y / 2.0);
    let size = extent.x.max(extent.y).max(1.0);
    let at = |dx: f64, y: f64, dz: f64| centre + DVec3::new(dx, y, dz);
    vec![
        Camera::new(at(0.0, hi + 2.0 * size, 0.0), 0.0, -90.0, (128, 72)),
        Camera::new(at(-size, hi + 0.1 * size, 0.0), 90.0, -10.0, (128, 72)),
        Camera::new(at(0.1 * size, lo + 1.0, 0.1 * size), 30.0, 0.0, (128, 72)),
        Camera::new(at(0.0, lo - size, 0.0), 0.0, 90.0, (128, 72)),
        Camera::new(at(0.0, (lo + hi) / 2.0, 0.0), 200.0, 5.0, (128, 72)),
    ]
}

#[test]
fn extreme_maps_keep_exact_bounds_and_finite_errors() {
    for (name, map) in maps() {
        let pyramid = Pyramid::build_with_patch(&map, 8);
        check_invariants(&map, &pyramid);
        let (lo, hi) = map.height_range_m();
        let root = pyramid.bounds(all_nodes(&pyramid)[0]);
        assert_eq!(
            (root.min_m, root.max_m),
            (lo, hi),
            "{name}: the root spans the data"
        );
        for id in all_nodes(&pyramid) {
            let b = pyramid.bounds(id);
            // The error of any node is at most the height range it spans.
            assert!(b.error_m <= hi - lo + 1e-3, "{name}: {id:?} {b:?}");
        }
    }
}

#[test]
fn a_flat_map_has_no_error_and_a_spike_is_exact() {
    let maps = maps();
    let flat = Pyramid::build_with_patch(&maps[1].1, 8);
    assert!(all_nodes(&flat)
        .iter()
        .all(|&id| flat.bounds(id).error_m == 0.0));
    let spike = Pyramid::build_with_patch(&maps[2].1, 8);
    let root = spike.bounds(all_nodes(&spike)[0]);
    // The root draws the spike's neighbourhood at 100 m unless the spike is one of its vertices.
    assert_eq!(root.error_m, 5_000.0, "{root:?}");
}

#[test]
fn extreme_maps_select_within_tau_and_render_with_finite_stats() {
    let gpu = Gpu::headless().unwrap_or_else(|e| panic!("GPU tests need an adapter: {e}"));
    for (name, map) in maps() {
        let cameras = cameras(&map);
        let terrain = Terrain::new(map, name);
        let mut headless = Headless::new(&gpu, &terrain).unwrap();
        for (k, camera) in cameras.iter().enumerate() {
            for tau_px in [0.5, 1.0, 8.0] {
                let techniques = Techniques {
                    tau_px,
                    ..Techniques::default()
                };
                let list = build_draw_list(&terrain, camera, &techniques);
                let s = &list.stats;
                assert!(
                    s.max_error_px.is_finite() && s.max_error_px <= tau_px * 1.001,
                    "{name}, camera {k}, τ {tau_px}: accepted {}",
                    s.max_error_px
                );
                assert!(s.total_ms.is_finite());
            }
            let list = build_draw_list(&terrain, camera, &Techniques::default());
            let (image, stats) = headless
                .render_image(&gpu, &terrain, camera, &list, &RenderOptions::default())
                .unwrap();
            assert_eq!(image.dimensions(), (128, 72), "{name}, camera {k}");
            if k == 0 && terrain.heightmap.data_size().0 > 3 {
                // Looking straight down from above: shaded relief, not one flat colour.
                let mut colours: Vec<[u8; 4]> = image.pixels().map(|p| p.0).collect();
                colours.sort_unstable();
                colours.dedup();
                assert!(
                    colours.len() > 20,
                    "{name}: {} colours from above",
                    colours.len()
                );
            }
            assert!(stats.draw_calls < 1000, "{name}, camera {k}: {stats:?}");
        }
    }
}

#[test]
fn an_entirely_null_map_loads_selects_nothing_and_renders_only_sky() {
    let map = synthetic(65, 65, 10.0, |_, _| f32::NAN);
    assert_eq!(map.null_count(), 65 * 65);
    assert_eq!(map.height_range_m(), (0.0, 0.0));
    let terrain = Terrain::new(map, "all null");
    let pyramid = &terrain.pyramid;
    assert!(all_nodes(pyramid)
        .iter()
        .all(|&id| pyramid.bounds(id).is_empty()));
    let gpu = Gpu::headless().unwrap_or_else(|e| panic!("GPU tests need an adapter: {e}"));
    let mut headless = Headless::new(&gpu, &terrain).unwrap();
    for camera in cameras(&terrain.heightmap) {
        let list = build_draw_list(&terrain, &camera, &Techniques::default());
        assert!(
            list.terrain.nodes.is_empty(),
            "{} nodes",
            list.terrain.nodes.len()
        );
        assert_eq!(list.triangles(), 0);
        let (image, _) = headless
            .render_image(&gpu, &terrain, &camera, &list, &RenderOptions::default())
            .unwrap();
        // Sky only: the same as the same view with nothing drawn at all.
        let (sky, _) = headless
            .render_image(
                &gpu,
                &terrain,
                &camera,
                &Default::default(),
                &RenderOptions::default(),
            )
            .unwrap();
        assert_eq!(image, sky);
        assert!(image.pixels().any(|p| p.0[2] > 100), "the sky is drawn");
    }
}
