//! The frame-depth test's two tests: which deferred trees and clusters (and, with
//! `terrain_nodes`, terrain nodes) the first pass's depth hides, what the second pass draws, and
//! what the frame's final depth still shows (the next frame's first pass).

use std::collections::HashMap;

use glam::DVec3;

use super::terrain_nodes::{
    node_pixels, seen_nodes, surviving_nodes, NodeBox, SeenNodes, TerrainDeferral,
};
use super::{DepthTest, ReducedDepth};
use crate::camera::Camera;
use crate::mesh::clusters::{octant_of, ClusterMask, CLUSTERS, OCTANTS};
use crate::visibility::instances::{
    cluster_keys, BatchLevel, ClusterBox, DeferredTree, DrawnTree, InstanceBatch, SeenTrees,
};

/// What the frame-depth test decided.
#[derive(Clone, Debug, Default)]
pub struct FrameDepthOutcome {
    /// The deferred trees and clusters it could not hide, in batches per (model, level,
    /// cluster): the second pass.
    pub survivors: Vec<InstanceBatch>,
    /// The survivors' boxes: with the first pass's, what [`seen_in`] tests against the frame's
    /// final depth for the next frame's first pass.
    pub survivor_boxes: Vec<DrawnTree>,
    /// The deferred terrain nodes it could not hide: drawn in the second pass, before its trees.
    pub node_survivors: Vec<NodeBox>,
    /// The pixels the survivors may cover, `[x0, y0, x1, y1]` inclusive (none for one off the
    /// screen or behind the eye): where the second pass shades its nodes.
    pub node_pixels: Vec<[u32; 4]>,
    /// The pixels each tree or cluster drawn second may cover, as `node_pixels`: with them, where
    /// the second pass can change the depth.
    pub tree_pixels: Vec<[u32; 4]>,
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
    /// Terrain nodes drawn in the first pass (seen last frame), deferred to the test, and hidden
    /// by it (not drawn).
    pub nodes_first_pass: u32,
    pub nodes_tested: u32,
    pub nodes_culled: u32,
    /// Triangles the culled trees, clusters and terrain nodes would have drawn.
    pub culled_triangles: u64,
    /// Reading the reduced depths back once the GPU has got there (map and unpack), milliseconds:
    /// the first pass's, and the final depth of the frame before (read when its driver took the
    /// trees seen). The reductions themselves are the GPU's, in the timestamps of
    /// `Pass::DepthReduceFirst` and `Pass::DepthReduce` (`crate::render::timing`).
    pub readback_ms: f64,
    /// Splitting the terrain's nodes, building the pyramids and testing the deferred trees and
    /// nodes against the first pass's depth and the drawn ones against the final depth (the frame
    /// before's, as above), milliseconds.
    pub test_ms: f64,
    /// The share of the final depth's reduction the GPU redrew: only where the second pass drew
    /// (1: all of it).
    pub final_reduced_share: f32,
}

/// Every cluster set for a tree drawn whole, unclustered.
const WHOLE: ClusterMask = ClusterMask::MAX;

impl DepthTest {
    /// The clusters of `clusters` it does not hide. The box around those of each octant is tried
    /// first where it holds several: a hidden octant hides them all, untested. Its box holds
    /// theirs, so it hides only what is hidden, and the answer is that of testing each cluster but
    /// for boxes whose rounded projections differ at a texel's edge (either way conservative).
    fn visible(&self, clusters: &[ClusterBox]) -> ClusterMask {
        let mut octants = [(DVec3::INFINITY, DVec3::NEG_INFINITY, 0u32); OCTANTS];
        for c in clusters {
            let (lo, hi, n) = &mut octants[usize::from(octant_of(c.cluster))];
            (*lo, *hi, *n) = (lo.min(c.min_m), hi.max(c.max_m), *n + 1);
        }
        let hidden_octants = octants
            .iter()
            .enumerate()
            .filter(|(_, (lo, hi, n))| *n > 1 && self.hides(*lo, *hi))
            .fold(0u8, |m, (o, _)| m | 1 << o);
        clusters
            .iter()
            .filter(|c| hidden_octants & 1 << octant_of(c.cluster) == 0)
            .filter(|c| !self.hides(c.min_m, c.max_m))
            .fold(0, |mask, c| mask | 1 << c.cluster)
    }

    /// What it leaves of a deferred tree: `None` where it hides the tree whole, else the mask of
    /// its waiting clusters it does not hide.
    fn deferred_mask(&self, tree: &DeferredTree) -> Option<ClusterMask> {
        let hidden = tree.whole && self.hides(tree.box_min_m, tree.box_max_m);
        (!hidden).then(|| self.visible(&tree.clusters))
    }

