//! Frame-time statistics of a viewer run (frame time, overlay CPU and GPU time), printed at exit so
//! the overlay's cost can be measured.

/// Frame-time statistics of a run, printed when the viewer closes.
#[derive(Debug, Default)]
pub(super) struct RunTimes {
    pub frame_ms: Vec<f32>,
    pub overlay_cpu_ms: Vec<f64>,
    pub overlay_gpu_ms: Vec<f64>,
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
    }
}
