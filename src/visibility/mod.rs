//! Visibility: decides what is drawn this frame and hands the renderer a [`DrawList`]. CPU only.

// The frustum lives below terrain (whose selection tests against it); re-exported at its old path.
pub use crate::frustum;
pub mod frame_depth;
pub mod instance_levels;
pub mod instances;
pub mod occlusion;
pub mod portal;
pub mod shadow;
pub mod shadow_casters;
pub mod shadow_view;
mod techniques;
mod triangles;

pub use techniques::Techniques;
pub use triangles::{draw_triangles, IMPOSTOR_TRIANGLES};

use std::time::Instant;

use glam::Vec3;

use crate::camera::Camera;
use crate::scene::{Objects, Scene};
use crate::terrain::select::{select, PreviousView, SelectParams, Selection};
use crate::terrain::Terrain;
use frustum::Frustum;
use instance_levels::LevelView;
use instances::{select_instances, InstanceBatch, InstanceParams, InstanceStats};
use occlusion::{OcclusionCuller, OcclusionStats};

/// A terrain node's box as drawn; `None` where it holds no data.
type NodeAabb = Option<(glam::DVec3, glam::DVec3)>;

/// Counters and CPU times of one frame's visibility work.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct VisibilityStats {
    pub terrain_select_ms: f64,
    pub terrain_nodes: u32,
    pub terrain_frustum_culled: u32,
    pub terrain_triangles: u64,
    /// Largest screen-space error accepted (terrain and mesh levels), pixels.
    pub max_error_px: f32,
    pub instance_select_ms: f64,
    pub instances: InstanceStats,
    /// Triangles of the instance batches (a fading instance counts in both its levels).
    pub instance_triangles: u64,
    /// One per non-empty (model, level) batch.
    pub instance_draw_calls: u32,
    /// Which stages ran this frame.
    pub stages: Stages,
    pub occlusion: OcclusionStats,
    pub portal_ms: f64,
    /// Terrain nodes culled by portals (the camera indoors, the outdoors seen through openings).
    pub portal_terrain_culled: u32,
    /// The camera's CPG cell, when portal culling ran.
    pub camera_cell: Option<usize>,
    /// Shadow cascades: CPU time of their windows (and, when the sun or scene changed, of indexing
    /// the casters), and the trees and buildings that cast.
    pub shadow_ms: f64,
    pub shadow_casters: u32,
    /// CPU time of the whole visibility stage, milliseconds.
    pub total_ms: f64,
    /// A streamed terrain's extra error and tile cache.
    pub streaming: Option<crate::terrain::tiles::stream::StreamingStats>,
}

impl VisibilityStats {
    /// Terrain nodes and instances culled by the view frustum.
    pub fn culled_by_frustum(&self) -> u32 {
        self.terrain_frustum_culled + self.instances.frustum_culled
    }

    /// Terrain nodes and instances culled by portals.
    pub fn culled_by_portals(&self) -> u32 {
        self.portal_terrain_culled + self.instances.portal_culled
    }

    /// Terrain nodes and instances culled by the eq. 7 occlusion test.
    pub fn culled_by_occlusion(&self) -> u32 {
        self.occlusion.terrain_culled + self.occlusion.instances_culled
    }

    /// The errors the frame accepted, in display pixels (`scale`: the render scale): the terrain's
    /// and mesh levels' (within τ), and apart from them the impostors' bound, which an impostor
    /// chosen by its size alone may take past τ.
    pub fn error_phrase(&self, scale: f32) -> String {
        let mut phrase = format!("{:.3} px", self.max_error_px / scale);
        if self.instances.impostors > 0 {
            phrase += &format!(
                ", impostors up to {:.3} px",
                self.instances.impostor_max_error_px / scale
            );
        }
        phrase
    }

    /// CPU milliseconds of each visibility stage, named as the overlay and benchmark show them.
    pub fn stage_ms(&self) -> [(&'static str, f64); 6] {
        [
            ("selection", self.terrain_select_ms),
            ("portals", self.portal_ms),
            ("occluders", self.occlusion.raster_ms),
            ("occlusion tests", self.occlusion.test_ms),
            ("instances", self.instance_select_ms),
            ("shadow casters", self.shadow_ms),
        ]
    }
}

/// The visibility stages that ran (a scene pays only for what it has).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stages {
    pub terrain: bool,
    pub trees: bool,
    pub buildings: bool,
    pub movers: bool,
    pub portal: bool,
    pub occlusion: bool,
    /// Object shadow cascades (scenes with trees or buildings).
    pub shadows: bool,
}

