//! Composite pass: colour + ambient · V into the final target (`shaders/composite.wgsl`), reading the
//! layer that holds the whole scene (the movers' layer when movers were drawn, else the static one),
//! and the sky table where nothing was drawn.

use super::gpu::Gpu;
use super::gpu_data::CompositeUniform;
use super::layers::{FrameLayers, Layer};
use super::shaders;
use super::sky::SkyLut;

/// `SKY_GRID` in sky.wgsl: quads across and down, each 6 vertices (row by row from the top).
pub(super) const SKY_GRID: (u32, u32) = (32, 18);
/// Its vertices.
pub(super) const SKY_GRID_VERTICES: u32 = SKY_GRID.0 * SKY_GRID.1 * 6;

pub struct CompositePass {
    pipeline: wgpu::RenderPipeline,
    /// `fs_meter`: the exposure meter, reading what the composite reads.
    meter_pipeline: wgpu::RenderPipeline,
    uniform: wgpu::Buffer,
    /// Per layer (static, then movers'), reading that layer and the blurred AO; for the composite,
    /// then for the meter.
    bind_groups: Vec<wgpu::BindGroup>,
    meter_bind_groups: Vec<wgpu::BindGroup>,
}

impl CompositePass {
    pub fn new(gpu: &Gpu, target_format: wgpu::TextureFormat) -> Self {
        let device = &gpu.device;
        let module = shaders::COMPOSITE.module(device);
        let pipeline = super::fullscreen_pipeline(device, &module, "fs_composite", target_format);
        let meter_format = super::exposure_meter::ExposureMeter::FORMAT;
        Self {
            pipeline,
            meter_pipeline: super::fullscreen_pipeline_from(
                device,
                &module,
                "vs_meter",
                "fs_meter",
                meter_format,
            ),
            uniform: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("CompositePass::uniform"),
                size: std::mem::size_of::<CompositeUniform>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            bind_groups: Vec::new(),
            meter_bind_groups: Vec::new(),
        }
    }

    /// Rebinds after the layers or the AO target changed.
    pub fn rebind(
        &mut self,
        gpu: &Gpu,
        layers: &FrameLayers,
        ao: &wgpu::TextureView,
        sky: &SkyLut,
    ) {
        let bind = |layout: &wgpu::BindGroupLayout, layer: &Layer| {
            let view = wgpu::BindingResource::TextureView;
            gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("CompositePass::bind_group"),
                layout,
                entries: &[
                    &[
                        wgpu::BindGroupEntry {
                            binding: 0,
                            resource: self.uniform.as_entire_binding(),
                        },
                        wgpu::BindGroupEntry {
                            binding: 1,
                            resource: view(&layer.color_view),
                        },
                        wgpu::BindGroupEntry {
                            binding: 2,
                            resource: view(&layer.ambient_view),
                        },
                        wgpu::BindGroupEntry {
                            binding: 3,
                            resource: view(&layer.depth_view),
                        },
                        wgpu::BindGroupEntry {
                            binding: 4,
                            resource: view(ao),
                        },
                    ][..],
                    &sky.entries(5),
                ]
                .concat(),
            })
        };
        let per_layer = |pipeline: &wgpu::RenderPipeline| {
            let layout = pipeline.get_bind_group_layout(0);
            std::iter::once(&layers.static_layer)
                .chain(layers.mover_layer.as_ref())
                .map(|l| bind(&layout, l))
                .collect()
        };
        self.bind_groups = per_layer(&self.pipeline);
        self.meter_bind_groups = per_layer(&self.meter_pipeline);
    }

    pub fn prepare(&self, gpu: &Gpu, uniform: &CompositeUniform) {
        gpu.queue
            .write_buffer(&self.uniform, 0, bytemuck::bytes_of(uniform));
    }

    /// Records the exposure meter into `meter`'s target, reading layer `layer`, and its copy.
    pub fn record_meter(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        meter: &mut super::exposure_meter::ExposureMeter,
        layer: usize,
        timestamp_writes: Option<wgpu::RenderPassTimestampWrites<'_>>,
    ) {
        let Some(bind_group) = self.meter_bind_groups.get(layer) else {
            return;
        };
        {
            let mut pass =
                super::fullscreen_pass(encoder, "exposure meter", &meter.view, timestamp_writes);
            pass.set_pipeline(&self.meter_pipeline);
            pass.set_bind_group(0, bind_group, &[]);
            pass.draw(0..3, 0..1);
        }
        meter.record_copy(encoder);
    }

    /// Records the composite into `target`, reading layer `layer` (0 static, 1 movers').
    pub fn record(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        target: &wgpu::TextureView,
        layer: usize,
        timestamp_writes: Option<wgpu::RenderPassTimestampWrites<'_>>,
    ) {
        let Some(bind_group) = self.bind_groups.get(layer) else {
            return;
        };
        let mut pass = super::fullscreen_pass(encoder, "composite", target, timestamp_writes);
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, bind_group, &[]);
        // The sky grid of composite.wgsl: 32 × 18 quads.
        pass.draw(0..SKY_GRID_VERTICES, 0..1);
    }
}
