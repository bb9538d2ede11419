//! The AO quality presets: plain data, shared by scene files, the command line and the AO pass
//! (which lives above them in the layers and re-exports it).

/// Cost/quality presets: resolution, slices and steps per side of a slice. Priced on lavapipe (2 cores)
/// at 1280×720, where the default must cost at most two full-screen passes (≈ 8 ms) with its blur;
/// the README has the measured error and time of each.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AoQuality {
    /// Quarter resolution, 2 slices × 4 steps.
    Low,
    /// Quarter resolution, 2 slices × 6 steps.
    #[default]
    Medium,
    /// Half resolution, 3 slices × 6 steps.
    High,
    /// Full resolution, 8 slices × 16 steps: close to the estimator's limit, for error tables.
    Ultra,
}

impl AoQuality {
    pub const ALL: [AoQuality; 4] = [
        AoQuality::Low,
        AoQuality::Medium,
        AoQuality::High,
        AoQuality::Ultra,
    ];

    /// (pixels per AO texel, slices, steps per side).
    pub fn params(self) -> (u32, u32, u32) {
        match self {
            AoQuality::Low => (4, 2, 4),
            AoQuality::Medium => (4, 2, 6),
            AoQuality::High => (2, 3, 6),
            AoQuality::Ultra => (1, 8, 16),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            AoQuality::Low => "low",
            AoQuality::Medium => "medium",
            AoQuality::High => "high",
            AoQuality::Ultra => "ultra",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|q| q.name() == s)
    }
}
