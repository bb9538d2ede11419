//! `bench --target-fps N`: the error each scene needs to hold a frame budget, the paper's "error
//! against run time" turned around. Each scene's flight is flown (looped to twice its frames) with
//! the viewer's controller choosing τ and render scale from the frames before, exactly as `view`
//! does for a moving camera; the settled half of the run reports its frame time, the τ and scale it
//! needed, and the largest screen-space error it accepted, in display pixels.

use std::fmt::Write as _;
use std::time::Instant;

use anyhow::Result;

use super::Shot;
use crate::frame_budget::{BudgetBounds, BudgetChoice, BudgetLimits, FrameBudget, OVER};
use crate::render::gpu::Gpu;
use crate::render::headless::Headless;
use crate::render::upscale::at_render_scale;
use crate::render::RenderOptions;
use crate::scene::Scene;
use crate::visibility::{Techniques, Visibility};

/// One scene at one size under the budget.
#[derive(Clone, Debug)]
pub struct BudgetRun {
    pub scene: String,
    pub size: (u32, u32),
    pub target_fps: f64,
    /// The range the budget moved in (the user's limits, τ never below `--tau`).
    pub bounds: BudgetBounds,
    /// Frames flown, and how many (the last half) the summary is over.
    pub frames: usize,
    pub settled_frames: usize,
    /// Mean wall time of a settled frame (visibility, draw and GPU wait), milliseconds.
    pub settled_ms_mean: f64,
    /// The choice at the end of the run, and the coarsest of the settled half.
    pub final_choice: BudgetChoice,
    pub coarsest_tau_px: f32,
    pub smallest_scale: f32,
    /// The largest screen-space error accepted over the settled half, display pixels.
    pub max_error_display_px: f32,
    /// Settled frames over the budget by more than the controller's dead band.
    pub frames_over: usize,
}

impl BudgetRun {
    /// Whether the settled frames held the budget (mean within the dead band).
    pub fn held(&self) -> bool {
        self.settled_ms_mean <= OVER * 1e3 / self.target_fps
    }
}

/// Flies `shots` (looped to `frames`) under a budget of `target_fps`, starting from `techniques`'
/// τ at full scale.
#[allow(clippy::too_many_arguments)]
pub fn hold_budget(
    gpu: &Gpu,
    headless: &mut Headless,
    scene_name: &str,
    scene: &Scene,
    shots: &[Shot],
    techniques: &Techniques,
    options: &RenderOptions,
    target_fps: f64,
    limits: BudgetLimits,
    frames: usize,
) -> Result<BudgetRun> {
    let mut controller = FrameBudget::new(target_fps, BudgetBounds::new(techniques.tau_px, limits));
    let mut visibility = Visibility::default();
    let mut measured = Vec::with_capacity(frames);
    for i in 0..frames.max(1) {
        let Some((t, camera)) = shots.get(i % shots.len().max(1)) else {
            break;
        };
        let choice = controller.choice();
        let (camera, scaled, opts) = at_render_scale(camera, techniques, options, choice);
        let start = Instant::now();
        let list = visibility.build_for_scene(scene, &camera, &scaled, *t);
        headless.draw(gpu, &scene.terrain, &camera, &list, &opts)?;
        visibility.remember_seen(headless.renderer.take_seen(gpu, &list));
        let ms = start.elapsed().as_secs_f64() * 1e3;
        controller.update(ms);
        measured.push((choice, ms, list.stats.max_error_px / choice.scale));
    }
    let settled = &measured[measured.len() / 2..];
    let n = settled.len().max(1) as f64;
    let target_ms = 1e3 / target_fps;
    Ok(BudgetRun {
        scene: scene_name.to_string(),
        size: shots.first().map_or((0, 0), |(_, c)| c.viewport_px),
        target_fps,
        bounds: controller.bounds,
        frames: measured.len(),
        settled_frames: settled.len(),
        settled_ms_mean: settled.iter().map(|(_, ms, _)| ms).sum::<f64>() / n,
        final_choice: controller.choice(),
        coarsest_tau_px: settled.iter().map(|(c, _, _)| c.tau_px).fold(0.0, f32::max),
        smallest_scale: settled.iter().map(|(c, _, _)| c.scale).fold(1.0, f32::min),
        max_error_display_px: settled.iter().map(|(_, _, e)| *e).fold(0.0, f32::max),
        frames_over: settled
            .iter()
            .filter(|(_, ms, _)| *ms > OVER * target_ms)
            .count(),
    })
}

/// The runs as a Markdown table (printed and written as `budget.md`).
pub fn table(runs: &[BudgetRun], adapter: &str) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "Frame budget held by τ and render scale (bench --target-fps), {adapter}\n"
    );
    let _ = writeln!(
        out,
        "| scene | size | budget | bounds: τ px, scale | settled frame ms | held | τ px (coarsest) | scale (smallest) | max error, display px | frames over |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|---|---|---|");
    for r in runs {
        let _ = writeln!(
            out,
            "| {} | {}x{} | {:.0} fps ({:.1} ms) | ≤ {}, ≥ {:.3} | {:.1} | {} | {} ({}) | {:.3} ({:.3}) | {:.2} | {}/{} |",
            r.scene,
            r.size.0,
            r.size.1,
            r.target_fps,
            1e3 / r.target_fps,
            r.bounds.tau_max_px,
            r.bounds.scale_min,
            r.settled_ms_mean,
            if r.held() { "yes" } else { "no" },
            r.final_choice.tau_px,
            r.coarsest_tau_px,
            r.final_choice.scale,
            r.smallest_scale,
            r.max_error_display_px,
            r.frames_over,
            r.settled_frames
        );
    }
    out
}
