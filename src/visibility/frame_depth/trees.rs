//! The trees of the frame-depth test: which deferred trees and clusters the first pass's depth
//! hides, what the second pass draws, and what the frame's final depth still shows (the next
//! frame's first pass).

use super::{FarthestDepthPyramid, ReducedDepth};
use crate::camera::Camera;
use crate::mesh::clusters::ClusterMask;
use crate::visibility::instances::{
    BatchLevel, ClusterBox, DeferredTree, DrawnTree, InstanceBatch, SeenTrees,
};

/// What the frame-depth test decided.
#[derive(Clone, Debug, Default)]
pub struct FrameDepthOutcome {
    /// The deferred trees and clusters it could not hide, in batches per (model, level,
    /// cluster): the second pass.
    pub survivors: Vec<InstanceBatch>,
    /// The trees and clusters seen this frame: the next frame's first pass. [`test_deferred`]
    /// fills it with the survivors and the first-pass parts the first pass's depth does not hide;
    /// [`seen_in`] against the frame's final depth narrows it.
    pub seen: SeenTrees,
    /// The survivors' boxes (for [`seen_in`]).
    pub survivor_boxes: Vec<DrawnTree>,
    pub stats: FrameDepthStats,
}

/// Counters and cost of the frame-depth step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FrameDepthStats {
    /// Trees drawn in the first pass, whole or in part (seen last frame).
    pub first_pass: u32,
    /// Trees deferred to the test, whole or in part.
    pub tested: u32,
    /// Deferred trees hidden whole by the frame's depth (not drawn).
    pub culled: u32,
    /// Clusters of trees not hidden whole that it hid (not drawn).
    pub culled_clusters: u32,
    /// Triangles the culled trees and clusters would have drawn.
    pub culled_triangles: u64,
    /// Reducing the depth on the GPU and copying it to the CPU, milliseconds, after the first
    /// pass and after the second (each once it finished).
    pub readback_ms: f64,
    /// Building the pyramid and testing every deferred and first-pass tree, milliseconds.
    pub test_ms: f64,
}

/// Every cluster set for a tree drawn whole, unclustered.
const WHOLE: ClusterMask = ClusterMask::MAX;

/// The parts of `drawn` the frame's final depth does not hide: what the next frame draws first.
pub fn seen_in(depth: ReducedDepth, camera: &Camera, drawn: &[&[DrawnTree]]) -> SeenTrees {
    let pyramid = FarthestDepthPyramid::new(depth);
    let mut seen = SeenTrees::new();
    for tree in drawn.iter().flat_map(|trees| trees.iter()) {
        see(&mut seen, tree.tree, visible_mask(&pyramid, camera, tree));
    }
    seen
}

/// The clusters of a drawn tree that `pyramid` does not hide ([`WHOLE`] or 0 for an unclustered one).
fn visible_mask(pyramid: &FarthestDepthPyramid, camera: &Camera, tree: &DrawnTree) -> ClusterMask {
    if tree.clusters.is_empty() {
        let hidden = pyramid.hides(camera, tree.box_min_m, tree.box_max_m);
        return if hidden { 0 } else { WHOLE };
    }
    tree.clusters
        .iter()
        .filter(|c| !pyramid.hides(camera, c.min_m, c.max_m))
        .fold(0, |mask, c| mask | 1 << c.cluster)
}

/// Adds the clusters `mask` of `tree` to `seen` (a tree may be drawn in both passes, in parts).
fn see(seen: &mut SeenTrees, tree: u32, mask: ClusterMask) {
    if mask != 0 {
        *seen.entry(tree).or_default() |= mask;
    }
}

/// Every deferred tree's draws in batches, untested (where the depth cannot be read).
pub fn all_deferred(deferred: &[DeferredTree]) -> Vec<InstanceBatch> {
    let mut batches: Vec<InstanceBatch> = Vec::new();
    for tree in deferred {
        add_draws(&mut batches, tree, drawn_parts(tree, &tree.clusters));
    }
    sort_batches(&mut batches);
    batches
}

/// Which parts of a deferred tree to draw when `kept` of its waiting clusters survive: `None`
/// for the whole tree (unclustered, or wholly deferred with every cluster kept).
fn drawn_parts<'c>(tree: &DeferredTree, kept: &'c [ClusterBox]) -> Option<&'c [ClusterBox]> {
    let whole = tree.clusters.is_empty() || tree.whole && kept.len() == tree.clusters.len();
    (!whole).then_some(kept)
}

