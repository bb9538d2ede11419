//! Instances (trees, buildings, movers): frustum culling (trees through their grid) and the LOD choice
//! by projected error against τ, with a dithered cross-fade band at each level switch.
//!
//! **Why a dithered cross-fade.** Levels made by meshoptimizer, card thinning or an artist share no
//! vertex correspondence, so they cannot morph. Within the last fade band of a level's error budget
//! (a fraction of τ, [`FADE_BAND`] by default) an instance is drawn in both that level and the next
//! finer one, with complementary screen-space dither masks; both levels are within τ, so the error
//! bound holds through the fade, and nothing needs sorting or blending (depth writes and alpha
//! testing stay as they are).
//!
//! **Why 0.1 of τ.** A fading tree is drawn twice, the finer level four times the coarser's
//! triangles. With a band of 0.3 of τ, 39 % of the forest's visible trees were fading and 42 % of its
//! triangles were theirs (τ = 1 px, 30 path frames); 0.1 draws 22 % fewer triangles. What the band
//! buys is smoothness: pixels that LOD changes alone flip (by more than 8/255) in one 1/30 s step of the
//! forest path at 640×360, over 48 steps: band 0.3 mean 100, largest 196; band 0.1 mean 140, largest
//! 248; no fade mean 149, largest 649 (whole crowns switching at once).

use glam::DVec3;

use std::collections::{BTreeMap, HashMap};

use super::frustum::{Containment, Frustum};
use super::instance_levels::{choose_levels, drawn_box, LevelChoice, LevelView};
use super::occlusion::OcclusionCuller;
use super::portal::PortalView;
use crate::camera::Camera;
use crate::mesh::clusters::{ClusterMask, CLUSTERS};
use crate::mesh::Aabb;
use crate::scene::cpg::OUTDOORS;
use crate::scene::instance::{Instance, Placement};
use crate::scene::model::Model;
use crate::scene::Objects;

pub use super::instance_levels::{FADE_BAND, IMPOSTOR_FADE_BAND};

/// Which representation of a model a batch draws.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum BatchLevel {
    Mesh(u32),
    Impostor,
}

/// One instance to draw: where (world metres), turned and scaled, and which dither range it covers
/// (`[0, 1)` is the whole instance; a fading pair splits it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InstanceDraw {
    pub position_m: DVec3,
    pub yaw_rad: f32,
    pub scale: f32,
    pub fade: [f32; 2],
}

/// All visible instances of one (model, level), or of one cluster of it: one instanced draw.
#[derive(Clone, Debug, PartialEq)]
pub struct InstanceBatch {
    pub model: u32,
    pub level: BatchLevel,
    /// `None`: the whole level; `Some(k)`: only its cluster `k` ([`crate::mesh::clusters`]).
    pub cluster: Option<u8>,
    pub instances: Vec<InstanceDraw>,
}

/// The trees the frame-depth test saw, each with the clusters of it that were seen (every bit
/// set for a tree drawn whole, unclustered): the next frame's first pass.
pub type SeenTrees = HashMap<u32, ClusterMask>;

/// One cluster of a tree as drawn: its world box, around that cluster at every level drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClusterBox {
    pub cluster: u8,
    pub min_m: DVec3,
    pub max_m: DVec3,
}

/// The clusters of `clusters`, as a mask.
pub fn mask_of(clusters: &[ClusterBox]) -> ClusterMask {
    clusters.iter().fold(0, |mask, c| mask | 1 << c.cluster)
}

/// The cluster of each draw of a tree: `[None]` for a tree drawn whole (`parts` is `None`), else
/// `Some(k)` for each cluster `k` of `parts`.
pub fn cluster_keys(parts: Option<&[ClusterBox]>) -> Vec<Option<u8>> {
    match parts {
        None => vec![None],
        Some(parts) => parts.iter().map(|c| Some(c.cluster)).collect(),
    }
}

