//! Command-line interface: argument types and the `render` command. `main` parses and dispatches.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use glam::{DVec2, DVec3};

use crate::camera::Camera;
use crate::render::gpu::Gpu;
use crate::render::headless::Headless;
use crate::render::overlay::{headless_input, OverlayControls, OverlayInfo, OverlayPass};
use crate::render::terrain_pass::TerrainDebugView;
use crate::render::RenderOptions;
use crate::scene::{load_scene, sidecar, Scene, TerrainConfig};
use crate::terrain::heightmap::{HeightSource, RawFormat};
use crate::terrain::select::DEFAULT_TAU_PX;
use crate::terrain::Terrain;
use crate::visibility::{Techniques, Visibility};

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
    /// Scene file (default: the bundled real DEM scene).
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
    /// With --exit-after: resize the window (640x360, 333x187, 1x1), minimise it and restore it at
    /// 800x450 during the run, to test the window path.
    #[arg(long, requires = "exit_after")]
    pub exercise_window: bool,
}

#[derive(Debug, Args)]
pub struct RenderArgs {
    #[command(flatten)]
    pub world: WorldArgs,
    #[command(flatten)]
    pub view: ViewOptions,
    /// Image size: WIDTHxHEIGHT.
    #[arg(long, default_value = "1280x720")]
    pub size: String,
    /// Output PNG.
    #[arg(long, default_value = "frame.png")]
    pub out: PathBuf,
    /// Replace the output file if it exists.
    #[arg(long)]
    pub overwrite: bool,
    /// Scene time, seconds (poses the movers).
    #[arg(long, default_value_t = 0.0)]
    pub time: f64,
    /// Take the camera from the scene's camera path at this time, seconds (also sets --time).
    #[arg(long, conflicts_with = "camera")]
    pub path_time: Option<f64>,
    /// Take the camera from frame N of the camera path flown in --path-frames even steps, as the
    /// benchmark does (so any configuration can be compared on a benchmark frame).
    #[arg(long, conflicts_with_all = ["camera", "path_time"])]
    pub path_frame: Option<u32>,
    /// Frames the path is divided into for --path-frame (the benchmark's --frames).
    #[arg(long, default_value_t = 60)]
    pub path_frames: u32,
    /// Draw the stats overlay into the image, as the viewer shows it.
    #[arg(long)]
    pub overlay: bool,
    /// Also write the occlusion buffers (OUT.occlusion-static/dynamic/horizon/combined.png) and the
    /// portal regions (OUT.portals.png) as images.
    #[arg(long)]
    pub debug_occlusion: bool,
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

use crate::shading_settings::parse_positive_metres;
/// Parses `WIDTHxHEIGHT`.
pub use crate::shading_settings::{parse_ao_quality, scene_render_options, AoChoice};

pub fn parse_size(text: &str) -> Result<(u32, u32)> {
    let (w, h) = text
        .split_once(['x', 'X'])
        .with_context(|| format!("size {text:?} is not WIDTHxHEIGHT"))?;
    let w: u32 = w
        .trim()
        .parse()
        .with_context(|| format!("width in {text:?}"))?;
    let h: u32 = h
        .trim()
        .parse()
        .with_context(|| format!("height in {text:?}"))?;
    Ok((w, h))
}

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
        let path = self
            .scene
            .clone()
            .unwrap_or_else(crate::scene::default_scene_path);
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

/// `heritage-lod render`: one frame to a PNG.
pub fn run_render(args: &RenderArgs) -> Result<()> {
    if args.out.exists() && !args.overwrite {
        bail!(
            "{}: already exists; pass --overwrite to replace it",
            args.out.display()
        );
    }
    let size = parse_size(&args.size)?;
    if size.0 == 0 || size.1 == 0 {
        bail!("--size {}: width and height must be at least 1", args.size);
    }
    let scene = args.world.load()?;
    let mut camera = args.view.camera(&scene, size)?;
    let mut time = args.time;
    let frame_time = match (args.path_frame, &scene.camera_path) {
        (Some(n), Some(path)) => {
            if n >= args.path_frames {
                bail!(
                    "--path-frame {n}: the path has {} frames (0 to {})",
                    args.path_frames,
                    args.path_frames.saturating_sub(1)
                );
            }
            Some(
                path.keys[0].t_s
                    + path.duration_s() * f64::from(n) / f64::from(args.path_frames.max(2) - 1),
            )
        }
        (Some(_), None) => bail!("--path-frame: the scene has no camera path"),
        (None, _) => None,
    };
    if let Some(t) = args.path_time.or(frame_time) {
        let Some(path) = &scene.camera_path else {
            bail!("--path-time: the scene has no camera path");
        };
        if !t.is_finite() {
            bail!("--path-time {t} must be a finite number of seconds");
        }
        let fov = camera.fov_y_rad;
        camera = path.camera_at(t, size);
        camera.fov_y_rad = fov;
        time = t;
    }
    let gpu = Gpu::headless()?;
    eprintln!("adapter: {}", gpu.describe());
    if !time.is_finite() {
        bail!("--time {time} must be a finite number of seconds");
    }
    let mut headless = Headless::for_scene(&gpu, &scene)?;
    let mut visibility = Visibility::default();
    let draw_list = visibility.build_for_scene(&scene, &camera, &args.view.techniques()?, time);
    let techniques = args.view.techniques()?;
    let mut overlay = args.overlay.then(|| {
        OverlayPass::new(
            &gpu,
            crate::render::target::OFFSCREEN_FORMAT.remove_srgb_suffix(),
        )
    });
    let info = OverlayInfo {
        scene_label: scene.label.clone(),
        terrain_label: scene.terrain.label.clone(),
        adapter: gpu.describe(),
        techniques: techniques.name(),
        tau_px: techniques.tau_px,
        full_detail_triangles: scene.full_detail_triangles(),
        triangles: draw_list.triangles(),
        draw_calls: draw_list.stats.instance_draw_calls
            + u32::from(draw_list.stats.terrain_nodes > 0),
        visibility: draw_list.stats,
        ao: args.view.render_options_for(&scene).ao.describe(),
        wireframe_supported: gpu.supports_wireframe(),
        // With --debug-occlusion the panel shows the buffers too, as the viewer's switch does.
        debug_buffers: if args.debug_occlusion {
            visibility.debug_images(&camera, (320, 180))
        } else {
            Vec::new()
        },
        ..OverlayInfo::default()
    };
    let options = args.view.render_options_for(&scene);
    options.check(&gpu)?;
    let mut controls = OverlayControls::new(techniques, &options);
    controls.show_buffers = args.debug_occlusion;
    if let Some(o) = overlay.as_mut() {
        o.prime(&gpu, headless_input(size), &info, &mut controls);
    }
    let (image, frame) = headless.render_image_with(
        &gpu,
        &scene.terrain,
        &camera,
        &draw_list,
        &args.view.render_options_for(&scene),
        &mut |encoder, view, timestamps| {
            if let Some(o) = overlay.as_mut() {
                let _ = o.draw(
                    &gpu,
                    encoder,
                    view,
                    size,
                    1.0,
                    headless_input(size),
                    &info,
                    &mut controls,
                    timestamps,
                );
                true
            } else {
                false
            }
        },
    )?;
    let v = &draw_list.stats;
    eprintln!(
        "visibility: {:.2} ms (selection {:.2}, portals {:.2}, occluders {:.2} (horizon {:.2}, {} triangles), occlusion tests {:.2}, instances {:.2})",
        v.total_ms,
        v.terrain_select_ms,
        v.portal_ms,
        v.occlusion.raster_ms,
        v.occlusion.horizon_ms,
        v.occlusion.occluder_triangles,
        v.occlusion.test_ms,
        v.instance_select_ms
    );
    eprintln!(
        "{} (AO {})",
        crate::render::overlay::pass_times_line(&frame.pass_ms),
        options.ao.describe()
    );
    let stats = frame.stats;
    save_png_atomically(&image, &args.out)?;
    if args.debug_occlusion {
        write_debug_views(&visibility, &camera, &args.out, args.overwrite)?;
    }
    println!(
        "{}: {}x{}, techniques {}, stages {}, {} terrain nodes, {} instances, {} portal/occlusion-culled, {} triangles, {} draw call(s), max error {:.3} px, adapter {}",
        args.out.display(),
        size.0,
        size.1,
        args.view.techniques()?.name(),
        draw_list.stats.stages.describe(),
        draw_list.stats.terrain_nodes,
        draw_list.stats.instances.visible,
        draw_list.stats.occlusion.terrain_culled
            + draw_list.stats.occlusion.instances_culled
            + draw_list.stats.portal_terrain_culled
            + draw_list.stats.instances.portal_culled,
        stats.triangles,
        stats.draw_calls,
        draw_list.stats.max_error_px,
        gpu.describe()
    );
    Ok(())
}

/// The occlusion buffers and portal regions of the frame, beside `out`.
fn write_debug_views(
    visibility: &Visibility,
    camera: &Camera,
    out: &Path,
    overwrite: bool,
) -> Result<()> {
    let stem = out.with_extension("");
    let images = visibility.debug_images(camera, camera.viewport_px);
    if images.is_empty() {
        eprintln!("--debug-occlusion: no occlusion or portal stage ran (see --techniques)");
    }
    for (name, img) in images {
        let path = PathBuf::from(format!("{}.{name}.png", stem.display()));
        if path.exists() && !overwrite {
            bail!(
                "{}: already exists; pass --overwrite to replace it",
                path.display()
            );
        }
        save_png_atomically(&img, &path)?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}

/// Writes a PNG through a temporary file, so a failure leaves no partial output.
pub fn save_png_atomically(image: &image::RgbaImage, out: &Path) -> Result<()> {
    let tmp = out.with_extension("png.partial");
    image
        .save_with_format(&tmp, image::ImageFormat::Png)
        .with_context(|| format!("{}: cannot write PNG", tmp.display()))?;
    std::fs::rename(&tmp, out).with_context(|| format!("{}: cannot write", out.display()))?;
    Ok(())
}
