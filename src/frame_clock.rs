//! The viewer's frame rate as the user sees it: wall time between presented frames, not the time
//! between redraw calls (a redraw that gets no surface texture presents nothing, and a driver may
//! block in acquire or present, so only the presents say how often the picture changes).

use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// The frame rate is averaged over the frames presented in this last stretch of time (at least the
/// last frame, however long it took).
pub const RATE_WINDOW: Duration = Duration::from_secs(1);

/// Intervals kept for the graph.
const HISTORY: usize = 120;

/// What the overlay shows of the frame rate.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FrameRate {
    /// Wall time from the previous present to the last one, milliseconds.
    pub last_ms: f64,
    /// Frames presented per second over the window.
    pub fps: f64,
    /// How many intervals the window held, and how long they took together, seconds.
    pub frames: usize,
    pub window_s: f64,
    /// The last frame's redraw, from its start to its present, less `wait_ms`: the CPU's work,
    /// milliseconds.
    pub cpu_ms: f64,
    /// Of the last redraw, the time spent waiting for the surface's next texture and in present
    /// (for the GPU to free one), milliseconds.
    pub wait_ms: f64,
}

/// Presents seen so far.
#[derive(Debug, Default)]
pub struct FrameClock {
    last_present: Option<Instant>,
    /// (when presented, interval before it in ms), oldest first.
    intervals: VecDeque<(Instant, f64)>,
    last_cpu_ms: f64,
    last_wait_ms: f64,
}

impl FrameClock {
    /// Records a frame presented at `at` whose redraw began at `redraw_started` and waited `waited`
    /// of that time for the surface.
    pub fn presented(&mut self, at: Instant, redraw_started: Instant, waited: Duration) {
        let redraw_ms = at.saturating_duration_since(redraw_started).as_secs_f64() * 1e3;
        self.last_wait_ms = (waited.as_secs_f64() * 1e3).min(redraw_ms);
        self.last_cpu_ms = redraw_ms - self.last_wait_ms;
        if let Some(before) = self.last_present.replace(at) {
            let ms = at.saturating_duration_since(before).as_secs_f64() * 1e3;
            self.intervals.push_back((at, ms));
            while self.intervals.len() > HISTORY {
                self.intervals.pop_front();
            }
        }
    }

    /// Forgets the interval in progress (after a minimise or a device loss the next present is not
    /// one frame after the last).
    pub fn restart(&mut self) {
        self.last_present = None;
    }

    /// The rate over [`RATE_WINDOW`] before the last present; `None` before two presents.
    pub fn rate(&self) -> Option<FrameRate> {
        let &(newest, last_ms) = self.intervals.back()?;
        let mut frames = 0;
        let mut total_ms = 0.0;
        for &(at, ms) in self.intervals.iter().rev() {
            if frames > 0
                && newest.saturating_duration_since(at) + Duration::from_secs_f64(ms / 1e3)
                    > RATE_WINDOW
            {
                break;
            }
            frames += 1;
            total_ms += ms;
        }
        Some(FrameRate {
            last_ms,
            fps: if total_ms > 0.0 {
                frames as f64 * 1e3 / total_ms
            } else {
                0.0
            },
            frames,
            window_s: total_ms / 1e3,
            cpu_ms: self.last_cpu_ms,
            wait_ms: self.last_wait_ms,
        })
    }

    /// The recent intervals, milliseconds, oldest first (for the graph).
    pub fn history_ms(&self) -> Vec<f32> {
        self.intervals.iter().map(|&(_, ms)| ms as f32).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn clock_with(intervals_ms: &[u64]) -> (FrameClock, Instant) {
        let mut clock = FrameClock::default();
        let mut t = Instant::now();
        clock.presented(t, t, Duration::ZERO);
        for &ms in intervals_ms {
            let started = t;
            t += Duration::from_millis(ms);
            // Half of each interval in the redraw, a fifth of that waiting for the surface.
            clock.presented(
                t,
                started + Duration::from_millis(ms / 2),
                Duration::from_millis(ms / 10),
            );
        }
        (clock, t)
    }

    #[test]
    fn the_rate_averages_the_last_second_of_presents() {
        // Fast frames long ago, then ten of 50 ms: the window holds 20 fps, not the old ones.
        let mut intervals = vec![5; 40];
        intervals.extend([50; 30]);
        let (clock, _) = clock_with(&intervals);
        let rate = clock.rate().unwrap();
        assert_eq!(rate.frames, 20);
        assert!((rate.fps - 20.0).abs() < 1e-6, "{rate:?}");
        assert!((rate.last_ms - 50.0).abs() < 1e-6);
        assert!((rate.cpu_ms - 20.0).abs() < 1e-6, "{rate:?}");
        assert!((rate.wait_ms - 5.0).abs() < 1e-6, "{rate:?}");
    }

    #[test]
    fn one_slow_frame_is_the_whole_window() {
        let (clock, _) = clock_with(&[16, 16, 16, 1500]);
        let rate = clock.rate().unwrap();
        assert_eq!(rate.frames, 1);
        assert!((rate.fps - 1.0 / 1.5).abs() < 1e-6, "{rate:?}");
        assert!((rate.window_s - 1.5).abs() < 1e-6);
    }

    #[test]
    fn no_rate_before_two_presents_and_none_across_a_restart() {
        let (mut clock, t) = clock_with(&[]);
        assert!(clock.rate().is_none());
        clock.restart();
        let later = t + Duration::from_secs(30);
        clock.presented(later, later, Duration::ZERO);
        assert!(clock.rate().is_none(), "a minimised stretch is not a frame");
        assert_eq!(clock.history_ms().len(), 0);
    }
}
