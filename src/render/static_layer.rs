//! The static layer's passes: one pass (terrain, buildings, trees), or with the frame-depth test
//! two — the trees and terrain nodes seen last frame first, then, after reading that depth back
//! and testing the others against it, the nodes and trees it could not hide, with the final
//! depth's reduction and copy behind them, read by [`Renderer::take_seen`] once the frame is
//! submitted. Each pass begins with its terrain's depth and deferred shading, each a render pass
//! of its own (the second's shades only the pixels its nodes won).

use super::depth_reduce::{DepthReducer, PendingReducedDepth};
use super::gpu::{Gpu, WaitError};
use super::mesh_pass::DrawGroup;
use super::timing::Pass;
use super::Renderer;
use crate::camera::Camera;
use crate::visibility::frame_depth::{self, DepthImage, FrameDepthOutcome, ReducedDepth, Seen};
use crate::visibility::DrawList;

/// The frame's final depth on its way to the CPU, for the seen test of [`Renderer::take_seen`].
#[derive(Default)]
pub(super) struct FinalDepth {
    /// The reduced depth recorded behind the second pass, its submit, and the frame's camera.
    pending: Option<(PendingReducedDepth, wgpu::SubmissionIndex, Camera)>,
    /// What reading and testing the last one cost, milliseconds (read-back, test): the next
    /// frame's step counts them.
    cost_ms: (f64, f64),
}

impl FinalDepth {
    /// At a frame's start: forgets a depth no driver took (this frame's test replaces it) and
    /// hands over what the last one cost (for this frame's step; lost if it runs no test).
    pub(super) fn begin_frame(&mut self) -> (f64, f64) {
        self.pending = None;
        std::mem::take(&mut self.cost_ms)
    }
}

impl Renderer {
    /// The shadow casters, then the static layer's terrain, buildings and first-pass trees, and
    /// with `late` the second pass's trees in the same pass.
    pub(super) fn record_first_pass(&mut self, encoder: &mut wgpu::CommandEncoder, late: bool) {
        let Some(layers) = &self.layers else {
            return;
        };
        if self.object_shadows {
            if let (Some(casters), Some(mesh)) = (&mut self.casters, &self.mesh) {
                let timestamps = casters
                    .pending()
                    .then(|| self.timer.writes(Pass::Shadow))
                    .flatten();
                casters.record(encoder, &self.shadow_map, mesh, timestamps);
            }
        }
        let (frame, shadow) = (&self.frame_bind_group, self.sun_shadow.bind_group());
        // The terrain's depth, its deferred shading, then trees and buildings over it (the
        // terrain's pixels behind them are shaded too, but each once a pass; see terrain_shade.rs).
        let timestamps = self.timer.writes_part(Pass::Static, true);
        if self.terrain.shades_deferred() {
            let mut pass = layers.static_layer.begin_depth_pass(
                encoder,
                "static layer, terrain depth",
                timestamps,
            );
            self.terrain.record(&mut pass, frame, shadow);
            drop(pass);
            self.terrain.record_shading(
                encoder,
                &layers.static_layer,
                frame,
                shadow,
                self.plan.clear,
            );
        } else {
            let mut pass = layers.static_layer.begin_pass(
                encoder,
                "static layer, terrain",
                Some(self.plan.clear),
                timestamps,
            );
            self.terrain.record(&mut pass, frame, shadow);
        }
        let mut pass = layers.static_layer.begin_pass(
            encoder,
            "static layer",
            None,
            self.timer.writes_part(Pass::Static, false),
        );
        if let Some(mesh) = &self.mesh {
            mesh.record_prepass(&mut pass, frame, shadow, DrawGroup::Static);
            mesh.record(&mut pass, frame, shadow, DrawGroup::Static);
            if late {
                mesh.record_prepass(&mut pass, frame, shadow, DrawGroup::Late);
                mesh.record(&mut pass, frame, shadow, DrawGroup::Late);
            }
        }
    }

    /// The frame-depth test's survivors, drawn over the first pass: the terrain nodes (depth
    /// and mark, then their shading, where the terrain's shading is deferred), then the trees.
    pub(super) fn record_second_pass(&mut self, encoder: &mut wgpu::CommandEncoder) {
        let Some(layers) = &self.layers else {
            return;
        };
        let (frame, shadow) = (&self.frame_bind_group, self.sun_shadow.bind_group());
        let terrain = &self.terrain;
        // The mark exists once the layers do (`TerrainPass::bind_depth`).
        let marked = terrain
            .late_shades_deferred()
            .then(|| terrain.mark_view())
            .flatten();
        debug_assert!(marked.is_some() || !terrain.late_shades_deferred());
        let timestamps = if let Some(mark) = marked {
            let mut pass = layers.static_layer.begin_marked_depth_pass(
                encoder,
                "static layer, second pass terrain depth",
                mark,
                self.timer.writes_part(Pass::StaticLate, true),
            );
            terrain.record_late(&mut pass, frame, shadow);
            drop(pass);
            terrain.record_late_shading(encoder, &layers.static_layer, frame, shadow);
            self.timer.writes_part(Pass::StaticLate, false)
        } else {
            self.timer.writes(Pass::StaticLate)
        };
        let mut pass =
            layers
                .static_layer
                .begin_pass(encoder, "static layer, second pass", None, timestamps);
        if marked.is_none() {
            terrain.record_late(&mut pass, frame, shadow);
        }
        if let Some(mesh) = &self.mesh {
            mesh.record_prepass(&mut pass, frame, shadow, DrawGroup::Late);
            mesh.record(&mut pass, frame, shadow, DrawGroup::Late);
        }
    }

