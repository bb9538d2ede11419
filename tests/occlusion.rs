//! Occlusion culling: the conservative rasteriser against brute force, the Hi-Z pyramid, the terrain
//! horizon, eq. 7's `min(D_static, D_dynamic)`, and the pixel-for-pixel test that culling never
//! changes what is drawn.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use glam::{DVec3, Vec2, Vec4};
use heritage_lod::camera::Camera;
use heritage_lod::mesh::clusters::{non_empty, ClusterMask};
use heritage_lod::mesh::lod::LodChain;
use heritage_lod::mesh::tree_gen::{generate_tree, TreeParams};
use heritage_lod::rng::Rng;
use heritage_lod::scene::instance::{Instance, InstanceGrid};
use heritage_lod::scene::model::{Model, ModelRole};
use heritage_lod::scene::Objects;
use heritage_lod::visibility::instances::{
    select_instances, ClusterBox, InstanceParams, SeenTrees, SelectedInstances, FADE_BAND,
};
use heritage_lod::visibility::occlusion::hiz::{HiZ, PixelRect};
use heritage_lod::visibility::occlusion::raster::{DepthBuffer, MaskedDepth, ScreenVertex};
use heritage_lod::visibility::{Techniques, Visibility};

fn random_triangle(rng: &mut Rng, size: f32, w: f32, h: f32) -> [ScreenVertex; 3] {
    let c = Vec2::new(rng.range(0.0, w), rng.range(0.0, h));
    [0, 1, 2].map(|_| ScreenVertex {
        xy: c + Vec2::new(rng.range(-size, size), rng.range(-size, size)),
        depth: rng.range(0.05, 1.0),
    })
}

/// Exact (f64) inside test of a point, and the triangle's depth plane there.
fn inside_and_depth(v: &[ScreenVertex; 3], p: (f64, f64)) -> (bool, f64) {
    let q = v.map(|v| (f64::from(v.xy.x), f64::from(v.xy.y), f64::from(v.depth)));
    let area = (q[1].0 - q[0].0) * (q[2].1 - q[0].1) - (q[2].0 - q[0].0) * (q[1].1 - q[0].1);
    let bary = |a: (f64, f64, f64), b: (f64, f64, f64)| {
        ((b.0 - a.0) * (p.1 - a.1) - (p.0 - a.0) * (b.1 - a.1)) / area
    };
    let (w0, w1, w2) = (bary(q[1], q[2]), bary(q[2], q[0]), bary(q[0], q[1]));
    let inside = w0 >= -1e-9 && w1 >= -1e-9 && w2 >= -1e-9;
    (inside, w0 * q[0].2 + w1 * q[1].2 + w2 * q[2].2)
}

/// The pixels a buffer has a depth for: `(x, y, depth)`.
fn written(buffer: &DepthBuffer) -> impl Iterator<Item = (u32, u32, f32)> + '_ {
    (0..buffer.height)
        .flat_map(move |y| (0..buffer.width).map(move |x| (x, y, buffer.at(x, y))))
        .filter(|&(_, _, d)| d > 0.0)
}

#[test]
fn the_rasteriser_only_writes_fully_covered_pixels_never_nearer_than_the_surface() {
    let mut rng = Rng::new(42);
    let (w, h) = (96u32, 64u32);
    let mut written_total = 0;
    // 120 px: spans longer than the buffer, and triangles over many tiles.
    for size in [3.0f32, 10.0, 40.0, 120.0] {
        for _ in 0..300 {
            let tri = random_triangle(&mut rng, size, w as f32, h as f32);
            let mut blocks = MaskedDepth::new(w, h);
            blocks.draw_screen_triangle(tri);
            let buffer = blocks.resolve();
            for (x, y, d) in written(&buffer) {
                written_total += 1;
                for (dx, dy) in [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)] {
                    let corner = (f64::from(x) + dx, f64::from(y) + dy);
                    let (inside, true_depth) = inside_and_depth(&tri, corner);
                    assert!(
                        inside,
                        "pixel ({x},{y}) written but corner {corner:?} is outside {tri:?}"
                    );
                    assert!(
                        f64::from(d) <= true_depth + 1e-5,
                        "pixel ({x},{y}) depth {d} nearer than the surface {true_depth}"
                    );
                }
            }
            // Completeness: a pixel well inside (all corners inside by a margin) is written.
            for y in 0..h {
                for x in 0..w {
                    let c = (f64::from(x) + 0.5, f64::from(y) + 0.5);
                    let deep = [(-0.6, -0.6), (0.6, -0.6), (-0.6, 0.6), (0.6, 0.6)]
                        .iter()
                        .all(|(dx, dy)| inside_and_depth(&tri, (c.0 + dx, c.1 + dy)).0);
                    if deep {
                        assert!(
                            buffer.at(x, y) > 0.0,
                            "pixel ({x},{y}) deep inside {tri:?} not written"
                        );
                    }
                }
            }
        }
    }
    assert!(
        written_total > 10_000,
        "the test wrote almost nothing ({written_total})"
    );
}

