//! Node selection: error budget, extremes of τ, and frustum culling against a brute-force check.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use glam::{DVec3, Vec4Swizzles};
use heritage_lod::camera::Camera;
use heritage_lod::terrain::pyramid::{NodeId, Pyramid};
use heritage_lod::terrain::select::{select, PreviousView, SelectParams, SelectedNode, EDGES};
use heritage_lod::terrain::Terrain;

fn terrain() -> Terrain {
    Terrain::new(
        common::synthetic(257, 257, 20.0, common::rugged),
        "test relief",
    )
}

fn cameras() -> Vec<Camera> {
    let vp = (640, 360);
    vec![
        Camera::new(DVec3::new(2560.0, 600.0, 5800.0), 0.0, -15.0, vp),
        Camera::new(DVec3::new(300.0, 250.0, 300.0), 135.0, -5.0, vp),
        Camera::new(DVec3::new(2560.0, 4000.0, 2560.0), 0.0, -90.0, vp),
        Camera::new(DVec3::new(2560.0, 100.0, 2560.0), 60.0, 20.0, vp),
        Camera::new(DVec3::new(-3000.0, 300.0, -3000.0), 135.0, -3.0, vp),
        Camera::new(DVec3::new(-3000.0, 300.0, -3000.0), -45.0, 0.0, vp),
    ]
}

#[test]
fn accepted_error_never_exceeds_tau() {
    let t = terrain();
    for tau in [0.25, 1.0, 4.0, 16.0] {
        for cam in cameras() {
            let params = SelectParams {
                tau_px: tau,
                ..SelectParams::default()
            };
            let s = select(&t.pyramid, &t.heightmap, &cam, &params);
            assert!(
                s.max_error_px <= tau,
                "τ {tau}: accepted {}",
                s.max_error_px
            );
            for n in &s.nodes {
                assert!(n.error_px <= tau || n.id.depth == t.pyramid.leaf_depth());
            }
        }
    }
}

#[test]
fn tau_zero_is_full_resolution_and_huge_tau_is_the_root() {
    let t = terrain();
    let cam = cameras()[0];
    let zero = SelectParams {
        tau_px: 0.0,
        ..SelectParams::default()
    };
    let s = select(&t.pyramid, &t.heightmap, &cam, &zero);
    assert!(!s.nodes.is_empty());
    assert!(s.nodes.iter().all(|n| n.id.depth == t.pyramid.leaf_depth()));
    let huge = SelectParams {
        tau_px: 1e12,
        ..SelectParams::default()
    };
    let s = select(&t.pyramid, &t.heightmap, &cam, &huge);
    assert_eq!(s.nodes.len(), 1);
    assert_eq!(
        s.nodes[0].id,
        NodeId {
            depth: 0,
            x: 0,
            z: 0
        }
    );
}

/// True when any point of the leaf's sample grid projects inside the view volume.
fn leaf_visibly_inside(t: &Terrain, cam: &Camera, id: NodeId) -> bool {
    let p: &Pyramid = &t.pyramid;
    let (x0, z0) = p.origin_sample(id);
    let size = p.node_size(id.depth);
    let m = cam.clip_from_world_rel();
    for z in (z0..=z0 + size).step_by(2) {
        for x in (x0..=x0 + size).step_by(2) {
            let Some(h) = t.heightmap.get(x, z) else {
                continue;
            };
            let w = t
                .heightmap
                .world_position(f64::from(x), f64::from(z), f64::from(h));
            let c = m * (w - cam.position_m).as_vec3().extend(1.0);
            if c.w > 0.0
                && c.xy().abs().cmple(glam::Vec2::splat(c.w)).all()
                && c.z <= c.w
                && c.z >= 0.0
            {
                return true;
            }
        }
    }
    false
}

/// True when all eight corners of the leaf's box lie behind one frustum plane (clip-space test).
fn leaf_provably_outside(t: &Terrain, cam: &Camera, id: NodeId) -> bool {
    let Some((lo, hi)) = t.pyramid.world_aabb(&t.heightmap, id) else {
        return true;
    };
    let m = cam.clip_from_world_rel();
    let corners: Vec<glam::Vec4> = (0..8)
        .map(|i| {
            let c = DVec3::new(
                if i & 1 == 0 { lo.x } else { hi.x },
                if i & 2 == 0 { lo.y } else { hi.y },
                if i & 4 == 0 { lo.z } else { hi.z },
            );
            m * (c - cam.position_m).as_vec3().extend(1.0)
        })
        .collect();
    let tests: [fn(&glam::Vec4) -> bool; 5] = [
        |c| c.x < -c.w,
        |c| c.x > c.w,
        |c| c.y < -c.w,
        |c| c.y > c.w,
        |c| c.z > c.w,
    ];
    tests.iter().any(|outside| corners.iter().all(outside))
}

