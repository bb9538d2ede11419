//! One viewer frame: move the camera, take the surface's texture, choose τ and scale under the
//! frame budget, run visibility, draw, overlay, present, and keep the frame's numbers.

use std::time::Instant;

use anyhow::Result;

use super::{capture, status, Viewer, DEBUG_BUFFER_SIZE};
use crate::camera::Camera;
use crate::frame_budget::BudgetFrame;
use crate::render::overlay::OverlayInfo;
use crate::render::upscale::at_render_scale;
use crate::render::{RenderOptions, RenderStats};
use crate::visibility::{DrawList, Techniques};

/// How long the panel's numbers stand before they are read again (twice a second, as a stats
/// display's numbers can be read)...
const PANEL_REFRESH: std::time::Duration = std::time::Duration::from_millis(500);

/// ...and at least this many frames: each new set of numbers redraws the panel, which costs egui's
/// pass over the panel's pixels (about 25 ms on lavapipe), so at 4 fps a twice-a-second refresh
/// made every other frame pay it.
const PANEL_REFRESH_FRAMES: f64 = 4.0;

/// How long the panel's numbers stand when frames take `frame_ms`.
fn panel_refresh(frame_ms: f64) -> std::time::Duration {
    let ms = if frame_ms.is_nan() {
        0.0
    } else {
        frame_ms.clamp(0.0, 60e3)
    };
    PANEL_REFRESH.max(std::time::Duration::from_secs_f64(
        PANEL_REFRESH_FRAMES * ms / 1e3,
    ))
}

/// What this frame draws with: the budget's choice applied to the user's camera and settings.
struct Planned {
    budget: Option<BudgetFrame>,
    camera: Camera,
    techniques: Techniques,
    options: RenderOptions,
}

impl Viewer {
    pub(super) fn redraw(&mut self) -> Result<()> {
        if self.minimised {
            self.times.skipped_minimised += 1;
            self.clock.restart();
            return Ok(());
        }
        self.redraw_started = Instant::now();
        self.advance_camera();
        let acquire = Instant::now();
        let Some(frame) = self.acquire_frame()? else {
            return Ok(());
        };
        let mut waited = acquire.elapsed();
        let planned = self.plan_frame();
        let t_s = self.started.elapsed().as_secs_f64();
        let list =
            self.visibility
                .build_for_scene(&self.scene, &planned.camera, &planned.techniques, t_s);
        let Some(state) = &mut self.state else {
            return Ok(());
        };
        let targets = capture::FrameTargets::new(
            &state.gpu,
            &state.config,
            &frame.texture,
            self.screenshot.is_some(),
        );
        let (view, overlay_view) = targets.views();
        let stats = state.renderer.prepare(
            &state.gpu,
            &self.scene.terrain,
            &planned.camera,
            &list,
            &planned.options,
        );
        self.last_redrew_static = !stats.static_layer_reused;
        let mut encoder = state.gpu.device.create_command_encoder(&Default::default());
        state.renderer.record(&mut encoder, view);
        let info = self.panel_info(&stats, &list, planned.budget);
        self.draw_overlay(&mut encoder, overlay_view, &info);
        let Some(state) = &mut self.state else {
            return Ok(());
        };
        targets.show_on_surface(&state.gpu, &mut encoder);
        state.renderer.finish(&mut encoder);
        state.gpu.queue.submit([encoder.finish()]);
        // Once the frame is submitted: the GPU goes on with it while the CPU tests the final depth.
        self.visibility
            .remember_seen(state.renderer.take_seen(&state.gpu, &list));
        // Shown by the overlay when they arrive (a few frames late): never waits for the GPU.
        if let Some(times) = state.renderer.poll_pass_times(&state.gpu) {
            self.pass_times = times;
            self.times.pass_ms.add(&times);
            if let Some(ms) = times.get(crate::render::timing::Pass::Overlay) {
                self.times.overlay_gpu_ms.push(ms);
            }
        }
        if let Some(mean_log2) = state.renderer.poll_exposure(&state.gpu) {
            self.eye.metered(mean_log2);
        }
        self.save_screenshot(targets.drawn_texture());
        drop(targets); // its views borrow the frame, which presenting consumes
        let Some(state) = &mut self.state else {
            return Ok(());
        };
        if let Some(delay) = self.config.frame_delay {
            std::thread::sleep(delay); // --frame-delay-ms: a slower machine's CPU work
        }
        state.window.pre_present_notify();
        let present = Instant::now();
        state.gpu.queue.present(frame);
        waited += present.elapsed();
        self.clock
            .presented(Instant::now(), self.redraw_started, waited);
        if let Some(rate) = self.clock.rate() {
            self.times.frame_ms.push(rate.last_ms as f32);
        }
        self.frames_drawn += 1;
        if self.trim.after_frame(self.frames_drawn, stats.triangles) {
            self.return_freed_memory();
        }
        self.update_title(&stats, &list, planned.budget);
        Ok(())
    }

