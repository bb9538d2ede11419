//! `bench`, `sweep` and `ao-error` arguments.

use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::Args;

use super::budget::BudgetArgs;
use super::values::{image_size, image_sizes, number_list, positive_list, techniques};
use super::world::WorldArgs;
use crate::bench::ao_error::AoErrorConfig;
use crate::bench::sweep::SweepConfig;
use crate::bench::BenchConfig;
use crate::render::LeftOut;
use crate::settings::{AoQuality, DEFAULT_AO_RADIUS_M};

#[derive(Debug, Args)]
pub struct BenchArgs {
    #[command(flatten)]
    pub world: WorldArgs,
    /// Bench these bundled scenes (comma-separated names, or `all` for all seven). Default: all seven,
    /// unless a scene file, heightmap or --path is given.
    #[arg(long, conflicts_with_all = ["scene", "heightmap"])]
    pub scenes: Option<String>,
    /// Measured frames per configuration (fewer when --max-seconds runs out first).
    #[arg(long, default_value_t = 30, value_parser = super::values::frame_count)]
    pub frames: u32,
    /// Warm-up frames per configuration (not measured; they stop early after a quarter of
    /// --max-seconds, keeping at least one).
    #[arg(long, default_value_t = 2)]
    pub warmup: u32,
    /// Stop measuring a configuration after this many seconds (the frames measured are reported;
    /// it bounds `none` on tens of millions of triangles), once it has --min-frames.
    #[arg(long, default_value_t = 8.0, allow_hyphen_values = true)]
    pub max_seconds: f64,
    /// Frames every configuration measures however long they take (fewer only when the path has
    /// fewer): a ratio over one view is one view's, not the flight's.
    #[arg(long, default_value_t = 3, value_parser = super::values::frame_count)]
    pub min_frames: u32,
    /// Viewports, comma-separated WIDTHxHEIGHT: each scene and configuration runs at each.
    #[arg(long, alias = "size", default_value = "1280x720,1920x1080")]
    pub sizes: String,
    /// Error budget of the LOD configuration, pixels.
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
    pub tau: f32,
    /// Cells per side of the terrain's patches: `auto` (8 on a CPU rasteriser, 32 on a GPU) or a
    /// power of two from 4 to 256 (see `view --help`).
    #[arg(long, default_value = "auto", value_parser = super::values::patch_cells)]
    pub patch_cells: crate::settings::PatchCells,
    /// Fraction of τ over which tree levels cross-fade (see `view --help`).
    #[arg(long, default_value_t = crate::visibility::instances::FADE_BAND, allow_hyphen_values = true)]
    pub fade_band: f32,
    /// Configurations to compare, comma-separated (each `none` or techniques joined by `+`). The
    /// paper's four: none,lod,occlusion,lod+occlusion.
    #[arg(long, default_value = "none,lod,occlusion,lod+occlusion")]
    pub techniques: String,
    /// Bilinearly up-sample the terrain to SIDE² first (adds no detail; labelled as such).
    #[arg(long, value_parser = super::values::upsample_side)]
    pub upsample: Option<u32>,
    /// Ambient occlusion. Default: the scene's `[shading] ao`, else medium.
    #[arg(long, value_enum)]
    pub ao: Option<AoQuality>,
    /// No sun shadows (terrain and objects), whatever the scene says, to price them.
    #[arg(long)]
    pub no_shadows: bool,
    /// Draw every tree in one pass, without the leaf cards' depth pre-pass, to price it.
    #[arg(long)]
    pub no_depth_prepass: bool,
    /// Leave these kinds of draw out of every frame, to price them (comma-separated: buildings,
    /// movers, near-trees, far-trees, impostors). For measurement only: the images are incomplete.
    #[arg(long, value_parser = LeftOut::parse, default_value = "")]
    pub leave_out: LeftOut,
    /// Write results.json, results.csv, report.md and the plots into a new folder under this one
    /// (never an existing folder).
    #[arg(long, default_value = "bench-results")]
    pub out: PathBuf,
    /// A smoke test of the whole pipeline: the movers scene, 640x360, 4 frames after 1 warm-up, the
    /// paper's four configurations (overrides --scenes, --sizes, --frames, --warmup).
    #[arg(long)]
    pub quick: bool,
    /// Compare two earlier runs (result folders or their results.json) instead of running: the ratio
    /// B / A of each metric, per scene, configuration and size both have.
    #[arg(long, num_args = 2, value_names = ["A", "B"])]
    pub compare: Option<Vec<PathBuf>>,
    /// Fly this camera path (as the viewer records with R) instead of the scene's own.
    #[arg(long, conflicts_with = "scenes")]
    pub path: Option<PathBuf>,
    /// Instead of the comparison: fly each scene under a frame budget of this many frames per
    /// second (the viewer's controller, lod+occlusion at --tau) and report the τ, render scale and
    /// screen-space error it needed to hold it.
    #[arg(long, allow_hyphen_values = true)]
    pub target_fps: Option<f64>,
    #[command(flatten)]
    pub budget: BudgetArgs,
}

