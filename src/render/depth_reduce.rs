//! The frame-depth test's read-back: the static layer's depth reduced on the GPU to the farthest
//! depth of each 4 × 4 block (`shaders/depth_reduce.wgsl`), then copied to the CPU. A sixteenth of
//! the bytes to copy and two pyramid levels the CPU need not build; and since it is a draw and a
//! colour copy, it works where depth textures cannot be copied (GL).

use super::gpu::{Gpu, WaitError};
use super::shaders::DEPTH_REDUCE;
use super::target::TextureReadback;
use crate::visibility::frame_depth::{DepthImage, ReducedDepth, IMPRECISE_DEPTH_ERROR};

/// Pyramid levels the GPU reduces (each halves the image per axis): 4 × 4 pixels a texel.
pub const REDUCED_LEVELS: u32 = 2;

/// The depth's bits as integers: R32Float is not renderable on GL.
const REDUCED_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Uint;

/// The reduction's pipeline (made once) and its target for the current layer size.
pub struct DepthReducer {
    /// Pyramid levels reduced: [`REDUCED_LEVELS`], or 0 for a copy.
    levels: u32,
    pipeline: wgpu::RenderPipeline,
    layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    target: Option<ReducedTarget>,
}

struct ReducedTarget {
    screen: (u32, u32),
    texture: wgpu::Texture,
    view: wgpu::TextureView,
    bind_group: wgpu::BindGroup,
}

impl DepthReducer {
    /// Reduces by 4 × 4 ([`REDUCED_LEVELS`]).
    pub fn new(gpu: &Gpu) -> Self {
        Self::with_levels(gpu, REDUCED_LEVELS)
    }

    /// Copies the depth unchanged (where the device cannot copy a depth texture to a buffer).
    pub fn copier(gpu: &Gpu) -> Self {
        Self::with_levels(gpu, 0)
    }

    fn with_levels(gpu: &Gpu, levels: u32) -> Self {
        let device = &gpu.device;
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("depth reduce"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: false },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::NonFiltering),
                    count: None,
                },
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("depth reduce"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let module = DEPTH_REDUCE.module(device);
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("depth reduce"),
            layout: Some(&pipeline_layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs_fullscreen"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: Default::default(),
            depth_stencil: None,
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some(if levels == 0 { "fs_copy" } else { "fs_reduce" }),
                compilation_options: Default::default(),
                targets: &[Some(REDUCED_FORMAT.into())],
            }),
            multiview_mask: None,
            cache: None,
        });
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("depth reduce"),
            ..Default::default()
        });
        Self {
            levels,
            pipeline,
            layout,
            sampler,
            target: None,
        }
    }

    /// Forgets the target (the layers it read were replaced).
    pub fn forget_target(&mut self) {
        self.target = None;
    }

    /// Reduces `depth` (a `screen`-sized depth view) and reads the result back, waiting for the GPU.
    /// The target and its bind group are kept for the next call of the same size: call
    /// [`DepthReducer::forget_target`] when the view is replaced.
    pub fn read(
        &mut self,
        gpu: &Gpu,
        depth: &wgpu::TextureView,
        screen: (u32, u32),
    ) -> Result<ReducedDepth, WaitError> {
        let mut encoder = gpu.device.create_command_encoder(&Default::default());
        let pending = self.record(gpu, &mut encoder, depth, screen, None);
        let submission = gpu.queue.submit([encoder.finish()]);
        pending.map();
        pending.read(gpu, submission)
    }

    /// Records the reduction of `depth` and its copy to the CPU into `encoder` (behind the passes
    /// that draw it); read it with [`PendingReducedDepth::read`] once the encoder is submitted.
    pub fn record(
        &mut self,
        gpu: &Gpu,
        encoder: &mut wgpu::CommandEncoder,
        depth: &wgpu::TextureView,
        screen: (u32, u32),
        timestamps: Option<wgpu::RenderPassTimestampWrites<'_>>,
    ) -> PendingReducedDepth {
        let target = match &mut self.target {
            Some(t) if t.screen == screen => t,
            slot => slot.insert(ReducedTarget::new(
                gpu,
                (&self.layout, &self.sampler),
                depth,
                screen,
                self.levels,
            )),
        };
        {
            let mut pass =
                super::fullscreen_pass(encoder, "depth reduce", &target.view, timestamps);
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &target.bind_group, &[]);
            pass.draw(0..3, 0..1);
        }
        PendingReducedDepth {
            copy: TextureReadback::record(gpu, encoder, &target.texture, 4),
            size: (target.texture.width(), target.texture.height()),
            level: self.levels,
            screen,
            depth_error: if gpu.depth_is_precise() {
                0.0
            } else {
                IMPRECISE_DEPTH_ERROR
            },
        }
    }
}

/// A reduced depth recorded into an encoder, on its way to the CPU.
pub struct PendingReducedDepth {
    copy: TextureReadback,
    size: (u32, u32),
    level: u32,
    screen: (u32, u32),
    depth_error: f32,
}

impl PendingReducedDepth {
    /// Asks for the copy to be mapped; call once after the encoder holding it is submitted.
    pub fn map(&self) {
        self.copy.map();
    }

    /// The reduced depth, once the GPU has run `submission` (the submit that held it).
    pub fn read(
        self,
        gpu: &Gpu,
        submission: wgpu::SubmissionIndex,
    ) -> Result<ReducedDepth, WaitError> {
        let bytes = self.copy.read(gpu, submission)?;
        Ok(ReducedDepth {
            image: DepthImage {
                width: self.size.0,
                height: self.size.1,
                depth: bytes
                    .chunks_exact(4)
                    .map(|b| f32::from_bits(u32::from_le_bytes([b[0], b[1], b[2], b[3]])))
                    .collect(),
            },
            level: self.level,
            screen: self.screen,
            depth_error: self.depth_error,
        })
    }
}

impl ReducedTarget {
    fn new(
        gpu: &Gpu,
        (layout, sampler): (&wgpu::BindGroupLayout, &wgpu::Sampler),
        depth: &wgpu::TextureView,
        screen: (u32, u32),
        levels: u32,
    ) -> Self {
        let block = 1 << levels;
        let texture = gpu.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("depth reduce"),
            size: wgpu::Extent3d {
                width: screen.0.div_ceil(block).max(1),
                height: screen.1.div_ceil(block).max(1),
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: REDUCED_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        });
        let view = texture.create_view(&Default::default());
        let bind_group = gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("depth reduce"),
            layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::TextureView(depth),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::Sampler(sampler),
                },
            ],
        });
        Self {
            screen,
            texture,
            view,
            bind_group,
        }
    }
}