#[test]
fn frustum_culling_matches_a_brute_force_test_over_all_leaves() {
    let t = terrain();
    let leaf = t.pyramid.leaf_depth();
    let n = 1u32 << leaf;
    let full = SelectParams {
        tau_px: 0.0,
        ..SelectParams::default()
    };
    for cam in cameras() {
        let s = select(&t.pyramid, &t.heightmap, &cam, &full);
        let selected: std::collections::HashSet<NodeId> = s.nodes.iter().map(|n| n.id).collect();
        for i in 0..n * n {
            let id = NodeId {
                depth: leaf,
                x: i % n,
                z: i / n,
            };
            if leaf_visibly_inside(&t, &cam, id) {
                assert!(
                    selected.contains(&id),
                    "{cam:?}: visible leaf {id:?} was dropped"
                );
            }
            if selected.contains(&id) {
                assert!(
                    !leaf_provably_outside(&t, &cam, id),
                    "{cam:?}: {id:?} is outside but selected"
                );
            }
        }
    }
}

#[test]
fn neighbour_levels_are_recorded_for_stitching() {
    let t = terrain();
    let cam = cameras()[1];
    let s = select(
        &t.pyramid,
        &t.heightmap,
        &cam,
        &SelectParams {
            tau_px: 2.0,
            ..SelectParams::default()
        },
    );
    let depths: std::collections::HashSet<u32> = s.nodes.iter().map(|n| n.id.depth).collect();
    assert!(depths.len() > 1, "the test view must mix levels");
    assert!(s
        .nodes
        .iter()
        .any(|n| n.neighbour_coarser_by.iter().any(|k| *k > 0)));
    for n in &s.nodes {
        for k in n.neighbour_coarser_by {
            assert!(k <= n.id.depth);
        }
    }
}

/// The drawn node covering sample (x, z), found by looking through every selected node.
fn drawn_at(p: &Pyramid, nodes: &[SelectedNode], x: i64, z: i64) -> Option<NodeId> {
    nodes.iter().map(|n| n.id).find(|id| {
        let (x0, z0) = p.origin_sample(*id);
        let size = i64::from(p.node_size(id.depth));
        (i64::from(x0)..i64::from(x0) + size).contains(&x)
            && (i64::from(z0)..i64::from(z0) + size).contains(&z)
    })
}

#[test]
fn every_recorded_neighbour_level_matches_the_node_drawn_across_the_edge() {
    // Brute force: for every drawn node and edge, the drawn node over the sample just across the
    // edge's midpoint, and how many levels coarser it is (0 when as fine, finer or absent). With
    // 8- and 32-cell patches, every test view, no frustum culling (so every neighbour is drawn).
    let mut t = terrain();
    let mut coarser_seen = 0;
    for patch in [8, 32] {
        assert_eq!(t.use_patch_cells(patch), patch);
        let p = &t.pyramid;
        let cells = i64::from(p.side()) - 1;
        for cam in cameras() {
            let params = SelectParams {
                tau_px: 2.0,
                frustum_cull: false,
                ..SelectParams::default()
            };
            let s = select(p, &t.heightmap, &cam, &params);
            for n in &s.nodes {
                let (x0, z0) = p.origin_sample(n.id);
                let (x0, z0) = (i64::from(x0), i64::from(z0));
                let size = i64::from(p.node_size(n.id.depth));
                for (edge, (dx, dz)) in EDGES.iter().enumerate() {
                    let probe = |d: i32, o: i64| match d {
                        -1 => o - 1,
                        1 => o + size + 1,
                        _ => o + size / 2,
                    };
                    let (x, z) = (probe(*dx, x0), probe(*dz, z0));
                    let inside = (0..cells).contains(&x) && (0..cells).contains(&z);
                    let want = drawn_at(p, &s.nodes, x, z)
                        .filter(|_| inside)
                        .map_or(0, |m| n.id.depth.saturating_sub(m.depth));
                    assert_eq!(
                        n.neighbour_coarser_by[edge], want,
                        "patch {patch}, {cam:?}: {:?} edge {edge}",
                        n.id
                    );
                    coarser_seen += usize::from(want > 0);
                }
            }
        }
    }
    assert!(coarser_seen > 20, "only {coarser_seen} coarser neighbours");
}

