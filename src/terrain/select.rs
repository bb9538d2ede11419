//! Per-frame node selection: refine a node while its projected error exceeds τ pixels, cull nodes
//! outside the frustum, and record for each selected node how coarse its four neighbours are so the
//! renderer can stitch the seams (see `render::terrain_pass`).
//!
//! **Hysteresis against the previous frame's camera.** A node whose error hovers at τ would split and
//! merge on alternate frames as the camera jitters (a walker's bob, a hand on the mouse). A node the
//! previous camera refined therefore stays refined until its error falls below
//! `(1 − HYSTERESIS)·τ`. What "refined before" means is the plain rule applied to the previous
//! camera, not the previous frame's selection: it is a pure function of two cameras, so it is the
//! same with or without culling (a frame remembers nothing culling removed) and the bound holds, since
//! hysteresis only ever refines more: every drawn node is still within τ.

use glam::DVec3;

use super::pyramid::{GridPlacement, NodeId, Pyramid};
use crate::camera::Camera;
use crate::frustum::{distance_to_aabb, Containment, Frustum};

/// Default error budget, pixels: one pixel is where geometric change stops being visible.
pub const DEFAULT_TAU_PX: f32 = 1.0;
/// Fraction of τ below which a node the previous camera refined may merge again.
pub const HYSTERESIS: f64 = 0.2;

/// Where the previous frame's camera was, for hysteresis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PreviousView {
    pub position_m: DVec3,
    pub pixels_per_radian: f32,
}

impl PreviousView {
    pub fn of(camera: &Camera) -> Self {
        Self {
            position_m: camera.position_m,
            pixels_per_radian: camera.pixels_per_radian(),
        }
    }
}

/// How to select.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SelectParams {
    /// Largest accepted screen-space error, pixels.
    pub tau_px: f32,
    /// When false every visible leaf is drawn (full resolution).
    pub lod: bool,
    /// When false no node is frustum-culled.
    pub frustum_cull: bool,
    /// The previous frame's camera (`None`: no hysteresis, the first frame or a cut).
    pub previous: Option<PreviousView>,
}

impl Default for SelectParams {
    fn default() -> Self {
        Self {
            tau_px: DEFAULT_TAU_PX,
            lod: true,
            frustum_cull: true,
            previous: None,
        }
    }
}

/// Edge order used by [`SelectedNode::neighbour_coarser_by`]: west (−x), east (+x), north (−z), south (+z).
pub const EDGES: [(i32, i32); 4] = [(-1, 0), (1, 0), (0, -1), (0, 1)];

/// A node chosen for drawing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SelectedNode {
    pub id: NodeId,
    /// Its projected error, pixels.
    pub error_px: f32,
    /// Levels by which the drawn neighbour across each edge (see [`EDGES`]) is coarser; 0 when it is as
    /// fine or finer, or absent.
    pub neighbour_coarser_by: [u32; 4],
    /// Lowest height of the node, metres (a finite fallback for null vertices).
    pub min_height_m: f32,
    /// Distance from the camera to the node's box, metres (nodes are returned near first).
    pub distance_m: f64,
}