    /// The trees and terrain nodes deferred to the frame-depth test: the first pass is drawn now,
    /// its depth reduced and read back, and only the trees and nodes it does not hide are added.
    /// The second pass is submitted too, with the reduction and copy of the frame's final depth
    /// behind it, which nothing waits for here: [`Renderer::take_seen`] reads it. `carried_ms` is
    /// the last frame's final-depth read-back and test ([`FinalDepth::begin_frame`]).
    pub(super) fn prepare_second_pass(
        &mut self,
        gpu: &Gpu,
        camera: &Camera,
        draw_list: &DrawList,
        (carried_readback_ms, carried_test_ms): (f64, f64),
    ) {
        let size = self.layers.as_ref().map_or((1, 1), |l| l.size);
        let (depth, readback_ms) =
            self.draw_and_read_depth(gpu, |r, e| r.record_first_pass(e, false));
        let tested = depth.is_some();
        let mut outcome = match (depth, &self.mesh) {
            (Some(depth), mesh) => frame_depth::test_deferred(
                depth,
                camera,
                &draw_list.deferred,
                &draw_list.terrain_deferral,
                draw_list.drawn_trees.len(),
                |model, level, cluster| {
                    mesh.as_ref()
                        .map_or(0, |m| m.draw_triangles(model, level, cluster))
                },
            ),
            // No depth to test against: draw every deferred tree and node, anywhere.
            (None, _) => FrameDepthOutcome {
                survivors: frame_depth::all_deferred(&draw_list.deferred),
                node_survivors: draw_list.terrain_deferral.deferred.clone(),
                node_pixels: vec![[0, 0, size.0 - 1, size.1 - 1]],
                ..FrameDepthOutcome::default()
            },
        };
        outcome.stats.readback_ms = readback_ms + carried_readback_ms;
        // The split of the terrain's nodes is the test's too (made with the draw list).
        outcome.stats.test_ms += carried_test_ms + draw_list.terrain_deferral.split_ms;
        if let Some(mesh) = &mut self.mesh {
            mesh.prepare_late(gpu, camera, &outcome.survivors);
        }
        self.terrain
            .prepare_late(gpu, &outcome.node_survivors, &outcome.node_pixels, size);
        let mut encoder = gpu.device.create_command_encoder(&Default::default());
        self.record_second_pass(&mut encoder);
        // The reduction still holds the first pass's depth: only where the second pass drew can
        // the final depth differ. Without a first depth (not tested) all of it is reduced again.
        let changed: Vec<[u32; 4]> = [&outcome.node_pixels, &outcome.tree_pixels]
            .into_iter()
            .flatten()
            .copied()
            .collect();
        let final_depth = self.record_depth_reduction(
            gpu,
            &mut encoder,
            Pass::DepthReduce,
            tested.then_some(&changed[..]),
        );
        if let Some(depth) = &final_depth {
            outcome.stats.final_reduced_share = depth.share_reduced();
        }
        let submission = gpu.queue.submit([encoder.finish()]);
        self.final_depth.pending = final_depth.map(|depth| {
            depth.map();
            (depth, submission, *camera)
        });
        self.plan.drawn_in_prepare = true;
        self.frame_depth = Some(outcome);
    }

    /// The trees and terrain nodes the frame-depth test saw this frame (for
    /// [`crate::visibility::Visibility::remember_seen`]), if it ran: the parts of the first
    /// pass's trees and its nodes (`draw_list`, the list the frame was prepared with) and of the
    /// second pass's that the frame's final depth does not hide, the next frame's first pass.
    /// Waits for the GPU to have drawn the second pass, not the rest of the frame: call it once
    /// the frame is submitted. Reading and testing are counted in the next frame's step.
    pub fn take_seen(&mut self, gpu: &Gpu, draw_list: &DrawList) -> Option<Seen> {
        self.take_seen_keeping(gpu, draw_list, false)
            .map(|(seen, _)| seen)
    }

    /// [`Renderer::take_seen`], and a copy of the final depth as reduced for it (tests).
    pub fn take_seen_and_final_depth(
        &mut self,
        gpu: &Gpu,
        draw_list: &DrawList,
    ) -> Option<(Seen, ReducedDepth)> {
        let (seen, depth) = self.take_seen_keeping(gpu, draw_list, true)?;
        Some((seen, depth?))
    }

