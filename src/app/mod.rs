//! The interactive viewer: a winit window, a fly camera and the shared renderer.

mod budget;
pub mod capture;
mod events;
pub mod eye;
pub mod fly;
mod frame;
pub mod keys;
pub mod motion;
mod notices;
mod run_times;
mod status;
mod trim;
mod window_script;

use std::collections::HashSet;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, Result};
use glam::Vec2;
use winit::event_loop::{ActiveEventLoop, EventLoop, OwnedDisplayHandle};
use winit::keyboard::KeyCode;
use winit::window::Window;

use crate::camera::Camera;
use crate::frame_clock::FrameClock;
use crate::render::gpu::Gpu;
use crate::render::overlay::{OverlayControls, OverlayPass};
use crate::render::timing::PassTimes;
use crate::render::{RenderOptions, Renderer};
use crate::scene::camera_path::{CameraPath, KeyFile};
use crate::scene::collision::Collider;
use crate::scene::Scene;
use crate::visibility::{Techniques, Visibility};
use fly::FlyInput;
use motion::{Motion, Solids};
use notices::Notices;
use run_times::RunTimes;
use window_script::{WindowStep, WINDOW_SCRIPT};

struct WindowState {
    window: Arc<Window>,
    gpu: Gpu,
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    renderer: Renderer,
    overlay: OverlayPass,
    egui: egui_winit::State,
    /// What the adapter lacks (`Gpu::limitations`), probed once, for the overlay.
    adapter_lacks: Vec<String>,
}

/// Size the portal regions are drawn at in the overlay (the occlusion buffers keep their own).
const DEBUG_BUFFER_SIZE: (u32, u32) = (320, 180);

/// The viewer's frame budget unless `--target-fps` says otherwise: an interactive rate that a
/// slow adapter can reach with coarser τ and a smaller render scale, and a fast one never notices.
pub const DEFAULT_TARGET_FPS: f64 = 30.0;

/// The viewer's state across events.
pub struct Viewer {
    scene: Scene,
    camera: Camera,
    techniques: Techniques,
    options: RenderOptions,
    display: OwnedDisplayHandle,
    state: Option<WindowState>,
    held: HashSet<KeyCode>,
    looking: bool,
    look_px: Vec2,
    /// Mode (fly, walk, ghost) and speeds.
    motion: Motion,
    /// The buildings' triangles and the trees' trunks the camera collides with.
    collider: Collider,
    /// Where Home goes back to.
    start_camera: Camera,
    last_frame: Instant,
    /// Presents, for the true frame rate.
    clock: FrameClock,
    /// When this frame's redraw began (its CPU time ends at its present).
    redraw_started: Instant,
    /// What the window says just happened (a key's effect, a file saved).
    notices: Notices,
    /// The last screenshot or path written, shown in the panel's status.
    last_saved: Option<PathBuf>,
    /// Memory in use, sampled twice a second, and when.
    memory: Option<(Instant, crate::render::memory::MemoryUse)>,
    /// When freed memory goes back to the system.
    trim: trim::TrimAfterHeavy,
    /// The panel's numbers as last shown, when, and with which switches: refreshed twice a second
    /// or every fourth frame, whichever is rarer (`frame::panel_refresh`; at once when a switch or a
    /// notice changes), so the kept panel is not redrawn every frame.
    panel: Option<(
        Instant,
        OverlayControls,
        crate::render::overlay::OverlayInfo,
    )>,
    error: Option<anyhow::Error>,
    /// Close after this long (scripted runs); frames drawn so far are counted.
    exit_at: Option<Instant>,
    frames_drawn: u64,
    /// Scene time zero (movers are posed from it; a played path starts here).
    started: Instant,
    config: ViewerConfig,
    /// Where the next presented frame is saved, if anywhere.
    screenshot: Option<PathBuf>,
    /// The recording in progress (R toggles) and when its last key was taken.
    recording: Option<(Vec<KeyFile>, f64)>,
    /// Set once the final screenshot is written: leave at the next chance.
    exit_now: bool,
    /// Occlusion buffers kept across frames.
    visibility: Visibility,
    /// What the overlay's switches say; applied at the start of each frame.
    controls: OverlayControls,
    /// GPU time per pass of the last frame.
    pass_times: PassTimes,
    full_detail_triangles: u64,
    /// The window reported a 0×0 size: draw nothing until it has a size again.
    minimised: bool,
    /// Scripted window changes still to come (`exercise_window`).
    window_script: Vec<(Instant, WindowStep)>,
    /// `frames_drawn` when the script's last step ran: the run ends only after frames drawn since.
    script_end_frame: Option<u64>,
    times: RunTimes,
    /// The frame budget (`--target-fps`), when on.
    budget: Option<budget::ViewerBudget>,
    /// Whether the last frame redrew the static layer (the budget judges only such frames).
    last_redrew_static: bool,
    /// The eye's adaptation to the metered frame (X fixes the exposure).
    eye: eye::EyeAdaptation,
}

