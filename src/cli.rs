//! Command-line interface: argument types, parsing helpers and the `tree` command (`render` is in
//! [`crate::render_command`]). `main` parses and dispatches.

pub use crate::render_command::{run_render, RenderArgs};

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use glam::{DVec2, DVec3};

use crate::camera::Camera;
use crate::render::terrain_pass::TerrainDebugView;
use crate::render::RenderOptions;
use crate::scene::{load_scene, sidecar, Scene, TerrainConfig};
use crate::terrain::heightmap::{HeightSource, RawFormat};
use crate::terrain::select::DEFAULT_TAU_PX;
use crate::terrain::Terrain;
use crate::visibility::Techniques;

#[derive(Debug, Parser)]
#[command(
    name = "heritage-lod",
    version,
    about = "Real-time LOD + occlusion renderer for heritage landscapes",
    args_conflicts_with_subcommands = true
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    /// With no command: the viewer's arguments.
    #[command(flatten)]
    pub view: ViewArgs,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Open the interactive viewer (the default).
    View(ViewArgs),
    /// Render one frame headless to a PNG.
    Render(RenderArgs),
    /// The paper's comparisons: each scene's path under each technique configuration and size,
    /// into a results folder (JSON, CSV, report beside the paper's tables, plots).
    Bench(crate::bench::BenchArgs),
    /// Image error against run time: τ and impostor settings against a full-detail reference.
    Sweep(crate::bench::sweep::SweepArgs),
    /// AO error against a ray-marched reference, per quality setting, with its GPU time.
    AoError(crate::bench::ao_error::AoErrorArgs),
    /// Report what a scene or a `.glb` model contains (triangles, LOD chains, load times, parts).
    Inspect(crate::inspect::InspectArgs),
    /// Grow a procedural tree and write it as a `.glb`.
    Tree(TreeArgs),
}

/// Which world to load: a scene file, or a bare heightmap.
#[derive(Debug, Args, Clone, Default)]
pub struct WorldArgs {
    /// Scene file, or a bundled scene by name (`temple`, `forest`, ...); default: `shennongjia`.
    pub scene: Option<PathBuf>,
    /// Load a heightmap directly (PNG, TIFF, or raw with --raw-format/--raw-size). A `FILE.json`
    /// sidecar beside it may give vertical_scale/scale_m, vertical_offset_m/offset_m and spacing_m.
    #[arg(long, conflicts_with = "scene")]
    pub heightmap: Option<PathBuf>,
    /// Metres per raw height unit.
    #[arg(long)]
    pub vertical_scale: Option<f64>,
    /// Metres added to every height.
    #[arg(long, allow_hyphen_values = true)]
    pub vertical_offset: Option<f64>,
    /// Horizontal sample spacing in metres: `X` or `X,Z`.
    #[arg(long)]
    pub spacing: Option<String>,
    /// Raw sample format: f32 or u16 (little-endian).
    #[arg(long)]
    pub raw_format: Option<String>,
    /// Raw size: WIDTHxHEIGHT.
    #[arg(long)]
    pub raw_size: Option<String>,
}

/// Shared view options.
#[derive(Debug, Args, Clone)]
pub struct ViewOptions {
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
    #[arg(long, default_value_t = DEFAULT_TAU_PX)]
    pub tau: f32,
    /// Fraction of τ over which tree levels cross-fade (0: switch at once; 1: the whole budget).
    /// Each fading tree is drawn twice: a wider band is smoother and dearer (see the README).
    #[arg(long, default_value_t = crate::visibility::instances::FADE_BAND)]
    pub fade_band: f32,
    /// Vertical field of view, degrees.
    #[arg(long, default_value_t = crate::camera::DEFAULT_FOV_Y_DEG)]
    pub fov: f32,
    /// Colour the terrain by LOD level.
    #[arg(long, conflicts_with = "debug_ao")]
    pub debug_lod: bool,
    /// Show the AO visibility alone, as grey.
    #[arg(long)]
    pub debug_ao: bool,
    /// Ambient occlusion: `off`, `low`, `medium`, `high` or `ultra` (see the README for their costs).
    /// Default: the scene's `[shading] ao`, else medium.
    #[arg(long, value_parser = parse_ao_quality)]
    pub ao: Option<AoChoice>,
    /// AO radius, metres: occluders farther than this from a point do not shade it. Default: the
    /// scene's `[shading] ao_radius_m`, else 8.
    #[arg(long, value_parser = parse_positive_metres)]
    pub ao_radius: Option<f32>,
    /// Let the AO noise pattern change every frame (default: fixed, so frames are repeatable).
    #[arg(long)]
    pub ao_animated_noise: bool,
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
}