/// A tree deferred to the frame-depth test ([`super::frame_depth`]): its box, and what drawing it would draw.
#[derive(Clone, Debug, PartialEq)]
pub struct DeferredTree {
    /// Index into the scene's trees.
    pub tree: u32,
    pub box_min_m: DVec3,
    pub box_max_m: DVec3,
    /// Whether the whole tree waits for the test (it was not seen last frame). Otherwise the
    /// clusters seen last frame are in the first pass and only `clusters` wait: the tree's box then
    /// holds drawn parts of it and is not tested. A whole tree cut by the frustum
    /// (`cut_by_frustum`) is tested by its box too, but never drawn whole.
    pub whole: bool,
    /// The clusters that wait, each tested by its box; empty for a tree drawn unclustered (an
    /// impostor, a level too coarse to cluster), tested and drawn whole.
    pub clusters: Vec<ClusterBox>,
    /// Some of its clusters lie outside the frustum and are in neither pass: it is never drawn
    /// whole.
    pub cut_by_frustum: bool,
    /// (model, level, draw): one entry, or two for a cross-fading pair.
    pub draws: Vec<(u32, BatchLevel, InstanceDraw)>,
}

impl DeferredTree {
    /// Which parts of it to draw when `kept` of its waiting clusters survive: `None` for the whole
    /// tree (unclustered, or wholly deferred, inside the frustum, with every cluster kept).
    pub fn drawn_parts<'c>(&self, kept: &'c [ClusterBox]) -> Option<&'c [ClusterBox]> {
        let complete = self.whole && !self.cut_by_frustum && kept.len() == self.clusters.len();
        let whole = self.clusters.is_empty() || complete;
        (!whole).then_some(kept)
    }
}

/// A tree of the first pass (the frame-depth test), kept to tell whether it is still seen (for the next frame's set).
#[derive(Clone, Debug, PartialEq)]
pub struct DrawnTree {
    pub tree: u32,
    pub box_min_m: DVec3,
    pub box_max_m: DVec3,
    /// The clusters drawn, each with its box; empty: drawn whole, unclustered.
    pub clusters: Vec<ClusterBox>,
}

/// Counters of the instance stage.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct InstanceStats {
    pub candidates: u32,
    pub visible: u32,
    pub frustum_culled: u32,
    /// Clusters outside the frustum of the trees across its edge that are drawn in part (a tree
    /// with none inside counts in `frustum_culled` alone); with the frame-depth test only, where
    /// trees are drawn in clusters.
    pub frustum_culled_clusters: u32,
    pub occlusion_culled: u32,
    pub portal_culled: u32,
    /// Grid blocks and cells tested against the frustum (a block or cell may be accepted or rejected
    /// whole).
    pub grid_cells_tested: u32,
    /// Instances drawn twice because they are in a fade band.
    pub fading: u32,
    pub impostors: u32,
    /// Largest projected error of a chosen mesh level, pixels (≤ τ).
    pub max_error_px: f32,
    /// Largest projected error of an impostor drawn (its bound, [`crate::mesh::impostor_views`]), pixels.
    pub impostor_max_error_px: f32,
}

/// Inputs of the stage that do not change per instance.
pub struct InstanceParams<'a> {
    pub camera: &'a Camera,
    pub frustum: Option<&'a Frustum>,
    /// Portal culling, when on and the camera is in a cell.
    pub portal: Option<&'a PortalView>,
    /// Eq. 7 occlusion test, when on.
    pub occlusion: Option<&'a OcclusionCuller>,
    pub lod: bool,
    pub tau_px: f32,
    /// Fraction of τ over which mesh levels cross-fade, 0 to 1.
    pub fade_band: f32,
    /// With the frame-depth test: the trees and clusters seen last frame. The other trees, and
    /// the unseen clusters of trees seen in part, are deferred, to be tested against the depth
    /// the first pass draws.
    pub seen_last_frame: Option<&'a SeenTrees>,
}

/// What the instance stage found: the first pass's batches, and with the frame-depth test the
/// trees deferred to it and the first pass's trees.
#[derive(Clone, Debug, Default)]
pub struct SelectedInstances {
    pub batches: Vec<InstanceBatch>,
    pub deferred: Vec<DeferredTree>,
    pub drawn_trees: Vec<DrawnTree>,
    pub stats: InstanceStats,
}

