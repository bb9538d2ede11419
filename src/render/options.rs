//! What a frame is asked to draw (light, debug views, AO, shadows, render scale) and what it
//! reports back, and the options an adapter cannot honour.

use super::gpu::Gpu;
use super::impostor_capture::ImpostorError;
use super::left_out::LeftOut;
use super::terrain_pass::{TerrainDebugView, TextureTooLarge};
use crate::settings::{AoSettings, Lighting, UpscaleFilter};

/// Per-frame render options.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderOptions {
    pub lighting: Lighting,
    pub debug_view: TerrainDebugView,
    pub ao: AoSettings,
    /// Terrain shadows from the sun (on terrain, trees, buildings and movers).
    pub shadows: bool,
    /// Draw triangle edges only (where the adapter can: [`Gpu::supports_wireframe`]); AO is off in
    /// this view, since lines leave no surfaces to occlude.
    pub wireframe: bool,
    /// Overrides the clear colour (tests use a colour the shading never produces).
    pub clear_color: Option<[f64; 4]>,
    /// Close seams between nodes of different levels. Always on, except in the test that proves the
    /// crack test can see cracks.
    pub stitch_seams: bool,
    /// Let trees and buildings with few triangles per pixel take the depth pre-pass (see
    /// `mesh_pipelines`): the same image, each pixel lit once.
    pub depth_prepass: bool,
    /// The target's size when it is larger than the camera's viewport (the viewer's frame budget
    /// chose a render scale below 1): the frame is drawn at the viewport and upscaled onto the
    /// target. `None`: the target is the viewport's size.
    pub output_size: Option<(u32, u32)>,
    /// The filter of that upscale.
    pub upscale: UpscaleFilter,
    /// The eye's adaptation, multiplying the final colour after lighting (the viewer's; `render`,
    /// `bench` and `sweep` keep 1: a fixed exposure, the scene's `Lighting::exposure`).
    pub eye_exposure: f32,
    /// Meter the frame's luminance for the eye's adaptation ([`super::Renderer::poll_exposure`]).
    pub meter_exposure: bool,
    /// Kinds of instanced draw left out of the view, to price them (`--leave-out`).
    pub left_out: LeftOut,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            lighting: Lighting::default(),
            debug_view: TerrainDebugView::Shaded,
            ao: AoSettings::default(),
            shadows: true,
            wireframe: false,
            clear_color: None,
            stitch_seams: true,
            depth_prepass: true,
            output_size: None,
            upscale: UpscaleFilter::Auto,
            eye_exposure: 1.0,
            meter_exposure: false,
            left_out: LeftOut::NONE,
        }
    }
}

/// What the GPU was asked to draw this frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RenderStats {
    pub draw_calls: u32,
    /// Instances drawn with the depth pre-pass (alpha-tested cards that shade each pixel once).
    pub prepassed_instances: u32,
    pub triangles: u64,
    /// Triangles of the draws left out (`RenderOptions::left_out`), not counted in `triangles`.
    pub left_out_triangles: u64,
    /// Whether the static layer (with Ds) was kept from the previous frame (camera and static world
    /// unchanged).
    pub static_layer_reused: bool,
    /// Whether the AO (and its blur) was reused from the previous frame.
    pub ao_reused: bool,
    /// What the frame-depth test found, when it ran (the static layer redrawn with trees deferred
    /// to it).
    pub frame_depth: Option<crate::visibility::frame_depth::FrameDepthStats>,
    /// What the object shadow cache redrew (scenes with casters, shadows on).
    pub shadow_cache: Option<super::object_shadow::ShadowCacheStats>,
    /// A streamed terrain's GPU tiles.
    pub tile_atlas: Option<super::tile_atlas::AtlasStats>,
}

/// Could not set up rendering for this terrain.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error(transparent)]
    TextureTooLarge(#[from] TextureTooLarge),
    #[error(
        "the wireframe view needs line polygon mode, which the adapter {adapter} does not offer"
    )]
    WireframeUnsupported { adapter: String },
    #[error(transparent)]
    Impostor(#[from] ImpostorError),
}

impl RenderOptions {
    /// Refuses options the adapter cannot honour (rather than quietly drawing something else).
    pub fn check(&self, gpu: &Gpu) -> Result<(), RenderError> {
        if self.wireframe && !gpu.supports_wireframe() {
            return Err(RenderError::WireframeUnsupported {
                adapter: gpu.describe(),
            });
        }
        Ok(())
    }
}