impl Stages {
    /// e.g. "terrain+trees+movers".
    pub fn describe(&self) -> String {
        let names = [
            (self.terrain, "terrain"),
            (self.trees, "trees"),
            (self.buildings, "buildings"),
            (self.movers, "movers"),
            (self.portal, "portal"),
            (self.occlusion, "occlusion"),
            (self.shadows, "shadows"),
        ];
        let on: Vec<&str> = names.iter().filter(|(b, _)| *b).map(|(_, n)| *n).collect();
        on.join("+")
    }
}

/// Everything the renderer draws this frame.
#[derive(Clone, Debug)]
pub struct DrawList {
    pub terrain: Selection,
    /// One entry per (model, level) with visible instances.
    pub batches: Vec<InstanceBatch>,
    /// The sun's object shadows: its frame, the trees and buildings casting, and the cascades'
    /// windows; `None` when the scene has no casters.
    pub shadows: Option<shadow_view::ShadowView>,
    /// Towards the sun (unit): the scene's, for which the casters were chosen and with which the
    /// renderer lights the frame (one source, so the two cannot disagree).
    pub sun_dir: Vec3,
    /// With the frame-depth test: trees not seen last frame, for the renderer to test against the
    /// depth of the first pass (`batches`) and draw second if they survive.
    pub deferred: Vec<instances::DeferredTree>,
    /// With the frame-depth test: the first pass's trees (tested too, for the next frame's set).
    pub drawn_trees: Vec<instances::DrawnTree>,
    /// With the frame-depth test: the terrain nodes (of `terrain`) drawn first and those waiting.
    pub terrain_deferral: frame_depth::TerrainDeferral,
    pub stats: VisibilityStats,
}

impl Default for DrawList {
    /// Nothing to draw, under the default sun.
    fn default() -> Self {
        Self {
            terrain: Selection::default(),
            batches: Vec::new(),
            shadows: None,
            sun_dir: crate::scene::DEFAULT_SUN_DIRECTION.normalize(),
            deferred: Vec::new(),
            drawn_trees: Vec::new(),
            terrain_deferral: frame_depth::TerrainDeferral::default(),
            stats: VisibilityStats::default(),
        }
    }
}

impl DrawList {
    /// Triangles this list draws: terrain nodes plus every batch.
    pub fn triangles(&self) -> u64 {
        self.stats.terrain_triangles + self.stats.instance_triangles
    }
}

/// Runs the enabled visibility stages for a bare terrain.
pub fn build_draw_list(terrain: &Terrain, camera: &Camera, techniques: &Techniques) -> DrawList {
    Visibility::default().build(terrain, &Objects::default(), camera, techniques, 0.0)
}

/// Runs the enabled visibility stages for a scene at time `t_s` (which poses the movers). Stateless:
/// a viewer or benchmark keeps a [`Visibility`] instead, so `D_static` can be reused.
pub fn build_scene_draw_list(
    scene: &Scene,
    camera: &Camera,
    techniques: &Techniques,
    t_s: f64,
) -> DrawList {
    Visibility::default().build_for_scene(scene, camera, techniques, t_s)
}

/// Visibility state kept across frames (the occlusion buffers).
#[derive(Default)]
pub struct Visibility {
    occlusion: Option<OcclusionCuller>,
    /// The last frame's camera, for the terrain selection's hysteresis.
    previous_view: Option<PreviousView>,
    /// The last portal traversal, for debug views.
    portal_view: Option<portal::PortalView>,
    /// The trees and terrain nodes the frame-depth test saw last frame: this frame's first pass.
    seen: frame_depth::Seen,
    /// The shadow casters of the last sun.
    shadow_cache: shadow_view::ShadowCache,
    /// A streamed terrain draws what is loaded and never waits for tiles (the window); otherwise
    /// every frame waits for the tiles it needs (headless output is final).
    stream_without_waiting: bool,
}