    /// The clusters of a drawn tree it does not hide ([`WHOLE`] or 0 for an unclustered one).
    fn visible_mask(&self, tree: &DrawnTree) -> ClusterMask {
        if tree.clusters.is_empty() {
            return if self.hides(tree.box_min_m, tree.box_max_m) {
                0
            } else {
                WHOLE
            };
        }
        self.visible(&tree.clusters)
    }
}

/// What a frame's final depth showed of what it drew: the next frame's first pass.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Seen {
    pub trees: SeenTrees,
    /// `None` before any frame's depth was read (then every node goes first); an empty set is a
    /// frame that saw no terrain.
    pub nodes: Option<SeenNodes>,
}

/// The parts of the trees `drawn` and the terrain nodes `nodes` the frame's final depth does not
/// hide: what the next frame draws first.
pub fn seen_in(
    depth: ReducedDepth,
    camera: &Camera,
    drawn: &[&[DrawnTree]],
    nodes: &[&[NodeBox]],
) -> Seen {
    let test = DepthTest::new(depth, camera);
    let mut trees = SeenTrees::new();
    for tree in drawn.iter().flat_map(|trees| trees.iter()) {
        see(&mut trees, tree.tree, test.visible_mask(tree));
    }
    Seen {
        trees,
        nodes: Some(seen_nodes(&test, nodes)),
    }
}

/// Adds the clusters `mask` of `tree` to `seen` (a tree may be drawn in both passes, in parts).
fn see(seen: &mut SeenTrees, tree: u32, mask: ClusterMask) {
    if mask != 0 {
        *seen.entry(tree).or_default() |= mask;
    }
}

/// Every deferred tree's draws in batches, untested (where the depth cannot be read).
pub fn all_deferred(deferred: &[DeferredTree]) -> Vec<InstanceBatch> {
    let (mut batches, mut index) = (Vec::new(), BatchIndex::default());
    for tree in deferred {
        index.add_draws(&mut batches, tree, tree.drawn_parts(&tree.clusters));
    }
    sort_batches(&mut batches);
    batches
}

fn sort_batches(batches: &mut [InstanceBatch]) {
    batches.sort_by_key(|b| (b.model, b.level, b.cluster));
}

/// Adds every tree's draws, whole, to the batches of their (model, level).
pub fn add_whole_draws<'t>(
    batches: &mut Vec<InstanceBatch>,
    trees: impl IntoIterator<Item = &'t DeferredTree>,
) {
    let mut index = BatchIndex::of(batches);
    for tree in trees {
        index.add_draws(batches, tree, None);
    }
}

/// Where each (model, level, cluster)'s batch is in a list being built, so that adding a draw
/// does not search a list of up to a few hundred batches: per (model, level), the batch of the
/// whole level (slot 0) and of each cluster `k` (slot `k + 1`), `NO_BATCH` where none yet.
#[derive(Default)]
struct BatchIndex(HashMap<(u32, BatchLevel), [u32; CLUSTERS + 1]>);

const NO_BATCH: u32 = u32::MAX;

fn slot_of(cluster: Option<u8>) -> usize {
    cluster.map_or(0, |k| usize::from(k) + 1)
}

impl BatchIndex {
    /// The index of `batches`, whose keys are distinct (a list of the instance stage's).
    fn of(batches: &[InstanceBatch]) -> Self {
        let mut index = Self::default();
        for (i, b) in batches.iter().enumerate() {
            let slot = &mut index.slots(b.model, b.level)[slot_of(b.cluster)];
            debug_assert_eq!(*slot, NO_BATCH, "two batches of one key");
            *slot = i as u32;
        }
        index
    }

    fn slots(&mut self, model: u32, level: BatchLevel) -> &mut [u32; CLUSTERS + 1] {
        self.0
            .entry((model, level))
            .or_insert([NO_BATCH; CLUSTERS + 1])
    }

    /// Adds a deferred tree's draws (whole, or only the clusters `parts`) to the batch of their
    /// (model, level, cluster), making it where missing.
    fn add_draws(
        &mut self,
        batches: &mut Vec<InstanceBatch>,
        tree: &DeferredTree,
        parts: Option<&[ClusterBox]>,
    ) {
        let clusters = cluster_keys(parts);
        for &(model, level, draw) in &tree.draws {
            let slots = self.slots(model, level);
            for &cluster in &clusters {
                let slot = &mut slots[slot_of(cluster)];
                if *slot == NO_BATCH {
                    *slot = batches.len() as u32;
                    batches.push(InstanceBatch {
                        model,
                        level,
                        cluster,
                        instances: Vec::new(),
                    });
                }
                batches[*slot as usize].instances.push(draw);
            }
        }
    }
}

