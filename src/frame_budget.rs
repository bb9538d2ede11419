//! A frame-time budget: each frame, from the wall time of the frames before, choose the screen-space
//! error τ (terrain and instances) and, when τ alone is not enough, a render scale (the frame drawn
//! smaller and upscaled), within stated bounds. Pure: the viewer feeds it frame times and applies
//! its choice; a test drives it with a cost model.
//!
//! The rule: coarsen one step when the smoothed frame time is over the budget by more than
//! [`OVER`], refine one step when it is under [`UNDER`] of it, else hold (the dead band between
//! them is the hysteresis). After each step the controller waits [`SETTLE_FRAMES`] frames and
//! restarts its average, so it judges a step by frames drawn with it (the viewer's timestamps and
//! presents lag a frame or two). Far over the budget it takes one step per doubling of the
//! overshoot (up to four). Coarsening raises τ first (×2 up to [`BudgetBounds::tau_max_px`]),
//! then lowers the scale (through [`scale_steps`] down to [`BudgetBounds::scale_min`]); refining undoes
//! the scale first, then τ, so the image gets back to full resolution before it gets back its
//! detail. τ is in display pixels: with a render scale s the selection runs at τ·s of the smaller
//! image, so the error it accepts, divided by s, stays within τ on the screen.

/// Over the budget by more than this factor: coarsen.
pub const OVER: f64 = 1.15;
/// Under this fraction of the budget: refine (a step back up must fit: τ halves, the scale rises
/// by one step, which costs at most about 2× and 1.6×).
pub const UNDER: f64 = 0.6;
/// Frames drawn after a step before the controller judges it.
pub const SETTLE_FRAMES: u32 = 3;
/// Render-scale step (of each axis) from 1 down to [`DEFAULT_SCALE_MIN`]; below it each step is
/// [`SCALE_RATIO`] of the one before, so no step back up costs more than 0.625 → 0.5's 1.56× the
/// pixels (a fixed step would cost 4× from 0.125 to 0.25, past the dead band).
pub const SCALE_STEP: f32 = 0.125;
/// Each render scale below [`DEFAULT_SCALE_MIN`] is this much of the one before.
pub const SCALE_RATIO: f32 = 0.8;
/// Weight of a new frame in the smoothed frame time.
const SMOOTHING: f64 = 0.35;

/// How far from full detail a budget may go: its coarsest τ and its smallest render scale (the
/// user's: `--budget-max-tau`, `--budget-min-scale`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BudgetLimits {
    /// The coarsest τ, display pixels.
    pub tau_max_px: f32,
    /// The smallest render scale, of each axis.
    pub scale_min: f32,
}

/// Default coarsest τ: the forest sweep's FLIP is 0.062 there.
pub const DEFAULT_TAU_MAX_PX: f32 = 16.0;
/// Default smallest render scale: a quarter of the pixels. Below it the picture turns blocky
/// (README, "Frame budget": at 0.375 the crowns' edges show their texels).
pub const DEFAULT_SCALE_MIN: f32 = 0.5;
/// The smallest render scale a user may ask for (a 1280×720 window drawn at 160×90).
pub const SCALE_MIN_FLOOR: f32 = 0.125;
/// The coarsest τ a user may ask for, display pixels.
pub const TAU_MAX_CEILING_PX: f32 = 256.0;

impl Default for BudgetLimits {
    fn default() -> Self {
        Self {
            tau_max_px: DEFAULT_TAU_MAX_PX,
            scale_min: DEFAULT_SCALE_MIN,
        }
    }
}

impl BudgetLimits {
    /// Limits from the user's values, or why they cannot be used (naming the flag).
    pub fn checked(tau_max_px: f32, scale_min: f32) -> Result<Self, String> {
        if !(tau_max_px.is_finite() && (1.0..=TAU_MAX_CEILING_PX).contains(&tau_max_px)) {
            return Err(format!(
                "--budget-max-tau {tau_max_px} must be a screen-space error from 1 to \
                 {TAU_MAX_CEILING_PX} pixels"
            ));
        }
        if !(scale_min.is_finite() && (SCALE_MIN_FLOOR..=1.0).contains(&scale_min)) {
            return Err(format!(
                "--budget-min-scale {scale_min} must be a render scale from {SCALE_MIN_FLOOR} \
                 to 1 (of each axis; 1 keeps full resolution)"
            ));
        }
        Ok(Self {
            tau_max_px,
            scale_min,
        })
    }
}