#[test]
fn smaller_patches_draw_fewer_triangles_within_the_same_error() {
    // What the CPU rasteriser's 8-cell patches buy: the selection stops refining closer to where
    // the error allows, so fewer triangles are drawn for the same τ, still all within it.
    let mut t = terrain();
    let cam = cameras()[0];
    let mut triangles = Vec::new();
    for patch in [32, 8] {
        t.use_patch_cells(patch);
        let s = select(&t.pyramid, &t.heightmap, &cam, &SelectParams::default());
        assert!(s.max_error_px <= 1.0, "patch {patch}: {}", s.max_error_px);
        triangles.push(s.nodes.len() as u64 * 2 * u64::from(patch * patch));
    }
    assert!(triangles[1] < triangles[0], "{triangles:?}");
}

#[test]
fn nodes_come_near_first_for_front_to_back_drawing() {
    let t = terrain();
    for cam in cameras() {
        let s = select(&t.pyramid, &t.heightmap, &cam, &SelectParams::default());
        let d: Vec<f64> = s
            .nodes
            .iter()
            .map(|n| {
                let (lo, hi) = t.pyramid.world_aabb(&t.heightmap, n.id).unwrap();
                heritage_lod::visibility::frustum::distance_to_aabb(cam.position_m, lo, hi)
            })
            .collect();
        assert!(
            d.windows(2).all(|w| w[0] <= w[1]),
            "{cam:?}: not sorted near to far"
        );
    }
}

/// Issue 8's stability: a still camera gets the same selection every frame (with the occlusion
/// buffers kept across frames), and under a smooth monotone motion each node's drawn state changes
/// at most once per crossing of its threshold. Measured on a vertical descent over the centre of
/// the map with LOD alone: every box's distance to the camera then only shrinks, so each node's
/// projected error only grows and it can appear once (its parent splits) and vanish once (it
/// splits) — two changes at most. Flicker would show as more.
#[test]
fn the_selection_is_stable_for_a_still_camera_and_changes_once_per_crossing_in_motion() {
    use heritage_lod::visibility::{Techniques, Visibility};
    use std::collections::HashMap;
    let t = terrain();
    let still = Camera::new(DVec3::new(2560.0, 600.0, 5800.0), 0.0, -15.0, (640, 360));
    let techniques = Techniques::parse("lod+occlusion", 1.0).unwrap();
    let mut visibility = Visibility::default();
    let objects = heritage_lod::scene::Objects::default();
    let first = visibility.build(&t, &objects, &still, &techniques, 0.0);
    for frame in 1..20 {
        let again = visibility.build(&t, &objects, &still, &techniques, f64::from(frame) * 0.1);
        let ids = |l: &heritage_lod::visibility::DrawList| {
            l.terrain.nodes.iter().map(|n| n.id).collect::<Vec<_>>()
        };
        assert_eq!(ids(&again), ids(&first), "frame {frame}");
    }

    let (_, hi) = t.heightmap.height_range_m();
    let params = SelectParams {
        frustum_cull: false,
        ..SelectParams::default()
    };
    let mut drawn: HashMap<NodeId, bool> = HashMap::new();
    let mut changes: HashMap<NodeId, u32> = HashMap::new();
    let steps = 400;
    for step in 0..=steps {
        // From 20 km down to 50 m over the highest point, in even steps of log height.
        let f = f64::from(step) / f64::from(steps);
        let height = f64::from(hi) + 20_000.0 * (50.0f64 / 20_000.0).powf(f);
        let camera = Camera::new(DVec3::new(2570.0, height, 2570.0), 0.0, -90.0, (640, 360));
        let selection = select(&t.pyramid, &t.heightmap, &camera, &params);
        let now: std::collections::HashSet<NodeId> = selection.nodes.iter().map(|n| n.id).collect();
        for id in now.iter().chain(drawn.keys()).copied().collect::<Vec<_>>() {
            let is = now.contains(&id);
            let was = drawn.insert(id, is).unwrap_or(false);
            if was != is {
                *changes.entry(id).or_default() += 1;
            }
        }
    }
    let most = changes.values().copied().max().unwrap_or(0);
    assert!(
        changes.len() > 50,
        "the descent refined the map ({} nodes changed)",
        changes.len()
    );
    assert!(
        most <= 2,
        "a node changed {most} times on a monotone descent"
    );
}

