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
use rustc_hash::FxHashSet;

use super::DepthTest;
use crate::terrain::pyramid::NodeId;
use crate::terrain::select::SelectedNode;
use crate::terrain::Terrain;

/// A terrain node in the frame-depth test: where it is in the frame's selection and its box as
/// drawn ([`Terrain::drawn_node_aabb`]).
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
    /// Nodes drawn in the first pass (seen last frame), tested against the final depth for the next.
    pub first_pass: Vec<NodeBox>,
    /// Nodes waiting for the test.
    pub deferred: Vec<NodeBox>,
    /// Triangles one node draws.
    pub node_triangles: u64,
}

impl TerrainDeferral {
    /// Splits `nodes`: a node goes first when it, its parent or one of its children was seen last
    /// frame (a node that splits or merges as the camera moves covers what was seen); the rest
    /// wait. With nothing seen (the first frame, or the test did not run) every node goes first,
    /// so that the trees have the ground to hide behind. A node without a box (no data) is drawn
    /// first and never tested.
    pub fn split(terrain: &Terrain, nodes: &[SelectedNode], seen: &SeenNodes) -> Self {
        let patch = u64::from(terrain.drawn_pyramid().patch_cells());
        let mut split = Self {
            node_triangles: patch * patch * 2,
            ..Self::default()
        };
        for (index, node) in nodes.iter().enumerate() {
            let Some((min_m, max_m)) = terrain.drawn_node_aabb(node) else {
                continue;
            };
            let entry = NodeBox {
                index: index as u32,
                id: node.id,
                min_m,
                max_m,
            };
            if seen.is_empty() || was_seen(node.id, seen) {
                split.first_pass.push(entry);
            } else {
                split.deferred.push(entry);
            }
        }
        split
    }
}

fn was_seen(id: NodeId, seen: &SeenNodes) -> bool {
    let parent = (id.depth > 0).then(|| NodeId {
        depth: id.depth - 1,
        x: id.x / 2,
        z: id.z / 2,
    });
    let child = |k: u32| NodeId {
        depth: id.depth + 1,
        x: id.x * 2 + (k & 1),
        z: id.z * 2 + (k >> 1),
    };
    seen.contains(&id)
        || parent.is_some_and(|p| seen.contains(&p))
        || (0..4).any(|k| seen.contains(&child(k)))
}

/// The deferred nodes `test` does not hide (the second pass's), and how many it hid.
pub(super) fn surviving_nodes(test: &DepthTest, deferred: &[NodeBox]) -> (Vec<NodeBox>, u32) {
    let survivors: Vec<NodeBox> = deferred
        .iter()
        .filter(|n| !test.hides(n.min_m, n.max_m))
        .copied()
        .collect();
    let hidden = (deferred.len() - survivors.len()) as u32;
    (survivors, hidden)
}

/// The nodes of `drawn` that `test` (the frame's final depth) does not hide: the next frame's
/// first pass.
pub(super) fn seen_nodes(test: &DepthTest, drawn: &[&[NodeBox]]) -> SeenNodes {
    drawn
        .iter()
        .flat_map(|nodes| nodes.iter())
        .filter(|n| !test.hides(n.min_m, n.max_m))
        .map(|n| n.id)
        .collect()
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
        assert_eq!(
            seen,
            SeenNodes::from_iter([node(1, 0.0).id, node(2, 0.0).id])
        );
    }

    #[test]
    fn a_node_that_splits_or_merges_counts_as_seen() {
        let id = |depth, x, z| NodeId { depth, x, z };
        let seen = SeenNodes::from_iter([id(4, 6, 9)]);
        assert!(was_seen(id(4, 6, 9), &seen));
        assert!(was_seen(id(5, 13, 19), &seen), "a child of a seen node");
        assert!(was_seen(id(3, 3, 4), &seen), "the parent of a seen node");
        assert!(!was_seen(id(4, 7, 9), &seen), "its neighbour");
        assert!(!was_seen(id(6, 26, 38), &seen), "a grandchild");
    }
}
