//! The scripted window changes of `view --exercise-window`: resizes, a lost device, a minimise and a
//! restore, each at a fraction of the run, so the window path can be tested under Xvfb.

use std::time::Instant;

use winit::application::ApplicationHandler;
use winit::event::WindowEvent;
use winit::event_loop::ActiveEventLoop;
use winit::window::Window;

use super::Viewer;

/// One scripted window change of [`super::ViewerConfig::exercise_window`].
#[derive(Clone, Copy, Debug)]
pub(super) enum WindowStep {
    Resize(u32, u32),
    /// Minimise: winit's request, and the 0×0 size some platforms report for it (Xvfb has no window
    /// manager to act on the request, so the size event is sent through the viewer's own handler).
    Minimise,
    /// Restore from minimised at this size.
    Restore(u32, u32),
    /// Destroy the device, as a driver reset would lose it: the viewer must open a new one.
    LoseDevice,
}

/// When (as a fraction of `exit_after`) each scripted window change happens.
pub(super) const WINDOW_SCRIPT: [(f64, WindowStep); 6] = [
    (0.15, WindowStep::Resize(640, 360)),
    (0.3, WindowStep::Resize(333, 187)),
    (0.38, WindowStep::LoseDevice),
    (0.45, WindowStep::Resize(1, 1)),
    (0.6, WindowStep::Minimise),
    (0.75, WindowStep::Restore(800, 450)),
];

impl Viewer {
    /// Whether a timed run (`--exit-after`) should end now: its time has come, and its window
    /// script (if any) has run with two frames drawn after the last change (on a slow adapter the
    /// script's times can all pass before the window shows its last size).
    pub(super) fn exit_due(&self) -> bool {
        let settled = self.window_script.is_empty()
            && self
                .script_end_frame
                .is_none_or(|at| self.frames_drawn >= at + 2);
        settled && self.exit_at.is_some_and(|t| Instant::now() >= t)
    }

    /// Carries out the scripted window changes that are due.
    pub(super) fn run_window_script(&mut self, event_loop: &ActiveEventLoop) {
        let now = Instant::now();
        while self.window_script.first().is_some_and(|(at, _)| *at <= now) {
            let (_, step) = self.window_script.remove(0);
            if self.window_script.is_empty() {
                self.script_end_frame = Some(self.frames_drawn);
            }
            let Some(state) = &self.state else { return };
            let window = state.window.clone();
            println!("window script: {step:?}");
            match step {
                WindowStep::Resize(w, h) => self.request_size(&window, w, h),
                WindowStep::Minimise => {
                    window.set_minimized(true);
                    let zero = WindowEvent::Resized(winit::dpi::PhysicalSize::new(0, 0));
                    self.window_event(event_loop, window.id(), zero);
                }
                WindowStep::Restore(w, h) => {
                    window.set_minimized(false);
                    self.request_size(&window, w, h);
                }
                WindowStep::LoseDevice => state.gpu.device.destroy(),
            }
        }
    }

    /// Asks for a new inner size; on X11 it arrives later as a resize event, elsewhere it may be
    /// applied at once with no event.
    fn request_size(&mut self, window: &Window, width: u32, height: u32) {
        if let Some(now) = window.request_inner_size(winit::dpi::PhysicalSize::new(width, height)) {
            self.resize(now.width, now.height);
        }
    }
}