/// Many overlapping triangles in one buffer: every written pixel must lie wholly inside one of them,
/// no nearer than that triangle anywhere in the pixel. This is what the blocks' merging of
/// triangles (layers folded into the reference, layers restarted) must preserve.
#[test]
fn overlapping_triangles_keep_every_pixel_behind_one_triangle_that_covers_it() {
    let mut rng = Rng::new(11);
    let (w, h) = (80u32, 48u32);
    let mut written_total = 0;
    for trial in 0..60 {
        let mut blocks = MaskedDepth::new(w, h);
        let sizes = [6.0f32, 20.0, 60.0, 150.0];
        let tris: Vec<_> = (0..24)
            .map(|i| random_triangle(&mut rng, sizes[(i + trial) % 4], w as f32, h as f32))
            .collect();
        for t in &tris {
            blocks.draw_screen_triangle(*t);
        }
        let buffer = blocks.resolve();
        for (x, y, d) in written(&buffer) {
            written_total += 1;
            let corners = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)]
                .map(|(dx, dy)| (f64::from(x) + dx, f64::from(y) + dy));
            let behind_one = tris.iter().any(|t| {
                corners.iter().all(|&c| {
                    let (inside, depth) = inside_and_depth(t, c);
                    inside && f64::from(d) <= depth + 1e-5
                })
            });
            assert!(
                behind_one,
                "trial {trial}: pixel ({x},{y}) at {d} is behind no triangle covering it"
            );
        }
    }
    assert!(
        written_total > 20_000,
        "the test wrote almost nothing ({written_total})"
    );
}

/// A wall of two triangles at one depth: every pixel is written with that depth except those its
/// shared diagonal crosses (no triangle covers them wholly), so blocks complete and the reference
/// rises where both halves meet.
#[test]
fn a_quad_of_two_triangles_is_written_everywhere_but_along_its_diagonal() {
    let (w, h) = (96u32, 64u32);
    let v = |x: f32, y: f32| ScreenVertex {
        xy: Vec2::new(x, y),
        depth: 0.5,
    };
    // Corners past the buffer, so only the diagonal cuts pixels.
    let (a, b) = ((-8.0, -8.0), (104.0, 72.0));
    let mut blocks = MaskedDepth::new(w, h);
    blocks.draw_screen_triangle([v(a.0, a.1), v(b.0, a.1), v(b.0, b.1)]);
    blocks.draw_screen_triangle([v(a.0, a.1), v(b.0, b.1), v(a.0, b.1)]);
    let buffer = blocks.resolve();
    let line_y = |x: f32| a.1 + (x - a.0) * (b.1 - a.1) / (b.0 - a.0);
    let mut on_diagonal = 0;
    for y in 0..h {
        for x in 0..w {
            // The diagonal's heights over the pixel's columns, against its rows (a 0.01 px band
            // either side is left to rounding).
            let (lo, hi) = (line_y(x as f32), line_y(x as f32 + 1.0));
            let (top, bottom) = (y as f32, (y + 1) as f32);
            let d = buffer.at(x, y);
            if hi > top + 0.01 && lo < bottom - 0.01 {
                on_diagonal += 1;
                assert_eq!(d, 0.0, "pixel ({x},{y}) on the diagonal written");
            } else if hi < top - 0.01 || lo > bottom + 0.01 {
                assert_eq!(d, 0.5, "pixel ({x},{y}) off the diagonal not written");
            }
        }
    }
    assert!(
        on_diagonal > 100,
        "the diagonal crossed {on_diagonal} pixels"
    );
}

