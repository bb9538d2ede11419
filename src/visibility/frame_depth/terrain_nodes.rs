//! The terrain's part in the frame-depth test. A node seen last frame is drawn in the first pass;
//! every other node waits, is tested with its box against the first pass's depth like a tree, and
//! is drawn second only if that depth does not hide it. In a closed stand at walking height the
//! trees hide nearly all the ground, which eq. 7 cannot (the eye is below the crowns, not behind
//! a ridge), so this is where the stand's terrain triangles go.
//!
//! Which nodes go first only decides what the second pass saves, never the image: the test is
//! conservative and the renderer shades a second-pass node's pixels with the first's bits
//! (`crate::render`, the marked resolve).

use glam::DVec3;
use rustc_hash::{FxHashMap, FxHashSet};

use super::DepthTest;
use crate::terrain::pyramid::NodeId;
use crate::terrain::select::SelectedNode;

/// A terrain node in the frame-depth test: where it is in the frame's selection and its box as
/// drawn ([`crate::terrain::Terrain::drawn_node_aabb`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NodeBox {
    /// Index into the frame's `Selection::nodes`.
    pub index: u32,
    pub id: NodeId,
    pub min_m: DVec3,
    pub max_m: DVec3,
}

/// The terrain nodes the frame-depth test saw last frame.
pub type SeenNodes = FxHashSet<NodeId>;

/// The frame's nodes split for the two passes. Empty (every node in the first pass, untested)
/// without the frame-depth test, and for a terrain with imagery: its deferred shading reads its
/// neighbours' depths, which the first pass's trees have changed by the time a second-pass node
/// would be shaded.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TerrainDeferral {
    /// Nodes drawn in the first pass (seen last frame), tested against the final depth for the
    /// next.
    pub first_pass: Vec<NodeBox>,
    /// Nodes waiting for the test.
    pub deferred: Vec<NodeBox>,
    /// Triangles one node draws.
    pub node_triangles: u64,
    /// What splitting cost, milliseconds (part of the frame-depth step's test time).
    pub split_ms: f64,
}

impl TerrainDeferral {
    /// Splits `nodes`: a node goes first when it, its parent or one of its children was seen last
    /// frame (a node that splits or merges as the camera moves covers what was seen); the rest
    /// wait. Before any frame's depth was read (`seen` is `None`: the first frame, or a driver
    /// that never hands the seen set back) every node goes first, so that the trees have the
    /// ground to hide behind. A node without a box (no data) is drawn first and never tested.
    /// `boxes` are the nodes' as drawn ([`crate::terrain::Terrain::drawn_node_aabb`], in the
    /// order of `nodes`), and each node draws patches of `patch_cells`².
    pub fn split(
        nodes: &[SelectedNode],
        boxes: &[Option<(DVec3, DVec3)>],
        seen: Option<&SeenNodes>,
        patch_cells: u64,
    ) -> Self {
        debug_assert_eq!(nodes.len(), boxes.len());
        let started = std::time::Instant::now();
        let mut split = Self {
            node_triangles: patch_cells * patch_cells * 2,
            ..Self::default()
        };
        for (index, (node, aabb)) in nodes.iter().zip(boxes).enumerate() {
            let Some((min_m, max_m)) = *aabb else {
                continue;
            };
            let entry = NodeBox {
                index: index as u32,
                id: node.id,
                min_m,
                max_m,
            };
            if seen.is_none_or(|s| s.contains(&node.id)) {
                split.first_pass.push(entry);
            } else {
                split.deferred.push(entry);
            }
        }
        split.split_ms = started.elapsed().as_secs_f64() * 1e3;
        split
    }
}

/// Adds a node seen to `seen` with its parent and its children: the nodes that stand for it when
/// it merges or splits (one look-up a node at the split, and few nodes are seen).
fn see(seen: &mut SeenNodes, id: NodeId) {
    seen.insert(id);
    if id.depth > 0 {
        seen.insert(NodeId {
            depth: id.depth - 1,
            x: id.x / 2,
            z: id.z / 2,
        });
    }
    for k in 0..4 {
        seen.insert(NodeId {
            depth: id.depth + 1,
            x: id.x * 2 + (k & 1),
            z: id.z * 2 + (k >> 1),
        });
    }
}

