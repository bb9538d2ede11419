//! What a frame is asked to draw (light, debug views, AO, shadows, render scale) and what it
//! reports back, and the options an adapter cannot honour.

use super::gpu::Gpu;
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

/// A kind of instanced draw, as `--leave-out` names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DrawKind {
    /// Static models without leaf cards (buildings, walls, props).
    Buildings,
    /// Models that move (walkers, carts, birds).
    Movers,
    /// Levels 0 and 1 of models with leaf cards (trees near the camera).
    NearTrees,
    /// Their levels 2 and coarser (billboard clouds by default).
    FarTrees,
    /// Impostor cards.
    Impostors,
}

impl DrawKind {
    pub const ALL: [DrawKind; 5] = [
        DrawKind::Buildings,
        DrawKind::Movers,
        DrawKind::NearTrees,
        DrawKind::FarTrees,
        DrawKind::Impostors,
    ];

    pub fn name(self) -> &'static str {
        match self {
            DrawKind::Buildings => "buildings",
            DrawKind::Movers => "movers",
            DrawKind::NearTrees => "near-trees",
            DrawKind::FarTrees => "far-trees",
            DrawKind::Impostors => "impostors",
        }
    }

    fn bit(self) -> u8 {
        1 << self as u8
    }
}

/// Kinds of instanced draw a frame leaves out of its view (not of the shadow map), to measure what
/// they cost: the draws compete for the same cores, so leaving one out is the way to price it on a
/// CPU rasteriser. The image is then incomplete, and the frame-depth test, which trusts what the
/// first pass drew, culls less behind what is missing.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct LeftOut(u8);

impl LeftOut {
    pub const NONE: LeftOut = LeftOut(0);

    /// A comma-separated list of [`DrawKind::name`]s; an unknown name is an error listing them.
    pub fn parse(list: &str) -> Result<Self, String> {
        let mut left_out = LeftOut::NONE;
        for word in list.split(',').map(str::trim).filter(|w| !w.is_empty()) {
            let Some(kind) = DrawKind::ALL.into_iter().find(|k| k.name() == word) else {
                let names: Vec<_> = DrawKind::ALL.iter().map(|k| k.name()).collect();
                return Err(format!(
                    "no draw kind `{word}` (kinds: {})",
                    names.join(", ")
                ));
            };
            left_out.0 |= kind.bit();
        }
        Ok(left_out)
    }

    pub fn contains(self, kind: DrawKind) -> bool {
        self.0 & kind.bit() != 0
    }

    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The kinds' names, comma-separated (`parse` reads it back).
    pub fn describe(self) -> String {
        let names: Vec<_> = DrawKind::ALL
            .into_iter()
            .filter(|&k| self.contains(k))
            .map(DrawKind::name)
            .collect();
        names.join(",")
    }
}

/// What the GPU was asked to draw this frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RenderStats {
    pub draw_calls: u32,
    /// Triangles of the draws left out (`RenderOptions::left_out`), not counted in `triangles`.
    pub left_out_triangles: u64,
    /// Instances drawn with the depth pre-pass (alpha-tested cards that shade each pixel once).
    pub prepassed_instances: u32,
    pub triangles: u64,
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

#[cfg(test)]
mod tests {
    use super::{DrawKind, LeftOut};

    #[test]
    fn a_leave_out_list_reads_back_and_an_unknown_kind_names_the_kinds() {
        let left_out = LeftOut::parse("far-trees, impostors").unwrap();
        assert!(left_out.contains(DrawKind::FarTrees) && left_out.contains(DrawKind::Impostors));
        assert!(!left_out.contains(DrawKind::NearTrees) && !left_out.contains(DrawKind::Buildings));
        assert_eq!(LeftOut::parse(&left_out.describe()).unwrap(), left_out);
        assert!(LeftOut::parse("").unwrap().is_empty());
        let err = LeftOut::parse("trees").unwrap_err();
        assert!(
            err.contains("`trees`") && err.contains("near-trees, far-trees"),
            "{err}"
        );
    }
}