/// The rasteriser and the blocks-to-pixels step exist twice (AVX2 kernels chosen at run time, and
/// the portable code): both must give the same bits, on triangles of every size, partly off the
/// buffer, drawn over each other (so layers complete, restart and lift the reference).
#[test]
fn the_avx2_and_portable_rasterisers_write_the_same_bits() {
    let mut rng = Rng::new(7);
    // 203 × 124: partial tiles, and a last block of 3 pixels in each row.
    let (mut dispatched, mut portable) = (MaskedDepth::new(203, 124), MaskedDepth::new(203, 124));
    for size in [1.0f32, 4.0, 9.0, 17.0, 60.0, 250.0] {
        for _ in 0..400 {
            let tri = random_triangle(&mut rng, size, 203.0, 124.0);
            dispatched.draw_screen_triangle(tri);
            portable.draw_screen_triangle_portable(tri);
        }
    }
    let (dispatched, portable) = (dispatched.resolve(), portable.resolve_portable());
    let written = dispatched.depth.iter().filter(|&&d| d > 0.0).count();
    assert!(written > 10_000, "only {written} pixels written");
    let differing = dispatched
        .depth
        .iter()
        .zip(&portable.depth)
        .filter(|(a, b)| a.to_bits() != b.to_bits())
        .count();
    assert_eq!(differing, 0, "pixels differing between the two builds");
}

#[test]
fn near_plane_clipping_keeps_the_front_part_only() {
    let mut buffer = MaskedDepth::new(64, 64);
    // A triangle crossing the near plane (clip z > w behind it); reversed-Z depth = z / w.
    buffer.draw_clip_triangle([
        Vec4::new(-1.0, -1.0, 0.5, 1.0),
        Vec4::new(1.0, -1.0, 0.5, 1.0),
        Vec4::new(0.0, 1.0, 2.0, 1.0),
    ]);
    let buffer = buffer.resolve();
    assert!(buffer.depth.iter().all(|d| *d <= 1.0));
    assert!(buffer.depth.iter().any(|d| *d > 0.0));
    let mut behind = MaskedDepth::new(16, 16);
    behind.draw_clip_triangle([
        Vec4::new(-1.0, -1.0, 2.0, 1.0),
        Vec4::new(1.0, -1.0, 2.0, 1.0),
        Vec4::new(0.0, 1.0, 2.0, 1.0),
    ]);
    assert!(behind.resolve().depth.iter().all(|d| *d == 0.0));
}

#[test]
fn hiz_levels_keep_the_farthest_and_boxes_peeking_by_a_pixel_are_kept() {
    let mut base = DepthBuffer::new(64, 32);
    // A wall at depth 0.5 covering x < 40, nothing beyond.
    for y in 0..32 {
        for x in 0..40 {
            base.depth[(y * 64 + x) as usize] = 0.5;
        }
    }
    let hiz = HiZ::build(&base);
    for pair in hiz.levels.windows(2) {
        let (fine, coarse) = (&pair[0], &pair[1]);
        for y in 0..coarse.height {
            for x in 0..coarse.width {
                let mut want = f32::INFINITY;
                for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                    want = want.min(fine.at(
                        (2 * x + dx).min(fine.width - 1),
                        (2 * y + dy).min(fine.height - 1),
                    ));
                }
                assert_eq!(coarse.at(x, y), want);
            }
        }
    }
    let behind = PixelRect {
        x0: 5,
        y0: 3,
        x1: 30,
        y1: 20,
    };
    assert_eq!(
        hiz.farthest_over(behind),
        0.5,
        "a box behind the wall sees the wall"
    );
    let peeking = PixelRect {
        x0: 5,
        y0: 3,
        x1: 40,
        y1: 20,
    };
    assert_eq!(
        hiz.farthest_over(peeking),
        0.0,
        "one pixel past the edge sees past the wall"
    );
}