/// The range the budget may move in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BudgetBounds {
    /// The user's τ (px): the budget never asks for more detail than this.
    pub tau_min_px: f32,
    /// The coarsest τ it may choose (px); never below `tau_min_px`.
    pub tau_max_px: f32,
    /// The smallest render scale (of each axis).
    pub scale_min: f32,
}

impl BudgetBounds {
    pub fn new(tau_min_px: f32, limits: BudgetLimits) -> Self {
        Self {
            tau_min_px,
            tau_max_px: tau_min_px.max(limits.tau_max_px),
            scale_min: limits.scale_min,
        }
    }
}

/// The render scales the budget steps through, largest first: 1 down to [`DEFAULT_SCALE_MIN`] by
/// [`SCALE_STEP`], then by [`SCALE_RATIO`], ending at `scale_min` (which need not be one of them).
pub fn scale_steps(scale_min: f32) -> Vec<f32> {
    let mut steps = Vec::new();
    let mut s = 1.0_f32;
    while s > scale_min + 1e-4 {
        steps.push(s);
        s = if s > DEFAULT_SCALE_MIN + 1e-4 {
            s - SCALE_STEP
        } else {
            s * SCALE_RATIO
        };
    }
    steps.push(scale_min);
    steps
}

/// The smallest τ the budget steps to when refining towards a user's τ of 0 (full detail at any
/// size): halving towards 0 would never end.
const TAU_REFINE_FLOOR_PX: f32 = 1.0 / 64.0;

/// What the budget chose for the next frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BudgetChoice {
    /// Screen-space error threshold, display pixels.
    pub tau_px: f32,
    /// Render scale of each axis, in (0, 1].
    pub scale: f32,
}

impl BudgetChoice {
    /// The viewport to draw at for a window of `size`: at least 1×1.
    pub fn viewport(&self, size: (u32, u32)) -> (u32, u32) {
        let scaled = |n: u32| ((n as f32 * self.scale).round() as u32).clamp(1, n.max(1));
        (scaled(size.0), scaled(size.1))
    }

    /// τ for the selection over the scaled viewport (rendered pixels).
    pub fn render_tau_px(&self) -> f32 {
        self.tau_px * self.scale
    }
}

/// What a frame budget decided for one frame (shown by the overlay).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BudgetFrame {
    pub target_fps: f64,
    /// The range the budget moved in.
    pub bounds: BudgetBounds,
    pub choice: BudgetChoice,
    /// Why this frame is drawn at full detail instead of the budget's choice, if it is.
    pub full_detail: Option<FullDetail>,
}

/// Frames the viewer draws at the user's τ and full scale whatever the budget says.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FullDetail {
    /// The camera stood still: the sharp frame is kept while nothing moves.
    Still,
    /// The frame is saved (F12, `--screenshot`): a picture is not degraded for speed.
    Screenshot,
}

impl FullDetail {
    pub fn describe(self) -> &'static str {
        match self {
            FullDetail::Still => "camera still: full detail",
            FullDetail::Screenshot => "screenshot: full detail",
        }
    }
}

/// The controller's state across frames.
#[derive(Clone, Debug)]
pub struct FrameBudget {
    pub target_ms: f64,
    pub bounds: BudgetBounds,
    choice: BudgetChoice,
    smoothed_ms: Option<f64>,
    settle: u32,
    /// Steps taken so far (coarser or finer).
    pub steps: u32,
    /// [`scale_steps`] of the bounds' smallest scale.
    scale_steps: Vec<f32>,
}

impl FrameBudget {
    /// A budget of `target_fps` frames per second (> 0), starting at full detail and scale.
    pub fn new(target_fps: f64, bounds: BudgetBounds) -> Self {
        Self {
            target_ms: 1e3 / target_fps,
            bounds,
            choice: BudgetChoice {
                tau_px: bounds.tau_min_px,
                scale: 1.0,
            },
            smoothed_ms: None,
            settle: 0,
            steps: 0,
            scale_steps: scale_steps(bounds.scale_min),
        }
    }

    pub fn choice(&self) -> BudgetChoice {
        self.choice
    }

    /// The smoothed frame time the controller is judging, if it has one.
    pub fn smoothed_ms(&self) -> Option<f64> {
        self.smoothed_ms
    }

