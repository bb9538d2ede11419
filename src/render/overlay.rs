//! The egui stats overlay: what the frame drew and cost, and switches for the techniques. Drawn by its
//! own pass into the same target as the scene (loaded, not cleared), so headless renders carry it too.
//!
//! The text is made by [`overlay_lines`], a pure function of the frame's numbers, so a test can check
//! exactly what egui is given.

use super::egui_painter::EguiPainter;
use super::gpu::Gpu;
use super::overlay_layer::{layer_key, layer_rect, OverlayLayer};
use super::overlay_widgets::{frame_graph, key_list, lod_legend, notices};
use super::terrain_pass::TerrainDebugView;
use super::timing::PassTimes;
use super::RenderOptions;
use crate::frame_budget::BudgetFrame;
use crate::frame_clock::{FrameRate, RATE_WINDOW};
use crate::settings::{AoQuality, AoSettings};
use crate::visibility::{Techniques, VisibilityStats};

/// Numbers one overlay frame shows.
#[derive(Clone, Debug, Default)]
pub struct OverlayInfo {
    pub scene_label: String,
    pub terrain_label: String,
    pub adapter: String,
    /// What the adapter lacks and what that turns off ([`Gpu::limitations`]).
    pub adapter_lacks: Vec<String>,
    /// What the scene asked for but could not place (`Scene::warnings`).
    pub scene_warnings: Vec<String>,
    pub techniques: String,
    pub tau_px: f32,
    /// Presented-frame rate and times (`None` for a single headless frame), and the recent
    /// intervals between presents for the graph, milliseconds.
    pub frame_rate: Option<FrameRate>,
    pub frame_history_ms: Vec<f32>,
    /// The viewer's state in words (mode, speed, recording, the last file saved), one per line.
    pub status: Vec<String>,
    /// Short notices of what just happened (a key's effect, a file saved), newest last; shown
    /// even when the panel is hidden.
    pub notices: Vec<String>,
    /// The viewer's keys and what they do, for the panel's key list (empty headless).
    pub keys: &'static [(&'static str, &'static str)],
    /// Resident and GPU memory, sampled now and then (`None`: not sampled).
    pub memory: Option<super::memory::MemoryUse>,
    /// The deepest quadtree level the terrain has (the LOD-levels legend runs 0 ..= this).
    pub terrain_depth: u32,
    pub draw_calls: u32,
    pub triangles: u64,
    pub full_detail_triangles: u64,
    pub visibility: VisibilityStats,
    /// GPU time per pass of the newest frame whose timestamps have arrived.
    pub pass_ms: PassTimes,
    /// The viewer's frame budget and what it chose, when it has one.
    pub budget: Option<BudgetFrame>,
    /// AO setting in use, e.g. "medium, 8 m" or "off".
    pub ao: String,
    /// Whether the adapter can draw the wireframe view.
    pub wireframe_supported: bool,
    /// Whether this frame kept the static layer (and Ds) from the last one, and the AO with it.
    pub static_layer_reused: bool,
    pub ao_reused: bool,
    /// What the frame-depth test found, when it ran this frame.
    pub frame_depth: Option<crate::visibility::frame_depth::FrameDepthStats>,
    /// What the object shadow cache redrew this frame (scenes with casters, shadows on).
    pub shadow_cache: Option<super::object_shadow::ShadowCacheStats>,
    /// A streamed terrain's GPU tiles.
    pub tile_atlas: Option<super::tile_atlas::AtlasStats>,
    /// The occlusion buffers and portal regions (`Visibility::debug_images`), when
    /// [`OverlayControls::show_buffers`] asks for them.
    pub debug_buffers: Vec<(String, image::RgbaImage)>,
}

/// The switches the overlay offers; the caller applies them to the next frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OverlayControls {
    pub techniques: Techniques,
    pub debug_view: TerrainDebugView,
    pub ao: AoSettings,
    pub shadows: bool,
    pub wireframe: bool,
    /// Show the occlusion buffers and portal regions in a window of their own.
    pub show_buffers: bool,
    /// The sun's azimuth and elevation, degrees (the time-of-day sliders); `None` leaves the
    /// scene's.
    pub sun_deg: Option<(f32, f32)>,
}

impl OverlayControls {
    /// The switches as `techniques` and `options` set them.
    pub fn new(techniques: Techniques, options: &RenderOptions) -> Self {
        Self {
            techniques,
            debug_view: options.debug_view,
            ao: options.ao,
            shadows: options.shadows,
            wireframe: options.wireframe,
            show_buffers: false,
            sun_deg: None,
        }
    }