/// Tests the deferred trees and clusters and the deferred terrain nodes (`terrain`) against the
/// first pass's `depth` (that pass drew `first_pass` trees). `triangles(model, level, cluster)`
/// prices a draw for the stats.
pub fn test_deferred(
    depth: ReducedDepth,
    camera: &Camera,
    deferred: &[DeferredTree],
    terrain: &TerrainDeferral,
    first_pass: usize,
    triangles: impl Fn(u32, BatchLevel, Option<u8>) -> u64,
) -> FrameDepthOutcome {
    let started = std::time::Instant::now();
    let test = DepthTest::new(depth, camera);
    let mut outcome = FrameDepthOutcome::default();
    let (mut batches, mut index) = (Vec::new(), BatchIndex::default());
    let price = |tree: &DeferredTree, cluster: Option<u8>| {
        tree.draws
            .iter()
            .map(|(model, level, _)| triangles(*model, *level, cluster))
            .sum::<u64>()
    };
    let price_all = |tree: &DeferredTree, clusters: &[ClusterBox]| {
        clusters
            .iter()
            .map(|c| price(tree, Some(c.cluster)))
            .sum::<u64>()
    };
    for tree in deferred {
        let Some(visible) = test.deferred_mask(tree) else {
            outcome.stats.culled += 1;
            outcome.stats.culled_triangles += if tree.clusters.is_empty() {
                price(tree, None)
            } else {
                price_all(tree, &tree.clusters)
            };
            continue;
        };
        let (kept, hidden): (Vec<ClusterBox>, Vec<ClusterBox>) = tree
            .clusters
            .iter()
            .partition(|c| visible & 1 << c.cluster != 0);
        outcome.stats.culled_clusters += hidden.len() as u32;
        outcome.stats.culled_triangles += price_all(tree, &hidden);
        if !tree.clusters.is_empty() && kept.is_empty() {
            continue;
        }
        let parts = tree.drawn_parts(&kept);
        match parts {
            None => outcome
                .tree_pixels
                .extend(test.pixels(tree.box_min_m, tree.box_max_m)),
            Some(parts) => {
                let pixels = parts.iter().filter_map(|c| test.pixels(c.min_m, c.max_m));
                outcome.tree_pixels.extend(pixels);
            }
        }
        index.add_draws(&mut batches, tree, parts);
        outcome.survivor_boxes.push(DrawnTree {
            tree: tree.tree,
            box_min_m: tree.box_min_m,
            box_max_m: tree.box_max_m,
            clusters: kept,
        });
    }
    sort_batches(&mut batches);
    outcome.survivors = batches;
    outcome.stats.tested = deferred.len() as u32;
    outcome.stats.first_pass = first_pass as u32;
    let (node_survivors, nodes_culled) = surviving_nodes(&test, &terrain.deferred);
    outcome.node_pixels = node_pixels(&test, &node_survivors);
    outcome.node_survivors = node_survivors;
    outcome.stats.nodes_first_pass = terrain.first_pass.len() as u32;
    outcome.stats.nodes_tested = terrain.deferred.len() as u32;
    outcome.stats.nodes_culled = nodes_culled;
    outcome.stats.culled_triangles += u64::from(nodes_culled) * terrain.node_triangles;
    outcome.stats.test_ms = started.elapsed().as_secs_f64() * 1e3;
    outcome
}

#[cfg(test)]
mod tests {
    use super::super::tests::{camera, cube, depth_at, wall};
    use super::super::DepthImage;
    use super::*;
    use crate::mesh::clusters::CLUSTERS_PER_OCTANT;
    use crate::visibility::instances::{mask_of, InstanceDraw};
    use glam::DVec3;