impl Visibility {
    /// State for a window: a streamed terrain draws what has loaded, never waiting for tiles.
    pub fn never_waiting_for_tiles() -> Self {
        Self {
            stream_without_waiting: true,
            ..Self::default()
        }
    }

    /// The occlusion culler, once occlusion has run.
    pub fn occlusion(&self) -> Option<&OcclusionCuller> {
        self.occlusion.as_ref()
    }

    /// Forgets the last frame's occluders, so the next frame draws them even for the same camera
    /// (what it built from the scene alone, such as the terrain's cell pyramid, is kept).
    pub fn forget_last_frame(&mut self) {
        if let Some(o) = &mut self.occlusion {
            o.forget_static_occluders();
        }
    }

    /// Keeps the trees and terrain nodes the frame-depth test saw (`Renderer::take_seen`) for
    /// the next frame's first pass (`None`: no final depth was read — the test did not run, or the
    /// read failed — and the last set stays). A driver that never calls this still draws exactly
    /// the same image; every tree then waits for the test (trees do not hide trees) and every
    /// terrain node goes first.
    pub fn remember_seen(&mut self, seen: Option<frame_depth::Seen>) {
        if let Some(seen) = seen {
            self.seen = seen;
        }
    }

    /// The last portal traversal, when portal culling ran with the camera in a cell.
    pub fn portal_view(&self) -> Option<&portal::PortalView> {
        self.portal_view.as_ref()
    }

    /// The last frame's occlusion buffers and portal regions as images, named `occlusion-static`,
    /// `-dynamic`, `-horizon`, `-combined` and `portals` (the portal regions drawn at `portal_size`);
    /// only those of stages that ran.
    pub fn debug_images(
        &self,
        camera: &Camera,
        portal_size: (u32, u32),
    ) -> Vec<(String, image::RgbaImage)> {
        let mut images = Vec::new();
        if let Some(culler) = &self.occlusion {
            for (name, gray) in culler.debug_images(camera) {
                let rgba = image::DynamicImage::ImageLuma8(gray).to_rgba8();
                images.push((format!("occlusion-{name}"), rgba));
            }
        }
        if let Some(view) = &self.portal_view {
            let rgb = view.debug_image(portal_size);
            images.push((
                "portals".into(),
                image::DynamicImage::ImageRgb8(rgb).to_rgba8(),
            ));
        }
        images
    }

    /// The object shadows' view for `camera` (`None` when the scene has no trees or buildings).
    pub fn shadow_view(
        &mut self,
        scene: &Scene,
        camera: &Camera,
    ) -> Option<shadow_view::ShadowView> {
        let objects = &scene.objects;
        (!objects.trees.is_empty() || !objects.buildings.is_empty()).then(|| {
            self.shadow_cache.view(
                &scene.terrain.heightmap,
                objects,
                scene.sun(),
                camera.position_m,
            )
        })
    }

    /// The draw list of a scene at time `t_s`.
    pub fn build_for_scene(
        &mut self,
        scene: &Scene,
        camera: &Camera,
        techniques: &Techniques,
        t_s: f64,
    ) -> DrawList {
        let mut list = self.build(&scene.terrain, &scene.objects, camera, techniques, t_s);
        list.sun_dir = scene.sun();
        let start = Instant::now();
        if let Some(view) = self.shadow_view(scene, camera) {
            let ms = start.elapsed().as_secs_f64() * 1e3;
            list.stats.stages.shadows = true;
            list.stats.shadow_ms = ms;
            list.stats.shadow_casters = view.casters.len() as u32;
            list.stats.total_ms += ms;
            list.shadows = Some(view);
        }
        list
    }