impl BenchArgs {
    pub fn config(&self) -> Result<BenchConfig> {
        if let Some(fps) = self.target_fps {
            if !(fps.is_finite() && fps > 0.0) {
                bail!("--target-fps {fps} must be a positive number of frames per second");
            }
        }
        if !(self.max_seconds.is_finite() && self.max_seconds > 0.0) {
            bail!(
                "--max-seconds {} must be a positive number of seconds",
                self.max_seconds
            );
        }
        Ok(BenchConfig {
            world: self.world.source()?,
            scenes: self.scenes.clone(),
            frames: self.frames,
            warmup: self.warmup,
            max_seconds: self.max_seconds,
            min_frames: self.min_frames,
            sizes: image_sizes("--sizes", &self.sizes)?,
            tau: self.tau,
            fade_band: self.fade_band,
            techniques: self
                .techniques
                .split(',')
                .map(|name| techniques(name.trim(), self.tau, self.fade_band))
                .collect::<Result<_>>()?,
            upsample: self.upsample,
            ao: self.ao,
            no_shadows: self.no_shadows,
            no_depth_prepass: self.no_depth_prepass,
            left_out: self.leave_out,
            out: self.out.clone(),
            quick: self.quick,
            compare: self
                .compare
                .as_ref()
                .map(|pair| [pair[0].clone(), pair[1].clone()]),
            path: self.path.clone(),
            target_fps: self.target_fps,
            budget_limits: self.budget.limits(self.target_fps.is_some())?,
            patch_cells: self.patch_cells,
        })
    }
}

#[derive(Debug, Args)]
pub struct SweepArgs {
    /// Bundled scenes, comma-separated, or `all`.
    #[arg(long, default_value = "all")]
    pub scenes: String,
    /// Error budgets to sweep, pixels.
    #[arg(long, default_value = "0.25,0.5,1,2,4,8,16")]
    pub taus: String,
    /// Tree impostor thresholds to sweep at the default τ, projected pixels (0: no impostors).
    /// Scenes whose trees have impostors off keep them off.
    #[arg(long, default_value = "0,48")]
    pub impostors: String,
    /// The metric's noise floor: the full-detail reference rendered again with the camera turned
    /// so that the image's centre moves by these many pixels, and compared with itself (`none`:
    /// not measured). Any shortcut's FLIP
    /// is read against what a sub-pixel turn of the full-detail picture already costs.
    #[arg(long, default_value = "0.25,1")]
    pub reference_turns: String,
    /// Path frames per scene.
    #[arg(long, default_value_t = 4, value_parser = super::values::frame_count)]
    pub frames: u32,
    /// Viewport: WIDTHxHEIGHT.
    #[arg(long, default_value = "1280x720", value_parser = image_size)]
    pub size: (u32, u32),
    /// Write sweep.json, sweep.csv, sweep.md and the plots into a new folder under this one.
    #[arg(long, default_value = "sweep-results")]
    pub out: PathBuf,
    /// Cells per side of the terrain's patches: `auto` (8 on a CPU rasteriser, 32 on a GPU) or a
    /// power of two from 2 to 256 (see `view --help`).
    #[arg(long, default_value = "auto", value_parser = super::values::patch_cells)]
    pub patch_cells: crate::settings::PatchCells,
}

impl SweepArgs {
    pub fn config(&self) -> Result<SweepConfig> {
        let taus = positive_list("--taus", &self.taus, "an error budget")?;
        Ok(SweepConfig {
            scenes: self.scenes.clone(),
            taus,
            impostors: number_list("--impostors", &self.impostors)?,
            reference_turns_px: reference_turns(&self.reference_turns)?,
            frames: self.frames,
            size: self.size,
            out: self.out.clone(),
            patch_cells: self.patch_cells,
        })
    }
}

/// `--reference-turns`: pixels above 0, or `none`.
fn reference_turns(list: &str) -> Result<Vec<f32>> {
    if list.trim() == "none" {
        return Ok(Vec::new());
    }
    positive_list(
        "--reference-turns",
        list,
        "a turn (or the whole list `none`)",
    )
}

#[derive(Debug, Args)]
pub struct AoErrorArgs {
    #[command(flatten)]
    pub world: WorldArgs,
    /// Viewport: WIDTHxHEIGHT.
    #[arg(long, default_value = "1280x720", value_parser = image_size)]
    pub size: (u32, u32),
    /// AO radius, metres.
    #[arg(long, default_value_t = DEFAULT_AO_RADIUS_M, value_parser = super::values::positive_metres)]
    pub radius: f32,
    /// Reference rays per pixel.
    #[arg(long, default_value_t = 1024)]
    pub rays: u32,
    /// Compare every STRIDE-th pixel in x and y.
    #[arg(long, default_value_t = 24)]
    pub stride: u32,
    /// Frames timed per setting.
    #[arg(long, default_value_t = 8)]
    pub frames: u32,
    /// Views along the scene's path, evenly spaced with both ends (3: start, middle, end).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(2..=64))]
    pub views: u32,
    /// Keep only the views whose eye is inside a building's cell (a room, a courtyard).
    #[arg(long)]
    pub inside: bool,
}

impl AoErrorArgs {
    pub fn config(&self) -> Result<AoErrorConfig> {
        if self.rays == 0 || self.stride == 0 || self.frames == 0 {
            bail!("--rays, --stride and --frames must each be at least 1");
        }
        Ok(AoErrorConfig {
            world: self.world.source()?,
            size: self.size,
            radius: self.radius,
            rays: self.rays,
            stride: self.stride,
            frames: self.frames,
            views: self.views,
            inside_only: self.inside,
        })
    }
}
