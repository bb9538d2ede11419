//! Criterion benches of the CPU visibility stages.
//!
//! - `raster/10px`, `raster/50px`: the conservative occluder rasteriser filling batches of 10×10 and
//!   50×50 px triangles into a 1280×720 buffer — the throughput Intel's Masked Occlusion Culling is
//!   quoted at (9.9 M/s and 7.1 M/s on one core of this machine). Triangles/s = batch / time.
//! - `raster/resolve_1280x720`: turning the blocks into per-pixel depths (pixels/s), done once a frame.
//! - `frame/shennongjia`: the whole visibility stage (selection, portals, occluders, tests) for one
//!   view of the default scene (4097² terrain, 1400 trees, buildings, movers), camera flying or
//!   still; `frame/terrain4097_trees1000`: the same flight over that terrain with its 1000 broadleaf
//!   trees alone, the workload the ≤ 3 ms target names.
//! - `frame/trees_lod+frustum/N`, `frame/trees_lod+occlusion/N`: the visibility stage over N trees at
//!   constant density on the `forest` terrain (one still view, so `D_static` is reused), for
//!   sub-linear scaling.
//! - `frame_depth/box_test_visible`, `frame_depth/box_test_hidden`: the frame-depth test of one
//!   box (4–12 m, 20–120 m ahead) against a 1280×720 depth reduced by 4 × 4, over 4,096 boxes,
//!   the depth behind them all (every box visible) or in front of them all (every box hidden).

use criterion::{criterion_group, criterion_main, Bencher, BenchmarkId, Criterion, Throughput};
use glam::{DVec2, DVec3, Vec2};
use heritage_lod::rng::Rng;
use heritage_lod::scene::camera_path::CameraPath;
use heritage_lod::scene::instance::{Instance, InstanceGrid};
use heritage_lod::scene::{bundled_scene_path, load_scene, Scene, TREE_GRID_CELL_M};
use heritage_lod::visibility::occlusion::raster::{MaskedDepth, ScreenVertex};
use heritage_lod::visibility::{Techniques, Visibility};

fn triangles(count: usize, size: f32) -> Vec<[ScreenVertex; 3]> {
    let mut rng = Rng::new(3);
    (0..count)
        .map(|_| {
            let c = Vec2::new(rng.range(0.0, 1280.0 - size), rng.range(0.0, 720.0 - size));
            let d = rng.range(0.1, 0.9);
            // Right triangles of `size` px legs: half a size×size square, as MOC's figures use.
            [c, c + Vec2::new(size, 0.0), c + Vec2::new(0.0, size)]
                .map(|xy| ScreenVertex { xy, depth: d })
        })
        .collect()
}

fn raster(c: &mut Criterion) {
    let mut group = c.benchmark_group("raster");
    for size in [10.0f32, 50.0] {
        let batch = triangles(10_000, size);
        group.throughput(Throughput::Elements(batch.len() as u64));
        group.bench_function(format!("{size}px"), |b| {
            let mut buffer = MaskedDepth::new(1280, 720);
            b.iter(|| {
                buffer.clear();
                for t in &batch {
                    buffer.draw_screen_triangle(*t);
                }
            })
        });
    }
    // Turning the blocks into per-pixel depths for the pyramid, once per frame (not per triangle).
    let mut buffer = MaskedDepth::new(1280, 720);
    for t in &triangles(10_000, 50.0) {
        buffer.draw_screen_triangle(*t);
    }
    group.throughput(Throughput::Elements(1280 * 720));
    group.bench_function("resolve_1280x720", |b| b.iter(|| buffer.resolve()));
    group.finish();
}

/// The whole visibility stage once per iteration, the camera half a second further along `path`
/// each time, so `D_static` is redrawn too.
fn flying(b: &mut Bencher<'_>, scene: &Scene, path: &CameraPath, techniques: &Techniques) {
    let mut t = 0.0;
    let mut visibility = Visibility::default();
    b.iter(|| {
        t = (t + 0.5) % path.duration_s();
        let camera = path.camera_at(t, (1280, 720));
        visibility.build_for_scene(scene, &camera, techniques, t)
    })
}