/// Frustum culling removes nodes but never changes how the drawn ones stitch: every node it keeps
/// is selected, with the same neighbour levels, without culling (a culled neighbour counts at the
/// level LOD alone gives it). Before, a node at the screen edge stitched to nothing across a culled
/// neighbour, and the sweep saw one pixel change in Shennongjia.
#[test]
fn frustum_culling_keeps_the_stitching_of_the_nodes_it_draws() {
    use std::collections::HashMap;
    let t = terrain();
    for (k, cam) in cameras().into_iter().enumerate() {
        for tau_px in [1.0, 8.0] {
            let with = |frustum_cull| {
                let params = SelectParams {
                    tau_px,
                    frustum_cull,
                    ..SelectParams::default()
                };
                select(&t.pyramid, &t.heightmap, &cam, &params)
            };
            let all: HashMap<NodeId, [u32; 4]> = with(false)
                .nodes
                .iter()
                .map(|n| (n.id, n.neighbour_coarser_by))
                .collect();
            let culled = with(true);
            for n in &culled.nodes {
                assert_eq!(
                    all.get(&n.id),
                    Some(&n.neighbour_coarser_by),
                    "camera {k}, τ {tau_px}: {:?}",
                    n.id
                );
            }
            assert!(culled.nodes.len() <= all.len());
        }
    }
}

/// Hysteresis: a camera jittering between two heights 5 % apart splits and merges nodes on every
/// frame without it; with the previous frame's camera remembered, both positions draw the same nodes
/// (those either camera alone refines), and every drawn node is still within τ.
#[test]
fn a_camera_jittering_between_two_heights_does_not_flip_nodes() {
    // Finer than `terrain()`, so that a few nodes lie near τ at each height.
    let t = Terrain::new(
        common::synthetic(1025, 1025, 5.0, common::rugged),
        "test relief",
    );
    let (_, hi) = t.heightmap.height_range_m();
    let at = |height: f64| {
        Camera::new(
            DVec3::new(2570.0, f64::from(hi) + height, 2570.0),
            20.0,
            -35.0,
            (640, 360),
        )
    };
    let ids = |s: &heritage_lod::terrain::select::Selection| {
        let mut v: Vec<NodeId> = s.nodes.iter().map(|n| n.id).collect();
        v.sort_by_key(|id| (id.depth, id.x, id.z));
        v
    };
    let mut jitters_seen = 0;
    for base in [40.0, 60.0, 90.0, 150.0, 250.0, 400.0, 650.0, 1000.0] {
        let (a, b) = (at(base), at(base * 1.05));
        // Without frustum culling: moving up also widens the view, which changes the set legitimately.
        let lod_only = SelectParams {
            frustum_cull: false,
            ..SelectParams::default()
        };
        let plain = |cam: &Camera| select(&t.pyramid, &t.heightmap, cam, &lod_only);
        if ids(&plain(&a)) != ids(&plain(&b)) {
            jitters_seen += 1;
        }
        let after = |cam: &Camera, previous: &Camera| {
            let params = SelectParams {
                previous: Some(PreviousView::of(previous)),
                ..lod_only
            };
            select(&t.pyramid, &t.heightmap, cam, &params)
        };
        let (at_a, at_b) = (after(&a, &b), after(&b, &a));
        assert_eq!(ids(&at_a), ids(&at_b), "{base} m: the jitter flips nodes");
        for s in [&at_a, &at_b] {
            assert!(s.max_error_px <= 1.0, "{base} m: error {}", s.max_error_px);
        }
        // No hysteresis without a previous camera, and a still camera is its own previous one.
        assert_eq!(ids(&after(&a, &a)), ids(&plain(&a)));
    }
    assert!(
        jitters_seen >= 4,
        "only {jitters_seen} jitters changed the plain selection"
    );
}