    /// Runs the enabled stages: terrain selection, mover poses, occluder rasterisation, then the
    /// occlusion test of terrain nodes and the instance stage.
    pub fn build(
        &mut self,
        terrain: &Terrain,
        objects: &Objects,
        camera: &Camera,
        techniques: &Techniques,
        t_s: f64,
    ) -> DrawList {
        let began = Instant::now();
        let start = Instant::now();
        let params = SelectParams {
            tau_px: techniques.tau_px,
            lod: techniques.lod,
            frustum_cull: techniques.frustum_cull,
            previous: self.previous_view.replace(PreviousView::of(camera)),
        };
        let mut selection = match &terrain.stream {
            Some(s) if self.stream_without_waiting => s.select(camera, &params),
            Some(s) => s.select_complete(camera, &params),
            None => select(&terrain.pyramid, &terrain.heightmap, camera, &params),
        };
        let mut stats = VisibilityStats {
            terrain_select_ms: start.elapsed().as_secs_f64() * 1e3,
            terrain_frustum_culled: selection.frustum_culled,
            max_error_px: selection.max_error_px,
            streaming: terrain.stream.as_ref().map(|s| s.stats(&selection)),
            stages: Stages {
                terrain: true,
                trees: !objects.trees.is_empty(),
                buildings: !objects.buildings.is_empty(),
                movers: !objects.movers.is_empty(),
                portal: false,
                occlusion: techniques.occlusion,
                shadows: false,
            },
            ..VisibilityStats::default()
        };
        let movers = objects.mover_instances(t_s, &terrain.heightmap);

        // Kept while the culler borrows the rest (and back in place for the next frame).
        let seen_last_frame = std::mem::take(&mut self.seen);
        // Portals: only when the scene has cells and the camera is in one.
        let portal_view = match (&objects.cpg, techniques.portal) {
            (Some(cpg), true) => portal_stage(cpg, terrain, camera, &mut selection, &mut stats),
            _ => None,
        };
        // With the boxes eq. 7 tested the nodes with, for the frame-depth test's split.
        let (culler, node_boxes) = self.occlusion_stage(
            terrain,
            objects,
            camera,
            techniques,
            &movers,
            &mut selection,
            &mut stats,
        );
        let patch = u64::from(terrain.drawn_pyramid().patch_cells());
        stats.terrain_nodes = selection.nodes.len() as u32;
        stats.terrain_triangles = selection.nodes.len() as u64 * patch * patch * 2;

        let frame_depth = techniques.occlusion && techniques.frame_depth;
        let terrain_deferral = terrain_deferral(
            frame_depth,
            terrain,
            objects,
            &selection,
            &node_boxes,
            &seen_last_frame,
        );
        let seen = frame_depth.then_some(&seen_last_frame.trees);
        let selected = if objects.models.is_empty() {
            instances::SelectedInstances::default()
        } else {
            let params = InstanceParams {
                camera,
                frustum: None,
                portal: portal_view.as_ref(),
                occlusion: culler,
                lod: techniques.lod,
                tau_px: techniques.tau_px,
                fade_band: techniques.fade_band,
                seen_last_frame: seen,
            };
            instance_stage(objects, &movers, techniques, &params, &mut stats)
        };
        // The node split is the frame-depth step's (its test time), not counted here too.
        stats.total_ms = began.elapsed().as_secs_f64() * 1e3 - terrain_deferral.split_ms;
        self.portal_view = portal_view;
        self.seen = seen_last_frame;
        DrawList {
            terrain: selection,
            batches: selected.batches,
            deferred: selected.deferred,
            drawn_trees: selected.drawn_trees,
            terrain_deferral,
            stats,
            ..DrawList::default()
        }
    }

    /// With occlusion on: rasterises the occluders into `D_static` (kept while the camera is still)
    /// and `D_dynamic`, and culls the terrain nodes behind them; returns the culler for the instances
    /// and the boxes of the nodes kept (`Terrain::drawn_node_aabb`, in `selection`'s order).
    #[allow(clippy::too_many_arguments)]
    fn occlusion_stage(
        &mut self,
        terrain: &Terrain,
        objects: &Objects,
        camera: &Camera,
        techniques: &Techniques,
        movers: &[crate::scene::instance::Instance],
        selection: &mut Selection,
        stats: &mut VisibilityStats,
    ) -> (Option<&OcclusionCuller>, Vec<NodeAabb>) {
        if !techniques.occlusion {
            return (None, Vec::new());
        }
        let culler = match self.occlusion.take() {
            Some(c) if c.width == techniques.occlusion_width.max(8) => c,
            _ => OcclusionCuller::new(terrain, objects, techniques.occlusion_width),
        };
        let culler = self.occlusion.insert(culler);
        let view = LevelView::new(
            camera,
            techniques.lod,
            techniques.tau_px,
            techniques.fade_band,
        );
        let levels = occlusion::building_occluder_levels(objects, &view);
        stats.occlusion = culler.prepare(terrain, selection, camera, levels, movers);
        let test = Instant::now();
        let before = selection.nodes.len();
        let mut boxes = Vec::with_capacity(before);
        selection.nodes.retain(|n| {
            let aabb = terrain.drawn_node_aabb(n);
            let kept = aabb.is_none_or(|(lo, hi)| !culler.is_occluded(lo, hi));
            if kept {
                boxes.push(aabb);
            }
            kept
        });
        stats.occlusion.terrain_culled = (before - selection.nodes.len()) as u32;
        stats.occlusion.test_ms += test.elapsed().as_secs_f64() * 1e3;
        (Some(culler), boxes)
    }
}