impl ViewOptions {
    /// Render options: the scene's sun and `[shading]`, then whatever the command line names.
    pub fn render_options_for(&self, scene: &Scene) -> RenderOptions {
        let mut options = scene_render_options(scene, self.ao, self.ao_radius);
        options.debug_view = if self.debug_lod {
            TerrainDebugView::LodLevels
        } else if self.debug_ao {
            TerrainDebugView::AmbientOcclusion
        } else {
            TerrainDebugView::Shaded
        };
        options.wireframe = self.wireframe;
        options.depth_prepass = !self.no_depth_prepass;
        options.ao.deterministic = !self.ao_animated_noise;
        if self.no_shadows {
            options.shadows = false;
        }
        if self.shadows {
            options.shadows = true;
        }
        options
    }
}

#[derive(Debug, Args)]
pub struct ViewArgs {
    #[command(flatten)]
    pub world: WorldArgs,
    #[command(flatten)]
    pub view: ViewOptions,
    /// Close the window after this many seconds (scripted runs and tests).
    #[arg(long)]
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
    /// Frame budget: each frame chooses τ (up to 16 px) and then a render scale (down to 0.5 of
    /// each axis, upscaled) to hold this many frames per second; 0 turns it off (τ stays as given,
    /// full resolution).
    #[arg(long, default_value_t = crate::app::DEFAULT_TARGET_FPS)]
    pub target_fps: f64,
}

#[derive(Debug, Args)]
pub struct TreeArgs {
    /// broadleaf or conifer.
    #[arg(long, default_value = "broadleaf")]
    pub kind: String,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Triangle count to aim for (met within 2).
    #[arg(long, default_value_t = crate::mesh::tree_gen::PAPER_TREE_TRIANGLES)]
    pub triangles: u32,
    /// Height, metres.
    #[arg(long, default_value_t = 14.0)]
    pub height: f32,
    /// Output `.glb`.
    #[arg(long, default_value = "tree.glb")]
    pub out: PathBuf,
    /// Replace the output file if it exists.
    #[arg(long)]
    pub overwrite: bool,
}

/// `heritage-lod tree`: a procedural tree to `.glb`.
pub fn run_tree(args: &TreeArgs) -> Result<()> {
    use crate::mesh::tree_gen::{generate_tree, TreeKind, TreeParams};
    if args.out.exists() && !args.overwrite {
        bail!(
            "{}: already exists; pass --overwrite to replace it",
            args.out.display()
        );
    }
    let kind = match args.kind.as_str() {
        "broadleaf" => TreeKind::Broadleaf,
        "conifer" => TreeKind::Conifer,
        other => bail!("--kind {other:?}: use broadleaf or conifer"),
    };
    if !(args.height.is_finite() && args.height > 0.0) {
        bail!(
            "--height {} must be a positive number of metres",
            args.height
        );
    }
    let tree = generate_tree(&TreeParams {
        kind,
        seed: args.seed,
        target_triangles: args.triangles,
        height_m: args.height,
    });
    crate::mesh::glb_write::write_glb(&tree, &args.out)
        .with_context(|| format!("{}: cannot write", args.out.display()))?;
    println!(
        "{}: {:?} tree, {} triangles, {} vertices",
        args.out.display(),
        kind,
        tree.triangle_count(),
        tree.vertices.len()
    );
    Ok(())
}

pub use crate::arg_values::{checked_fade_band, parse_size};
use crate::shading_settings::parse_positive_metres;
pub use crate::shading_settings::{parse_ao_quality, scene_render_options, AoChoice};

/// Parses `x,y,z,yaw,pitch` into a camera for the given viewport.
pub fn parse_camera(text: &str, viewport_px: (u32, u32)) -> Result<Camera> {
    let values: Vec<f64> = text
        .split(',')
        .map(|v| v.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("camera {text:?} is not x,y,z,yaw,pitch numbers"))?;
    let [x, y, z, yaw, pitch] = values[..] else {
        bail!(
            "camera {text:?} needs 5 values x,y,z,yaw,pitch, got {}",
            values.len()
        );
    };
    if values.iter().any(|v| !v.is_finite()) {
        bail!("camera {text:?} has a non-finite value");
    }
    Ok(Camera::new(
        DVec3::new(x, y, z),
        yaw as f32,
        pitch as f32,
        viewport_px,
    ))
}