    /// Writes the rendering switches into `options`.
    pub fn apply_to(&self, options: &mut RenderOptions) {
        options.debug_view = self.debug_view;
        options.ao = self.ao;
        options.shadows = self.shadows;
        options.wireframe = self.wireframe;
    }
}

/// The overlay's text lines, in order.
pub fn overlay_lines(info: &OverlayInfo) -> Vec<String> {
    let v = &info.visibility;
    let stage_ms: Vec<String> = v
        .stage_ms()
        .iter()
        .map(|(name, ms)| format!("{name} {ms:.2}"))
        .collect();
    // With a render scale below 1 the selection ran on a smaller image: its error in display
    // pixels is larger by 1/scale.
    let scale = info.budget.map_or(1.0, |b| b.choice.scale);
    let budget = info.budget.map(|b| {
        format!(
            "frame budget {:.0} fps ({:.1} ms): τ {} px (≤ {}), render scale {:.3} (≥ {:.3}){}",
            b.target_fps,
            1e3 / b.target_fps,
            b.choice.tau_px,
            b.bounds.tau_max_px,
            b.choice.scale,
            b.bounds.scale_min,
            b.full_detail
                .map(|f| format!(", {}", f.describe()))
                .unwrap_or_default()
        )
    });
    let lacks = (!info.adapter_lacks.is_empty())
        .then(|| format!("adapter lacks: {}", info.adapter_lacks.join("; ")));
    [
        info.scene_label.clone(),
        format!("terrain: {}", info.terrain_label),
        format!("adapter: {}", info.adapter),
    ]
    .into_iter()
    .chain(lacks)
    .chain(info.scene_warnings.iter().map(|w| format!("warning: {w}")))
    .chain(info.status.iter().cloned())
    .chain([format!(
        "technique: {} (τ = {} px)",
        info.techniques, info.tau_px
    )])
    .chain(budget)
    .chain([
        frame_rate_line(info.frame_rate, &info.pass_ms),
        format!(
            "{} draw calls, {} triangles of {} at full detail",
            info.draw_calls, info.triangles, info.full_detail_triangles
        ),
        format!(
            "culled: {} by frustum, {} by portals, {} by occlusion (eq. 7){}",
            v.culled_by_frustum(),
            v.culled_by_portals(),
            v.culled_by_occlusion(),
            info.frame_depth.map_or(String::new(), |f| format!(
                ", {} of {} trees, {} clusters and {} of {} terrain nodes by the frame's depth ({} trees and {} nodes first; read-back {:.1} ms, test {:.1} ms; final depth reduced over {:.0} %)",
                f.culled,
                f.tested,
                f.culled_clusters,
                f.nodes_culled,
                f.nodes_tested,
                f.first_pass,
                f.nodes_first_pass,
                f.readback_ms,
                f.test_ms,
                f.final_reduced_share * 100.0
            ))
        ),
        format!("largest screen-space error: {}", v.error_phrase(scale)),
    ])
    .chain(v.streaming.map(|s| s.describe()))
    .chain(info.tile_atlas.map(|a| a.describe()))
    .chain([
        format!("CPU ms: {}", stage_ms.join(", ")),
        format!(
            "shadow casters: {}{}; static layer (Ds) {}, AO {}",
            v.shadow_casters,
            info.shadow_cache.map_or(String::new(), shadow_cache_phrase),
            if info.static_layer_reused {
                "kept"
            } else {
                "redrawn"
            },
            if info.ao_reused { "kept" } else { "recomputed" }
        ),
        format!("stages: {}", v.stages.describe()),
        format!("AO: {}", info.ao),
        pass_times_line(&info.pass_ms),
    ])
    .chain(info.memory.map(|m| m.describe()))
    .collect()
}

/// "4.8 fps (5 frames presented in the last 1.04 s; window 1 s), last frame 210.0 ms: CPU 30.0 ms,
/// waiting for the surface 170.0 ms, GPU 180.0 ms", from the wall time between presents, or why
/// there is none.
pub fn frame_rate_line(rate: Option<FrameRate>, pass_ms: &PassTimes) -> String {
    let Some(r) = rate else {
        return "frame rate: n/a (fewer than two frames presented)".to_string();
    };
    let gpu = match (pass_ms.ran().next(), pass_ms.frame_wait_ms) {
        (Some(_), _) => format!("{:.1} ms", pass_ms.total_ms()),
        (None, Some(ms)) => format!("{ms:.1} ms (frame wait)"),
        (None, None) => "n/a".to_string(),
    };
    format!(
        "{:.1} fps ({} frame{} presented in the last {:.2} s; window {} s), last frame {:.1} ms: CPU {:.1} ms, waiting for the surface {:.1} ms, GPU {gpu}",
        r.fps,
        r.frames,
        if r.frames == 1 { "" } else { "s" },
        r.window_s,
        RATE_WINDOW.as_secs(),
        r.last_ms,
        r.cpu_ms,
        r.wait_ms,
    )
}

