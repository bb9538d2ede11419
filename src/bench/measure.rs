//! Measuring one configuration: warm-up, then frames in the shared spread order under a time cap
//! with a minimum count.

use std::time::Instant;

use anyhow::Result;

use super::{results, shot_order, RunSummary, Shot};
use crate::render::gpu::Gpu;
use crate::render::headless::{FrameResult, Headless};
use crate::render::timing::{Pass, TimingSource};
use crate::render::RenderOptions;
use crate::scene::Scene;
use crate::visibility::{DrawList, Techniques, Visibility};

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
        visibility.remember_seen(headless.renderer.take_seen(gpu, &list));
    }
    // The first measured view may be the last warm-up's (a slow run warms up on one frame): it must
    // not reuse that frame's occluders or static layer, as no frame of a flight can.
    visibility.forget_last_frame();
    headless.renderer.forget_last_frame();
    let began = Instant::now();
    let mut sums = Sums::default();
    // In an order whose every prefix spreads over the whole flight: a run that `max_seconds` cuts
    // short (`none` on the forest measures 2–3 of 30) still samples all of it, not its start.
    for i in shot_order::spread_order(shots.len()) {
        if began.elapsed().as_secs_f64() > max_seconds
            && sums.frame_ms.len() >= min_frames.max(1) as usize
        {
            break;
        }
        let lead = lead_in(techniques, scene, shots, i);
        if lead.is_empty() {
            fly_shadows_before(gpu, headless, &mut visibility, scene, shots, i)?;
        }
        for (t, camera) in &lead {
            // Untimed: the frames before this one in the flight, for the state a flight carries.
            let list = visibility.build_for_scene(scene, camera, techniques, *t);
            headless.draw(gpu, &scene.terrain, camera, &list, options)?;
            visibility.remember_seen(headless.renderer.take_seen(gpu, &list));
        }
        if !lead.is_empty() {
            // At the path's start the lead-in is this very view: nothing of it may be kept but
            // the trees it saw.
            visibility.forget_last_frame();
            headless.renderer.forget_last_frame();
        }
        let (t, camera) = &shots[i];
        let start = Instant::now();
        let list = visibility.build_for_scene(scene, camera, techniques, *t);
        let frame = headless.draw(gpu, &scene.terrain, camera, &list, options)?;
        visibility.remember_seen(headless.renderer.take_seen(gpu, &list));
        sums.add(start.elapsed().as_secs_f64() * 1e3, &list, &frame);
    }
    Ok(sums.summary(name, shots))
}