/// Levels up to the ancestor whose waiting descendants (up to 16) are first tried together.
const GROUP_LEVELS: u32 = 2;

/// The deferred nodes `test` does not hide (the second pass's), and how many it hid. The box
/// around the waiting nodes under each ancestor [`GROUP_LEVELS`] up is tried first where it holds
/// several: in a stand nearly all the ground is hidden, and one test then stands for up to 16.
/// A box around others hides only what hides each of them (its rectangle covers theirs, its
/// nearest point is nearer), so the answer is theirs but where the levels read round differently
/// (either way conservative).
pub(super) fn surviving_nodes(test: &DepthTest, deferred: &[NodeBox]) -> (Vec<NodeBox>, u32) {
    let mut index = FxHashMap::<NodeId, u32>::default();
    let mut groups: Vec<(DVec3, DVec3, u32)> = Vec::new();
    let group_of: Vec<u32> = deferred
        .iter()
        .map(|n| {
            let up = GROUP_LEVELS.min(n.id.depth);
            let key = NodeId {
                depth: n.id.depth - up,
                x: n.id.x >> up,
                z: n.id.z >> up,
            };
            let g = *index.entry(key).or_insert_with(|| {
                groups.push((DVec3::INFINITY, DVec3::NEG_INFINITY, 0));
                groups.len() as u32 - 1
            });
            let (lo, hi, count) = &mut groups[g as usize];
            (*lo, *hi, *count) = (lo.min(n.min_m), hi.max(n.max_m), *count + 1);
            g
        })
        .collect();
    let hidden_group: Vec<bool> = groups
        .iter()
        .map(|(lo, hi, count)| *count > 1 && test.hides(*lo, *hi))
        .collect();
    let survivors: Vec<NodeBox> = deferred
        .iter()
        .zip(&group_of)
        .filter(|(n, &g)| !hidden_group[g as usize] && !test.hides(n.min_m, n.max_m))
        .map(|(n, _)| *n)
        .collect();
    let hidden = (deferred.len() - survivors.len()) as u32;
    (survivors, hidden)
}

/// The pixels each of `nodes` may cover (`[x0, y0, x1, y1]`, inclusive): where the second pass's
/// shading of its nodes runs.
pub(super) fn node_pixels(test: &DepthTest, nodes: &[NodeBox]) -> Vec<[u32; 4]> {
    nodes
        .iter()
        .filter_map(|n| test.pixels(n.min_m, n.max_m))
        .collect()
}

/// The nodes of `drawn` that `test` (the frame's final depth) does not hide: the next frame's
/// first pass.
pub(super) fn seen_nodes(test: &DepthTest, drawn: &[&[NodeBox]]) -> SeenNodes {
    let mut seen = SeenNodes::default();
    for node in drawn.iter().flat_map(|nodes| nodes.iter()) {
        if !test.hides(node.min_m, node.max_m) {
            see(&mut seen, node.id);
        }
    }
    seen
}

#[cfg(test)]
mod tests {
    use super::super::tests::{camera, cube, wall};
    use super::*;

    fn node(index: u32, z: f64) -> NodeBox {
        let (min_m, max_m) = cube(z, 2.0);
        NodeBox {
            index,
            id: NodeId {
                depth: 3,
                x: index,
                z: 0,
            },
            min_m,
            max_m,
        }
    }