    /// Takes the wall time of the frame just presented and returns the choice for the next one.
    pub fn update(&mut self, frame_ms: f64) -> BudgetChoice {
        if !frame_ms.is_finite() || frame_ms < 0.0 {
            return self.choice;
        }
        if self.settle > 0 {
            self.settle -= 1;
            return self.choice;
        }
        let smoothed = match self.smoothed_ms {
            Some(s) => s + SMOOTHING * (frame_ms - s),
            None => frame_ms,
        };
        self.smoothed_ms = Some(smoothed);
        let mut next = self.choice;
        if smoothed > OVER * self.target_ms {
            // Far over the budget (a slow adapter's first frames): one step per doubling, up to
            // four at once, so a 3 s frame reaches the bounds in two judgements, not eight.
            let steps = (smoothed / self.target_ms).log2().ceil().clamp(1.0, 4.0) as u32;
            for _ in 0..steps {
                match self.coarser(next) {
                    Some(c) => next = c,
                    None => break,
                }
            }
        } else if smoothed < UNDER * self.target_ms {
            next = self.finer(next).unwrap_or(next);
        }
        if next != self.choice {
            self.choice = next;
            self.smoothed_ms = None;
            self.settle = SETTLE_FRAMES;
            self.steps += 1;
        }
        self.choice
    }

    fn coarser(&self, from: BudgetChoice) -> Option<BudgetChoice> {
        let BudgetChoice { tau_px, scale } = from;
        if tau_px < self.bounds.tau_max_px {
            // From a τ of 0, to 1 px: doubling 0 would never move.
            let doubled = if tau_px > 0.0 { tau_px * 2.0 } else { 1.0 };
            Some(BudgetChoice {
                tau_px: doubled.min(self.bounds.tau_max_px),
                scale,
            })
        } else {
            let smaller = self.scale_steps.iter().find(|&&s| s < scale - 1e-4)?;
            Some(BudgetChoice {
                tau_px,
                scale: *smaller,
            })
        }
    }