/// ", shadow map kept", ", shadow map: 1.6 % redrawn (89 casters)" or, for a new sun or scene,
/// ", shadow map redrawn whole (new sun or scene; 1000 casters)".
fn shadow_cache_phrase(c: super::object_shadow::ShadowCacheStats) -> String {
    if c.full {
        format!(
            ", shadow map redrawn whole (new sun or scene; {} casters)",
            c.casters
        )
    } else if c.texels == 0 {
        ", shadow map kept".to_string()
    } else {
        format!(
            ", shadow map: {:.1} % redrawn ({} casters)",
            100.0 * c.fraction,
            c.casters
        )
    }
}

/// "GPU ms: static depth 1.20, AO 3.40, … (total 9.10)", or why there are none.
pub fn pass_times_line(times: &PassTimes) -> String {
    let parts: Vec<String> = times
        .ran()
        .map(|(pass, ms)| format!("{} {ms:.2}", pass.name()))
        .collect();
    if let (true, Some(ms)) = (parts.is_empty(), times.frame_wait_ms) {
        format!("GPU ms: frame {ms:.2} ({})", times.source.describe())
    } else if parts.is_empty() {
        format!("GPU ms: n/a ({})", times.source.describe())
    } else {
        format!(
            "GPU ms: {} (total {:.2})",
            parts.join(", "),
            times.total_ms()
        )
    }
}

/// egui state and its wgpu renderer.
pub struct OverlayPass {
    pub ctx: egui::Context,
    painter: EguiPainter,
    pub visible: bool,
    /// The panel kept between frames where it does not change (the viewer's; a single headless
    /// frame draws egui straight into the target).
    layer: Option<OverlayLayer>,
    /// egui textures of the debug buffers shown, by name.
    buffer_textures: Vec<(String, egui::TextureHandle)>,
}

impl OverlayPass {
    /// An overlay that keeps its drawn panel between frames and redraws it only when its pixels
    /// would change (see `overlay_layer`).
    pub fn kept(gpu: &Gpu, color_format: wgpu::TextureFormat) -> Self {
        Self {
            layer: Some(OverlayLayer::new(gpu, color_format)),
            ..Self::new(gpu, color_format)
        }
    }

    /// Frames that reused the kept panel and that redrew it (0, 0 without one).
    pub fn layer_counts(&self) -> (u64, u64) {
        self.layer
            .as_ref()
            .map_or((0, 0), |l| (l.reused, l.redrawn))
    }

    pub fn new(gpu: &Gpu, color_format: wgpu::TextureFormat) -> Self {
        let ctx = egui::Context::default();
        // No drop shadows: on a CPU rasteriser a window's shadow, a feathered rectangle larger
        // than the window, was about a quarter of each panel redraw's ~40 ms (README, "Overlay").
        ctx.all_styles_mut(|style| {
            style.visuals.window_shadow = egui::epaint::Shadow::NONE;
            style.visuals.popup_shadow = egui::epaint::Shadow::NONE;
        });
        Self {
            ctx,
            painter: EguiPainter::new(gpu, color_format),
            visible: true,
            layer: None,
            buffer_textures: Vec::new(),
        }
    }

    /// Uploads this frame's debug buffers as egui textures (before the pass that shows them) and
    /// frees those no longer shown.
    fn update_buffer_textures(&mut self, info: &OverlayInfo) {
        let shown = self.visible && !info.debug_buffers.is_empty();
        let mut kept = Vec::new();
        for (name, img) in info.debug_buffers.iter().filter(|_| shown) {
            let colour = egui::ColorImage::from_rgba_unmultiplied(
                [img.width() as usize, img.height() as usize],
                img.as_raw(),
            );
            let options = egui::TextureOptions::NEAREST;
            let existing = self
                .buffer_textures
                .iter()
                .position(|(n, _)| n == name)
                .map(|i| self.buffer_textures.swap_remove(i).1);
            let handle = match existing {
                Some(mut h) => {
                    h.set(colour, options);
                    h
                }
                None => self.ctx.load_texture(name, colour, options),
            };
            kept.push((name.clone(), handle));
        }
        self.buffer_textures = kept; // dropping a handle frees its texture
    }