/// Scripted-run settings of the viewer.
#[derive(Clone, Debug)]
pub struct ViewerConfig {
    /// Close after this long.
    pub exit_after: Option<std::time::Duration>,
    /// Fly this path from the start instead of the keyboard.
    pub path: Option<CameraPath>,
    /// Save the last frame here when closing after `exit_after`.
    pub screenshot_at_exit: Option<PathBuf>,
    /// Wait for the display refresh (default) or present immediately.
    pub vsync: bool,
    /// Start with the overlay shown (F1 toggles it either way).
    pub overlay: bool,
    /// With `exit_after`: resize the window, minimise and restore it on a schedule (tests of the
    /// window path under Xvfb).
    pub exercise_window: bool,
    /// Frame budget, frames per second; 0 is none.
    pub target_fps: f64,
    /// The bounds that budget moves in.
    pub budget_limits: crate::frame_budget::BudgetLimits,
    /// Where F12's screenshots and R's recorded paths go (made when the first is saved).
    pub captures: PathBuf,
    /// Extra CPU time spent in every frame (`--frame-delay-ms`: how the viewer and its budget
    /// behave on a slower machine, and a known slow frame for the frame-rate test).
    pub frame_delay: Option<std::time::Duration>,
    /// Adapt the exposure to the view (else fixed at ×1, as `render` draws).
    pub eye_adaptation: bool,
    /// The terrain's patch size, fitted to the adapter when the window opens.
    pub patch_cells: crate::settings::PatchCells,
}

/// Seconds between keys of a recorded path.
const RECORD_INTERVAL_S: f64 = 0.25;