#[test]
fn a_mover_in_front_of_a_wall_occludes_and_moving_it_away_unoccludes() {
    // Eq. 7 on synthetic buffers: static wall far, dynamic mover near, candidate between them.
    let (w, h) = (32, 32);
    let mut static_depth = DepthBuffer::new(w, h);
    let mut dynamic = DepthBuffer::new(w, h);
    for y in 0..h {
        for x in 0..w {
            static_depth.depth[(y * w + x) as usize] = 0.1; // far wall
            if (8..24).contains(&x) && (8..24).contains(&y) {
                dynamic.depth[(y * w + x) as usize] = 0.8; // near mover
            }
        }
    }
    let candidate_depth = 0.5; // between the two
    let rect = PixelRect {
        x0: 10,
        y0: 10,
        x1: 20,
        y1: 20,
    };
    let combined = |d: &DepthBuffer| {
        let mut c = static_depth.clone();
        c.merge_nearest(d);
        HiZ::build(&c)
    };
    assert!(
        candidate_depth < combined(&dynamic).farthest_over(rect),
        "hidden behind the mover"
    );
    assert!(
        candidate_depth > HiZ::build(&static_depth).farthest_over(rect),
        "in front of the wall"
    );
    let mut moved = DepthBuffer::new(w, h);
    for y in 0..h {
        for x in 24..w {
            moved.depth[(y * w + x) as usize] = 0.8;
        }
    }
    assert!(
        candidate_depth > combined(&moved).farthest_over(rect),
        "visible once the mover left"
    );
}

#[test]
fn the_terrain_horizon_hides_what_is_behind_a_ridge_and_nothing_above_it() {
    // A ridge 300 m high across the middle of a flat map; camera low on the south side.
    let hm = common::synthetic(257, 257, 10.0, |_, z| {
        if (120..=136).contains(&z) {
            300.0
        } else {
            0.0
        }
    });
    let terrain = heritage_lod::terrain::Terrain::new(hm, "ridge");
    let camera = Camera::new(DVec3::new(1280.0, 20.0, 2400.0), 0.0, 0.0, (640, 360));
    let techniques = Techniques {
        occlusion: true,
        ..Techniques::default()
    };
    let mut visibility = Visibility::default();
    let objects = heritage_lod::scene::Objects::default();
    let list = visibility.build(&terrain, &objects, &camera, &techniques, 0.0);
    assert!(list.stats.occlusion.terrain_occluders_used);
    assert!(
        list.stats.occlusion.terrain_culled > 0,
        "nothing behind the ridge was culled"
    );
    let culler = visibility.occlusion().unwrap();
    // A box on the ground behind the ridge is hidden; one towering above the ridge is not.
    let behind = (
        DVec3::new(1200.0, 0.0, 600.0),
        DVec3::new(1300.0, 50.0, 700.0),
    );
    assert!(culler.is_occluded(behind.0, behind.1));
    let tower = (
        DVec3::new(1200.0, 0.0, 600.0),
        DVec3::new(1300.0, 900.0, 700.0),
    );
    assert!(!culler.is_occluded(tower.0, tower.1));
    // In front of the ridge nothing is hidden.
    let front = (
        DVec3::new(1200.0, 0.0, 1800.0),
        DVec3::new(1300.0, 10.0, 1900.0),
    );
    assert!(!culler.is_occluded(front.0, front.1));
    // A camera below the surface gets no terrain occlusion at all.
    let under = Camera::new(DVec3::new(1280.0, -5.0, 2400.0), 0.0, 0.0, (640, 360));
    let list = Visibility::default().build(&terrain, &objects, &under, &techniques, 0.0);
    assert!(!list.stats.occlusion.terrain_occluders_used);
    assert_eq!(list.stats.occlusion.terrain_culled, 0);
}

#[test]
fn a_map_with_interior_holes_gets_no_terrain_occlusion() {
    let hm = common::synthetic(129, 129, 10.0, |x, z| {
        if x == 64 && z == 64 {
            f32::NAN
        } else if (60..=68).contains(&z) {
            300.0
        } else {
            0.0
        }
    });
    let terrain = heritage_lod::terrain::Terrain::new(hm, "holed ridge");
    let camera = Camera::new(DVec3::new(640.0, 20.0, 1200.0), 0.0, 0.0, (320, 180));
    let techniques = Techniques {
        occlusion: true,
        ..Techniques::default()
    };
    let list =
        Visibility::default().build(&terrain, &Default::default(), &camera, &techniques, 0.0);
    assert!(!list.stats.occlusion.terrain_occluders_used);
}