/// Collects batches for trees (via the grid), buildings and movers (already posed for this frame).
pub fn select_instances(
    scene: &Objects,
    movers: &[Instance],
    params: &InstanceParams<'_>,
) -> SelectedInstances {
    let mut collector = Collector::new(&scene.models, params);
    // Trees: blocks, then their cells, then instances; a box culled culls all it holds.
    let grid = &scene.tree_grid;
    for block in &grid.blocks {
        let in_view = collector.classify_group(block.min_m, block.max_m);
        if collector.culled_whole(block.min_m, block.max_m, in_view, block.instances) {
            continue;
        }
        for cell in grid.block_cells(block) {
            let containment = match in_view {
                Containment::Inside => Containment::Inside,
                _ => collector.classify_group(cell.min_m, cell.max_m),
            };
            if collector.culled_whole(cell.min_m, cell.max_m, containment, cell.count) {
                continue;
            }
            let test_frustum = containment == Containment::Intersects;
            for &i in grid.cell_instances(cell) {
                collector.add(
                    &scene.trees[i as usize],
                    test_frustum,
                    Some(OUTDOORS),
                    Some(i),
                );
            }
        }
    }
    for b in &scene.buildings {
        collector.add(&b.instance, true, b.cell, None);
    }
    for m in movers {
        collector.add(m, true, Some(OUTDOORS), None);
    }
    collector.finish()
}

struct Collector<'a> {
    models: &'a [Model],
    params: &'a InstanceParams<'a>,
    /// Per model: one list per mesh level, then the impostor list.
    lists: Vec<Vec<Vec<InstanceDraw>>>,
    /// Parts of trees the first pass draws: per (model, mesh level), one list per cluster.
    cluster_lists: BTreeMap<(u32, u32), Vec<Vec<InstanceDraw>>>,
    deferred: Vec<DeferredTree>,
    drawn_trees: Vec<DrawnTree>,
    stats: InstanceStats,
    level_view: LevelView,
}

impl<'a> Collector<'a> {
    fn new(models: &'a [Model], params: &'a InstanceParams<'a>) -> Self {
        Self {
            models,
            params,
            lists: models
                .iter()
                .map(|m| vec![Vec::new(); m.chain.levels.len() + 1])
                .collect(),
            cluster_lists: BTreeMap::new(),
            deferred: Vec::new(),
            drawn_trees: Vec::new(),
            stats: InstanceStats::default(),
            level_view: LevelView::new(params.camera, params.lod, params.tau_px, params.fade_band),
        }
    }

    /// Where a group of trees' box lies against the frustum (inside, without one), counting the test.
    fn classify_group(&mut self, min_m: DVec3, max_m: DVec3) -> Containment {
        match self.params.frustum {
            Some(f) => {
                self.stats.grid_cells_tested += 1;
                f.classify_aabb(min_m, max_m)
            }
            None => Containment::Inside,
        }
    }

    /// Whether a group of `count` outdoor trees in the box `min_m..max_m` is culled whole: outside
    /// the frustum, outside every portal region of the outdoors, or behind the occluders. Each test
    /// holds for anything inside the box, so nothing it culls could have been drawn.
    fn culled_whole(
        &mut self,
        min_m: DVec3,
        max_m: DVec3,
        containment: Containment,
        count: u32,
    ) -> bool {
        let culled = if containment == Containment::Outside {
            &mut self.stats.frustum_culled
        } else if self
            .params
            .portal
            .is_some_and(|view| !view.visible(OUTDOORS, min_m, max_m))
        {
            &mut self.stats.portal_culled
        } else if self
            .params
            .occlusion
            .is_some_and(|o| o.is_occluded(min_m, max_m))
        {
            &mut self.stats.occlusion_culled
        } else {
            return false;
        };
        *culled += count;
        self.stats.candidates += count;
        true
    }