    #[test]
    fn the_outcome_draws_survivors_and_the_final_depth_says_what_was_seen() {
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
                cut_by_frustum: false,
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
        // Two terrain nodes wait too: one behind the wall, one before it.
        let node = |index: u32, z: f64| {
            let (min_m, max_m) = cube(z, 2.0);
            let id = crate::terrain::pyramid::NodeId {
                depth: 2,
                x: index,
                z: 1,
            };
            NodeBox {
                index,
                id,
                min_m,
                max_m,
            }
        };
        let terrain = TerrainDeferral {
            first_pass: vec![node(0, -5.0)],
            deferred: vec![node(1, -30.0), node(2, -15.0)],
            node_triangles: 128,
            split_ms: 0.0,
        };
        let out = test_deferred(
            wall(&c, 20.0).into(),
            &c,
            &[tree(1, -40.0), tree(2, -12.0)],
            &terrain,
            drawn.len(),
            |_, _, _| 100,
        );
        assert_eq!(out.stats.culled, 1);
        assert_eq!((out.stats.nodes_first_pass, out.stats.nodes_tested), (1, 2));
        assert_eq!(out.stats.nodes_culled, 1);
        assert_eq!(out.node_survivors, vec![node(2, -15.0)]);
        // The hidden tree's 100 and the hidden node's 128.
        assert_eq!(out.stats.culled_triangles, 228);
        assert_eq!(out.survivors.len(), 1);
        assert_eq!(out.survivors[0].instances.len(), 1);
        // Seen, for the next frame: the survivor and the first-pass tree, both before the wall.
        let seen = seen_in(
            wall(&c, 20.0).into(),
            &c,
            &[&drawn, &out.survivor_boxes],
            &[&terrain.first_pass, &out.node_survivors],
        );
        assert_eq!(seen.trees, SeenTrees::from([(2, WHOLE), (7, WHOLE)]));
        let seen_nodes = seen.nodes.unwrap_or_default();
        let seen_ids = [0, 1, 2].map(|i| seen_nodes.contains(&node(i, 0.0).id));
        assert_eq!(seen_ids, [true, false, true]);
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

    /// The cluster of [`straddling_tree`] in the open: the second of octant 1.
    const OPEN: u8 = CLUSTERS_PER_OCTANT as u8 + 1;

    /// A tree 30 m ahead whose cluster 0 is behind the wall (left) and cluster [`OPEN`] in the open.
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
            clusters: vec![part(0, -8.0, -2.0), part(OPEN, 2.0, 8.0)],
            cut_by_frustum: false,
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
                &TerrainDeferral::default(),
                0,
                price,
            );
            assert_eq!(out.stats.culled, 0);
            assert_eq!(out.stats.culled_clusters, 1);
            assert_eq!(out.stats.culled_triangles, 10);
            assert_eq!(out.survivors.len(), 1);
            assert_eq!(out.survivors[0].cluster, Some(OPEN));
            // What the final depth then sees of it: the drawn cluster, still in the open.
            let seen = seen_in(half_wall(&c).into(), &c, &[&out.survivor_boxes], &[]);
            assert_eq!(seen.trees, SeenTrees::from([(5, 1 << OPEN)]));
        }
        // Every cluster in the open: a wholly deferred tree is drawn whole, one batch.
        let open = DepthImage {
            depth: vec![0.0; 64 * 64],
            ..wall(&c, 10.0)
        };
        let out = test_deferred(
            open.into(),
            &c,
            &[straddling_tree(true)],
            &TerrainDeferral::default(),
            0,
            price,
        );
        assert_eq!(out.survivors.len(), 1);
        assert_eq!(out.survivors[0].cluster, None);
        assert_eq!(mask_of(&out.survivor_boxes[0].clusters), 1 | 1 << OPEN);
        // All behind a full wall: hidden whole, priced by its clusters.
        let out = test_deferred(
            wall(&c, 10.0).into(),
            &c,
            &[straddling_tree(true)],
            &TerrainDeferral::default(),
            0,
            price,
        );
        let open_price = 10 * (u64::from(OPEN) + 1);
        assert_eq!(
            (out.stats.culled, out.stats.culled_triangles),
            (1, 10 + open_price)
        );
        assert!(out.survivors.is_empty() && out.survivor_boxes.is_empty());
    }

    #[test]
    fn trying_octants_first_gives_the_answer_of_testing_each_cluster() {
        let c = camera();
        // Surfaces 10–25 m away with scattered pixels of sky.
        let depth = (0..64 * 64)
            .map(|i| {
                let (x, y) = (i % 64, i / 64);
                if (x * 7 + y * 13) % 97 == 0 {
                    0.0
                } else {
                    depth_at(&c, 10.0 + ((x * 3 + y) % 16) as f32)
                }
            })
            .collect();
        let image = DepthImage {
            width: 64,
            height: 64,
            depth,
        };
        let test = DepthTest::new(image.into(), &c);
        let mut rng = crate::rng::Rng::new(7);
        let mut next = || rng.range_f64(0.0, 1.0);
        let (mut hidden, mut kept) = (0, 0);
        for _ in 0..200 {
            // A tree of small clusters 12–40 m ahead, scattered through a 6 m box.
            let centre = DVec3::new(
                next() * 40.0 - 20.0,
                next() * 20.0 - 10.0,
                -12.0 - next() * 28.0,
            );
            let mut clusters = Vec::new();
            for cluster in 0..CLUSTERS as u8 {
                if next() < 0.7 {
                    let offset = DVec3::new(next(), next(), next()) * 6.0 - 3.0;
                    let half = 0.2 + next() * 0.8;
                    clusters.push(ClusterBox {
                        cluster,
                        min_m: centre + offset - half,
                        max_m: centre + offset + half,
                    });
                }
            }
            let each = clusters
                .iter()
                .filter(|b| !test.hides(b.min_m, b.max_m))
                .fold(0, |m, b| m | 1 << b.cluster);
            assert_eq!(test.visible(&clusters), each);
            hidden += (mask_of(&clusters) & !each).count_ones();
            kept += each.count_ones();
        }
        assert!(hidden > 500 && kept > 500, "{hidden} hidden, {kept} kept");
    }
}
