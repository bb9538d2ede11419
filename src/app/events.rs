//! The viewer's window events: keys, mouse, redraws and the event loop's pacing.

use std::time::Instant;

use glam::Vec2;
use winit::application::ApplicationHandler;
use winit::event::{DeviceEvent, ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow};
use winit::keyboard::{KeyCode, PhysicalKey};
use winit::window::WindowId;

use super::{status, Viewer};

/// How long past `--exit-after` a scripted run may take to draw its last frame (a forest frame at full
/// detail takes seconds on a CPU driver).
const EXIT_GRACE: std::time::Duration = std::time::Duration::from_secs(60);

impl Viewer {
    /// What a key does the moment it goes down (held keys steer the camera in `input`); each says
    /// what it did on screen.
    fn key_pressed(&mut self, code: KeyCode, event_loop: &ActiveEventLoop) {
        match code {
            KeyCode::Escape => event_loop.exit(),
            KeyCode::KeyL => {
                let said = flip(
                    &mut self.controls.techniques.lod,
                    "LOD on",
                    "LOD off: every visible node and tree at full detail",
                );
                self.notices.say(said);
            }
            KeyCode::F12 => {
                self.screenshot = self.capture_path("heritage-lod", "png");
                if self.screenshot.is_some() {
                    self.notices.say("screenshot: saving the next frame");
                }
            }
            KeyCode::KeyR => self.toggle_recording(),
            KeyCode::KeyG => {
                let said = flip(
                    &mut self.motion.walking,
                    "walking: on the ground and the floors, up stairs (Shift runs; G flies)",
                    "flying (G walks)",
                );
                self.notices.say(said);
            }
            KeyCode::KeyC => {
                let said = flip(
                    &mut self.motion.ghost,
                    "flying through walls and under the ground (C collides again)",
                    "flying collides with the terrain and the buildings",
                );
                self.notices.say(said);
            }
            KeyCode::KeyX => {
                self.eye.on = !self.eye.on;
                self.notices.say(self.eye.describe());
            }
            KeyCode::Home => {
                let viewport = self.camera.viewport_px;
                self.camera = self.start_camera;
                self.camera.viewport_px = viewport;
                self.notices.say("back to the starting view");
            }
            KeyCode::F1 => {
                if let Some(s) = &mut self.state {
                    s.overlay.visible = !s.overlay.visible;
                }
            }
            KeyCode::Equal | KeyCode::NumpadAdd => self.change_speed(1.0),
            KeyCode::Minus | KeyCode::NumpadSubtract => self.change_speed(-1.0),
            _ => {}
        }
    }

    /// Scroll notches or +/−: the speed of the current mode by the same step, said on screen.
    fn change_speed(&mut self, notches: f32) {
        self.motion.change_speed(notches);
        let speed = self.motion.speed_now_mps(&self.camera, self.solids());
        self.notices.say(format!("speed {}", status::speed(speed)));
    }
}

/// Turns `flag` over and returns what to say of its new state.
fn flip(flag: &mut bool, on: &'static str, off: &'static str) -> &'static str {
    *flag = !*flag;
    if *flag {
        on
    } else {
        off
    }
}

impl ApplicationHandler for Viewer {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.state.is_none() {
            if let Err(e) = self.open_window(event_loop) {
                self.error = Some(e);
                event_loop.exit();
            }
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        // The overlay sees every event first; what it uses (a click on a switch, a drag of the
        // slider) does not also steer the camera.
        let consumed = match &mut self.state {
            Some(s) => {
                let response = s.egui.on_window_event(&s.window, &event);
                if response.repaint && !self.minimised {
                    s.window.request_redraw();
                }
                response.consumed
            }
            None => false,
        };
        let input_event = matches!(
            event,
            WindowEvent::KeyboardInput { .. }
                | WindowEvent::MouseInput { .. }
                | WindowEvent::MouseWheel { .. }
        );
        if consumed && input_event && !self.looking {
            return;
        }
        match event {
            WindowEvent::CloseRequested => event_loop.exit(),
            WindowEvent::Resized(size) => self.resize(size.width, size.height),
            WindowEvent::KeyboardInput { event, .. } => {
                if let PhysicalKey::Code(code) = event.physical_key {
                    match event.state {
                        ElementState::Pressed => {
                            self.key_pressed(code, event_loop);
                            self.held.insert(code);
                        }
                        ElementState::Released => {
                            self.held.remove(&code);
                        }
                    }
                }
            }
            WindowEvent::MouseInput {
                state,
                button: MouseButton::Right,
                ..
            } => {
                self.looking = state == ElementState::Pressed;
                if let Some(s) = &self.state {
                    let mode = if self.looking {
                        winit::window::CursorGrabMode::Confined
                    } else {
                        winit::window::CursorGrabMode::None
                    };
                    // Not every platform can confine the cursor; looking works without it.
                    let _ = s.window.set_cursor_grab(mode);
                    s.window.set_cursor_visible(!self.looking);
                }
            }
            WindowEvent::MouseWheel { delta, .. } => {
                let notches = match delta {
                    MouseScrollDelta::LineDelta(_, y) => y,
                    MouseScrollDelta::PixelDelta(p) => (p.y / 40.0) as f32,
                };
                self.change_speed(notches);
            }
            WindowEvent::RedrawRequested => {
                if let Err(e) = self.redraw() {
                    self.error = Some(e);
                    event_loop.exit();
                }
            }
            _ => {}
        }
    }

    fn device_event(&mut self, _: &ActiveEventLoop, _: winit::event::DeviceId, event: DeviceEvent) {
        if let DeviceEvent::MouseMotion { delta } = event {
            if self.looking {
                self.look_px += Vec2::new(delta.0 as f32, delta.1 as f32);
            }
        }
    }

    fn about_to_wait(&mut self, event_loop: &ActiveEventLoop) {
        if self.exit_now || self.error.is_some() {
            event_loop.exit();
            return;
        }
        if self
            .exit_at
            .is_some_and(|t| Instant::now() >= t + EXIT_GRACE)
        {
            // A scripted run must end even when no frame can be drawn any more.
            self.error = Some(anyhow::anyhow!(
                "--exit-after: the last frame could not be drawn within {} s of the exit time",
                EXIT_GRACE.as_secs()
            ));
            event_loop.exit();
            return;
        }
        if self.exit_due() {
            match self.config.screenshot_at_exit.take() {
                // One more frame, saved, then exit.
                Some(out) => self.screenshot = Some(out),
                None if self.screenshot.is_none() => {
                    event_loop.exit();
                    return;
                }
                None => {}
            }
        }
        self.run_window_script(event_loop);
        if self.minimised {
            // Nothing to draw: sleep until the next scripted change or the exit time, if any.
            let wake = self
                .window_script
                .first()
                .map(|(at, _)| *at)
                .or(self.exit_at);
            event_loop.set_control_flow(match wake {
                Some(at) => ControlFlow::WaitUntil(at),
                None => ControlFlow::Wait,
            });
            return;
        }
        event_loop.set_control_flow(ControlFlow::Poll);
        if let Some(state) = &self.state {
            state.window.request_redraw();
        }
    }
}
