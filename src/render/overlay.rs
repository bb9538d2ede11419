//! The egui stats overlay: what the frame drew and cost, and switches for the techniques. Drawn by its
//! own pass into the same target as the scene (loaded, not cleared), so headless renders carry it too.
//!
//! The text is made by [`overlay_lines`], a pure function of the frame's numbers, so a test can check
//! exactly what egui is given.

use super::ao_pass::{AoQuality, AoSettings};
use super::gpu::Gpu;
use super::terrain_pass::TerrainDebugView;
use super::timing::PassTimes;
use crate::visibility::{Techniques, VisibilityStats};

/// Numbers one overlay frame shows.
#[derive(Clone, Debug, Default)]
pub struct OverlayInfo {
    pub scene_label: String,
    pub terrain_label: String,
    pub adapter: String,
    pub techniques: String,
    pub tau_px: f32,
    /// Frame time, milliseconds (smoothed by the caller), and its recent history for the graph.
    pub frame_ms: f64,
    pub frame_history_ms: Vec<f32>,
    pub draw_calls: u32,
    pub triangles: u64,
    pub full_detail_triangles: u64,
    pub visibility: VisibilityStats,
    /// GPU time per pass of the last finished frame.
    pub pass_ms: PassTimes,
    /// AO setting in use, e.g. "medium, 8 m" or "off".
    pub ao: String,
}

/// The switches the overlay offers; the caller applies them to the next frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OverlayControls {
    pub techniques: Techniques,
    pub debug_view: TerrainDebugView,
    pub ao: AoSettings,
    pub shadows: bool,
}

/// The overlay's text lines, in order.
pub fn overlay_lines(info: &OverlayInfo) -> Vec<String> {
    let v = &info.visibility;
    let fps = if info.frame_ms > 0.0 {
        1e3 / info.frame_ms
    } else {
        0.0
    };
    let culled_occlusion = v.occlusion.terrain_culled + v.occlusion.instances_culled;
    let culled_portal = v.portal_terrain_culled + v.instances.portal_culled;
    let culled_frustum = v.terrain_frustum_culled + v.instances.frustum_culled;
    vec![
        info.scene_label.clone(),
        format!("terrain: {}", info.terrain_label),
        format!("adapter: {}", info.adapter),
        format!("technique: {} (τ = {} px)", info.techniques, info.tau_px),
        if info.frame_ms > 0.0 {
            format!("{fps:.1} fps, {:.1} ms", info.frame_ms)
        } else {
            "frame time: n/a (one headless frame)".to_string()
        },
        format!(
            "{} draw calls, {} triangles of {} at full detail",
            info.draw_calls, info.triangles, info.full_detail_triangles
        ),
        format!(
            "culled: {culled_frustum} by frustum, {culled_portal} by portals, {culled_occlusion} by occlusion"
        ),
        format!("largest screen-space error: {:.3} px", v.max_error_px),
        format!(
            "CPU ms: selection {:.2}, portals {:.2}, occluders {:.2}, occlusion tests {:.2}, instances {:.2}",
            v.terrain_select_ms,
            v.portal_ms,
            v.occlusion.raster_ms,
            v.occlusion.test_ms,
            v.instance_select_ms
        ),
        format!("stages: {}", v.stages.describe()),
        format!("AO: {}", info.ao),
        pass_times_line(&info.pass_ms),
    ]
}