    /// `cell`: the CPG cell the instance is in (`None`: not subject to portal culling); `tree`: its
    /// index among the scene's trees (`None`: a building or mover, always in the first pass).
    fn add(
        &mut self,
        instance: &Instance,
        test_frustum: bool,
        cell: Option<usize>,
        tree: Option<u32>,
    ) {
        self.stats.candidates += 1;
        let frustum = self.params.frustum.filter(|_| test_frustum);
        // Outside by its culling box (every level and card) is outside by any box it draws: no
        // level choice is paid for it.
        let outside =
            |f: &Frustum, (lo, hi): (DVec3, DVec3)| f.classify_aabb(lo, hi) == Containment::Outside;
        if frustum.is_some_and(|f| outside(f, instance.box_m())) {
            self.stats.frustum_culled += 1;
            return;
        }
        // Then the levels: the tests below box the instance by what it draws this frame
        // ([`drawn_box`]), tighter than the culling box the grid's cells are made of.
        let (choice, entries) = self.levels_for(instance);
        let (lo, hi) = drawn_box(&self.models[instance.model as usize], instance, &choice);
        let containment = frustum.map(|f| f.classify_aabb(lo, hi));
        if containment == Some(Containment::Outside) {
            self.stats.frustum_culled += 1;
            return;
        }
        if let (Some(view), Some(cell)) = (self.params.portal, cell) {
            if !view.visible(cell, lo, hi) {
                self.stats.portal_culled += 1;
                return;
            }
        }
        if let Some(occlusion) = self.params.occlusion {
            if occlusion.is_occluded(lo, hi) {
                self.stats.occlusion_culled += 1;
                return;
            }
        }
        let seen = self.params.seen_last_frame;
        let Some((tree, seen)) = tree.zip(seen) else {
            self.stats.visible += 1;
            self.count_choice(&choice);
            self.draw_whole(instance.model, entries);
            return;
        };
        let (box_min_m, box_max_m) = (lo, hi);
        let mut clusters = self.cluster_boxes(instance.model, &entries);
        let across_edge = containment == Some(Containment::Intersects);
        let Some(cut_by_frustum) =
            self.cut_at_frustum(frustum.filter(|_| across_edge), &mut clusters)
        else {
            self.stats.frustum_culled += 1; // every cluster outside: the tree is
            return;
        };
        self.stats.visible += 1;
        self.count_choice(&choice);
        let seen_mask = seen.get(&tree).copied().unwrap_or(0);
        let (first, rest): (Vec<ClusterBox>, Vec<ClusterBox>) = clusters
            .iter()
            .copied()
            .partition(|c| seen_mask & 1 << c.cluster != 0);
        let unseen = seen_mask == 0 || !clusters.is_empty() && first.is_empty();
        let all_seen = first.len() == clusters.len() && !cut_by_frustum;
        if unseen || !rest.is_empty() {
            let draws = entries
                .iter()
                .map(|&(list, draw)| (instance.model, self.batch_level(instance.model, list), draw))
                .collect();
            self.deferred.push(DeferredTree {
                tree,
                box_min_m,
                box_max_m,
                whole: unseen,
                clusters: if unseen { clusters } else { rest },
                cut_by_frustum,
                draws,
            });
            if unseen {
                return;
            }
        }
        let first_mask = mask_of(&first);
        self.drawn_trees.push(DrawnTree {
            tree,
            box_min_m,
            box_max_m,
            clusters: first,
        });
        if all_seen {
            self.draw_whole(instance.model, entries);
            return;
        }
        self.draw_clusters(instance.model, entries, first_mask);
    }

    /// Adds each draw of `entries` to the batches of the clusters in `mask`.
    fn draw_clusters(
        &mut self,
        model: u32,
        entries: Vec<(usize, InstanceDraw)>,
        mask: ClusterMask,
    ) {
        for (list, draw) in entries {
            let lists = self
                .cluster_lists
                .entry((model, list as u32))
                .or_insert_with(|| vec![Vec::new(); CLUSTERS]);
            let mut clusters = mask;
            while clusters != 0 {
                lists[clusters.trailing_zeros() as usize].push(draw);
                clusters &= clusters - 1;
            }
        }
    }

    /// A tree across the frustum's edge (`frustum` given) keeps only its clusters that reach into
    /// it (the GPU would clip the others away whole): a near tree is often mostly off the screen.
    /// Whether it lost any; `None` when it lost them all.
    fn cut_at_frustum(
        &mut self,
        frustum: Option<&Frustum>,
        clusters: &mut Vec<ClusterBox>,
    ) -> Option<bool> {
        let Some(f) = frustum.filter(|_| !clusters.is_empty()) else {
            return Some(false);
        };
        let before = clusters.len();
        clusters.retain(|c| f.classify_aabb(c.min_m, c.max_m) != Containment::Outside);
        if clusters.is_empty() {
            return None;
        }
        self.stats.frustum_culled_clusters += (before - clusters.len()) as u32;
        Some(clusters.len() < before)
    }