/// The trees a frame draws, by position (a fading tree is drawn twice, once per level).
fn drawn_trees(
    scene: &heritage_lod::scene::Scene,
    list: &heritage_lod::visibility::DrawList,
) -> std::collections::BTreeSet<(u64, u64, u64)> {
    let key = |p: DVec3| (p.x.to_bits(), p.y.to_bits(), p.z.to_bits());
    let trees: std::collections::BTreeSet<_> = scene
        .objects
        .trees
        .iter()
        .map(|t| key(t.position_m))
        .collect();
    // The first pass's batches and the trees deferred to the frame-depth test.
    let deferred = list
        .deferred
        .iter()
        .flat_map(|t| t.draws.iter().map(|d| &d.2));
    list.batches
        .iter()
        .flat_map(|b| &b.instances)
        .chain(deferred)
        .map(|d| key(d.position_m))
        .filter(|k| trees.contains(k))
        .collect()
}

#[test]
fn culling_trees_by_grid_block_and_cell_draws_the_same_trees_as_testing_each_tree() {
    use heritage_lod::visibility::frustum::{Containment, Frustum};
    use heritage_lod::visibility::instance_levels::{choose_levels, drawn_box, LevelView};
    use heritage_lod::visibility::instances::FADE_BAND;
    let mut checked = (0usize, 0usize, 0usize);
    for name in ["shennongjia", "forest"] {
        let scene = heritage_lod::scene::load_scene(&heritage_lod::scene::bundled_scene_path(name))
            .unwrap();
        let path = scene.camera_path.as_ref().unwrap();
        let techniques = Techniques::parse("lod+occlusion", 1.0).unwrap();
        let mut visibility = Visibility::default();
        for i in 0..24 {
            let t = path.duration_s() * f64::from(i) / 23.0;
            let camera = path.camera_at(t, (1280, 720));
            let list = visibility.build_for_scene(&scene, &camera, &techniques, t);
            let culler = visibility.occlusion().expect("occlusion ran");
            // With the camera in a cell (the temple's courtyard), the outdoors is seen through
            // its portals, which the grid tests too.
            let portals = visibility.portal_view();
            let outdoors = heritage_lod::scene::cpg::OUTDOORS;
            let frustum =
                Frustum::from_clip_from_world_rel(camera.clip_from_world_rel(), camera.position_m);
            // Each tree is boxed by the levels it is drawn at, as the instance stage boxes it.
            let view = LevelView::new(&camera, true, 1.0, FADE_BAND);
            let drawn_box = |tree: &heritage_lod::scene::instance::Instance| {
                let model = &scene.objects.models[tree.model as usize];
                drawn_box(model, tree, &choose_levels(model, tree, &view))
            };
            let one_by_one: std::collections::BTreeSet<_> = scene
                .objects
                .trees
                .iter()
                .filter(|tree| {
                    let (lo, hi) = drawn_box(tree);
                    frustum.classify_aabb(lo, hi) != Containment::Outside
                        && portals.is_none_or(|p| p.visible(outdoors, lo, hi))
                        && !culler.is_occluded(lo, hi)
                })
                .map(|tree| {
                    let p = tree.position_m;
                    (p.x.to_bits(), p.y.to_bits(), p.z.to_bits())
                })
                .collect();
            let drawn = drawn_trees(&scene, &list);
            // A tree across the frustum's edge whose every cluster lies outside it is culled too
            // (the instance stage draws clusters inside only): the one-by-one test checks that.
            let key = |tree: &heritage_lod::scene::instance::Instance| {
                let p = tree.position_m;
                (p.x.to_bits(), p.y.to_bits(), p.z.to_bits())
            };
            let clusters_all_outside = |tree: &heritage_lod::scene::instance::Instance| {
                let model = &scene.objects.models[tree.model as usize];
                let levels: Vec<_> = choose_levels(model, tree, &view)
                    .draws
                    .iter()
                    .map(|(l, _)| model.level_clusters.get(*l).filter(|c| !c.is_empty()))
                    .collect::<Option<_>>()
                    .unwrap_or_default();
                let count = levels.iter().map(|c| c.len()).min().unwrap_or(0);
                count > 0
                    && (0..count).all(|k| {
                        let b = levels
                            .iter()
                            .fold(heritage_lod::mesh::Aabb::EMPTY, |b, l| b.union(l[k].bounds));
                        let (lo, hi) = heritage_lod::scene::instance::world_box(
                            b,
                            tree.position_m,
                            tree.yaw_rad,
                            tree.scale,
                        );
                        b.is_empty() || frustum.classify_aabb(lo, hi) == Containment::Outside
                    })
            };
            let cut: std::collections::BTreeSet<_> = scene
                .objects
                .trees
                .iter()
                .filter(|tree| one_by_one.contains(&key(tree)) && clusters_all_outside(tree))
                .map(key)
                .collect();
            checked.2 += cut.len();
            let one_by_one: std::collections::BTreeSet<_> =
                one_by_one.difference(&cut).copied().collect();
            assert!(
                drawn == one_by_one,
                "{name} at t = {t:.1} s: {} drawn that one-by-one tests cull, {} culled that they keep",
                drawn.difference(&one_by_one).count(),
                one_by_one.difference(&drawn).count()
            );
            checked.0 += drawn.len();
            checked.1 += scene.objects.trees.len() - drawn.len();
        }
    }
    // Both kinds must occur, or the comparison proves nothing (and some trees across the edge
    // had every cluster outside).
    assert!(
        checked.0 > 1000 && checked.1 > 1000 && checked.2 > 0,
        "{checked:?}"
    );
}