    /// Runs the UI once without drawing, keeping its texture uploads: egui lays new windows out on
    /// their first pass and shows them from the second, so a single headless frame needs this first.
    pub fn prime(
        &mut self,
        gpu: &Gpu,
        input: egui::RawInput,
        info: &OverlayInfo,
        controls: &mut OverlayControls,
    ) {
        let mut textures = self.run_ui(gpu, input, info, controls).textures_delta;
        textures.clear(); // applied by `run_ui`; egui checks that nothing is dropped unapplied
    }

    /// Lays the UI out for `input` and uploads the textures it set; returns egui's output.
    fn run_ui(
        &mut self,
        gpu: &Gpu,
        input: egui::RawInput,
        info: &OverlayInfo,
        controls: &mut OverlayControls,
    ) -> egui::FullOutput {
        self.update_buffer_textures(info);
        let visible = self.visible;
        let buffers = &self.buffer_textures;
        let output = self.ctx.run_pass(input, |ctx| {
            if visible {
                stats_window(ctx, info, controls);
                buffers_window(ctx, buffers);
            }
            notices(ctx, &info.notices);
        });
        for (id, deltas) in &output.textures_delta.set {
            for delta in deltas {
                self.painter.update_texture(gpu, *id, delta);
            }
        }
        output
    }

    /// Runs the UI for `input` and records its drawing into `target` (which already holds the frame).
    /// Returns the platform output (cursor, clipboard) for a window to apply.
    #[allow(clippy::too_many_arguments)]
    pub fn draw(
        &mut self,
        gpu: &Gpu,
        encoder: &mut wgpu::CommandEncoder,
        target: &wgpu::TextureView,
        size_px: (u32, u32),
        pixels_per_point: f32,
        input: egui::RawInput,
        info: &OverlayInfo,
        controls: &mut OverlayControls,
        timestamp_writes: Option<wgpu::RenderPassTimestampWrites<'_>>,
    ) -> egui::PlatformOutput {
        let output = self.run_ui(gpu, input, info, controls);
        let mut textures = output.textures_delta;
        let jobs = self.ctx.tessellate(output.shapes, output.pixels_per_point);
        let size = (size_px.0.max(1), size_px.1.max(1));
        let key = layer_key(&jobs, size, pixels_per_point);
        let kept = self
            .layer
            .as_ref()
            .is_some_and(|l| textures.set.is_empty() && l.holds(key, size));
        // The timestamps bracket whatever this frame records: the layer's redraw and its blend,
        // or egui's pass alone.
        let (begin, end) = match &timestamp_writes {
            Some(t) => (
                Some(wgpu::RenderPassTimestampWrites {
                    query_set: t.query_set,
                    beginning_of_pass_write_index: t.beginning_of_pass_write_index,
                    end_of_pass_write_index: None,
                }),
                Some(wgpu::RenderPassTimestampWrites {
                    query_set: t.query_set,
                    beginning_of_pass_write_index: None,
                    end_of_pass_write_index: t.end_of_pass_write_index,
                }),
            ),
            None => (None, None),
        };
        if kept {
            let layer = self.layer.as_mut().expect("kept implies a layer");
            layer.reused += 1;
            layer.blend_onto(encoder, target, timestamp_writes);
        } else {
            self.painter.prepare(gpu, &jobs, size, pixels_per_point);
            let rect = layer_rect(&jobs, size, pixels_per_point);
            let (view, load, writes) = match &mut self.layer {
                Some(layer) => (
                    layer.redraw_target(gpu, size, key, rect),
                    wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                    begin,
                ),
                None => (target, wgpu::LoadOp::Load, timestamp_writes),
            };
            {
                let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("OverlayPass::pass"),
                    color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                        view,
                        depth_slice: None,
                        resolve_target: None,
                        ops: wgpu::Operations {
                            load,
                            store: wgpu::StoreOp::Store,
                        },
                    })],
                    depth_stencil_attachment: None,
                    timestamp_writes: writes,
                    occlusion_query_set: None,
                    multiview_mask: None,
                });
                self.painter.paint(&mut pass);
            }
            if let Some(layer) = &self.layer {
                layer.blend_onto(encoder, target, end);
            }
        }
        for id in &textures.free {
            self.painter.free_texture(id);
        }
        textures.clear(); // applied above; egui checks that nothing is dropped unapplied
        output.platform_output
    }
}