/// A camera south of the terrain, high enough to see all of it, looking north and down.
pub fn framing_camera(terrain: &Terrain, viewport_px: (u32, u32)) -> Camera {
    let hm = &terrain.heightmap;
    let extent = hm.data_extent_m();
    let (lo, hi) = hm.height_range_m();
    let size = extent.x.max(extent.y).max(1.0);
    let centre =
        hm.origin_m() + DVec3::new(extent.x * 0.5, f64::from(lo + hi) * 0.5, extent.y * 0.5);
    let eye = centre + DVec3::new(0.0, f64::from(hi - lo) * 0.5 + 0.45 * size, 0.95 * size);
    let to_centre = centre - eye;
    let pitch = (to_centre.y / DVec2::new(to_centre.x, to_centre.z).length()).atan();
    Camera::new(eye, 0.0, pitch.to_degrees() as f32, viewport_px)
}

impl WorldArgs {
    /// Loads the scene, the heightmap, or the bundled default.
    pub fn load(&self) -> Result<Scene> {
        if let Some(path) = &self.heightmap {
            let config = self.heightmap_config(path)?;
            let terrain = config.load()?;
            return Ok(Scene::terrain_only(terrain));
        }
        let path = self.scene.as_deref().map_or_else(
            crate::scene::default_scene_path,
            crate::scene::resolve_scene_path,
        );
        Ok(load_scene(&path)?)
    }

    fn heightmap_config(&self, path: &Path) -> Result<TerrainConfig> {
        let mut spec = sidecar::spec_for(path)?;
        if let Some(s) = self.vertical_scale {
            spec.vertical_scale = s;
        }
        if let Some(o) = self.vertical_offset {
            spec.vertical_offset_m = o;
        }
        if let Some(text) = &self.spacing {
            let parts: Vec<f64> = text
                .split(',')
                .map(|v| v.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .with_context(|| format!("--spacing {text:?} is not X or X,Z metres"))?;
            spec.spacing_m = match parts[..] {
                [s] => DVec2::splat(s),
                [x, z] => DVec2::new(x, z),
                _ => bail!("--spacing {text:?} is not X or X,Z metres"),
            };
        }
        let source = match (&self.raw_format, &self.raw_size) {
            (Some(format), Some(size)) => {
                let format = match format.as_str() {
                    "f32" => RawFormat::F32,
                    "u16" => RawFormat::U16,
                    other => bail!("--raw-format {other:?}: use f32 or u16"),
                };
                let (width, height) = parse_size(size)?;
                HeightSource::Raw {
                    path: path.to_path_buf(),
                    format,
                    width,
                    height,
                }
            }
            (None, None) => HeightSource::Image(path.to_path_buf()),
            _ => bail!("--raw-format and --raw-size must be given together"),
        };
        Ok(TerrainConfig {
            source,
            spec,
            label: format!("heightmap {}", path.display()),
        })
    }
}

impl ViewOptions {
    pub fn techniques(&self) -> Result<Techniques> {
        let mut t = Techniques::parse(&self.techniques, self.tau)
            .map_err(|e| anyhow::anyhow!("--techniques {:?}: {e}", self.techniques))?;
        if self.no_lod {
            t.lod = false;
        }
        t.fade_band = checked_fade_band(self.fade_band)?;
        Ok(t)
    }

    /// The camera from `--camera`, else the scene's start camera, else a framing view.
    pub fn camera(&self, scene: &Scene, viewport_px: (u32, u32)) -> Result<Camera> {
        if !(self.fov > 0.0 && self.fov < 180.0) {
            bail!("--fov {} must be between 0 and 180 degrees", self.fov);
        }
        if self.tau.is_nan() || self.tau < 0.0 {
            bail!("--tau {} must be a number ≥ 0", self.tau);
        }
        let mut camera = match (&self.camera, &scene.start_camera) {
            (Some(text), _) => parse_camera(text, viewport_px)?,
            (None, Some(c)) => Camera::new(c.position_m, c.yaw_deg, c.pitch_deg, viewport_px),
            (None, None) => framing_camera(&scene.terrain, viewport_px),
        };
        camera.fov_y_rad = self.fov.to_radians();
        Ok(camera)
    }
}