#[test]
fn forgetting_the_last_frame_redraws_the_static_occluders_for_the_same_camera() {
    let scene =
        heritage_lod::scene::load_scene(&heritage_lod::scene::bundled_scene_path("house")).unwrap();
    let path = scene.camera_path.as_ref().unwrap();
    let camera = path.camera_at(0.0, (640, 360));
    let techniques = Techniques::parse("lod+occlusion", 1.0).unwrap();
    let mut visibility = Visibility::default();
    let reused = |v: &mut Visibility| {
        v.build_for_scene(&scene, &camera, &techniques, 0.0)
            .stats
            .occlusion
            .static_reused
    };
    assert!(!reused(&mut visibility));
    assert!(reused(&mut visibility), "an unchanged view keeps D_static");
    visibility.forget_last_frame();
    assert!(!reused(&mut visibility));
}

/// One full-detail tree 30 m north of a camera looking at it, and the stage's inputs.
fn one_full_detail_tree() -> (Objects, Camera) {
    let mesh = generate_tree(&TreeParams {
        target_triangles: 8000,
        ..Default::default()
    });
    let model = Model::new("tree", ModelRole::Tree, LodChain::single(mesh));
    let tree = Instance::new(0, &model, DVec3::new(0.0, 0.0, -30.0), 0.3, 1.0);
    let objects = Objects {
        tree_grid: InstanceGrid::build(&[tree], 48.0),
        trees: vec![tree],
        models: vec![model],
        ..Objects::default()
    };
    (
        objects,
        Camera::new(DVec3::new(0.0, 5.0, 0.0), 0.0, 0.0, (640, 360)),
    )
}

fn select(objects: &Objects, camera: &Camera, seen: &SeenTrees) -> SelectedInstances {
    select_in(objects, camera, None, seen)
}

/// [`select`] with frustum culling against `frustum` where given.
fn select_in(
    objects: &Objects,
    camera: &Camera,
    frustum: Option<&heritage_lod::frustum::Frustum>,
    seen: &SeenTrees,
) -> SelectedInstances {
    let params = InstanceParams {
        camera,
        frustum,
        portal: None,
        occlusion: None,
        lod: false,
        tau_px: 1.0,
        fade_band: FADE_BAND,
        seen_last_frame: Some(seen),
    };
    select_instances(objects, &[], &params)
}

