//! Frame-time statistics of a viewer run (frame time, overlay CPU and GPU time), printed at exit so
//! the overlay's cost can be measured.

use crate::render::timing::{Pass, PassTimes};

/// Frame-time statistics of a run, printed when the viewer closes.
#[derive(Debug, Default)]
pub(super) struct RunTimes {
    pub frame_ms: Vec<f32>,
    pub overlay_cpu_ms: Vec<f64>,
    pub overlay_gpu_ms: Vec<f64>,
    /// Each frame's GPU times per pass, as they arrived (a few frames late).
    pub pass_ms: Vec<PassTimes>,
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
        ) + &self.pass_means()
    }

    /// Each pass's mean GPU time over the frames whose times arrived (first ones left out), and
    /// the share of frames it ran in: where a flight's frame goes.
    fn pass_means(&self) -> String {
        let frames = &self.pass_ms[Self::WARM_UP.min(self.pass_ms.len())..];
        if frames.is_empty() {
            return String::new();
        }
        let mut parts = Vec::new();
        let mut total = 0.0;
        for pass in Pass::ALL {
            let ran: Vec<f64> = frames.iter().filter_map(|t| t.get(pass)).collect();
            if ran.is_empty() {
                continue;
            }
            let per_frame = ran.iter().sum::<f64>() / frames.len() as f64;
            total += per_frame;
            parts.push(format!(
                "{} {per_frame:.2}{}",
                pass.name(),
                if ran.len() < frames.len() {
                    format!(" (in {} %)", 100 * ran.len() / frames.len())
                } else {
                    String::new()
                }
            ));
        }
        format!(
            "\nGPU ms per frame, mean over {} timed frames: {} (total {total:.1})",
            frames.len(),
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
            pass_ms: Vec::new(),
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
            let mut t = PassTimes::default();
            t.ms[Pass::Shadow.slot() as usize] = shadow;
            t.ms[Pass::Upscale.slot() as usize] = Some(upscale);
            t
        };
        let times = RunTimes {
            pass_ms: vec![
                frame(Some(500.0), 99.0), // warm-up, left out
                frame(Some(500.0), 99.0),
                frame(Some(8.0), 2.0),
                frame(None, 4.0),
            ],
            ..Default::default()
        };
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
