//! Frame-time statistics of a viewer run (frame time, overlay CPU and GPU time, each pass's mean GPU
//! time), printed at exit so the overlay's cost, and where a flight's frame goes, can be measured.

use crate::render::timing::{Pass, PassTimes, TimingSource};

/// Frame-time statistics of a run, printed when the viewer closes.
#[derive(Debug, Default)]
pub(super) struct RunTimes {
    pub frame_ms: Vec<f32>,
    pub overlay_cpu_ms: Vec<f64>,
    pub overlay_gpu_ms: Vec<f64>,
    /// The frames' GPU times per pass, as they arrived (a few frames late).
    pub pass_ms: PassMeans,
    pub skipped_minimised: u64,
    /// Times the device or surface was lost and opened again.
    pub gpu_reopened: u64,
}

impl RunTimes {
    /// Frames left out of the means: the first ones build pipelines and buffers.
    const WARM_UP: usize = 2;

    pub fn report(&self) -> String {
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        let mut frames: Vec<f64> = self
            .frame_ms
            .iter()
            .skip(Self::WARM_UP)
            .map(|&ms| f64::from(ms))
            .collect();
        frames.sort_by(f64::total_cmp);
        let pct = |p: f64| {
            frames
                .get(((frames.len() as f64 - 1.0) * p).round().max(0.0) as usize)
                .copied()
                .unwrap_or(f64::NAN)
        };
        let skip = Self::WARM_UP.min(self.overlay_cpu_ms.len());
        format!(
            "frame time: mean {:.1} ms, p50 {:.1}, p95 {:.1} over {} frames (first {} left out); overlay: CPU {:.2} ms, GPU {} per frame; frames skipped while minimised: {}; GPU reopened: {}",
            mean(&frames),
            pct(0.5),
            pct(0.95),
            frames.len(),
            Self::WARM_UP,
            mean(&self.overlay_cpu_ms[skip..]),
            if self.overlay_gpu_ms.is_empty() {
                "n/a".to_string()
            } else {
                format!("{:.2} ms", mean(&self.overlay_gpu_ms))
            },
            self.skipped_minimised,
            self.gpu_reopened,
        ) + &self.pass_ms.report()
    }
}

/// Each pass's summed GPU time over the timed frames (the first [`RunTimes::WARM_UP`] left out),
/// and the frames it ran in: a run's means without keeping every frame.
#[derive(Debug, Default)]
pub(super) struct PassMeans {
    arrived: usize,
    frames: u64,
    sums: [f64; Pass::ALL.len()],
    ran: [u64; Pass::ALL.len()],
}

impl PassMeans {
    /// Adds a frame's times; only timestamps count (an adapter without them reports none).
    pub fn add(&mut self, times: &PassTimes) {
        if times.source != TimingSource::Timestamps {
            return;
        }
        self.arrived += 1;
        if self.arrived <= RunTimes::WARM_UP {
            return;
        }
        self.frames += 1;
        for (pass, ms) in times.ran() {
            let slot = pass.slot() as usize;
            self.sums[slot] += ms;
            self.ran[slot] += 1;
        }
    }

    /// `\nGPU ms per frame, mean over N timed frames: …`: each pass's mean per frame (over every
    /// timed frame, so a pass that ran in some says in how many), or nothing without timed frames.
    fn report(&self) -> String {
        if self.frames == 0 {
            return String::new();
        }
        let frames = self.frames as f64;
        let mut total = 0.0;
        let parts: Vec<String> = Pass::ALL
            .iter()
            .filter(|p| self.ran[p.slot() as usize] > 0)
            .map(|pass| {
                let slot = pass.slot() as usize;
                let per_frame = self.sums[slot] / frames;
                total += per_frame;
                let share = if self.ran[slot] < self.frames {
                    format!(" (in {} %)", 100 * self.ran[slot] / self.frames)
                } else {
                    String::new()
                };
                format!("{} {per_frame:.2}{share}", pass.name())
            })
            .collect();
        format!(
            "\nGPU ms per frame, mean over {} timed frames: {} (total {total:.1})",
            self.frames,
            parts.join(", ")
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_report_leaves_out_the_warm_up_and_takes_percentiles_of_the_rest() {
        let times = RunTimes {
            frame_ms: vec![900.0, 800.0, 10.0, 20.0, 30.0, 40.0, 50.0],
            overlay_cpu_ms: vec![9.0, 9.0, 1.0, 1.0, 1.0, 1.0, 1.0],
            overlay_gpu_ms: vec![2.0, 4.0],
            pass_ms: PassMeans::default(),
            skipped_minimised: 3,
            gpu_reopened: 1,
        };
        let text = times.report();
        for needle in [
            "mean 30.0 ms",
            "p50 30.0",
            "p95 50.0",
            "over 5 frames",
            "CPU 1.00 ms",
            "GPU 3.00 ms",
            "minimised: 3",
            "GPU reopened: 1",
        ] {
            assert!(text.contains(needle), "{needle:?} not in {text:?}");
        }
        assert!(
            !text.contains("per frame, mean"),
            "no pass times, no line: {text:?}"
        );
    }

    #[test]
    fn pass_means_are_per_timed_frame_and_say_how_often_a_pass_ran() {
        let frame = |shadow: Option<f64>, upscale: f64| {
            let mut t = PassTimes {
                source: TimingSource::Timestamps,
                ..Default::default()
            };
            t.ms[Pass::Shadow.slot() as usize] = shadow;
            t.ms[Pass::Upscale.slot() as usize] = Some(upscale);
            t
        };
        let mut times = RunTimes::default();
        for t in [
            frame(Some(500.0), 99.0), // warm-up, left out
            frame(Some(500.0), 99.0),
            frame(Some(8.0), 2.0),
            PassTimes::default(), // not timed (an adapter without timestamps): not counted
            frame(None, 4.0),
        ] {
            times.pass_ms.add(&t);
        }
        let text = times.report();
        for needle in [
            "mean over 2 timed frames",
            "shadow map 4.00 (in 50 %)",
            "upscale 3.00 (total",
            "total 7.0",
        ] {
            assert!(text.contains(needle), "{needle:?} not in {text:?}");
        }
    }
}
