//! The viewer's frame budget: the [`FrameBudget`] controller fed with the wall time of frames that
//! drew the scene, plus full detail whenever the camera stands still.
//!
//! Only frames that redrew the static layer are judged: a frame that kept it (camera still) costs
//! a composite and says nothing about what moving costs. A camera that has not moved for
//! [`STILL_FRAMES`] frames gets one frame at the user's τ and full resolution, which the renderer
//! then keeps while nothing moves, so a view you stop at sharpens; moving again returns to the
//! budget's choice. A frame being saved as a screenshot is drawn at full detail too.

use crate::camera::Camera;
use crate::frame_budget::{
    BudgetBounds, BudgetChoice, BudgetFrame, BudgetLimits, FrameBudget, FullDetail,
};

/// Frames of an unmoved camera before it is drawn at full detail.
pub const STILL_FRAMES: u32 = 2;

pub struct ViewerBudget {
    target_fps: f64,
    limits: BudgetLimits,
    controller: FrameBudget,
    last_pose: Option<Pose>,
    still_for: u32,
    /// Whether the previous frame is one the controller should judge.
    judge_previous: bool,
}

/// The parts of a camera that change what is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Pose {
    position: glam::DVec3,
    yaw: f32,
    pitch: f32,
    fov: f32,
    viewport: (u32, u32),
}

impl Pose {
    fn of(c: &Camera) -> Self {
        Self {
            position: c.position_m,
            yaw: c.yaw_rad,
            pitch: c.pitch_rad,
            fov: c.fov_y_rad,
            viewport: c.viewport_px,
        }
    }
}

impl ViewerBudget {
    /// A budget of `target_fps` (> 0) whose finest τ is `user_tau_px`, within `limits`.
    pub fn new(target_fps: f64, user_tau_px: f32, limits: BudgetLimits) -> Self {
        Self {
            target_fps,
            limits,
            controller: FrameBudget::new(target_fps, BudgetBounds::new(user_tau_px, limits)),
            last_pose: None,
            still_for: 0,
            judge_previous: false,
        }
    }

    /// Chooses this frame's τ and scale. `previous_frame_ms`: the wall time since the previous
    /// frame began; `previous_redrew`: whether that frame redrew the static layer; `user_tau_px`:
    /// the τ the user set (the overlay's slider may have moved it); `saving`: this frame is a
    /// screenshot.
    pub fn plan(
        &mut self,
        camera: &Camera,
        user_tau_px: f32,
        previous_frame_ms: f64,
        previous_redrew: bool,
        saving: bool,
    ) -> BudgetFrame {
        if self.controller.bounds.tau_min_px != user_tau_px {
            // The previous frame was drawn for the old τ: not a judgement of the new one.
            self.controller =
                FrameBudget::new(self.target_fps, BudgetBounds::new(user_tau_px, self.limits));
            self.judge_previous = false;
        }
        if self.judge_previous && previous_redrew {
            self.controller.update(previous_frame_ms);
        }
        let pose = Pose::of(camera);
        self.still_for = if self.last_pose == Some(pose) {
            self.still_for.saturating_add(1)
        } else {
            0
        };
        self.last_pose = Some(pose);
        let full_detail = if saving {
            Some(FullDetail::Screenshot)
        } else {
            (self.still_for >= STILL_FRAMES).then_some(FullDetail::Still)
        };
        // A full-detail frame's time says nothing about the budget's choice.
        self.judge_previous = full_detail.is_none();
        let choice = match full_detail {
            Some(_) => BudgetChoice {
                tau_px: user_tau_px,
                scale: 1.0,
            },
            None => self.controller.choice(),
        };
        BudgetFrame {
            target_fps: self.target_fps,
            bounds: self.controller.bounds,
            choice,
            full_detail,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    fn camera_at(x: f64) -> Camera {
        Camera::new(DVec3::new(x, 100.0, 0.0), 0.0, 0.0, (1280, 720))
    }

    /// 40 slow moving frames (500 ms against 33): the last frame's decision.
    fn after_slow_flight(b: &mut ViewerBudget) -> BudgetFrame {
        let mut frame = b.plan(&camera_at(0.0), 1.0, 0.0, false, false);
        for i in 1..40 {
            frame = b.plan(&camera_at(f64::from(i)), 1.0, 500.0, true, false);
        }
        frame
    }

    #[test]
    fn slow_moving_frames_coarsen_and_a_still_camera_gets_full_detail() {
        let mut b = ViewerBudget::new(30.0, 1.0, BudgetLimits::default());
        let frame = after_slow_flight(&mut b);
        assert_eq!(frame.full_detail, None);
        assert!(frame.choice.tau_px > 1.0, "{frame:?}");
        // Standing still: full detail after STILL_FRAMES frames, however slow frames were.
        let still: Vec<BudgetFrame> = (0..4)
            .map(|_| b.plan(&camera_at(39.0), 1.0, 500.0, true, false))
            .collect();
        assert_eq!(still[0].full_detail, None);
        assert!(
            still[2].full_detail == Some(FullDetail::Still)
                && still[2].choice
                    == BudgetChoice {
                        tau_px: 1.0,
                        scale: 1.0
                    }
        );
        // The full-detail frame was slow, but it is not held against the budget: moving again
        // returns to the coarse choice, not a coarser one.
        let moving = b.plan(&camera_at(40.0), 1.0, 2000.0, true, false);
        assert_eq!(moving.choice, frame.choice);
    }

    #[test]
    fn a_screenshot_is_drawn_at_full_detail_and_not_held_against_the_budget() {
        let mut b = ViewerBudget::new(30.0, 1.0, BudgetLimits::default());
        let frame = after_slow_flight(&mut b);
        let shot = b.plan(&camera_at(40.0), 1.0, 500.0, true, true);
        assert_eq!(shot.full_detail, Some(FullDetail::Screenshot));
        assert_eq!(
            shot.choice,
            BudgetChoice {
                tau_px: 1.0,
                scale: 1.0
            }
        );
        // The slow screenshot frame is not judged: the next moving frame keeps the coarse choice.
        let after = b.plan(&camera_at(41.0), 1.0, 5000.0, true, false);
        assert_eq!(after.choice, frame.choice);
    }

    #[test]
    fn frames_that_kept_the_static_layer_are_not_judged() {
        let mut b = ViewerBudget::new(30.0, 1.0, BudgetLimits::default());
        for i in 0..40 {
            // Fast frames that redrew nothing must not refine, slow ones must not coarsen.
            let f = b.plan(&camera_at(f64::from(i)), 1.0, 900.0, false, false);
            assert_eq!(f.choice.tau_px, 1.0);
        }
    }

    #[test]
    fn moving_the_tau_slider_restarts_the_budget_at_the_new_tau() {
        let mut b = ViewerBudget::new(30.0, 1.0, BudgetLimits::default());
        for i in 0..40 {
            b.plan(&camera_at(f64::from(i)), 1.0, 500.0, true, false);
        }
        let f = b.plan(&camera_at(50.0), 2.0, 500.0, true, false);
        assert_eq!(
            f.choice,
            BudgetChoice {
                tau_px: 2.0,
                scale: 1.0
            }
        );
    }
}
