//! `BudgetArgs`: the limits a frame budget moves in (`view`, `bench --target-fps`).

use anyhow::{anyhow, bail, Result};
use clap::Args;

use crate::frame_budget::{BudgetLimits, DEFAULT_SCALE_MIN, DEFAULT_TAU_MAX_PX};

/// How far from full detail the frame budget may go.
#[derive(Debug, Args, Clone)]
pub struct BudgetArgs {
    /// The coarsest screen-space error the frame budget may choose, pixels (1 to 256). Larger
    /// holds the frame rate on a slower adapter with coarser trees and terrain; the overlay shows
    /// the error accepted. [default: 16]
    #[arg(long, allow_hyphen_values = true)]
    pub budget_max_tau: Option<f32>,
    /// The smallest render scale the frame budget may choose, of each axis (0.125 to 1; 1 keeps
    /// full resolution). The frame is drawn that much smaller and upscaled. [default: 0.5]
    #[arg(long, allow_hyphen_values = true)]
    pub budget_min_scale: Option<f32>,
}

impl BudgetArgs {
    /// The limits; `budget_on`: whether a frame budget runs (the flags mean nothing without one).
    pub fn limits(&self, budget_on: bool) -> Result<BudgetLimits> {
        if !budget_on {
            if let Some(flag) = [
                self.budget_max_tau.map(|_| "--budget-max-tau"),
                self.budget_min_scale.map(|_| "--budget-min-scale"),
            ]
            .into_iter()
            .flatten()
            .next()
            {
                bail!("{flag} bounds a frame budget: give a --target-fps above 0 with it");
            }
        }
        BudgetLimits::checked(
            self.budget_max_tau.unwrap_or(DEFAULT_TAU_MAX_PX),
            self.budget_min_scale.unwrap_or(DEFAULT_SCALE_MIN),
        )
        .map_err(|e| anyhow!(e))
    }
}