    #[test]
    fn nodes_behind_the_first_pass_wait_and_the_final_depth_says_what_was_seen() {
        let c = camera();
        let test = DepthTest::new(wall(&c, 20.0).into(), &c);
        let (survivors, hidden) = surviving_nodes(&test, &[node(0, -40.0), node(1, -12.0)]);
        assert_eq!(hidden, 1);
        assert_eq!(survivors, vec![node(1, -12.0)]);
        let seen = seen_nodes(&test, &[&[node(2, -10.0)], &survivors]);
        assert!(seen.contains(&node(1, 0.0).id) && seen.contains(&node(2, 0.0).id));
        assert!(!seen.contains(&node(0, 0.0).id));
    }

    #[test]
    fn trying_groups_first_gives_the_answer_of_testing_each_node() {
        let c = camera();
        // A wall 20 m ahead over the left half of the image, open sky over the right.
        let mut image = wall(&c, 20.0);
        for (i, d) in image.depth.iter_mut().enumerate() {
            if i % 64 >= 32 {
                *d = 0.0;
            }
        }
        let test = DepthTest::new(image.into(), &c);
        // A 16 × 16 block of depth-6 nodes 2 m wide across the view, 25–40 m ahead.
        let nodes: Vec<NodeBox> = (0..256u32)
            .map(|i| {
                let (x, z) = (i % 16, i / 16);
                let min_m = DVec3::new(f64::from(x) * 2.0 - 16.0, -1.0, -40.0 + f64::from(z));
                NodeBox {
                    index: i,
                    id: NodeId { depth: 6, x, z },
                    min_m,
                    max_m: min_m + DVec3::new(2.0, 1.0, 1.0),
                }
            })
            .collect();
        let each: Vec<NodeBox> = nodes
            .iter()
            .filter(|n| !test.hides(n.min_m, n.max_m))
            .copied()
            .collect();
        let (survivors, hidden) = surviving_nodes(&test, &nodes);
        assert_eq!(survivors, each);
        assert!(hidden > 64 && survivors.len() > 64, "{hidden} hidden");
    }

    #[test]
    fn the_split_puts_first_what_was_seen_and_everything_before_a_depth_was_read() {
        let selected = |x: u32| SelectedNode {
            id: NodeId { depth: 3, x, z: 0 },
            error_px: 0.0,
            neighbour_coarser_by: [0; 4],
            min_height_m: 0.0,
            distance_m: 0.0,
        };
        let nodes = [selected(0), selected(1), selected(2)];
        let boxes = [Some(cube(-10.0, 1.0)), None, Some(cube(-20.0, 1.0))];
        let indices = |list: &[NodeBox]| list.iter().map(|n| n.index).collect::<Vec<_>>();
        // Nothing read yet: every node with data first, the one without untested.
        let cold = TerrainDeferral::split(&nodes, &boxes, None, 8);
        assert_eq!(indices(&cold.first_pass), [0, 2]);
        assert!(cold.deferred.is_empty());
        assert_eq!(cold.node_triangles, 128);
        // Node 0 seen: node 2 waits.
        let mut seen = SeenNodes::default();
        see(&mut seen, nodes[0].id);
        let warm = TerrainDeferral::split(&nodes, &boxes, Some(&seen), 8);
        assert_eq!(indices(&warm.first_pass), [0]);
        assert_eq!(indices(&warm.deferred), [2]);
        // A frame that saw no terrain: everything waits.
        let none_seen = TerrainDeferral::split(&nodes, &boxes, Some(&SeenNodes::default()), 8);
        assert_eq!(indices(&none_seen.deferred), [0, 2]);
    }

    #[test]
    fn a_node_that_splits_or_merges_counts_as_seen() {
        let id = |depth, x, z| NodeId { depth, x, z };
        let mut seen = SeenNodes::default();
        see(&mut seen, id(4, 6, 9));
        assert!(seen.contains(&id(4, 6, 9)));
        assert!(seen.contains(&id(5, 13, 19)), "a child of a seen node");
        assert!(seen.contains(&id(3, 3, 4)), "the parent of a seen node");
        assert!(!seen.contains(&id(4, 7, 9)), "its neighbour");
        assert!(!seen.contains(&id(6, 26, 38)), "a grandchild");
        assert_eq!(seen.len(), 6);
    }
}