    fn draw_whole(&mut self, model: u32, entries: Vec<(usize, InstanceDraw)>) {
        let lists = &mut self.lists[model as usize];
        for (list, draw) in entries {
            lists[list].push(draw);
        }
    }

    /// Mesh level `list`, or the impostor after the last.
    fn batch_level(&self, model: u32, list: usize) -> BatchLevel {
        if list == self.models[model as usize].chain.levels.len() {
            BatchLevel::Impostor
        } else {
            BatchLevel::Mesh(list as u32)
        }
    }

    /// Each cluster holding triangles at some level drawn, boxed around that cluster at every
    /// level drawn; empty when a level drawn is not clustered (the impostor, a coarse level).
    fn cluster_boxes(&self, model: u32, entries: &[(usize, InstanceDraw)]) -> Vec<ClusterBox> {
        let model = &self.models[model as usize];
        let levels: Option<Vec<_>> = entries
            .iter()
            .map(|(list, _)| model.level_clusters.get(*list).filter(|c| !c.is_empty()))
            .collect();
        let (Some(levels), Some((_, draw))) = (levels, entries.first()) else {
            return Vec::new();
        };
        let placement = Placement::new(draw.position_m, draw.yaw_rad, draw.scale);
        let clusters = levels.iter().map(|l| l.len()).min().unwrap_or(0);
        (0..clusters)
            .filter_map(|k| {
                let bounds = levels
                    .iter()
                    .fold(Aabb::EMPTY, |b, level| b.union(level[k].bounds));
                (!bounds.is_empty()).then(|| {
                    let (min_m, max_m) = placement.world_box(bounds);
                    ClusterBox {
                        cluster: k as u8,
                        min_m,
                        max_m,
                    }
                })
            })
            .collect()
    }

    /// The level lists (mesh levels, then the impostor) an instance is drawn in, with the dither
    /// range of each: one, or two for a cross-fading pair; and the choice they come from.
    fn levels_for(&self, instance: &Instance) -> (LevelChoice, Vec<(usize, InstanceDraw)>) {
        let model = &self.models[instance.model as usize];
        let choice = choose_levels(model, instance, &self.level_view);
        let entries = choice
            .draws
            .iter()
            .map(|&(list, fade)| {
                let draw = InstanceDraw {
                    position_m: instance.position_m,
                    yaw_rad: instance.yaw_rad,
                    scale: instance.scale,
                    fade,
                };
                (list, draw)
            })
            .collect();
        (choice, entries)
    }

    /// Counts a drawn instance's levels: the errors accepted, impostors and fades.
    fn count_choice(&mut self, choice: &LevelChoice) {
        let stats = &mut self.stats;
        if let Some(error) = choice.error_px {
            stats.max_error_px = stats.max_error_px.max(error);
        }
        if let Some(error) = choice.impostor_error_px {
            stats.impostors += 1;
            stats.impostor_max_error_px = stats.impostor_max_error_px.max(error);
        }
        stats.fading += u32::from(choice.fading);
    }

    fn finish(self) -> SelectedInstances {
        let mut batches = Vec::new();
        for (model, lists) in self.lists.into_iter().enumerate() {
            let levels = lists.len() - 1;
            for (level, instances) in lists.into_iter().enumerate() {
                if instances.is_empty() {
                    continue;
                }
                batches.push(InstanceBatch {
                    model: model as u32,
                    level: if level == levels {
                        BatchLevel::Impostor
                    } else {
                        BatchLevel::Mesh(level as u32)
                    },
                    cluster: None,
                    instances,
                });
            }
        }
        for ((model, level), lists) in self.cluster_lists {
            for (cluster, instances) in lists.into_iter().enumerate() {
                if !instances.is_empty() {
                    batches.push(InstanceBatch {
                        model,
                        level: BatchLevel::Mesh(level),
                        cluster: Some(cluster as u8),
                        instances,
                    });
                }
            }
        }
        SelectedInstances {
            batches,
            deferred: self.deferred,
            drawn_trees: self.drawn_trees,
            stats: self.stats,
        }
    }
}
