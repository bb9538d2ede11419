//! `heritage-lod render`: one frame of a scene to PNG (optionally with the overlay and the occlusion
//! buffers), written atomically and never over a user's file unless asked.

use std::path::{Path, PathBuf};

use anyhow::{bail, Result};

use crate::camera::Camera;
use crate::frame_budget::BudgetChoice;
use crate::output_files::save_png_atomically;
use crate::render::gpu::Gpu;
use crate::render::headless::{FrameResult, Headless};
use crate::render::overlay::{headless_input, OverlayControls, OverlayInfo, OverlayPass};
use crate::render::upscale::at_render_scale;
use crate::render::{RenderOptions, RenderStats};
use crate::scene::{Scene, WorldSource};
use crate::settings::UpscaleFilter;
use crate::terrain::tiles::stream::StreamBudget;
use crate::view_settings::ViewSettings;
use crate::visibility::{DrawList, Techniques, Visibility, VisibilityStats};

/// What `render` draws and where it writes it.
#[derive(Clone, Debug)]
pub struct RenderConfig {
    pub world: WorldSource,
    /// Budgets a tile set streams under.
    pub stream: StreamBudget,
    pub view: ViewSettings,
    pub size: (u32, u32),
    pub out: PathBuf,
    /// Replace `out` (and the debug images beside it) if it exists.
    pub overwrite: bool,
    /// Scene time, seconds (poses the movers).
    pub time: f64,
    /// Take the camera from the scene's camera path at this time, seconds (also sets the time).
    pub path_time: Option<f64>,
    /// Take the camera from frame N of the camera path flown in `path_frames` even steps.
    pub path_frame: Option<u32>,
    pub path_frames: u32,
    /// Draw the stats overlay into the image.
    pub overlay: bool,
    /// Also write the occlusion buffers and portal regions as images beside `out`.
    pub debug_occlusion: bool,
    /// Draw at this fraction of `size` on each axis (0.1 to 1) and upscale.
    pub render_scale: f32,
}

/// `heritage-lod render`: one frame to a PNG.
pub fn run_render(config: &RenderConfig) -> Result<()> {
    crate::output_files::refuse_existing(&config.out, config.overwrite)?;
    let size = config.size;
    // The adapter first: a size it cannot draw is refused before the scene is loaded.
    let gpu = Gpu::headless()?;
    eprintln!("{}", gpu.adapter_lines());
    gpu.check_target_size(size)
        .map_err(|e| anyhow::anyhow!("--size {}x{}: {e}", size.0, size.1))?;
    let mut scene = config.world.load_with(&config.stream)?;
    for line in scene.load_report() {
        eprintln!("{line}");
    }
    config.view.apply_to_scene(&mut scene);
    eprintln!(
        "{}",
        crate::view_settings::fit_terrain_patches(&mut scene, config.view.patch_cells, &gpu)
    );
    let (camera, time) = frame_camera(config, &scene)?;
    let mut headless = Headless::for_scene(&gpu, &scene)?;
    let mut visibility = Visibility::default();
    let techniques = config.view.techniques;
    let (camera, scaled_techniques, options) = at_render_scale(
        &camera,
        &techniques,
        &config.view.render_options_for(&scene),
        BudgetChoice {
            tau_px: techniques.tau_px,
            scale: config.render_scale,
        },
    );
    let draw_list = visibility.build_for_scene(&scene, &camera, &scaled_techniques, time);
    options.check(&gpu)?;
    if let Some(w) = nothing_in_view(&scene, &camera, &draw_list) {
        eprintln!("warning: {w}");
        scene.warnings.push(w);
    }
    let frame = Frame {
        scene: &scene,
        camera: &camera,
        draw_list: &draw_list,
        options: &options,
    };
    let (image, result) = if config.overlay {
        let info = overlay_info(config, &gpu, &frame, &visibility);
        draw_with_overlay(
            &gpu,
            &mut headless,
            &frame,
            &info,
            techniques,
            config.debug_occlusion,
        )?
    } else {
        headless.render_image_with(
            &gpu,
            &scene.terrain,
            &camera,
            &draw_list,
            &options,
            &mut |_, _, _| false,
        )?
    };
    print_visibility_times(&draw_list.stats);
    eprintln!(
        "{} (AO {})",
        crate::render::overlay::pass_times_line(&result.pass_ms),
        options.ao.describe()
    );
    save_png_atomically(&image, &config.out)?;
    if config.debug_occlusion {
        write_debug_views(&visibility, &camera, &config.out, config.overwrite)?;
    }
    // Drawn smaller and upscaled only where the scaled viewport is smaller (0.999 rounds back).
    let upscaled = options
        .output_size
        .filter(|size| *size != camera.viewport_px)
        .map(|_| gpu.upscale_filter(options.upscale));
    print_summary(
        config,
        &gpu,
        &draw_list.stats,
        &result.stats,
        &scene.warnings,
        upscaled,
    );
    Ok(())
}

/// The camera (from the settings, or the scene's path at `path_time` or `path_frame`) and the
/// scene time of the frame.
fn frame_camera(config: &RenderConfig, scene: &Scene) -> Result<(Camera, f64)> {
    let size = config.size;
    let camera = config.view.camera(scene, size);
    let frame_time = match (config.path_frame, &scene.camera_path) {
        (Some(n), Some(path)) => {
            if n >= config.path_frames {
                bail!(
                    "--path-frame {n}: the path has {} frames (0 to {})",
                    config.path_frames,
                    config.path_frames.saturating_sub(1)
                );
            }
            Some(
                path.keys[0].t_s
                    + path.duration_s() * f64::from(n) / f64::from(config.path_frames.max(2) - 1),
            )
        }
        (Some(_), None) => bail!("--path-frame: the scene has no camera path"),
        (None, _) => None,
    };
    let Some(t) = config.path_time.or(frame_time) else {
        return Ok((camera, config.time));
    };
    let Some(path) = &scene.camera_path else {
        bail!("--path-time: the scene has no camera path");
    };
    let mut on_path = path.camera_at(t, size);
    on_path.fov_y_rad = camera.fov_y_rad;
    Ok((on_path, t))
}

