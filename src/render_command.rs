//! `heritage-lod render`: one frame of a scene to PNG (optionally with the overlay and the occlusion
//! buffers), written atomically and never over a user's file unless asked.

use std::path::{Path, PathBuf};

use anyhow::{bail, Result};
use clap::Args;

use crate::camera::Camera;
use crate::cli::{parse_size, ViewOptions, WorldArgs};
use crate::frame_budget::BudgetChoice;
use crate::output_files::save_png_atomically;
use crate::render::gpu::Gpu;
use crate::render::headless::Headless;
use crate::render::overlay::{headless_input, OverlayControls, OverlayInfo, OverlayPass};
use crate::render::upscale::at_render_scale;
use crate::visibility::Visibility;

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
    /// Draw at this fraction of --size on each axis (0.1 to 1) and upscale (Catmull-Rom), with τ
    /// kept in output pixels: what the viewer's frame budget does.
    #[arg(long, default_value_t = 1.0)]
    pub render_scale: f32,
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
    if !(0.1..=1.0).contains(&args.render_scale) {
        bail!(
            "--render-scale {} must be between 0.1 and 1 (a fraction of --size)",
            args.render_scale
        );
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
    eprintln!("{}", gpu.adapter_lines());
    gpu.check_target_size(size)
        .map_err(|e| anyhow::anyhow!("--size {}: {e}", args.size))?;
    if !time.is_finite() {
        bail!("--time {time} must be a finite number of seconds");
    }
    let mut headless = Headless::for_scene(&gpu, &scene)?;
    let mut visibility = Visibility::default();
    let techniques = args.view.techniques()?;
    let (camera, scaled_techniques, options) = at_render_scale(
        &camera,
        &techniques,
        &args.view.render_options_for(&scene),
        BudgetChoice {
            tau_px: techniques.tau_px,
            scale: args.render_scale,
        },
    );
    let draw_list = visibility.build_for_scene(&scene, &camera, &scaled_techniques, time);
    let mut overlay = args.overlay.then(|| {
        OverlayPass::new(
            &gpu,
            gpu.overlay_format(crate::render::target::OFFSCREEN_FORMAT, false),
        )
    });
    let info = OverlayInfo {
        scene_label: scene.label.clone(),
        terrain_label: scene.terrain.label.clone(),
        adapter: gpu.describe(),
        adapter_lacks: gpu.limitations(),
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
        &options,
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
        draw_list.stats.max_error_px / args.render_scale,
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