    /// Moves the camera by the input (or along the path) since the last frame.
    fn advance_camera(&mut self) {
        let now = Instant::now();
        let frame_s = (now - self.last_frame).as_secs_f32();
        // The camera moves by at most a second per frame, so a stall does not fling it; on a slow
        // adapter (a frame of 0.5 s) it still covers the distance the speed says.
        let dt = frame_s.min(1.0);
        self.last_frame = now;
        let input = self.input();
        let mut camera = self.camera;
        self.motion.step(&mut camera, &input, dt, self.solids());
        self.camera = camera;
        let t_now = self.started.elapsed().as_secs_f64();
        if let Some(path) = &self.config.path {
            let fov = self.camera.fov_y_rad;
            self.camera = path.camera_at(path.keys[0].t_s + t_now, self.camera.viewport_px);
            self.camera.fov_y_rad = fov;
        }
        self.record_key(t_now);
    }

    /// The surface's next texture, or `None` when there is nothing to draw into this time (a
    /// zero-sized or outdated surface; a lost one or a lost device is reopened).
    fn acquire_frame(&mut self) -> Result<Option<wgpu::SurfaceTexture>> {
        let Some(state) = &mut self.state else {
            return Ok(None);
        };
        if state.config.width == 0 || state.config.height == 0 {
            return Ok(None);
        }
        if let Some(why) = state.gpu.check_lost() {
            println!("the GPU device was lost ({why}); opening a new one");
            return self.reattach_gpu().map(|()| None);
        }
        match state.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(t)
            | wgpu::CurrentSurfaceTexture::Suboptimal(t) => Ok(Some(t)),
            wgpu::CurrentSurfaceTexture::Outdated => {
                state.surface.configure(&state.gpu.device, &state.config);
                Ok(None)
            }
            wgpu::CurrentSurfaceTexture::Lost => {
                println!("the window surface was lost; making a new one");
                self.reattach_gpu().map(|()| None)
            }
            wgpu::CurrentSurfaceTexture::Timeout | wgpu::CurrentSurfaceTexture::Occluded => {
                Ok(None)
            }
            other => {
                log::warn!("no frame from the surface: {other:?}");
                Ok(None)
            }
        }
    }

    /// The overlay's switches (changed last frame) applied, and the budget's τ and scale chosen.
    fn plan_frame(&mut self) -> Planned {
        // The budget judges the last presented interval (none yet: a frame that met it).
        let previous_ms = self.clock.rate().map_or(0.0, |r| r.last_ms);
        self.techniques = self.controls.techniques;
        self.controls.apply_to(&mut self.options);
        self.eye.advance(std::time::Instant::now());
        self.options.meter_exposure = self.eye.on;
        self.options.eye_exposure = self.eye.exposure();
        match self.controls.sun_deg {
            None => self.controls.sun_deg = Some(crate::settings::sun_angles(self.scene.sun())),
            Some((azimuth, elevation)) => {
                let sun = crate::settings::sun_direction(azimuth, elevation);
                // Only a real change: re-deriving the scene's own sun through the angles would
                // move it by rounding and redraw every shadow.
                if sun.angle_between(self.scene.sun()) > 1e-4 {
                    self.scene.sun_direction = Some(sun);
                }
            }
        }
        let budget = self.budget.as_mut().map(|b| {
            b.plan(
                &self.camera,
                self.techniques.tau_px,
                previous_ms,
                self.last_redrew_static,
                self.screenshot.is_some(),
            )
        });
        let (camera, techniques, options) = match &budget {
            Some(b) => at_render_scale(&self.camera, &self.techniques, &self.options, b.choice),
            None => (self.camera, self.techniques, self.options),
        };
        Planned {
            budget,
            camera,
            techniques,
            options,
        }
    }

    /// The panel's numbers: kept for [`panel_refresh`] while the switches, the notices and the
    /// occlusion-buffer images stay as they were, else made anew.
    fn panel_info(
        &mut self,
        stats: &RenderStats,
        list: &DrawList,
        budget: Option<BudgetFrame>,
    ) -> OverlayInfo {
        let notices = self.notices.current(Instant::now());
        if let Some((at, controls, info)) = &self.panel {
            let frame_ms = self.clock.rate().map_or(0.0, |r| r.last_ms);
            let fresh = at.elapsed() < panel_refresh(frame_ms)
                && *controls == self.controls
                && info.notices == notices
                && !self.controls.show_buffers;
            if fresh {
                return info.clone();
            }
        }
        let info = self.overlay_info(stats, list, budget);
        self.panel = Some((Instant::now(), self.controls, info.clone()));
        info
    }

    fn overlay_info(
        &mut self,
        stats: &RenderStats,
        list: &DrawList,
        budget: Option<BudgetFrame>,
    ) -> OverlayInfo {
        let speed = self.motion.speed_now_mps(&self.camera, self.solids());
        let status = status::status_lines(
            &self.motion,
            speed,
            self.recording.as_ref().map(|(keys, _)| keys.len()),
            &self.config.captures,
            self.last_saved.as_deref(),
            &self.eye.describe(),
        );
        let notices = self.notices.current(Instant::now());
        self.sample_memory();
        let state = self.state.as_ref();
        OverlayInfo {
            scene_label: self.scene.label.clone(),
            terrain_label: self.scene.terrain.label.clone(),
            adapter: state.map(|s| s.gpu.describe()).unwrap_or_default(),
            adapter_lacks: state.map(|s| s.adapter_lacks.clone()).unwrap_or_default(),
            scene_warnings: self.scene.warnings.clone(),
            techniques: self.techniques.name(),
            tau_px: self.techniques.tau_px,
            frame_rate: self.clock.rate(),
            frame_history_ms: self.clock.history_ms(),
            status,
            notices,
            keys: super::keys::KEYS,
            terrain_depth: self.scene.terrain.drawn_pyramid().leaf_depth(),
            memory: self.memory.map(|(_, m)| m),
            draw_calls: stats.draw_calls,
            triangles: stats.triangles,
            full_detail_triangles: self.full_detail_triangles,
            visibility: list.stats,
            pass_ms: self.pass_times,
            budget,
            ao: self.options.ao.describe(),
            wireframe_supported: state.is_some_and(|s| s.gpu.supports_wireframe()),
            static_layer_reused: stats.static_layer_reused,
            ao_reused: stats.ao_reused,
            frame_depth: stats.frame_depth,
            shadow_cache: stats.shadow_cache,
            tile_atlas: stats.tile_atlas,
            debug_buffers: if self.controls.show_buffers {
                self.visibility
                    .debug_images(&self.camera, DEBUG_BUFFER_SIZE)
            } else {
                Vec::new()
            },
        }
    }

    fn draw_overlay(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        view: &wgpu::TextureView,
        info: &OverlayInfo,
    ) {
        let Some(state) = &mut self.state else {
            return;
        };
        let input = state.egui.take_egui_input(&state.window);
        let started = Instant::now();
        let platform = state.overlay.draw(
            &state.gpu,
            encoder,
            view,
            (state.config.width, state.config.height),
            state.window.scale_factor() as f32,
            input,
            info,
            &mut self.controls,
            state.renderer.overlay_timestamps(),
        );
        self.times
            .overlay_cpu_ms
            .push(started.elapsed().as_secs_f64() * 1e3);
        state.egui.handle_platform_output(&state.window, platform);
    }

    /// Reads the memory in use when the last reading is half a second old (the allocator's report
    /// lists every allocation: not for every frame).
    fn sample_memory(&mut self) {
        let Some(state) = &self.state else {
            return;
        };
        let fresh = self
            .memory
            .is_some_and(|(at, _)| at.elapsed() <= std::time::Duration::from_millis(500));
        if !fresh {
            let m = crate::render::memory::MemoryUse::now(&state.gpu);
            self.memory = Some((Instant::now(), m));
        }
    }

    /// After a heavy stretch: the driver's freed working memory back to the system, said on screen.
    fn return_freed_memory(&mut self) {
        let started = Instant::now();
        if let Some((before, after)) = crate::render::memory::return_freed_memory() {
            self.notices.say(format!(
                "returned {:.2} GB of freed memory to the system (resident {:.2} → {:.2} GB, {:.0} ms)",
                before.saturating_sub(after) as f64 / 1e9,
                before as f64 / 1e9,
                after as f64 / 1e9,
                started.elapsed().as_secs_f64() * 1e3
            ));
            self.memory = None; // read it again
        }
    }

    /// Saves the frame where a screenshot was asked for (and leaves after the last one).
    fn save_screenshot(&mut self, drawn: &wgpu::Texture) {
        let (Some(out), Some(state)) = (self.screenshot.take(), &self.state) else {
            return;
        };
        let saved = capture::read_surface(&state.gpu, drawn)
            .and_then(|img| crate::output_files::save_png_atomically(&img, &out));
        match saved {
            Ok(()) => {
                self.notices.say(format!(
                    "screenshot: {} ({})",
                    out.display(),
                    self.eye.describe()
                ));
                self.last_saved = Some(out);
            }
            // The scripted run's final frame must be saved; a key's screenshot only says why not.
            Err(e) if self.exit_due() => self.error = Some(e),
            Err(e) => self
                .notices
                .say(format!("the screenshot was not saved: {e:#}")),
        }
        if self.exit_due() {
            self.exit_now = true;
        }
    }

    /// Fps (presented frames), triangles, draw calls, the error bound and τ in the window's title.
    fn update_title(&mut self, stats: &RenderStats, list: &DrawList, budget: Option<BudgetFrame>) {
        let (Some(state), Some(rate)) = (&self.state, self.clock.rate()) else {
            return;
        };
        if !self.frames_drawn.is_multiple_of(10) {
            return; // the window manager need not hear of every frame
        }
        state.window.set_title(&format!(
            "heritage-lod — {:.1} fps, {} triangles, {} draw call(s), max error {}, τ {} px{}",
            rate.fps,
            stats.triangles,
            stats.draw_calls,
            list.stats
                .error_phrase(budget.map_or(1.0, |b| b.choice.scale)),
            budget.map_or(self.techniques.tau_px, |b| b.choice.tau_px),
            if self.techniques.lod { "" } else { ", LOD off" },
        ));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_panel_refreshes_twice_a_second_or_every_fourth_frame_whichever_is_rarer() {
        assert_eq!(panel_refresh(16.7), PANEL_REFRESH);
        assert_eq!(panel_refresh(0.0), PANEL_REFRESH);
        assert_eq!(panel_refresh(250.0), std::time::Duration::from_secs(1));
        assert_eq!(panel_refresh(f64::NAN), PANEL_REFRESH);
        assert_eq!(
            panel_refresh(f64::INFINITY),
            std::time::Duration::from_secs(240)
        );
    }
}