/// Raw input for a headless frame of `size_px` (no events, fixed time so renders are repeatable).
pub fn headless_input(size_px: (u32, u32)) -> egui::RawInput {
    egui::RawInput {
        screen_rect: Some(egui::Rect::from_min_size(
            egui::Pos2::ZERO,
            egui::vec2(size_px.0 as f32, size_px.1 as f32),
        )),
        time: Some(0.0),
        ..Default::default()
    }
}

fn stats_window(ctx: &egui::Context, info: &OverlayInfo, controls: &mut OverlayControls) {
    egui::Window::new("heritage-lod")
        .default_pos(egui::pos2(8.0, 8.0))
        .resizable(false)
        // No fade-in: a headless frame has no time for it to finish.
        .fade_in(false)
        .show(ctx, |ui| {
            for line in overlay_lines(info) {
                ui.label(line);
            }
            if !info.frame_history_ms.is_empty() {
                frame_graph(ui, &info.frame_history_ms);
            }
            ui.separator();
            let t = &mut controls.techniques;
            ui.horizontal(|ui| {
                ui.checkbox(&mut t.lod, "LOD");
                ui.checkbox(&mut t.frustum_cull, "frustum");
                ui.checkbox(&mut t.portal, "portals");
                ui.checkbox(&mut t.occlusion, "occlusion");
                ui.add_enabled(
                    t.occlusion,
                    egui::Checkbox::new(&mut t.frame_depth, "trees hide trees"),
                );
            });
            ui.add(
                egui::Slider::new(&mut t.tau_px, 0.25..=16.0)
                    .logarithmic(true)
                    .text("τ px"),
            );
            if let Some((azimuth, elevation)) = &mut controls.sun_deg {
                // Each change re-lights the scene: the shadow map and the terrain's lit heights
                // are redrawn once (the stats line says so).
                ui.horizontal(|ui| {
                    ui.label("sun:");
                    ui.add(egui::Slider::new(azimuth, 0.0..=360.0).text("azimuth °"));
                    ui.add(egui::Slider::new(elevation, 2.0..=90.0).text("elevation °"));
                });
            }
            ui.horizontal(|ui| {
                ui.checkbox(&mut controls.shadows, "sun shadows");
                ui.label("AO:");
                for q in AoQuality::ALL {
                    ui.radio_value(&mut controls.ao.quality, q, q.name());
                }
            });
            ui.horizontal(|ui| {
                ui.label("view:");
                let view = &mut controls.debug_view;
                ui.radio_value(view, TerrainDebugView::Shaded, "shaded");
                ui.radio_value(view, TerrainDebugView::LodLevels, "LOD levels");
                ui.radio_value(view, TerrainDebugView::AmbientOcclusion, "AO only");
            });
            if controls.debug_view == TerrainDebugView::LodLevels {
                lod_legend(ui, info.terrain_depth);
            }
            ui.horizontal(|ui| {
                ui.add_enabled(
                    info.wireframe_supported,
                    egui::Checkbox::new(&mut controls.wireframe, "wireframe"),
                )
                .on_disabled_hover_text("this adapter has no line polygon mode");
                ui.checkbox(&mut controls.show_buffers, "occlusion buffers");
            });
            if info.keys.is_empty() {
                ui.label("F1 hides this panel");
            } else {
                egui::CollapsingHeader::new("keys (F1 hides this panel)")
                    .default_open(false)
                    .show(ui, |ui| key_list(ui, info.keys));
            }
        });
}

/// The occlusion buffers and portal regions, each scaled to a fixed width.
fn buffers_window(ctx: &egui::Context, buffers: &[(String, egui::TextureHandle)]) {
    if buffers.is_empty() {
        return;
    }
    egui::Window::new("occlusion buffers")
        .anchor(egui::Align2::RIGHT_TOP, egui::vec2(-8.0, 8.0))
        .resizable(false)
        .fade_in(false)
        .show(ctx, |ui| {
            // What each image is, so the view can be read without the README.
            ui.label("occlusion-static: buildings (D_static); -dynamic: movers (D_dynamic);");
            ui.label("-horizon: the terrain's horizon, beyond which it hides what lies behind.");
            ui.label("Grey: an occluder's depth, brighter nearer (log scale); black: none.");
            ui.label("portals: the screen regions seen through portals, one colour per cell.");
            for row in buffers.chunks(2) {
                ui.horizontal(|ui| {
                    for (name, texture) in row {
                        let [w, h] = texture.size();
                        let size = egui::vec2(200.0, 200.0 * h as f32 / w.max(1) as f32);
                        ui.vertical(|ui| {
                            ui.label(name.as_str());
                            ui.image((texture.id(), size));
                        });
                    }
                });
            }
        });
}