fn frame(c: &mut Criterion) {
    let mut group = c.benchmark_group("frame");
    group.sample_size(10);
    let scene = load_scene(&bundled_scene_path("shennongjia")).expect("bundled scene");
    let path = scene.camera_path.as_ref().expect("path");
    let camera = path.camera_at(20.0, (1280, 720));
    let all = Techniques {
        portal: true,
        occlusion: true,
        ..Techniques::default()
    };
    group.bench_function("shennongjia_lod+occlusion_flying", |b| {
        flying(b, &scene, path, &all)
    });
    // The same with the 8-cell patches a CPU rasteriser gets (`Gpu::terrain_patch_cells`): about
    // seven times the terrain nodes to select, stitch and test.
    let mut small_patches = scene.clone();
    small_patches.terrain.use_patch_cells(8);
    group.bench_function("shennongjia_lod+occlusion_flying_patch8", |b| {
        flying(b, &small_patches, path, &all)
    });
    group.bench_function("shennongjia_lod+occlusion_still", |b| {
        let mut t = 0.0;
        let mut visibility = Visibility::default();
        b.iter(|| {
            // A new time each frame: movers move, so D_dynamic is redrawn; D_static is reused.
            t += 0.033;
            visibility.build_for_scene(&scene, &camera, &all, t)
        })
    });

    // The workload as stated: the default scene's 4097² terrain and its 1000 broadleaf trees
    // alone (no buildings, pines or movers), on the same flight.
    let mut trees_only = load_scene(&bundled_scene_path("shennongjia")).expect("bundled scene");
    let broadleaf = (0..trees_only.objects.models.len() as u32)
        .max_by_key(|&m| {
            trees_only
                .objects
                .trees
                .iter()
                .filter(|t| t.model == m)
                .count()
        })
        .expect("models");
    trees_only.objects.trees.retain(|t| t.model == broadleaf);
    assert_eq!(trees_only.objects.trees.len(), 1000);
    trees_only.objects.tree_grid = InstanceGrid::build(&trees_only.objects.trees, TREE_GRID_CELL_M);
    trees_only.objects.buildings.clear();
    trees_only.objects.movers.clear();
    trees_only.objects.cpg = None;
    group.bench_function("terrain4097_trees1000_lod+occlusion_flying", |b| {
        flying(b, &trees_only, path, &all)
    });

    let mut forest = load_scene(&bundled_scene_path("forest")).expect("bundled scene");
    let model = forest.objects.models[0].clone();
    let fpath = forest.camera_path.clone().expect("path");
    let camera = fpath.camera_at(10.0, (1280, 720));
    for count in [1_000usize, 10_000, 100_000] {
        let mut rng = Rng::new(9);
        let centre = DVec2::new(12700.0, 20300.0);
        let radius = 380.0 * (count as f64 / 1000.0).sqrt();
        forest.objects.trees = (0..count)
            .filter_map(|_| {
                let p = centre
                    + DVec2::new(
                        rng.range_f64(-radius, radius),
                        rng.range_f64(-radius, radius),
                    );
                let h = forest.terrain.heightmap.height_at_world(p.x, p.y)?;
                Some(Instance::new(0, &model, DVec3::new(p.x, h, p.y), 0.0, 1.0))
            })
            .collect();
        forest.objects.tree_grid = InstanceGrid::build(&forest.objects.trees, TREE_GRID_CELL_M);
        for (name, techniques) in [
            ("trees_lod+frustum", Techniques::default()),
            ("trees_lod+occlusion", all),
        ] {
            group.bench_with_input(BenchmarkId::new(name, count), &count, |b, _| {
                let mut visibility = Visibility::default();
                b.iter(|| visibility.build_for_scene(&forest, &camera, &techniques, 0.0))
            });
        }
    }
    group.finish();
}

fn frame_depth(c: &mut Criterion) {
    use heritage_lod::camera::Camera;
    use heritage_lod::visibility::frame_depth::{
        reduce, DepthImage, FarthestDepthPyramid, ScreenProjection,
    };
    let camera = Camera::new(DVec3::new(0.0, 10.0, 0.0), 0.0, 0.0, (1280, 720));
    let mut rng = Rng::new(11);
    let boxes: Vec<(DVec3, DVec3)> = (0..4096)
        .map(|_| {
            // On the screen: within 17° of the view axis across and 11° up or down.
            let ahead = f64::from(rng.range(20.0, 120.0));
            let centre = DVec3::new(
                f64::from(rng.range(-0.3, 0.3)) * ahead,
                10.0 + f64::from(rng.range(-0.2, 0.2)) * ahead,
                -ahead,
            );
            let half = DVec3::splat(f64::from(rng.range(2.0, 6.0)));
            (centre - half, centre + half)
        })
        .collect();
    let view = ScreenProjection::new(&camera);
    let mut group = c.benchmark_group("frame_depth");
    group.throughput(Throughput::Elements(boxes.len() as u64));
    // Reversed-Z: a surface at distance d has depth near / d.
    for (name, distance) in [("box_test_visible", 1.0e4f32), ("box_test_hidden", 5.0)] {
        let depth = DepthImage {
            width: 1280,
            height: 720,
            depth: vec![camera.near_m / distance; 1280 * 720],
        };
        let pyramid = FarthestDepthPyramid::new(reduce(depth, 2));
        let hidden = boxes
            .iter()
            .filter(|(lo, hi)| pyramid.hides(&view, *lo, *hi))
            .count();
        assert_eq!(
            hidden == boxes.len(),
            distance < 10.0,
            "{name}: {hidden} hidden"
        );
        group.bench_function(name, |b| {
            b.iter(|| {
                boxes
                    .iter()
                    .filter(|(lo, hi)| pyramid.hides(&view, *lo, *hi))
                    .count()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, raster, frame, frame_depth);
criterion_main!(benches);
