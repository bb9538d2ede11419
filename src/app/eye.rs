//! The eye's adaptation: the viewer's exposure follows the frame's metered luminance (its geometric
//! mean, from `render::exposure_meter`) over about a second, so a room lit only through its windows
//! is seen as a person walking in would see it, and a sunlit slope as before. `render`, `bench` and
//! `sweep` keep a fixed exposure (×1).

use std::time::Instant;

/// Mean log2 luminance the eye brings to exposure ×1: the default scene's opening view meters −2.7
/// (the terrain's −1.9, the forest's −2.3, the Shennongjia path's last view −3.0; lavapipe).
pub const KEY_LOG2: f32 = -2.7;
/// Exposure bounds, log2: ×1 to ×8. The eye brightens a dim view (a room lit through its windows)
/// and never darkens a sunlit one below ×1, the exposure the scenes are made for; darker than ×8
/// stays dark, as a cellar does.
pub const LOG2_RANGE: (f32, f32) = (0.0, 3.0);
/// Time constant of the adaptation: 95 % of a step in about a second.
pub const TIME_CONSTANT_S: f32 = 0.33;

#[derive(Clone, Debug)]
pub struct EyeAdaptation {
    /// Adapting (else a fixed exposure ×1).
    pub on: bool,
    log2_exposure: f32,
    /// Where the last metering says the exposure should go.
    target_log2: Option<f32>,
    /// The last metered mean log2 luminance.
    pub metered_log2: Option<f32>,
    last: Option<Instant>,
}

impl EyeAdaptation {
    pub fn new(on: bool) -> Self {
        Self {
            on,
            log2_exposure: 0.0,
            target_log2: None,
            metered_log2: None,
            last: None,
        }
    }

    /// A frame's mean log2 luminance (before adaptation) arrived. The first one is taken at once: a
    /// viewer that opens indoors does not start blind.
    pub fn metered(&mut self, mean_log2: f32) {
        if !mean_log2.is_finite() {
            return;
        }
        self.metered_log2 = Some(mean_log2);
        let target = (KEY_LOG2 - mean_log2).clamp(LOG2_RANGE.0, LOG2_RANGE.1);
        if self.target_log2.is_none() {
            self.log2_exposure = target;
        }
        self.target_log2 = Some(target);
    }

    /// Moves the exposure towards the target by the time since the last call.
    pub fn advance(&mut self, now: Instant) {
        let dt = self
            .last
            .map_or(0.0, |l| now.saturating_duration_since(l).as_secs_f32());
        self.last = Some(now);
        if let Some(target) = self.target_log2 {
            let k = 1.0 - (-dt.min(10.0) / TIME_CONSTANT_S).exp();
            self.log2_exposure += (target - self.log2_exposure) * k;
        }
    }

    /// The exposure the composite applies.
    pub fn exposure(&self) -> f32 {
        if self.on {
            self.log2_exposure.exp2()
        } else {
            1.0
        }
    }

    /// Whether the exposure is still moving by more than a few percent.
    pub fn adapting(&self) -> bool {
        self.on
            && self
                .target_log2
                .is_some_and(|t| (t - self.log2_exposure).abs() > 0.05)
    }

    /// "exposure ×2.40 (adapting to the view)", for the status line and screenshots' notices.
    pub fn describe(&self) -> String {
        if !self.on {
            return "exposure ×1 fixed (X adapts to the view)".to_string();
        }
        let state = if self.adapting() {
            "adapting to the view"
        } else {
            "adapted to the view"
        };
        format!("exposure ×{:.2} ({state}; X fixes it)", self.exposure())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn the_eye_opens_adapted_then_follows_a_darker_view_over_about_a_second() {
        let t0 = Instant::now();
        let mut eye = EyeAdaptation::new(true);
        eye.advance(t0);
        eye.metered(KEY_LOG2);
        assert_eq!(eye.exposure(), 1.0, "a sunlit view at the key: ×1 at once");
        // Walking into a room 2 stops darker: ×4 is the goal, reached over about a second.
        eye.metered(KEY_LOG2 - 2.0);
        eye.advance(t0 + Duration::from_millis(100));
        let early = eye.exposure();
        assert!(early > 1.1 && early < 2.0, "after 0.1 s: ×{early}");
        assert!(eye.adapting());
        eye.advance(t0 + Duration::from_millis(1100));
        let late = eye.exposure();
        assert!((late - 4.0).abs() < 0.5, "after 1.1 s: ×{late}");
        eye.advance(t0 + Duration::from_secs(3));
        assert!(!eye.adapting());
        // Brighter than the key stays at ×1; darker than the range allows stays darker; fixed
        // exposure is ×1.
        eye.metered(KEY_LOG2 + 2.0);
        eye.advance(t0 + Duration::from_secs(10));
        assert!((eye.exposure() - 1.0).abs() < 1e-3, "×{}", eye.exposure());
        eye.metered(KEY_LOG2 - 10.0);
        eye.advance(t0 + Duration::from_secs(20));
        assert!((eye.exposure() - LOG2_RANGE.1.exp2()).abs() < 1e-3);
        eye.on = false;
        assert_eq!(eye.exposure(), 1.0);
        assert!(eye.describe().contains("fixed"));
    }
}