/// One frame's inputs.
struct Frame<'a> {
    scene: &'a Scene,
    camera: &'a Camera,
    draw_list: &'a DrawList,
    options: &'a RenderOptions,
}

/// What the overlay shows for this frame.
fn overlay_info(
    config: &RenderConfig,
    gpu: &Gpu,
    frame: &Frame<'_>,
    visibility: &Visibility,
) -> OverlayInfo {
    let (scene, draw_list) = (frame.scene, frame.draw_list);
    let techniques = config.view.techniques;
    OverlayInfo {
        scene_label: scene.label.clone(),
        terrain_label: scene.terrain.label.clone(),
        adapter: gpu.describe(),
        adapter_lacks: gpu.limitations(),
        scene_warnings: scene.warnings.clone(),
        techniques: techniques.name(),
        tau_px: techniques.tau_px,
        full_detail_triangles: scene.full_detail_triangles(),
        triangles: draw_list.triangles(),
        draw_calls: draw_list.stats.instance_draw_calls
            + u32::from(draw_list.stats.terrain_nodes > 0),
        visibility: draw_list.stats,
        ao: frame.options.ao.describe(),
        wireframe_supported: gpu.supports_wireframe(),
        terrain_depth: scene.terrain.drawn_pyramid().leaf_depth(),
        // With --debug-occlusion the panel shows the buffers too, as the viewer's switch does.
        debug_buffers: if config.debug_occlusion {
            visibility.debug_images(frame.camera, (320, 180))
        } else {
            Vec::new()
        },
        ..OverlayInfo::default()
    }
}

/// The frame with the stats overlay drawn over it.
fn draw_with_overlay(
    gpu: &Gpu,
    headless: &mut Headless,
    frame: &Frame<'_>,
    info: &OverlayInfo,
    techniques: Techniques,
    show_buffers: bool,
) -> Result<(image::RgbaImage, FrameResult)> {
    let size = frame.camera.viewport_px;
    let size = frame.options.output_size.unwrap_or(size);
    let mut overlay = OverlayPass::new(
        gpu,
        gpu.overlay_format(crate::render::target::OFFSCREEN_FORMAT, false),
    );
    let mut controls = OverlayControls::new(techniques, frame.options);
    controls.show_buffers = show_buffers;
    overlay.prime(gpu, headless_input(size), info, &mut controls);
    Ok(headless.render_image_with(
        gpu,
        &frame.scene.terrain,
        frame.camera,
        frame.draw_list,
        frame.options,
        &mut |encoder, view, timestamps| {
            let _ = overlay.draw(
                gpu,
                encoder,
                view,
                size,
                1.0,
                headless_input(size),
                info,
                &mut controls,
                timestamps,
            );
            true
        },
    )?)
}

/// A warning when the camera sees none of the scene (only sky), saying how far away the terrain is.
fn nothing_in_view(scene: &Scene, camera: &Camera, list: &DrawList) -> Option<String> {
    if list.stats.terrain_nodes > 0 || list.stats.instances.visible > 0 {
        return None;
    }
    let map = &scene.terrain.heightmap;
    let (w, h) = map.data_size();
    let (lo, hi) = map.height_range_m();
    let centre = map.world_position(
        f64::from(w.saturating_sub(1)) / 2.0,
        f64::from(h.saturating_sub(1)) / 2.0,
        f64::from(lo + hi) / 2.0,
    );
    Some(format!(
        "nothing of the scene is in view from this camera (only sky): the terrain's centre is {:.1} km away",
        camera.position_m.distance(centre) / 1000.0
    ))
}

fn print_visibility_times(v: &VisibilityStats) {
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
}

fn print_summary(
    config: &RenderConfig,
    gpu: &Gpu,
    v: &VisibilityStats,
    stats: &RenderStats,
    warnings: &[String],
    upscaled: Option<UpscaleFilter>,
) {
    let warned = match warnings.len() {
        0 => String::new(),
        n => format!(", {n} scene warning(s) (printed above)"),
    };
    if let Some(s) = &v.streaming {
        println!("{}", s.describe());
    }
    if let Some(a) = &stats.tile_atlas {
        println!("{}", a.describe());
    }
    println!(
        "{}: {}x{}{}, techniques {}, stages {}, {} terrain nodes, {} instances, {} portal/occlusion-culled, {} triangles, {} draw call(s), max error {}, adapter {}{warned}",
        config.out.display(),
        config.size.0,
        config.size.1,
        upscaled.map_or(String::new(), |filter| format!(
            " (drawn at render scale {}, upscaled {})",
            config.render_scale,
            filter.name()
        )),
        config.view.techniques.name(),
        v.stages.describe(),
        v.terrain_nodes,
        v.instances.visible,
        v.occlusion.terrain_culled
            + v.occlusion.instances_culled
            + v.portal_terrain_culled
            + v.instances.portal_culled,
        stats.triangles,
        stats.draw_calls,
        v.error_phrase(config.render_scale),
        gpu.describe()
    );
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