    fn finer(&self, from: BudgetChoice) -> Option<BudgetChoice> {
        let BudgetChoice { tau_px, scale } = from;
        if scale < 1.0 {
            // The next step up (from a `scale_min` between steps, the step above it).
            let larger = self
                .scale_steps
                .iter()
                .rev()
                .find(|&&s| s > scale + 1e-4)
                .copied()
                .unwrap_or(1.0);
            Some(BudgetChoice {
                tau_px,
                scale: larger,
            })
        } else if tau_px > self.bounds.tau_min_px {
            let half = tau_px / 2.0;
            let floor = self.bounds.tau_min_px.max(TAU_REFINE_FLOOR_PX);
            Some(BudgetChoice {
                tau_px: if half < floor {
                    self.bounds.tau_min_px
                } else {
                    half
                },
                scale,
            })
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A frame's cost: a fixed part plus parts that fall with τ and with the pixel count.
    fn cost_ms(c: BudgetChoice, fixed: f64, geometry_at_tau1: f64, pixels_at_full: f64) -> f64 {
        fixed
            + geometry_at_tau1 / f64::from(c.tau_px).sqrt()
            + pixels_at_full * f64::from(c.scale * c.scale)
    }

    fn run(
        budget: &mut FrameBudget,
        frames: usize,
        cost: impl Fn(BudgetChoice) -> f64,
    ) -> Vec<BudgetChoice> {
        (0..frames)
            .map(|_| {
                let c = budget.choice();
                budget.update(cost(c))
            })
            .collect()
    }

    #[test]
    fn a_fast_scene_keeps_full_detail_and_scale() {
        let mut b = FrameBudget::new(30.0, BudgetBounds::new(1.0, BudgetLimits::default()));
        let choices = run(&mut b, 200, |c| cost_ms(c, 2.0, 10.0, 5.0));
        assert!(choices.iter().all(|c| c.tau_px == 1.0 && c.scale == 1.0));
        assert_eq!(b.steps, 0);
    }

    #[test]
    fn a_slow_scene_coarsens_tau_first_then_scale_and_settles_within_the_budget() {
        let mut b = FrameBudget::new(30.0, BudgetBounds::new(1.0, BudgetLimits::default()));
        let cost = |c| cost_ms(c, 5.0, 60.0, 25.0);
        let choices = run(&mut b, 300, cost);
        let last = *choices.last().unwrap();
        assert!(
            cost(last) <= OVER * b.target_ms,
            "{last:?}: {} ms",
            cost(last)
        );
        // τ was raised before the scale was lowered.
        let first_scaled = choices.iter().position(|c| c.scale < 1.0);
        if let Some(i) = first_scaled {
            assert_eq!(choices[i].tau_px, 16.0, "{:?}", &choices[..=i]);
        }
        // Settled: no oscillation over the last 100 frames.
        assert!(
            choices[200..].iter().all(|c| *c == last),
            "{:?}",
            &choices[200..]
        );
    }

    #[test]
    fn a_scene_that_never_fits_stops_at_the_bounds() {
        let mut b = FrameBudget::new(60.0, BudgetBounds::new(1.0, BudgetLimits::default()));
        let choices = run(&mut b, 300, |c| cost_ms(c, 200.0, 100.0, 100.0));
        let last = *choices.last().unwrap();
        assert_eq!(
            last,
            BudgetChoice {
                tau_px: 16.0,
                scale: 0.5
            }
        );
    }

    #[test]
    fn the_users_limits_are_where_it_stops() {
        for (tau_max_px, scale_min) in [(64.0, 0.25), (32.0, 0.3), (4.0, 1.0)] {
            let limits = BudgetLimits::checked(tau_max_px, scale_min).unwrap();
            let mut b = FrameBudget::new(60.0, BudgetBounds::new(1.0, limits));
            let choices = run(&mut b, 300, |c| cost_ms(c, 200.0, 100.0, 100.0));
            assert!(choices
                .iter()
                .all(|c| c.tau_px <= tau_max_px && c.scale >= scale_min));
            assert_eq!(
                *choices.last().unwrap(),
                BudgetChoice {
                    tau_px: tau_max_px,
                    scale: scale_min
                }
            );
        }
        // A user's τ above the limit is kept: the budget never asks for more detail than it.
        let b = BudgetBounds::new(20.0, BudgetLimits::checked(8.0, 0.5).unwrap());
        assert_eq!(b.tau_max_px, 20.0);
    }

    #[test]
    fn limits_out_of_range_are_refused_by_name() {
        for (tau, scale, flag) in [
            (0.5, 0.5, "--budget-max-tau"),
            (f32::NAN, 0.5, "--budget-max-tau"),
            (1e6, 0.5, "--budget-max-tau"),
            (16.0, 0.0, "--budget-min-scale"),
            (16.0, 1.5, "--budget-min-scale"),
            (16.0, f32::INFINITY, "--budget-min-scale"),
        ] {
            let e = BudgetLimits::checked(tau, scale).unwrap_err();
            assert!(e.starts_with(flag), "{e}");
        }
    }

    #[test]
    fn when_the_load_drops_detail_comes_back_scale_first() {
        let mut b = FrameBudget::new(30.0, BudgetBounds::new(1.0, BudgetLimits::default()));
        run(&mut b, 300, |c| cost_ms(c, 200.0, 100.0, 100.0));
        let back = run(&mut b, 300, |c| cost_ms(c, 1.0, 4.0, 2.0));
        let first_finer_tau = back.iter().position(|c| c.tau_px < 16.0).unwrap();
        assert_eq!(back[first_finer_tau].scale, 1.0);
        assert_eq!(
            *back.last().unwrap(),
            BudgetChoice {
                tau_px: 1.0,
                scale: 1.0
            }
        );
    }

    #[test]
    fn a_cost_on_the_edge_of_a_step_does_not_flip_every_frame() {
        // Costs that put one step just over the budget and the next just under it: the dead band
        // and the settling frames keep the choice from alternating.
        let mut b = FrameBudget::new(30.0, BudgetBounds::new(1.0, BudgetLimits::default()));
        let choices = run(&mut b, 400, |c| if c.tau_px < 4.0 { 36.0 } else { 25.0 });
        let changes = choices.windows(2).filter(|w| w[0] != w[1]).count();
        assert!(changes <= 3, "{changes} changes: {:?}", &choices[..40]);
    }

    #[test]
    fn no_scale_step_back_up_costs_more_than_the_dead_band_allows() {
        for min in [0.5, 0.3, 0.25, 0.125] {
            let steps = scale_steps(min);
            assert_eq!(
                &steps[..5],
                &[1.0, 0.875, 0.75, 0.625, 0.5][..steps.len().min(5)]
            );
            assert_eq!(*steps.last().unwrap(), min);
            for w in steps.windows(2) {
                // Pixels of the step up over those of the step down: at most 0.625 → 0.5's,
                // well inside the dead band's OVER / UNDER (1.92).
                let ratio = f64::from(w[0] / w[1]).powi(2);
                assert!(ratio <= 1.5626, "{min}: {w:?} costs {ratio}");
            }
        }
    }

    #[test]
    fn a_pixel_bound_scene_at_a_small_scale_settles_and_refines_onto_the_steps() {
        // Nearly all pixel cost, so the scale decides: 40 ms at 0.25 (target 33): it settles on
        // one scale near the floor and does not swing between two.
        let limits = BudgetLimits::checked(1.0, 0.125).unwrap();
        let mut b = FrameBudget::new(30.0, BudgetBounds::new(1.0, limits));
        let choices = run(&mut b, 600, |c| cost_ms(c, 1.0, 0.0, 640.0));
        let tail = &choices[300..];
        let changes = tail.windows(2).filter(|w| w[0] != w[1]).count();
        assert_eq!(changes, 0, "{:?}", &tail[..20]);
        assert!(cost_ms(tail[0], 1.0, 0.0, 640.0) <= OVER * 1e3 / 30.0);
        // From a smallest scale between steps, refining goes onto the steps.
        let limits = BudgetLimits::checked(1.0, 0.3).unwrap();
        let mut b = FrameBudget::new(30.0, BudgetBounds::new(1.0, limits));
        run(&mut b, 300, |c| cost_ms(c, 200.0, 0.0, 100.0));
        assert_eq!(b.choice().scale, 0.3);
        let back = run(&mut b, 300, |c| cost_ms(c, 1.0, 0.0, 2.0));
        let mut seen: Vec<f32> = back.iter().map(|c| c.scale).collect();
        seen.dedup();
        let mut steps_up = scale_steps(0.3);
        steps_up.reverse();
        assert_eq!(seen, steps_up);
    }

    #[test]
    fn a_user_tau_of_zero_still_coarsens_and_comes_back() {
        let mut b = FrameBudget::new(30.0, BudgetBounds::new(0.0, BudgetLimits::default()));
        // (The cost model's geometry term at τ 0 is what 1 px costs, not infinite.)
        let at_least_1px = |c: BudgetChoice| BudgetChoice {
            tau_px: c.tau_px.max(1.0),
            ..c
        };
        let slow = run(&mut b, 300, |c| {
            cost_ms(at_least_1px(c), 200.0, 100.0, 100.0)
        });
        assert_eq!(
            *slow.last().unwrap(),
            BudgetChoice {
                tau_px: 16.0,
                scale: 0.5
            }
        );
        let back = run(&mut b, 600, |c| cost_ms(at_least_1px(c), 1.0, 0.0, 2.0));
        assert_eq!(back.last().unwrap().tau_px, 0.0);
        assert!(b.steps < 60, "{} steps", b.steps);
    }

    #[test]
    fn a_frame_far_over_the_budget_takes_several_steps_at_once() {
        let mut b = FrameBudget::new(30.0, BudgetBounds::new(1.0, BudgetLimits::default()));
        // 3 s against 33 ms: four steps, τ 1 → 16.
        assert_eq!(
            b.update(3000.0),
            BudgetChoice {
                tau_px: 16.0,
                scale: 1.0
            }
        );
        for _ in 0..SETTLE_FRAMES {
            b.update(3000.0);
        }
        assert_eq!(
            b.update(3000.0),
            BudgetChoice {
                tau_px: 16.0,
                scale: 0.5
            }
        );
        // Just over: one step.
        let mut b = FrameBudget::new(30.0, BudgetBounds::new(1.0, BudgetLimits::default()));
        assert_eq!(b.update(40.0).tau_px, 2.0);
    }

    #[test]
    fn the_viewport_and_render_tau_follow_the_scale() {
        let c = BudgetChoice {
            tau_px: 4.0,
            scale: 0.5,
        };
        assert_eq!(c.viewport((1280, 720)), (640, 360));
        assert_eq!(c.render_tau_px(), 2.0);
        assert_eq!(
            BudgetChoice {
                tau_px: 1.0,
                scale: 0.5
            }
            .viewport((1, 1)),
            (1, 1)
        );
    }
}