#[test]
fn a_tree_seen_in_part_draws_those_clusters_first_and_defers_the_rest() {
    let (objects, camera) = one_full_detail_tree();
    let clusters = non_empty(&objects.models[0].level_clusters[0]);
    assert!(clusters.count_ones() >= 4, "clusters {clusters:b}");
    // Not seen: deferred whole, every cluster waiting.
    let out = select(&objects, &camera, &SeenTrees::new());
    assert!(out.batches.is_empty());
    assert_eq!(out.deferred.len(), 1);
    assert!(out.deferred[0].whole);
    assert_eq!(out.deferred[0].clusters.len() as u32, clusters.count_ones());
    // Seen whole: one whole batch, nothing deferred.
    let out = select(&objects, &camera, &SeenTrees::from([(0, ClusterMask::MAX)]));
    assert!(out.deferred.is_empty());
    assert_eq!(out.batches.len(), 1);
    assert_eq!(out.batches[0].cluster, None);
    // Seen in part: a batch per seen cluster, the others deferred without the tree's box test
    // (a seen bit of a cluster the model does not have, if any, changes nothing).
    let lowest = clusters & clusters.wrapping_neg();
    let absent = !clusters & (!clusters).wrapping_neg();
    let out = select(&objects, &camera, &SeenTrees::from([(0, lowest | absent)]));
    let first: Vec<_> = out.batches.iter().map(|b| b.cluster).collect();
    assert_eq!(first, vec![Some(lowest.trailing_zeros() as u8)]);
    assert_eq!(out.deferred.len(), 1);
    assert!(!out.deferred[0].whole);
    let waiting = out.deferred[0]
        .clusters
        .iter()
        .fold(0, |m, c| m | 1 << c.cluster);
    assert_eq!(waiting, clusters & !lowest);
    assert_eq!(out.drawn_trees[0].clusters.len(), 1);
    // Each cluster's box holds its triangles and is within the tree's.
    let tree = &objects.trees[0];
    let level = &objects.models[0].chain.levels[0].mesh;
    for c in &out.deferred[0].clusters {
        let range = objects.models[0].level_clusters[0][c.cluster as usize];
        let indices = &level.indices[range.first_index as usize..][..range.index_count as usize];
        for &i in indices {
            let p = tree.to_world(glam::Vec3::from(level.vertices[i as usize].position));
            assert!(p.cmpge(c.min_m - 1e-4).all() && p.cmple(c.max_m + 1e-4).all());
        }
        assert!(c.min_m.cmpge(out.deferred[0].box_min_m - 1e-4).all());
        assert!(c.max_m.cmple(out.deferred[0].box_max_m + 1e-4).all());
    }
}

/// A tree across the frustum's right edge (the camera turned so its centre lies just outside the
/// view) draws only the clusters that reach into the frustum, whether it was seen whole last
/// frame (first pass, a batch per cluster) or not at all (deferred with those clusters alone,
/// never drawn whole).
#[test]
fn a_tree_across_the_frustums_edge_draws_only_its_clusters_inside() {
    use heritage_lod::frustum::{Containment, Frustum};
    use heritage_lod::visibility::frame_depth::all_deferred;
    let (objects, _) = one_full_detail_tree();
    // 30 m north; the half-angle across is about 45.7°, so looking 50° west of north the tree's
    // centre is just outside the right edge and its west side inside.
    let camera = Camera::new(DVec3::new(0.0, 5.0, 0.0), -50.0, 0.0, (640, 360));
    let frustum =
        Frustum::from_clip_from_world_rel(camera.clip_from_world_rel(), camera.position_m);
    let inside = |c: &ClusterBox| frustum.classify_aabb(c.min_m, c.max_m) != Containment::Outside;
    // Not seen: deferred whole but cut, with only the clusters inside waiting.
    let unseen = SeenTrees::new();
    let out = select_in(&objects, &camera, Some(&frustum), &unseen);
    assert_eq!(out.deferred.len(), 1);
    let tree = &out.deferred[0];
    assert!(tree.whole && tree.cut_by_frustum);
    let all = non_empty(&objects.models[0].level_clusters[0]).count_ones() as usize;
    assert!(
        !tree.clusters.is_empty() && tree.clusters.len() < all,
        "{} of {all}",
        tree.clusters.len()
    );
    assert!(tree.clusters.iter().all(inside));
    assert_eq!(
        out.stats.frustum_culled_clusters as usize,
        all - tree.clusters.len()
    );
    // Drawn untested, it is drawn in those clusters, not whole.
    let batches = all_deferred(&out.deferred);
    assert_eq!(batches.len(), tree.clusters.len());
    assert!(batches.iter().all(|b| b.cluster.is_some()));
    // Seen whole last frame: a batch per cluster inside, nothing deferred.
    let seen = SeenTrees::from([(0, ClusterMask::MAX)]);
    let out = select_in(&objects, &camera, Some(&frustum), &seen);
    assert!(out.deferred.is_empty());
    let drawn: Vec<Option<u8>> = out.batches.iter().map(|b| b.cluster).collect();
    let expected: Vec<Option<u8>> = tree.clusters.iter().map(|c| Some(c.cluster)).collect();
    assert_eq!(drawn, expected);
    assert_eq!(out.drawn_trees[0].clusters.len(), tree.clusters.len());
}