    fn take_seen_keeping(
        &mut self,
        gpu: &Gpu,
        draw_list: &DrawList,
        keep_depth: bool,
    ) -> Option<(Seen, Option<ReducedDepth>)> {
        let (depth, submission, camera) = self.final_depth.pending.take()?;
        // The GPU's drawing, untimed here (the reduction is timed on the GPU).
        gpu.wait_for(submission.clone()).ok()?;
        let started = std::time::Instant::now();
        let depth = depth.read(gpu, submission).ok()?;
        let kept = keep_depth.then(|| depth.clone());
        let tested = std::time::Instant::now();
        let (survivors, node_survivors) =
            self.frame_depth.as_ref().map_or((&[][..], &[][..]), |o| {
                (&o.survivor_boxes[..], &o.node_survivors[..])
            });
        let seen = frame_depth::seen_in(
            depth,
            &camera,
            &[&draw_list.drawn_trees, survivors],
            &[&draw_list.terrain_deferral.first_pass, node_survivors],
        );
        let ms = |from: std::time::Instant, to: std::time::Instant| (to - from).as_secs_f64() * 1e3;
        self.final_depth.cost_ms = (ms(started, tested), ms(tested, std::time::Instant::now()));
        Some((seen, kept))
    }

    /// Brings the object shadow cache to where a flight at `camera` would have left it (untimed):
    /// what a driver whose frames are far apart, such as the benchmark's, draws before each, so
    /// that the frame pays for its shadows what a frame of a flight pays.
    pub fn fly_shadows_to(
        &mut self,
        gpu: &Gpu,
        camera: &Camera,
        view: &crate::visibility::shadow_view::ShadowView,
    ) -> Result<(), super::gpu::WaitError> {
        let (Some(casters), Some(mesh)) = (&mut self.casters, &self.mesh) else {
            return Ok(());
        };
        casters.prepare(gpu, camera, view, mesh);
        let mut encoder = gpu
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("fly_shadows_to"),
            });
        casters.record(&mut encoder, &self.shadow_map, mesh, None);
        gpu.queue.submit([encoder.finish()]);
        gpu.wait()
    }

    /// The static layer's depth as last drawn, whole (diagnostics and tests; waits for the GPU):
    /// copied, or where depth cannot be copied (GL) drawn as the floats' bits into an integer
    /// target and read.
    pub fn read_static_depth(&self, gpu: &Gpu) -> Option<Result<DepthImage, WaitError>> {
        let layers = self.layers.as_ref()?;
        if gpu.copies_depth_textures() {
            return Some(layers.static_layer.read_depth(gpu));
        }
        let copy =
            DepthReducer::copier(gpu).read(gpu, &layers.static_layer.depth_view, layers.size);
        Some(copy.map(|d| d.image))
    }

    /// The static layer's depth as last drawn, reduced on the GPU as the frame-depth test reads it.
    pub fn read_static_depth_reduced(
        &mut self,
        gpu: &Gpu,
    ) -> Option<Result<ReducedDepth, WaitError>> {
        let layers = self.layers.as_ref()?;
        let reducer = self
            .depth_reducer
            .get_or_insert_with(|| DepthReducer::new(gpu));
        Some(reducer.read(gpu, &layers.static_layer.depth_view, layers.size))
    }

    /// Records with `record` and then the depth's reduction ([`DepthReducer`]) and copy, submits
    /// once, waits, and reads the reduced depth; returns it (`None` if the device failed) and the
    /// milliseconds of the read-back after the wait (the pass's and the reduction's own times are
    /// the GPU's, in their timestamps).
    fn draw_and_read_depth(
        &mut self,
        gpu: &Gpu,
        record: impl FnOnce(&mut Self, &mut wgpu::CommandEncoder),
    ) -> (Option<ReducedDepth>, f64) {
        let mut encoder = gpu.device.create_command_encoder(&Default::default());
        record(self, &mut encoder);
        let reduced = self.record_depth_reduction(gpu, &mut encoder, Pass::DepthReduceFirst, None);
        let submission = gpu.queue.submit([encoder.finish()]);
        let Some(reduced) = reduced else {
            return (None, 0.0);
        };
        reduced.map();
        let drawn = gpu.wait_for(submission.clone());
        let started = std::time::Instant::now();
        let depth = drawn.ok().and_then(|()| reduced.read(gpu, submission).ok());
        (depth, started.elapsed().as_secs_f64() * 1e3)
    }

    /// Records the static layer's depth reduced and copied for the CPU into `encoder`, timed as
    /// `pass`, only where `changed` since the last reduction if given
    /// ([`DepthReducer::record`]); `None` before the layers exist.
    fn record_depth_reduction(
        &mut self,
        gpu: &Gpu,
        encoder: &mut wgpu::CommandEncoder,
        pass: Pass,
        changed: Option<&[[u32; 4]]>,
    ) -> Option<PendingReducedDepth> {
        let layers = self.layers.as_ref()?;
        let reducer = self
            .depth_reducer
            .get_or_insert_with(|| DepthReducer::new(gpu));
        let timestamps = self.timer.writes(pass);
        Some(reducer.record(
            gpu,
            encoder,
            (&layers.static_layer.depth_view, layers.size),
            changed,
            timestamps,
        ))
    }
}
