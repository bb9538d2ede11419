//! Offscreen rendering of single frames: the path `render`, `bench` and the tests use.

use std::time::Instant;

use super::gpu::{Gpu, WaitError};
use super::target::{OffscreenTarget, OFFSCREEN_FORMAT};
use super::timing::PassTimes;
use super::{RenderError, RenderOptions, RenderStats, Renderer};
use crate::camera::Camera;
use crate::scene::Scene;
use crate::terrain::Terrain;
use crate::visibility::DrawList;

/// A renderer with its own offscreen target.
pub struct Headless {
    pub renderer: Renderer,
    target: Option<OffscreenTarget>,
}

/// One finished frame.
pub struct FrameResult {
    pub stats: RenderStats,
    /// Wall time from recording to the GPU finishing, milliseconds.
    pub gpu_wait_ms: f64,
    /// GPU time of each pass that ran.
    pub pass_ms: PassTimes,
}

/// Records passes after the frame into the same target: gets the encoder, the target's linear
/// `Rgba8Unorm` view and timestamp writes for its pass (the overlay); returns whether it recorded a
/// pass with them.
pub type AfterFrame<'a> = dyn FnMut(
        &mut wgpu::CommandEncoder,
        &wgpu::TextureView,
        Option<wgpu::RenderPassTimestampWrites<'_>>,
    ) -> bool
    + 'a;

impl Headless {
    pub fn new(gpu: &Gpu, terrain: &Terrain) -> Result<Self, RenderError> {
        Ok(Self {
            renderer: Renderer::new(gpu, terrain, OFFSCREEN_FORMAT)?,
            target: None,
        })
    }

    /// A headless renderer for a whole scene.
    pub fn for_scene(gpu: &Gpu, scene: &Scene) -> Result<Self, RenderError> {
        Ok(Self {
            renderer: Renderer::for_scene(gpu, scene, OFFSCREEN_FORMAT)?,
            target: None,
        })
    }

    /// Draws one frame and waits for the GPU to finish it.
    pub fn draw(
        &mut self,
        gpu: &Gpu,
        terrain: &Terrain,
        camera: &Camera,
        draw_list: &DrawList,
        options: &RenderOptions,
    ) -> Result<FrameResult, WaitError> {
        self.draw_with(gpu, terrain, camera, draw_list, options, &mut |_, _, _| {
            false
        })
    }

    /// Draws one frame, lets `after` record more passes into the same target (the overlay; it gets
    /// the target's overlay view, in [`Gpu::overlay_format`]), and waits for the GPU.
    pub fn draw_with(
        &mut self,
        gpu: &Gpu,
        terrain: &Terrain,
        camera: &Camera,
        draw_list: &DrawList,
        options: &RenderOptions,
        after: &mut AfterFrame<'_>,
    ) -> Result<FrameResult, WaitError> {
        // The target is the output's size: the viewport's, or larger with a render scale.
        let size = options.output_size.unwrap_or(camera.viewport_px);
        let size = (size.0.max(1), size.1.max(1));
        if self.target.as_ref().map(|t| t.size) != Some(size) {
            self.target = Some(OffscreenTarget::new(gpu, size));
        }
        let start = Instant::now();
        let stats = self
            .renderer
            .prepare(gpu, terrain, camera, draw_list, options);
        let mut encoder = gpu.device.create_command_encoder(&Default::default());
        if let Some(target) = &self.target {
            self.renderer.record(&mut encoder, &target.view);
            let used = after(
                &mut encoder,
                &target.overlay_view,
                self.renderer.overlay_timestamps(),
            );
            if !used {
                self.renderer.overlay_not_timed();
            }
        }
        self.renderer.finish(&mut encoder);
        gpu.queue.submit([encoder.finish()]);
        gpu.wait()?;
        let gpu_wait_ms = start.elapsed().as_secs_f64() * 1e3;
        let pass_ms = self.renderer.read_pass_times(gpu)?;
        Ok(FrameResult {
            stats,
            gpu_wait_ms,
            pass_ms,
        })
    }

    /// Draws one frame and reads it back.
    pub fn render_image(
        &mut self,
        gpu: &Gpu,
        terrain: &Terrain,
        camera: &Camera,
        draw_list: &DrawList,
        options: &RenderOptions,
    ) -> Result<(image::RgbaImage, RenderStats), WaitError> {
        let (image, frame) =
            self.render_image_with(gpu, terrain, camera, draw_list, options, &mut |_, _, _| {
                false
            })?;
        Ok((image, frame.stats))
    }

    /// [`Headless::render_image`] with extra passes recorded after the frame (see `draw_with`).
    pub fn render_image_with(
        &mut self,
        gpu: &Gpu,
        terrain: &Terrain,
        camera: &Camera,
        draw_list: &DrawList,
        options: &RenderOptions,
        after: &mut AfterFrame<'_>,
    ) -> Result<(image::RgbaImage, FrameResult), WaitError> {
        let frame = self.draw_with(gpu, terrain, camera, draw_list, options, after)?;
        let image = match &self.target {
            Some(target) => target.read_rgba(gpu)?,
            None => image::RgbaImage::new(1, 1),
        };
        Ok((image, frame))
    }
}
