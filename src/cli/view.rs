//! The view options (`view` and `render`) and the `view` command.

use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::Args;

use super::budget::BudgetArgs;
use super::stream::StreamArgs;
use super::values::{checked_seconds, parse_camera_pose, positive_metres, techniques};
use super::world::WorldArgs;
use crate::render::terrain_pass::TerrainDebugView;
use crate::render::LeftOut;
use crate::settings::{AoQuality, UpscaleFilter};
use crate::terrain::select::DEFAULT_TAU_PX;
use crate::view_settings::ViewSettings;

/// Shared view options.
#[derive(Debug, Args, Clone)]
pub struct ViewOptions {
    /// The sun: azimuth (degrees clockwise from north) and elevation (degrees above the horizon),
    /// `AZ,EL`, in place of the scene's `sun_direction`.
    #[arg(long, value_parser = super::values::sun, allow_hyphen_values = true)]
    pub sun: Option<glam::Vec3>,
    /// Camera: x,y,z (metres), yaw, pitch (degrees; yaw 0 looks north, 90 east). Default: frame the
    /// whole terrain.
    #[arg(long, allow_hyphen_values = true)]
    pub camera: Option<String>,
    /// Draw every visible node at full resolution (same as leaving `lod` out of --techniques).
    #[arg(long)]
    pub no_lod: bool,
    /// Optimisations: `none`, or `lod`, `frustum`, `occlusion` joined by `+` (`occlusion` includes
    /// frustum culling).
    #[arg(long, default_value = "lod+occlusion")]
    pub techniques: String,
    /// Screen-space error budget, pixels.
    #[arg(long, default_value_t = DEFAULT_TAU_PX, allow_hyphen_values = true)]
    pub tau: f32,
    /// Cells per side of the terrain's patches: `auto` (8 on a CPU rasteriser such as lavapipe,
    /// which pays per triangle; 32 on a GPU) or a power of two from 4 to 256. A tile set keeps the
    /// patches it was written with.
    #[arg(long, default_value = "auto", value_parser = super::values::patch_cells)]
    pub patch_cells: crate::settings::PatchCells,
    /// Fraction of τ over which tree levels cross-fade (0: switch at once; 1: the whole budget).
    /// Each fading tree is drawn twice: a wider band is smoother and dearer (see the README).
    #[arg(long, default_value_t = crate::visibility::instances::FADE_BAND, allow_hyphen_values = true)]
    pub fade_band: f32,
    /// Vertical field of view, degrees.
    #[arg(long, default_value_t = crate::camera::DEFAULT_FOV_Y_DEG, allow_hyphen_values = true)]
    pub fov: f32,
    /// Colour the terrain by LOD level.
    #[arg(long, conflicts_with = "debug_ao")]
    pub debug_lod: bool,
    /// Show the AO visibility alone, as grey.
    #[arg(long)]
    pub debug_ao: bool,
    /// Ambient occlusion (see the README for their costs). Default: the scene's `[shading] ao`,
    /// else medium.
    #[arg(long, value_enum)]
    pub ao: Option<AoQuality>,
    /// AO radius, metres: occluders farther than this from a point do not shade it. Default: the
    /// scene's `[shading] ao_radius_m`, else 8.
    #[arg(long, value_parser = positive_metres, allow_hyphen_values = true)]
    pub ao_radius: Option<f32>,
    /// Let the AO noise pattern change every frame (default: fixed, so frames are repeatable).
    #[arg(long)]
    pub ao_animated_noise: bool,
    /// Indoors, leave the AO to screen space alone: no sky light baked through the doors and
    /// windows (rooms then look as if they had no ceiling).
    #[arg(long)]
    pub no_sky_light: bool,
    /// No terrain shadows from the sun.
    #[arg(long)]
    pub no_shadows: bool,
    /// Terrain shadows from the sun even where the scene's `[shading] shadows` turns them off.
    #[arg(long, conflicts_with = "no_shadows")]
    pub shadows: bool,
    /// Draw triangle edges only (needs an adapter with line polygon mode; AO is off in this view).
    #[arg(long)]
    pub wireframe: bool,
    /// Draw every tree and building in one pass, without the depth pre-pass that lights each pixel
    /// once (same image; for measuring what the pre-pass saves).
    #[arg(long)]
    pub no_depth_prepass: bool,
    /// Leave these kinds of draw out of the view, to price them (comma-separated: buildings,
    /// movers, near-trees, far-trees, impostors). For measurement only: the image is incomplete.
    #[arg(long, value_parser = LeftOut::parse, default_value = "")]
    pub leave_out: LeftOut,
    /// How a frame drawn below the window's size (the frame budget's render scale, or
    /// `render --render-scale`) is drawn onto it: `auto` takes bilinear on a CPU rasteriser (about
    /// half the cost of Catmull-Rom there, for a FLIP 0.0012–0.0019 worse against full
    /// resolution; see the README's "Frame budget") and Catmull-Rom on a GPU.
    #[arg(long, value_enum, default_value_t = UpscaleFilter::Auto)]
    pub upscale: UpscaleFilter,
}

