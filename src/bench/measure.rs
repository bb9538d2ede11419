//! Measuring one configuration: warm-up, then frames in the shared spread order under a time cap
//! with a minimum count.

use std::time::Instant;

use anyhow::Result;

use super::{results, shot_order, RunSummary, Shot};
use crate::render::gpu::Gpu;
use crate::render::headless::Headless;
use crate::render::timing::{Pass, TimingSource};
use crate::render::RenderOptions;
use crate::scene::Scene;
use crate::visibility::{Techniques, Visibility};

/// How many frames a configuration draws: `warmup` unmeasured ones (stopping early after a quarter of
/// `max_seconds`, keeping one), then measured ones until `max_seconds` has passed and at least
/// `min_frames` were measured.
#[derive(Clone, Copy, Debug)]
pub struct FrameBudget {
    pub warmup: u32,
    pub max_seconds: f64,
    pub min_frames: u32,
}

/// Flies the shots with the given techniques and summarises them.
#[allow(clippy::too_many_arguments)]
pub fn measure(
    gpu: &Gpu,
    headless: &mut Headless,
    scene: &Scene,
    shots: &[Shot],
    techniques: &Techniques,
    budget: &FrameBudget,
    name: &str,
    options: &RenderOptions,
) -> Result<RunSummary> {
    let FrameBudget {
        warmup,
        max_seconds,
        min_frames,
    } = *budget;
    let mut visibility = Visibility::default();
    let warm_began = Instant::now();
    for (i, (t, camera)) in shots.iter().take(warmup as usize).enumerate() {
        if i > 0 && warm_began.elapsed().as_secs_f64() > max_seconds / 4.0 {
            break;
        }
        let list = visibility.build_for_scene(scene, camera, techniques, *t);
        headless.draw(gpu, &scene.terrain, camera, &list, options)?;
    }
    // The first measured view may be the last warm-up's (a slow run warms up on one frame): it must
    // not reuse that frame's occluders or static layer, as no frame of a flight can.
    visibility.forget_last_frame();
    headless.renderer.forget_last_frame();
    let mut static_layer_reused_frames = 0;
    let began = Instant::now();
    let (mut frame_ms, mut select_ms, mut triangles, mut draws, mut max_error) =
        (vec![], 0.0, vec![], 0.0, 0.0f32);
    let mut culled = results::Culled::default();
    let mut stage_sums = crate::visibility::VisibilityStats::default().stage_ms();
    let mut pass_sums = [(0.0, 0u32); Pass::ALL.len()];
    let mut timing = TimingSource::default();
    let mut wait_sum = (0.0, 0u32);
    // In an order whose every prefix spreads over the whole flight: a run that `max_seconds` cuts
    // short (`none` on the forest measures 2–3 of 30) still samples all of it, not its start.
    for (t, camera) in shot_order::spread_order(shots.len())
        .into_iter()
        .map(|i| &shots[i])
    {
        if began.elapsed().as_secs_f64() > max_seconds
            && frame_ms.len() >= min_frames.max(1) as usize
        {
            break;
        }
        let start = Instant::now();
        let list = visibility.build_for_scene(scene, camera, techniques, *t);
        let frame = headless.draw(gpu, &scene.terrain, camera, &list, options)?;
        frame_ms.push(start.elapsed().as_secs_f64() * 1e3);
        static_layer_reused_frames += usize::from(frame.stats.static_layer_reused);
        select_ms += list.stats.total_ms;
        triangles.push(list.triangles());
        draws += f64::from(frame.stats.draw_calls);
        max_error = max_error.max(list.stats.max_error_px);
        culled.frustum += f64::from(list.stats.culled_by_frustum());
        culled.portal += f64::from(list.stats.culled_by_portals());
        culled.occlusion += f64::from(list.stats.culled_by_occlusion());
        for (sum, (_, ms)) in stage_sums.iter_mut().zip(list.stats.stage_ms()) {
            sum.1 += ms;
        }
        timing = frame.pass_ms.source;
        if let Some(ms) = frame.pass_ms.frame_wait_ms {
            wait_sum = (wait_sum.0 + ms, wait_sum.1 + 1);
        }
        for (sum, ms) in pass_sums.iter_mut().zip(frame.pass_ms.ms) {
            if let Some(ms) = ms {
                *sum = (sum.0 + ms, sum.1 + 1);
            }
        }
    }
    let n = frame_ms.len().max(1) as f64;
    Ok(RunSummary {
        name: name.to_string(),
        size: shots.first().map_or((0, 0), |(_, c)| c.viewport_px),
        frames: frame_ms.len(),
        frame_ms: results::FrameStats::of(&frame_ms),
        select_ms_mean: select_ms / n,
        triangles_mean: triangles.iter().sum::<u64>() as f64 / n,
        static_layer_reused_frames,
        frame_ms_in_order: frame_ms,
        triangles_in_order: triangles,
        draw_calls_mean: draws / n,
        culled: results::Culled {
            frustum: culled.frustum / n,
            portal: culled.portal / n,
            occlusion: culled.occlusion / n,
        },
        stage_ms_mean: stage_sums
            .iter()
            .map(|(name, ms)| (*name, ms / n))
            .collect(),
        max_error_px: max_error,
        pass_ms_mean: pass_sums.map(|(sum, k)| (k > 0).then(|| sum / f64::from(k))),
        frame_wait_ms_mean: (wait_sum.1 > 0).then(|| wait_sum.0 / f64::from(wait_sum.1)),
        timing,
    })
}
