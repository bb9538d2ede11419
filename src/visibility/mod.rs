//! Visibility: decides what is drawn this frame and hands the renderer a [`DrawList`]. CPU only.

pub mod frustum;

use std::time::Instant;

use crate::camera::Camera;
use crate::terrain::select::{select, SelectParams, Selection};
use crate::terrain::Terrain;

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
    /// Largest screen-space error accepted, pixels.
    pub max_error_px: f32,
}

/// Everything the renderer draws this frame.
#[derive(Clone, Debug, Default)]
pub struct DrawList {
    pub terrain: Selection,
    pub stats: VisibilityStats,
}

/// Runs the enabled visibility stages for one camera.
pub fn build_draw_list(terrain: &Terrain, camera: &Camera, techniques: &Techniques) -> DrawList {
    let start = Instant::now();
    let params = SelectParams {
        tau_px: techniques.tau_px,
        lod: techniques.lod,
        frustum_cull: techniques.frustum_cull,
    };
    let selection = select(&terrain.pyramid, &terrain.heightmap, camera, &params);
    let patch = u64::from(terrain.pyramid.patch_cells());
    let stats = VisibilityStats {
        terrain_select_ms: start.elapsed().as_secs_f64() * 1e3,
        terrain_nodes: selection.nodes.len() as u32,
        terrain_frustum_culled: selection.frustum_culled,
        terrain_triangles: selection.nodes.len() as u64 * patch * patch * 2,
        max_error_px: selection.max_error_px,
    };
    DrawList {
        terrain: selection,
        stats,
    }
}