impl ViewOptions {
    /// The options, parsed and checked.
    pub fn settings(&self) -> Result<ViewSettings> {
        if !(self.fov > 0.0 && self.fov < 180.0) {
            bail!("--fov {} must be between 0 and 180 degrees", self.fov);
        }
        let mut techniques = techniques(&self.techniques, self.tau, self.fade_band)?;
        if self.no_lod {
            techniques.lod = false;
        }
        Ok(ViewSettings {
            camera: self.camera.as_deref().map(parse_camera_pose).transpose()?,
            techniques,
            fov_deg: self.fov,
            debug_view: if self.debug_lod {
                TerrainDebugView::LodLevels
            } else if self.debug_ao {
                TerrainDebugView::AmbientOcclusion
            } else {
                TerrainDebugView::Shaded
            },
            ao: self.ao,
            ao_radius_m: self.ao_radius,
            ao_animated_noise: self.ao_animated_noise,
            sky_light: !self.no_sky_light,
            shadows: match (self.shadows, self.no_shadows) {
                (true, _) => Some(true),
                (_, true) => Some(false),
                _ => None,
            },
            wireframe: self.wireframe,
            depth_prepass: !self.no_depth_prepass,
            left_out: self.leave_out,
            upscale: self.upscale,
            sun: self.sun,
            patch_cells: self.patch_cells,
        })
    }
}

#[derive(Debug, Args)]
pub struct ViewArgs {
    #[command(flatten)]
    pub world: WorldArgs,
    #[command(flatten)]
    pub view: ViewOptions,
    #[command(flatten)]
    pub stream: StreamArgs,
    #[command(flatten)]
    pub budget: BudgetArgs,
    /// Close the window after this many seconds (scripted runs and tests).
    #[arg(long, allow_hyphen_values = true)]
    pub exit_after: Option<f64>,
    /// Fly this camera path file (as recorded with R, or a scene's `paths/*.toml`).
    #[arg(long)]
    pub path: Option<PathBuf>,
    /// With --exit-after: save the last frame (with the overlay) to this PNG.
    #[arg(long, requires = "exit_after")]
    pub screenshot: Option<PathBuf>,
    /// Replace the --screenshot file if it exists.
    #[arg(long)]
    pub overwrite: bool,
    /// Present frames as fast as they come instead of waiting for the display's refresh.
    #[arg(long)]
    pub no_vsync: bool,
    /// Start with the stats overlay hidden (F1 shows it).
    #[arg(long)]
    pub no_overlay: bool,
    /// With --exit-after: resize the window (640x360, 333x187), lose the GPU device (as a driver
    /// reset would), resize to 1x1, minimise and restore at 800x450 during the run, to test the
    /// window path.
    #[arg(long, requires = "exit_after")]
    pub exercise_window: bool,
    /// Frame budget: each frame chooses τ (up to --budget-max-tau) and then a render scale (down
    /// to --budget-min-scale of each axis, upscaled) to hold this many frames per second; 0 turns
    /// it off (τ stays as given, full resolution).
    #[arg(long, default_value_t = crate::app::DEFAULT_TARGET_FPS, allow_hyphen_values = true)]
    pub target_fps: f64,
    /// Folder for F12's screenshots and R's recorded paths (made when the first is saved).
    /// Default: the pictures folder's `heritage-lod`, else `~/.local/share/heritage-lod/captures`,
    /// else `./captures`.
    #[arg(long)]
    pub captures: Option<PathBuf>,
    /// Add this much CPU time to every frame, milliseconds (to see how the viewer, its frame rate
    /// and its budget behave on a slower machine).
    #[arg(long, value_parser = clap::value_parser!(u64).range(0..=60_000))]
    pub frame_delay_ms: Option<u64>,
    /// Keep the exposure fixed at ×1, as `render` draws, instead of adapting it to the view over
    /// about a second as an eye does (X toggles it in the window).
    #[arg(long)]
    pub fixed_exposure: bool,
}

/// `heritage-lod view`: every value checked, then the scene loaded and the window opened.
pub(super) fn run_view(args: &ViewArgs) -> Result<()> {
    if !(args.target_fps.is_finite() && args.target_fps >= 0.0) {
        bail!(
            "--target-fps {} must be a number of frames per second ≥ 0 (0 turns the budget off)",
            args.target_fps
        );
    }
    let budget_limits = args.budget.limits(args.target_fps > 0.0)?;
    let exit_after = args
        .exit_after
        .map(|t| checked_seconds("--exit-after", t))
        .transpose()?;
    if let Some(out) = &args.screenshot {
        if out.exists() && !args.overwrite {
            bail!(
                "{}: already exists; pass --overwrite to replace it",
                out.display()
            );
        }
    }
    let settings = args.view.settings()?;
    let mut scene = args.world.source()?.load_with(&args.stream.budget()?)?;
    for line in scene.load_report() {
        eprintln!("{line}");
    }
    settings.apply_to_scene(&mut scene);
    let camera = settings.camera(&scene, (1280, 720));
    let options = settings.render_options_for(&scene);
    let path = match &args.path {
        Some(p) => {
            let path = crate::scene::camera_path::CameraPath::load(p, &scene.terrain.heightmap)?;
            if let Some(w) = crate::scene::camera_path_warning(&p.display().to_string(), &path) {
                eprintln!("warning: {w}");
                scene.warnings.push(w);
            }
            Some(path)
        }
        None => None,
    };
    let config = crate::app::ViewerConfig {
        exit_after: exit_after.map(std::time::Duration::from_secs_f64),
        path,
        screenshot_at_exit: args.screenshot.clone(),
        vsync: !args.no_vsync,
        overlay: !args.no_overlay,
        exercise_window: args.exercise_window,
        target_fps: args.target_fps,
        budget_limits,
        patch_cells: settings.patch_cells,
        captures: std::path::absolute(
            args.captures
                .clone()
                .unwrap_or_else(crate::output_files::default_captures_dir),
        )?,
        frame_delay: args.frame_delay_ms.map(std::time::Duration::from_millis),
        eye_adaptation: !args.fixed_exposure,
    };
    crate::app::run_viewer(scene, camera, settings.techniques, options, config)
}