/// With the frame-depth test (`frame_depth`): which terrain nodes wait for it. None where nothing of the static
/// layer but the terrain can hide them (eq. 7's horizon already lets terrain hide terrain, and a
/// second pass would only add a mid-frame wait), nor for a terrain with imagery (see
/// `TerrainDeferral`).
fn terrain_deferral(
    frame_depth: bool,
    terrain: &Terrain,
    objects: &Objects,
    selection: &Selection,
    boxes: &[NodeAabb],
    seen: &frame_depth::Seen,
) -> frame_depth::TerrainDeferral {
    let occluders = !objects.trees.is_empty() || !objects.buildings.is_empty();
    if !frame_depth || !occluders || terrain.imagery.is_some() {
        return frame_depth::TerrainDeferral::default();
    }
    let patch = u64::from(terrain.drawn_pyramid().patch_cells());
    frame_depth::TerrainDeferral::split(&selection.nodes, boxes, seen.nodes.as_ref(), patch)
}

/// The cells seen from the camera's cell through the portals; terrain nodes outdoors that no
/// portal shows are culled.
fn portal_stage(
    cpg: &crate::scene::cpg::Cpg,
    terrain: &Terrain,
    camera: &Camera,
    selection: &mut Selection,
    stats: &mut VisibilityStats,
) -> Option<portal::PortalView> {
    let start = Instant::now();
    let view = portal::traverse(cpg, camera);
    stats.stages.portal = true;
    if let Some(v) = &view {
        stats.camera_cell = Some(v.camera_cell);
        if !v.outdoors_unrestricted() {
            let before = selection.nodes.len();
            selection.nodes.retain(|n| {
                terrain
                    .drawn_node_aabb(n)
                    .is_none_or(|(lo, hi)| v.visible(crate::scene::cpg::OUTDOORS, lo, hi))
            });
            stats.portal_terrain_culled = (before - selection.nodes.len()) as u32;
        }
    }
    stats.portal_ms = start.elapsed().as_secs_f64() * 1e3;
    view
}

/// Trees, buildings and movers: frustum, portal and occlusion tests and a level each, in batches
/// per (model, level).
fn instance_stage(
    objects: &Objects,
    movers: &[crate::scene::instance::Instance],
    techniques: &Techniques,
    params: &InstanceParams<'_>,
    stats: &mut VisibilityStats,
) -> instances::SelectedInstances {
    let start = Instant::now();
    let camera = params.camera;
    let frustum = techniques.frustum_cull.then(|| {
        Frustum::from_clip_from_world_rel(camera.clip_from_world_rel(), camera.position_m)
    });
    let params = InstanceParams {
        frustum: frustum.as_ref(),
        ..*params
    };
    let selected = select_instances(objects, movers, &params);
    let (batches, instance_stats) = (&selected.batches, selected.stats);
    stats.instance_select_ms = start.elapsed().as_secs_f64() * 1e3;
    stats.instances = instance_stats;
    stats.occlusion.instances_culled = instance_stats.occlusion_culled;
    stats.max_error_px = stats.max_error_px.max(instance_stats.max_error_px);
    stats.instance_draw_calls = batches.len() as u32;
    stats.instance_triangles = triangles::batch_triangles(objects, batches)
        + selected
            .deferred
            .iter()
            .map(|t| triangles::deferred_triangles(objects, t))
            .sum::<u64>();
    selected
}