/// "GPU ms: static depth 1.20, AO 3.40, … (total 9.10)", or why there are none.
pub fn pass_times_line(times: &PassTimes) -> String {
    let parts: Vec<String> = times
        .ran()
        .map(|(pass, ms)| format!("{} {ms:.2}", pass.name()))
        .collect();
    if parts.is_empty() {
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
    renderer: egui_wgpu::Renderer,
    pub visible: bool,
}

impl OverlayPass {
    pub fn new(gpu: &Gpu, color_format: wgpu::TextureFormat) -> Self {
        Self {
            ctx: egui::Context::default(),
            renderer: egui_wgpu::Renderer::new(&gpu.device, color_format, Default::default()),
            visible: true,
        }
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
        let visible = self.visible;
        let output = self.ctx.run_pass(input, |ctx| {
            if visible {
                stats_window(ctx, info, controls);
            }
        });
        let mut textures = output.textures_delta;
        for (id, deltas) in &textures.set {
            for delta in deltas {
                self.renderer
                    .update_texture(&gpu.device, &gpu.queue, *id, delta);
            }
        }
        textures.clear(); // applied above; egui checks that nothing is dropped unapplied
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
        let visible = self.visible;
        let output = self.ctx.run_pass(input, |ctx| {
            if visible {
                stats_window(ctx, info, controls);
            }
        });
        let mut textures = output.textures_delta;
        let jobs = self.ctx.tessellate(output.shapes, output.pixels_per_point);
        let screen = egui_wgpu::ScreenDescriptor {
            size_in_pixels: [size_px.0.max(1), size_px.1.max(1)],
            pixels_per_point,
        };
        for (id, deltas) in &textures.set {
            for delta in deltas {
                self.renderer
                    .update_texture(&gpu.device, &gpu.queue, *id, delta);
            }
        }
        let extra = self
            .renderer
            .update_buffers(&gpu.device, &gpu.queue, encoder, &jobs, &screen);
        {
            let pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("OverlayPass::pass"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: target,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Load,
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: None,
                timestamp_writes,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            let mut pass = pass.forget_lifetime();
            self.renderer.render(&mut pass, &jobs, &screen);
        }
        for id in &textures.free {
            self.renderer.free_texture(id);
        }
        textures.clear(); // applied above; egui checks that nothing is dropped unapplied
        if !extra.is_empty() {
            gpu.queue.submit(extra);
        }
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
            frame_graph(ui, &info.frame_history_ms);
            ui.separator();
            let t = &mut controls.techniques;
            ui.horizontal(|ui| {
                ui.checkbox(&mut t.lod, "LOD");
                ui.checkbox(&mut t.frustum_cull, "frustum");
                ui.checkbox(&mut t.portal, "portals");
                ui.checkbox(&mut t.occlusion, "occlusion");
            });
            ui.add(
                egui::Slider::new(&mut t.tau_px, 0.25..=16.0)
                    .logarithmic(true)
                    .text("τ px"),
            );
            ui.horizontal(|ui| {
                ui.checkbox(&mut controls.shadows, "sun shadows");
                ui.checkbox(&mut controls.ao.enabled, "AO");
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
            ui.label("F1 hides this panel");
        });
}

/// A small frame-time line graph over the recent frames (0 at the bottom, the largest at the top).
fn frame_graph(ui: &mut egui::Ui, history_ms: &[f32]) {
    let (rect, _) = ui.allocate_exact_size(egui::vec2(240.0, 40.0), egui::Sense::hover());
    let painter = ui.painter_at(rect);
    painter.rect_filled(rect, 2.0, egui::Color32::from_black_alpha(96));
    let max = history_ms.iter().copied().fold(1.0f32, f32::max);
    let n = history_ms.len().max(2) as f32 - 1.0;
    let points: Vec<egui::Pos2> = history_ms
        .iter()
        .enumerate()
        .map(|(i, ms)| {
            egui::pos2(
                rect.left() + rect.width() * i as f32 / n,
                rect.bottom() - rect.height() * (ms / max),
            )
        })
        .collect();
    if points.len() >= 2 {
        painter.add(egui::Shape::line(
            points,
            egui::Stroke::new(1.5, egui::Color32::LIGHT_GREEN),
        ));
    }
    painter.text(
        rect.left_top() + egui::vec2(4.0, 2.0),
        egui::Align2::LEFT_TOP,
        format!("frame time, max {max:.0} ms"),
        egui::FontId::proportional(10.0),
        egui::Color32::WHITE,
    );
}