/// Opens the window and runs until it is closed.
pub fn run_viewer(
    scene: Scene,
    camera: Camera,
    techniques: Techniques,
    options: RenderOptions,
    config: ViewerConfig,
) -> Result<()> {
    let exit_after = config.exit_after;
    let eye_adaptation = config.eye_adaptation;
    let event_loop =
        EventLoop::new().context("cannot open a window (no display? use `heritage-lod render`)")?;
    let motion = Motion::for_extent(scene_extent_m(&scene));
    let mut viewer = Viewer {
        scene,
        camera,
        techniques,
        options,
        display: event_loop.owned_display_handle(),
        state: None,
        held: HashSet::new(),
        looking: false,
        look_px: Vec2::ZERO,
        motion,
        collider: Collider::default(),
        start_camera: camera,
        last_frame: Instant::now(),
        clock: FrameClock::default(),
        redraw_started: Instant::now(),
        notices: Notices::default(),
        last_saved: None,
        memory: None,
        trim: trim::TrimAfterHeavy::default(),
        panel: None,
        error: None,
        exit_at: exit_after.map(|d| Instant::now() + d),
        frames_drawn: 0,
        started: Instant::now(),
        config,
        screenshot: None,
        recording: None,
        exit_now: false,
        // The window draws what has streamed in and never waits on disk.
        visibility: Visibility::never_waiting_for_tiles(),
        controls: OverlayControls::new(techniques, &options),
        pass_times: PassTimes::default(),
        full_detail_triangles: 0,
        minimised: false,
        window_script: Vec::new(),
        script_end_frame: None,
        times: RunTimes::default(),
        budget: None,
        last_redrew_static: false,
        eye: eye::EyeAdaptation::new(eye_adaptation),
    };
    if viewer.config.target_fps > 0.0 {
        viewer.budget = Some(budget::ViewerBudget::new(
            viewer.config.target_fps,
            techniques.tau_px,
            viewer.config.budget_limits,
        ));
    }
    if let (Some(after), true) = (exit_after, viewer.config.exercise_window) {
        viewer.window_script = WINDOW_SCRIPT
            .iter()
            .map(|&(at, step)| (viewer.started + after.mul_f64(at), step))
            .collect();
    }
    viewer.full_detail_triangles = viewer.scene.full_detail_triangles();
    let started = Instant::now();
    viewer.collider = Collider::for_objects(&viewer.scene.objects);
    if viewer.collider.triangles() > 0 || !viewer.collider.trunks().is_empty() {
        println!(
            "collisions: {} building triangles and {} tree trunks in {:.0} ms",
            viewer.collider.triangles(),
            viewer.collider.trunks().len(),
            started.elapsed().as_secs_f64() * 1e3
        );
    }
    event_loop.run_app(&mut viewer)?;
    viewer.meter_last_frame();
    viewer.print_exit_report();
    match viewer.error {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

impl Viewer {
    /// Waits for the last frame (the run is over) and takes its metering, so the exit report says
    /// what the eye saw even when the run was too short for a reading to arrive on its own.
    fn meter_last_frame(&mut self) {
        let Some(state) = &mut self.state else {
            return;
        };
        if state.gpu.wait().is_ok() {
            if let Some(mean_log2) = state.renderer.poll_exposure(&state.gpu) {
                self.eye.metered(mean_log2);
            }
        }
    }

    /// What a run leaves on standard output: frames, the panel's reuse, memory, the eye, the frame
    /// rate and the run's times.
    fn print_exit_report(&self) {
        println!("frames drawn: {}", self.frames_drawn);
        if let Some(state) = &self.state {
            let (kept, redrawn) = state.overlay.layer_counts();
            println!("overlay panel: kept {kept} frames, redrawn {redrawn}");
        }
        if let Some((_, memory)) = &self.memory {
            println!("{} (at exit)", memory.describe());
        }
        println!(
            "eye at exit: {}; the frame metered at mean log2 luminance {}",
            self.eye.describe(),
            self.eye
                .metered_log2
                .map_or("n/a".to_string(), |m| format!("{m:.2}"))
        );
        println!(
            "frame rate at exit: {}",
            crate::render::overlay::frame_rate_line(self.clock.rate(), &self.pass_times)
        );
        println!("{}", self.times.report());
    }

    /// R: start recording the flight, or stop and write it as a path file (never overwriting).
    fn toggle_recording(&mut self) {
        match self.recording.take() {
            None => {
                self.recording = Some((Vec::new(), f64::NEG_INFINITY));
                self.notices
                    .say("recording the camera path (R stops and saves it)");
            }
            Some((keys, _)) => {
                let Some(out) = self.capture_path("path", "toml") else {
                    return;
                };
                match CameraPath::write_keys(&keys, &out) {
                    Ok(()) => {
                        self.notices.say(format!(
                            "recorded {} keys: {}",
                            keys.len(),
                            out.display()
                        ));
                        self.last_saved = Some(out);
                    }
                    // Not fatal: the flight goes on, and the notice says why nothing was saved.
                    Err(e) => self.notices.say(format!("the path was not saved: {e}")),
                }
            }
        }
    }

    /// A new timestamped file in the captures folder (made if missing), or `None` with a notice
    /// saying why there is none.
    fn capture_path(&mut self, prefix: &str, ext: &str) -> Option<PathBuf> {
        let dir = self.config.captures.clone();
        match std::fs::create_dir_all(&dir) {
            Ok(()) => Some(crate::output_files::timestamped_path(&dir, prefix, ext)),
            Err(e) => {
                self.notices.say(format!(
                    "cannot make the captures folder {}: {e} (--captures names another)",
                    dir.display()
                ));
                None
            }
        }
    }

    /// The scene's solid parts, for the camera's collisions.
    fn solids(&self) -> Solids<'_> {
        Solids {
            terrain: &self.scene.terrain,
            objects: &self.collider,
        }
    }

    fn record_key(&mut self, t_s: f64) {
        let Some((keys, last)) = &mut self.recording else {
            return;
        };
        if t_s - *last < RECORD_INTERVAL_S {
            return;
        }
        *last = t_s;
        keys.push(KeyFile {
            t_s,
            position_m: Some(self.camera.position_m.to_array()),
            ground_m: None,
            above_ground_m: None,
            yaw_deg: self.camera.yaw_rad.to_degrees(),
            pitch_deg: self.camera.pitch_rad.to_degrees(),
        });
    }

    fn open_window(&mut self, event_loop: &ActiveEventLoop) -> Result<()> {
        let attributes = Window::default_attributes()
            .with_title("heritage-lod")
            .with_inner_size(winit::dpi::LogicalSize::new(1280.0, 720.0));
        let window = Arc::new(event_loop.create_window(attributes)?);
        self.attach_gpu(window)
    }

    /// Opens a device and surface for `window` and builds the renderer and overlay on them: when the
    /// window opens, and again when the device or the surface is lost.
    fn attach_gpu(&mut self, window: Arc<Window>) -> Result<()> {
        let (gpu, surface) = Gpu::for_window(window.clone(), self.display.clone())?;
        self.options.check(&gpu)?;
        log::info!("adapter: {}", gpu.describe());
        println!("{}", gpu.adapter_lines());
        let size = window.inner_size();
        let caps = surface.get_capabilities(&gpu.adapter);
        let format = caps
            .formats
            .iter()
            .copied()
            .find(wgpu::TextureFormat::is_srgb)
            .or_else(|| caps.formats.first().copied())
            .context("the surface offers no formats")?;
        let mut config = surface
            .get_default_config(&gpu.adapter, size.width.max(1), size.height.max(1))
            .context("the surface is not supported by the adapter")?;
        config.format = format;
        config.present_mode = if self.config.vsync {
            wgpu::PresentMode::AutoVsync
        } else {
            wgpu::PresentMode::AutoNoVsync
        };
        // A linear view of the same surface for egui, which writes gamma-encoded colours, where
        // the device has view formats.
        let overlay_format = gpu.overlay_format(format, true);
        config.view_formats = gpu.overlay_view_formats(format, true);
        if caps.usages.contains(wgpu::TextureUsages::COPY_SRC) {
            config.usage |= wgpu::TextureUsages::COPY_SRC; // screenshots
        }
        surface.configure(&gpu.device, &config);
        let patches = crate::view_settings::fit_terrain_patches(
            &mut self.scene,
            self.config.patch_cells,
            &gpu,
        );
        println!("{patches}");
        let renderer = Renderer::for_scene(&gpu, &self.scene, format)?;
        let mut overlay = OverlayPass::kept(&gpu, overlay_format);
        overlay.visible = self.config.overlay;
        let egui = egui_winit::State::new(
            overlay.ctx.clone(),
            egui::ViewportId::ROOT,
            &window,
            Some(window.scale_factor() as f32),
            None,
            Some(gpu.device.limits().max_texture_dimension_2d as usize),
        );
        self.camera.viewport_px = (config.width, config.height);
        let gpu_lacks = gpu.limitations();
        self.state = Some(WindowState {
            window,
            gpu,
            surface,
            config,
            renderer,
            overlay,
            egui,
            adapter_lacks: gpu_lacks,
        });
        Ok(())
    }

    /// Drops the device and everything made on it, then opens a new one for the same window at its
    /// current size. CPU state (camera, occlusion buffers, overlay switches) carries over.
    fn reattach_gpu(&mut self) -> Result<()> {
        let Some(old) = self.state.take() else {
            return Ok(());
        };
        let (window, size) = (old.window.clone(), (old.config.width, old.config.height));
        drop(old);
        self.attach_gpu(window)?;
        self.times.gpu_reopened += 1;
        self.clock.restart();
        if let Some(state) = &mut self.state {
            if (state.config.width, state.config.height) != size {
                // The window's reported size may lag a scripted resize; keep the one last configured.
                state.config.width = size.0;
                state.config.height = size.1;
                state.surface.configure(&state.gpu.device, &state.config);
                self.camera.viewport_px = size;
            }
        }
        Ok(())
    }

    fn resize(&mut self, width: u32, height: u32) {
        let Some(state) = &mut self.state else { return };
        println!(
            "window size: {width}x{height} (after {} frames)",
            self.frames_drawn
        );
        self.minimised = width == 0 || height == 0;
        if self.minimised {
            return; // keep the old configuration; frames are skipped until a size comes back
        }
        state.config.width = width;
        state.config.height = height;
        state.surface.configure(&state.gpu.device, &state.config);
        self.camera.viewport_px = (width, height);
    }

    fn input(&mut self) -> FlyInput {
        let axis = |plus: KeyCode, minus: KeyCode| {
            f32::from(u8::from(self.held.contains(&plus)))
                - f32::from(u8::from(self.held.contains(&minus)))
        };
        FlyInput {
            forward: axis(KeyCode::KeyW, KeyCode::KeyS),
            right: axis(KeyCode::KeyD, KeyCode::KeyA),
            up: axis(KeyCode::KeyE, KeyCode::KeyQ),
            fast: self.held.contains(&KeyCode::ShiftLeft)
                || self.held.contains(&KeyCode::ShiftRight),
            look_px: std::mem::take(&mut self.look_px),
        }
    }
}

/// The larger side of the terrain's data, metres (what the flying speed is capped by).
fn scene_extent_m(scene: &Scene) -> f64 {
    let e = scene.terrain.heightmap.data_extent_m();
    e.x.max(e.y)
}