impl SelectedNode {
    /// How far (full-resolution samples) the triangles this node draws reach for their samples: its
    /// stride, widened 2^k times where a neighbour is k levels coarser (stitching pulls edge vertices
    /// onto that neighbour's samples). Conservative terrain bounds look this far around a point.
    pub fn sample_reach(&self, pyramid: &Pyramid) -> u32 {
        let k = self
            .neighbour_coarser_by
            .iter()
            .copied()
            .max()
            .unwrap_or(0)
            .min(20);
        pyramid.stride(self.id.depth) << k
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum State {
    Unvisited,
    /// No data under it.
    Culled,
    /// Outside the frustum: not drawn, but its drawn neighbours stitch to the level it would have.
    FrustumCulled,
    Refined,
    Selected,
}

/// The result of one selection.
#[derive(Clone, Debug, Default)]
pub struct Selection {
    pub nodes: Vec<SelectedNode>,
    /// Largest projected error among the selected nodes, pixels (the frame's own error bound).
    pub max_error_px: f32,
    /// Nodes rejected by the frustum test.
    pub frustum_culled: u32,
    /// Nodes visited.
    pub visited: u32,
    /// Largest projected error among the nodes drawn coarser than the LOD choice because the data
    /// their children need is not loaded yet (streaming), pixels; 0 when nothing waits.
    pub streaming_error_px: f32,
    /// The nodes whose data the frame wanted and lacked (children of a node it could not refine,
    /// or the root), with the urgency of the node that waits for them.
    pub waiting: Vec<WaitingNode>,
}

/// A node whose data is missing, and how much its absence costs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WaitingNode {
    pub id: NodeId,
    /// Projected error of the node drawn in its place, pixels.
    pub error_px: f32,
    /// Distance from the camera to that node's box, metres.
    pub distance_m: f64,
}

/// Chooses the nodes to draw for a camera.
pub fn select(
    pyramid: &Pyramid,
    heightmap: &impl GridPlacement,
    camera: &Camera,
    params: &SelectParams,
) -> Selection {
    let frustum =
        Frustum::from_clip_from_world_rel(camera.clip_from_world_rel(), camera.position_m);
    select_with_frustum(pyramid, heightmap, camera, &frustum, params)
}

/// As [`select`], with a given frustum (portal culling narrows it).
pub fn select_with_frustum(
    pyramid: &Pyramid,
    heightmap: &impl GridPlacement,
    camera: &Camera,
    frustum: &Frustum,
    params: &SelectParams,
) -> Selection {
    select_drawable(pyramid, heightmap, (camera, frustum), params, &|_| true)
}

/// As [`select_with_frustum`], drawing only nodes for which `drawable` holds (a streamed terrain:
/// whose tile is loaded). A node the LOD choice would refine is drawn itself while any child with
/// data is not drawable, and those children are listed in [`Selection::waiting`]; its error counts
/// in [`Selection::streaming_error_px`]. Seams stay closed: the stitching sees what is drawn. With
/// every node drawable this is exactly [`select_with_frustum`].
pub fn select_drawable(
    pyramid: &Pyramid,
    heightmap: &impl GridPlacement,
    (camera, frustum): (&Camera, &Frustum),
    params: &SelectParams,
    drawable: &dyn Fn(NodeId) -> bool,
) -> Selection {
    let mut states = vec![State::Unvisited; pyramid.node_count()];
    let mut selection = Selection::default();
    let pixels_per_radian = f64::from(camera.pixels_per_radian());
    let tau_px = f64::from(params.tau_px.max(0.0));
    // Whether a node with this box is refined (its projected error over τ), its error and distance:
    // the LOD choice alone, the same with or without culling.
    let lod_choice = |id: NodeId, lo: DVec3, hi: DVec3| {
        let error_m = pyramid.bounds(id).error_m;
        let distance_m = distance_to_aabb(camera.position_m, lo, hi);
        let error_px = projected_error_px(error_m, distance_m, pixels_per_radian);
        let refined_before = || {
            params.previous.is_some_and(|p| {
                let d = distance_to_aabb(p.position_m, lo, hi);
                projected_error_px(error_m, d, f64::from(p.pixels_per_radian)) > tau_px
            })
        };
        let is_leaf = id.depth == pyramid.leaf_depth();
        let refine = !params.lod
            || error_px > tau_px
            || (error_px > tau_px * (1.0 - HYSTERESIS) && refined_before());
        (!is_leaf && refine, error_px, distance_m)
    };
    // Whether a frustum-culled node would have been refined (`None`: it has no data), for its
    // neighbours' stitching.
    let would_refine = |id: NodeId| {
        pyramid
            .world_aabb(heightmap, id)
            .map(|(lo, hi)| lod_choice(id, lo, hi).0)
    };
    let root = NodeId {
        depth: 0,
        x: 0,
        z: 0,
    };
    if !drawable(root) {
        selection.waiting.push(WaitingNode {
            id: root,
            error_px: f32::INFINITY,
            distance_m: 0.0,
        });
        return selection;
    }
    let mut stack = vec![root];
    while let Some(id) = stack.pop() {
        selection.visited += 1;
        let index = pyramid.index(id);
        let Some((lo, hi)) = pyramid.world_aabb(heightmap, id) else {
            states[index] = State::Culled;
            continue;
        };
        if params.frustum_cull && frustum.classify_aabb(lo, hi) == Containment::Outside {
            states[index] = State::FrustumCulled;
            selection.frustum_culled += 1;
            continue;
        }
        let (refine, error_px, distance_m) = lod_choice(id, lo, hi);
        let children = pyramid.children(id);
        let missing = |c: &NodeId| !pyramid.bounds(*c).is_empty() && !drawable(*c);
        let waits = refine && children.iter().any(missing);
        if waits {
            selection.streaming_error_px = selection.streaming_error_px.max(error_px as f32);
            let waiting = children.iter().filter(|c| missing(c)).map(|c| WaitingNode {
                id: *c,
                error_px: error_px as f32,
                distance_m,
            });
            selection.waiting.extend(waiting);
        }
        if refine && !waits {
            states[index] = State::Refined;
            stack.extend(children.iter().rev());
        } else {
            states[index] = State::Selected;
            selection.max_error_px = selection.max_error_px.max(error_px as f32);
            selection.nodes.push(SelectedNode {
                id,
                error_px: error_px as f32,
                neighbour_coarser_by: [0; 4],
                min_height_m: pyramid.bounds(id).min_m,
                distance_m,
            });
        }
    }
    sort_and_stitch(pyramid, &states, &would_refine, &mut selection.nodes);
    selection
}

/// Orders the drawn nodes near first and records how coarse each one's neighbours are.
fn sort_and_stitch(
    pyramid: &Pyramid,
    states: &[State],
    would_refine: &dyn Fn(NodeId) -> Option<bool>,
    nodes: &mut [SelectedNode],
) {
    // Near nodes first: instances draw in order, so the depth test rejects hidden far terrain before
    // it is shaded (front-to-back order cuts overdraw shading on CPU rasterisers like lavapipe).
    nodes.sort_by(|a, b| a.distance_m.total_cmp(&b.distance_m));
    for node in nodes {
        for (edge, (dx, dz)) in EDGES.iter().enumerate() {
            node.neighbour_coarser_by[edge] =
                neighbour_coarser_by(pyramid, states, would_refine, node.id, *dx, *dz);
        }
    }
}

/// `ε · pixels_per_radian / distance`, with the distance from the camera to the nearest point of the
/// node's box; 0 error is 0 pixels even at distance 0, and any positive error at distance 0 is infinite.
pub fn projected_error_px(error_m: f32, distance: f64, pixels_per_radian: f64) -> f64 {
    if error_m <= 0.0 {
        return 0.0;
    }
    if distance <= 0.0 {
        f64::INFINITY
    } else {
        f64::from(error_m) * pixels_per_radian / distance
    }
}

/// Finds the drawn node covering the sample just across one edge of `id` (at the edge's midpoint) and
/// returns how many levels coarser it is. Finer or missing neighbours return 0: the finer side stitches.
/// A frustum-culled neighbour counts at the level the LOD choice alone gives it (`would_refine`
/// followed down from it), so culling never changes the stitching of what is drawn.
fn neighbour_coarser_by(
    pyramid: &Pyramid,
    states: &[State],
    would_refine: &dyn Fn(NodeId) -> Option<bool>,
    id: NodeId,
    dx: i32,
    dz: i32,
) -> u32 {
    let size = i64::from(pyramid.node_size(id.depth));
    let (x0, z0) = pyramid.origin_sample(id);
    let half = size / 2;
    let probe_x = match dx {
        -1 => i64::from(x0) - 1,
        1 => i64::from(x0) + size + 1,
        _ => i64::from(x0) + half,
    };
    let probe_z = match dz {
        -1 => i64::from(z0) - 1,
        1 => i64::from(z0) + size + 1,
        _ => i64::from(z0) + half,
    };
    let cells = i64::from(pyramid.side()) - 1;
    if probe_x < 0 || probe_z < 0 || probe_x >= cells || probe_z >= cells {
        return 0;
    }
    let at = |depth: u32| {
        let node_size = i64::from(pyramid.node_size(depth));
        NodeId {
            depth,
            x: (probe_x / node_size) as u32,
            z: (probe_z / node_size) as u32,
        }
    };
    let state_at = |depth: u32| states[pyramid.index(at(depth))];
    // Every visited node's ancestors are refined, so the probe's chain of ancestors reads refined
    // down to one node (selected, frustum-culled or empty) and unvisited below it. Walk up from this
    // node's depth to find that one: neighbours are mostly within a level, so this is a step or two
    // where walking down from the root took `id.depth` (it was half the selection's time with
    // 8-cell patches). A visited node at this depth is as fine or finer, or its parent refined.
    if state_at(id.depth) != State::Unvisited {
        return 0;
    }
    let Some(depth) = (0..id.depth)
        .rev()
        .find(|&d| state_at(d) != State::Unvisited)
    else {
        return 0;
    };
    match state_at(depth) {
        State::Selected => id.depth - depth,
        State::FrustumCulled => {
            for d in depth..id.depth {
                match would_refine(at(d)) {
                    Some(true) => continue,
                    Some(false) => return id.depth - d,
                    None => return 0,
                }
            }
            0
        }
        State::Refined | State::Culled | State::Unvisited => 0,
    }
}