fn sort_batches(batches: &mut [InstanceBatch]) {
    batches.sort_by_key(|b| (b.model, b.level, b.cluster));
}

/// Adds a deferred tree's draws (whole, or only the clusters `parts`) to the batch of their
/// (model, level, cluster), making it where missing.
pub fn add_draws(
    batches: &mut Vec<InstanceBatch>,
    tree: &DeferredTree,
    parts: Option<&[ClusterBox]>,
) {
    let whole = [None];
    let clusters: Vec<Option<u8>> = match parts {
        None => whole.to_vec(),
        Some(parts) => parts.iter().map(|c| Some(c.cluster)).collect(),
    };
    for &(model, level, draw) in &tree.draws {
        for &cluster in &clusters {
            match batches
                .iter_mut()
                .find(|b| b.model == model && b.level == level && b.cluster == cluster)
            {
                Some(b) => b.instances.push(draw),
                None => batches.push(InstanceBatch {
                    model,
                    level,
                    cluster,
                    instances: vec![draw],
                }),
            }
        }
    }
}

/// Tests the deferred trees and clusters (and, for the next frame, the first pass's) against
/// `depth`. `triangles(model, level, cluster)` prices a draw for the stats.
pub fn test_deferred(
    depth: ReducedDepth,
    camera: &Camera,
    deferred: &[DeferredTree],
    drawn: &[DrawnTree],
    triangles: impl Fn(u32, BatchLevel, Option<u8>) -> u64,
) -> FrameDepthOutcome {
    let started = std::time::Instant::now();
    let pyramid = FarthestDepthPyramid::new(depth);
    let mut outcome = FrameDepthOutcome::default();
    let mut batches: Vec<InstanceBatch> = Vec::new();
    let price = |tree: &DeferredTree, cluster: Option<u8>| {
        tree.draws
            .iter()
            .map(|(model, level, _)| triangles(*model, *level, cluster))
            .sum::<u64>()
    };
    for tree in deferred {
        if tree.whole && pyramid.hides(camera, tree.box_min_m, tree.box_max_m) {
            outcome.stats.culled += 1;
            outcome.stats.culled_triangles += if tree.clusters.is_empty() {
                price(tree, None)
            } else {
                tree.clusters
                    .iter()
                    .map(|c| price(tree, Some(c.cluster)))
                    .sum()
            };
            continue;
        }
        let (kept, hidden): (Vec<ClusterBox>, Vec<ClusterBox>) = tree
            .clusters
            .iter()
            .partition(|c| !pyramid.hides(camera, c.min_m, c.max_m));
        outcome.stats.culled_clusters += hidden.len() as u32;
        outcome.stats.culled_triangles += hidden
            .iter()
            .map(|c| price(tree, Some(c.cluster)))
            .sum::<u64>();
        if !tree.clusters.is_empty() && kept.is_empty() {
            continue;
        }
        let survivor = DrawnTree {
            tree: tree.tree,
            box_min_m: tree.box_min_m,
            box_max_m: tree.box_max_m,
            clusters: kept,
        };
        let kept_mask = survivor.clusters.iter().fold(0, |m, c| m | 1 << c.cluster);
        see(
            &mut outcome.seen,
            tree.tree,
            if tree.clusters.is_empty() {
                WHOLE
            } else {
                kept_mask
            },
        );
        add_draws(&mut batches, tree, drawn_parts(tree, &survivor.clusters));
        outcome.survivor_boxes.push(survivor);
    }
    for tree in drawn {
        see(
            &mut outcome.seen,
            tree.tree,
            visible_mask(&pyramid, camera, tree),
        );
    }
    sort_batches(&mut batches);
    outcome.survivors = batches;
    outcome.stats.tested = deferred.len() as u32;
    outcome.stats.first_pass = drawn.len() as u32;
    outcome.stats.test_ms = started.elapsed().as_secs_f64() * 1e3;
    outcome
}

#[cfg(test)]
mod tests {
    use super::super::tests::{camera, cube, wall};
    use super::super::DepthImage;
    use super::*;
    use crate::visibility::instances::InstanceDraw;
    use glam::DVec3;

