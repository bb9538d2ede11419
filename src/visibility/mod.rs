//! Visibility: decides what is drawn this frame and hands the renderer a [`DrawList`]. CPU only.

pub mod frustum;
pub mod instances;

use std::time::Instant;

use crate::camera::Camera;
use crate::scene::{Objects, Scene};
use crate::terrain::select::{select, SelectParams, Selection};
use crate::terrain::Terrain;
use frustum::Frustum;
use instances::{select_instances, BatchLevel, InstanceBatch, InstanceParams, InstanceStats};

/// Which optimisations are on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Techniques {
    pub lod: bool,
    pub frustum_cull: bool,
    /// Error budget, pixels.
    pub tau_px: f32,
}

impl Default for Techniques {
    fn default() -> Self {
        let p = SelectParams::default();
        Self {
            lod: p.lod,
            frustum_cull: p.frustum_cull,
            tau_px: p.tau_px,
        }
    }
}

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
}

/// The visibility stages that ran (a scene pays only for what it has).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stages {
    pub terrain: bool,
    pub trees: bool,
    pub buildings: bool,
    pub movers: bool,
}

impl Stages {
    /// e.g. "terrain+trees+movers".
    pub fn describe(&self) -> String {
        let names = [
            (self.terrain, "terrain"),
            (self.trees, "trees"),
            (self.buildings, "buildings"),
            (self.movers, "movers"),
        ];
        let on: Vec<&str> = names.iter().filter(|(b, _)| *b).map(|(_, n)| *n).collect();
        on.join("+")
    }
}

/// Everything the renderer draws this frame.
#[derive(Clone, Debug, Default)]
pub struct DrawList {
    pub terrain: Selection,
    /// One entry per (model, level) with visible instances.
    pub batches: Vec<InstanceBatch>,
    pub stats: VisibilityStats,
}

impl DrawList {
    /// Triangles this list draws: terrain nodes plus every batch.
    pub fn triangles(&self) -> u64 {
        self.stats.terrain_triangles + self.stats.instance_triangles
    }
}

/// Runs the enabled visibility stages for a bare terrain.
pub fn build_draw_list(terrain: &Terrain, camera: &Camera, techniques: &Techniques) -> DrawList {
    draw_list_for(terrain, &Objects::default(), camera, techniques, 0.0)
}

/// Runs the enabled visibility stages for a scene at time `t_s` (which poses the movers).
pub fn build_scene_draw_list(
    scene: &Scene,
    camera: &Camera,
    techniques: &Techniques,
    t_s: f64,
) -> DrawList {
    draw_list_for(&scene.terrain, &scene.objects, camera, techniques, t_s)
}

fn draw_list_for(
    terrain: &Terrain,
    objects: &Objects,
    camera: &Camera,
    techniques: &Techniques,
    t_s: f64,
) -> DrawList {
    let start = Instant::now();
    let params = SelectParams {
        tau_px: techniques.tau_px,
        lod: techniques.lod,
        frustum_cull: techniques.frustum_cull,
    };
    let selection = select(&terrain.pyramid, &terrain.heightmap, camera, &params);
    let patch = u64::from(terrain.pyramid.patch_cells());
    let mut stats = VisibilityStats {
        terrain_select_ms: start.elapsed().as_secs_f64() * 1e3,
        terrain_nodes: selection.nodes.len() as u32,
        terrain_frustum_culled: selection.frustum_culled,
        terrain_triangles: selection.nodes.len() as u64 * patch * patch * 2,
        max_error_px: selection.max_error_px,
        stages: Stages {
            terrain: true,
            trees: !objects.trees.is_empty(),
            buildings: !objects.buildings.is_empty(),
            movers: !objects.movers.is_empty(),
        },
        ..VisibilityStats::default()
    };
    let mut batches = Vec::new();
    if !objects.models.is_empty() {
        let start = Instant::now();
        let movers = objects.mover_instances(t_s, &terrain.heightmap);
        let frustum = techniques.frustum_cull.then(|| {
            Frustum::from_clip_from_world_rel(camera.clip_from_world_rel(), camera.position_m)
        });
        let params = InstanceParams {
            camera,
            frustum: frustum.as_ref(),
            lod: techniques.lod,
            tau_px: techniques.tau_px,
        };
        let (found, instance_stats) = select_instances(objects, &movers, &params);
        batches = found;
        stats.instance_select_ms = start.elapsed().as_secs_f64() * 1e3;
        stats.instances = instance_stats;
        stats.max_error_px = stats.max_error_px.max(instance_stats.max_error_px);
        stats.instance_draw_calls = batches.len() as u32;
        stats.instance_triangles = batches
            .iter()
            .map(|b| {
                let model = &objects.models[b.model as usize];
                let per_instance = match b.level {
                    BatchLevel::Mesh(l) => model.chain.levels[l as usize].mesh.triangle_count(),
                    BatchLevel::Impostor => IMPOSTOR_TRIANGLES,
                };
                per_instance * b.instances.len() as u64
            })
            .sum();
    }
    DrawList {
        terrain: selection,
        batches,
        stats,
    }
}

/// An impostor is one camera-facing quad.
pub const IMPOSTOR_TRIANGLES: u64 = 2;