/// The measured frames' numbers, summed.
#[derive(Default)]
struct Sums {
    frame_ms: Vec<f64>,
    triangles: Vec<u64>,
    terrain_triangles: u64,
    static_layer_reused_frames: usize,
    select_ms: f64,
    draws: f64,
    max_error: f32,
    culled: results::Culled,
    stage_ms: Option<[(&'static str, f64); 6]>,
    /// The frame-depth step's read-back and test, milliseconds.
    frame_depth_ms: (f64, f64),
    pass_ms: [(f64, u32); Pass::ALL.len()],
    timing: TimingSource,
    wait_ms: (f64, u32),
}

impl Sums {
    fn add(&mut self, frame_ms: f64, list: &DrawList, frame: &FrameResult) {
        self.frame_ms.push(frame_ms);
        self.static_layer_reused_frames += usize::from(frame.stats.static_layer_reused);
        self.select_ms += list.stats.total_ms;
        self.triangles.push(frame.stats.triangles);
        // Less the nodes the frame's depth hid (the frame's triangles count them out too).
        let hidden_nodes = frame
            .stats
            .frame_depth
            .map_or(0, |f| u64::from(f.nodes_culled));
        self.terrain_triangles +=
            list.stats.terrain_triangles - hidden_nodes * list.terrain_deferral.node_triangles;
        self.draws += f64::from(frame.stats.draw_calls);
        self.max_error = self.max_error.max(list.stats.max_error_px);
        self.culled.frustum += f64::from(list.stats.culled_by_frustum());
        self.culled.portal += f64::from(list.stats.culled_by_portals());
        self.culled.occlusion += f64::from(list.stats.culled_by_occlusion());
        self.culled.frustum_clusters += f64::from(list.stats.instances.frustum_culled_clusters);
        if let Some(f) = frame.stats.frame_depth {
            self.culled.frame_depth += f64::from(f.culled);
            self.culled.frame_depth_clusters += f64::from(f.culled_clusters);
            self.culled.frame_depth_nodes += f64::from(f.nodes_culled);
            self.frame_depth_ms.0 += f.readback_ms;
            self.frame_depth_ms.1 += f.test_ms;
        }
        let stages = self
            .stage_ms
            .get_or_insert_with(|| list.stats.stage_ms().map(|(name, _)| (name, 0.0)));
        for (sum, (_, ms)) in stages.iter_mut().zip(list.stats.stage_ms()) {
            sum.1 += ms;
        }
        self.timing = frame.pass_ms.source;
        if let Some(ms) = frame.pass_ms.frame_wait_ms {
            self.wait_ms = (self.wait_ms.0 + ms, self.wait_ms.1 + 1);
        }
        for (sum, ms) in self.pass_ms.iter_mut().zip(frame.pass_ms.ms) {
            if let Some(ms) = ms {
                *sum = (sum.0 + ms, sum.1 + 1);
            }
        }
    }

    fn summary(self, name: &str, shots: &[Shot]) -> RunSummary {
        let n = self.frame_ms.len().max(1) as f64;
        let stages = self.stage_ms.unwrap_or_default();
        RunSummary {
            name: name.to_string(),
            size: shots.first().map_or((0, 0), |(_, c)| c.viewport_px),
            frames: self.frame_ms.len(),
            frame_ms: results::FrameStats::of(&self.frame_ms),
            select_ms_mean: self.select_ms / n,
            triangles_mean: self.triangles.iter().sum::<u64>() as f64 / n,
            terrain_triangles_mean: self.terrain_triangles as f64 / n,
            static_layer_reused_frames: self.static_layer_reused_frames,
            frame_ms_in_order: self.frame_ms,
            triangles_in_order: self.triangles,
            draw_calls_mean: self.draws / n,
            culled: results::Culled {
                frustum: self.culled.frustum / n,
                portal: self.culled.portal / n,
                occlusion: self.culled.occlusion / n,
                frame_depth: self.culled.frame_depth / n,
                frame_depth_clusters: self.culled.frame_depth_clusters / n,
                frame_depth_nodes: self.culled.frame_depth_nodes / n,
                frustum_clusters: self.culled.frustum_clusters / n,
            },
            stage_ms_mean: stages
                .iter()
                .map(|(name, ms)| (*name, ms / n))
                .chain([
                    ("frame depth read-back", self.frame_depth_ms.0 / n),
                    ("frame depth test", self.frame_depth_ms.1 / n),
                ])
                .collect(),
            max_error_px: self.max_error,
            pass_ms_mean: self
                .pass_ms
                .map(|(sum, k)| (k > 0).then(|| sum / f64::from(k))),
            frame_wait_ms_mean: (self.wait_ms.1 > 0)
                .then(|| self.wait_ms.0 / f64::from(self.wait_ms.1)),
            timing: self.timing,
        }
    }
}

/// A flight's frame interval for [`lead_in`]: 30 frames per second.
const LEAD_IN_S: f64 = 1.0 / 30.0;
/// Frames flown before each measured one: enough for the trees seen to settle (the first hides
/// what the terrain hides, the next what those trees hide, and so on).
const LEAD_IN_FRAMES: u32 = 3;

/// With the frame-depth test, the views a flight would have drawn just before `shot`, oldest
/// first: the test's first pass is the trees the previous frame saw, and measured frames are out
/// of flight order (`spread_order`) and far apart, so each is drawn after the frames 1/30 s apart
/// before it on the scene's path (the previous shot on a path-less flight), as a viewer at 30 fps
/// would have.
fn lead_in(techniques: &Techniques, scene: &Scene, shots: &[Shot], i: usize) -> Vec<Shot> {
    if !(techniques.occlusion && techniques.frame_depth) {
        return Vec::new();
    }
    flight_before(scene, shots, i, LEAD_IN_FRAMES)
}

/// Untimed: brings the object shadow cache to where the frame 1/30 s before `shots[i]` left it, so
/// the measured frame pays for its shadows what a frame of a flight pays.
pub(super) fn fly_shadows_before(
    gpu: &Gpu,
    headless: &mut Headless,
    visibility: &mut Visibility,
    scene: &Scene,
    shots: &[Shot],
    i: usize,
) -> Result<()> {
    if let Some((_, before)) = flight_before(scene, shots, i, 1).first() {
        if let Some(view) = visibility.shadow_view(scene, before) {
            headless.renderer.fly_shadows_to(gpu, before, &view)?;
        }
    }
    Ok(())
}

/// The `frames` views 1/30 s apart before `shots[i]` on the scene's path, oldest first (the
/// previous shot on a path-less flight).
fn flight_before(scene: &Scene, shots: &[Shot], i: usize, frames: u32) -> Vec<Shot> {
    let Some((t, camera)) = shots.get(i) else {
        return Vec::new();
    };
    match &scene.camera_path {
        Some(path) => (1..=frames)
            .rev()
            .map(|k| {
                let before = (t - LEAD_IN_S * f64::from(k)).max(path.keys[0].t_s);
                let mut lead = path.camera_at(before, camera.viewport_px);
                lead.fov_y_rad = camera.fov_y_rad;
                (before, lead)
            })
            .collect(),
        None => i
            .checked_sub(1)
            .and_then(|prev| shots.get(prev))
            .copied()
            .into_iter()
            .collect(),
    }
}