    #[test]
    fn the_outcome_draws_survivors_and_remembers_what_was_seen() {
        let c = camera();
        let draw = InstanceDraw {
            position_m: DVec3::ZERO,
            yaw_rad: 0.0,
            scale: 1.0,
            fade: [0.0, 1.0],
        };
        let tree = |id: u32, z: f64| {
            let (lo, hi) = cube(z, 2.0);
            DeferredTree {
                tree: id,
                box_min_m: lo,
                box_max_m: hi,
                whole: true,
                clusters: Vec::new(),
                draws: vec![(0, BatchLevel::Mesh(0), draw)],
            }
        };
        let (lo, hi) = cube(-10.0, 2.0);
        let drawn = [DrawnTree {
            tree: 7,
            box_min_m: lo,
            box_max_m: hi,
            clusters: Vec::new(),
        }];
        let out = test_deferred(
            wall(&c, 20.0).into(),
            &c,
            &[tree(1, -40.0), tree(2, -12.0)],
            &drawn,
            |_, _, _| 100,
        );
        assert_eq!(out.stats.culled, 1);
        assert_eq!(out.stats.culled_triangles, 100);
        assert_eq!(out.survivors.len(), 1);
        assert_eq!(out.survivors[0].instances.len(), 1);
        assert_eq!(out.seen, SeenTrees::from([(2, WHOLE), (7, WHOLE)]));
    }

    /// A wall 10 m ahead over the left half of the image, sky over the right.
    fn half_wall(camera: &Camera) -> DepthImage {
        let mut image = wall(camera, 10.0);
        for (i, d) in image.depth.iter_mut().enumerate() {
            if i % 64 >= 32 {
                *d = 0.0;
            }
        }
        image
    }

    /// A tree 30 m ahead whose cluster 0 is behind the wall (left) and cluster 3 in the open.
    fn straddling_tree(whole: bool) -> DeferredTree {
        let draw = InstanceDraw {
            position_m: DVec3::new(0.0, 0.0, -30.0),
            yaw_rad: 0.0,
            scale: 1.0,
            fade: [0.0, 1.0],
        };
        let part = |cluster: u8, x0: f64, x1: f64| ClusterBox {
            cluster,
            min_m: DVec3::new(x0, -2.0, -32.0),
            max_m: DVec3::new(x1, 2.0, -28.0),
        };
        DeferredTree {
            tree: 5,
            box_min_m: DVec3::new(-8.0, -2.0, -32.0),
            box_max_m: DVec3::new(8.0, 2.0, -28.0),
            whole,
            clusters: vec![part(0, -8.0, -2.0), part(3, 2.0, 8.0)],
            draws: vec![(0, BatchLevel::Mesh(0), draw)],
        }
    }

    #[test]
    fn a_tree_half_behind_a_wall_draws_only_the_clusters_in_the_open() {
        let c = camera();
        // Cluster k costs 10 × (k + 1) triangles; the whole level 1000.
        let price =
            |_: u32, _: BatchLevel, k: Option<u8>| k.map_or(1000, |k| 10 * (u64::from(k) + 1));
        for whole in [true, false] {
            let out = test_deferred(
                half_wall(&c).into(),
                &c,
                &[straddling_tree(whole)],
                &[],
                price,
            );
            assert_eq!(out.stats.culled, 0);
            assert_eq!(out.stats.culled_clusters, 1);
            assert_eq!(out.stats.culled_triangles, 10);
            assert_eq!(out.survivors.len(), 1);
            assert_eq!(out.survivors[0].cluster, Some(3));
            assert_eq!(out.seen, SeenTrees::from([(5, 1 << 3)]));
            // What the final depth then sees of it: the drawn cluster, still in the open.
            let seen = seen_in(half_wall(&c).into(), &c, &[&out.survivor_boxes]);
            assert_eq!(seen, SeenTrees::from([(5, 1 << 3)]));
        }
        // Every cluster in the open: a wholly deferred tree is drawn whole, one batch.
        let open = DepthImage {
            depth: vec![0.0; 64 * 64],
            ..wall(&c, 10.0)
        };
        let out = test_deferred(open.into(), &c, &[straddling_tree(true)], &[], price);
        assert_eq!(out.survivors.len(), 1);
        assert_eq!(out.survivors[0].cluster, None);
        assert_eq!(out.seen, SeenTrees::from([(5, 1 | 1 << 3)]));
        // All behind a full wall: hidden whole, priced by its clusters.
        let out = test_deferred(
            wall(&c, 10.0).into(),
            &c,
            &[straddling_tree(true)],
            &[],
            price,
        );
        assert_eq!((out.stats.culled, out.stats.culled_triangles), (1, 50));
        assert!(out.survivors.is_empty() && out.seen.is_empty());
    }
}
