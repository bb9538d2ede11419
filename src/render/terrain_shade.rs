//! The terrain's deferred shading: after its patches are drawn depth-only, one full-screen pass
//! (`vs_resolve`, `fs_resolve` in `shaders/terrain.wgsl`) rebuilds each terrain pixel's point from
//! that depth and shades it once, into the layer's colour and ambient; trees and buildings are drawn
//! over it afterwards.
//!
//! Why: lavapipe (and any CPU rasteriser) runs the fragment shader on whole 4×4 blocks of every
//! triangle it touches, and the terrain's triangles are a few pixels each (τ = 1 px), so shading them
//! as drawn ran the shader several times per pixel covered. Measured on the terrain scene at
//! 1280×720 (lavapipe, README): see "The terrain pass" there.

use super::gpu::Gpu;
use super::layers::Layer;
use super::output::Output;
use super::terrain_program::TerrainProgram;

/// Vertices of the screen grid the resolve draws (`SKY_GRID` in sky.wgsl: 32 × 18 quads).
const GRID_VERTICES: u32 = super::composite_pass::SKY_GRID_VERTICES;

pub struct TerrainShade {
    /// The terrain program (heights held whole or streamed, imagery or not).
    program: TerrainProgram,
    /// Group 3: the static layer's depth.
    depth_layout: wgpu::BindGroupLayout,
    pipeline_layout: wgpu::PipelineLayout,
    pipeline: wgpu::RenderPipeline,
    /// Without the object-shadow code, made the first time shadows are switched off in a scene
    /// that has casters (a CPU rasteriser runs a disabled branch anyway).
    unshadowed_pipeline: Option<wgpu::RenderPipeline>,
    object_shadows: bool,
    /// This frame draws object shadows.
    shadows: bool,
    /// The depth it reads, bound when the layers are made.
    depth_bind_group: Option<wgpu::BindGroup>,
}

impl TerrainShade {
    pub fn new(
        gpu: &Gpu,
        frame_layout: &wgpu::BindGroupLayout,
        terrain_layout: &wgpu::BindGroupLayout,
        shadow_layout: &wgpu::BindGroupLayout,
        object_shadows: bool,
        program: TerrainProgram,
    ) -> Self {
        let device = &gpu.device;
        let depth_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("TerrainShade::depth_layout"),
            entries: &[super::texture_2d_layout_entry(
                0,
                false,
                wgpu::ShaderStages::FRAGMENT,
            )],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("TerrainShade::pipeline_layout"),
            bind_group_layouts: &[
                Some(frame_layout),
                Some(terrain_layout),
                Some(shadow_layout),
                Some(&depth_layout),
            ],
            immediate_size: 0,
        });
        let pipeline = create_pipeline(gpu, &pipeline_layout, object_shadows, program);
        Self {
            program,
            depth_layout,
            pipeline_layout,
            pipeline,
            unshadowed_pipeline: None,
            object_shadows,
            shadows: true,
            depth_bind_group: None,
        }
    }

    /// Reads `depth` (the static layer's) from now on.
    pub fn bind_depth(&mut self, gpu: &Gpu, depth: &wgpu::TextureView) {
        self.depth_bind_group = Some(gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("TerrainShade::depth"),
            layout: &self.depth_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::TextureView(depth),
            }],
        }));
    }

    /// Whether this frame draws object shadows; makes the pipeline without them if it needs it.
    pub fn prepare(&mut self, gpu: &Gpu, shadows: bool) {
        self.shadows = shadows;
        if self.object_shadows && !shadows && self.unshadowed_pipeline.is_none() {
            self.unshadowed_pipeline = Some(create_pipeline(
                gpu,
                &self.pipeline_layout,
                false,
                self.program,
            ));
        }
    }

    /// Shades the terrain pixels of `layer`'s depth into its colour and ambient targets, the rest
    /// cleared to `clear` (the terrain's depth pass before it cleared only the depth).
    pub fn record(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        layer: &Layer,
        groups: [&wgpu::BindGroup; 3],
        clear: wgpu::Color,
    ) {
        let mut pass = layer.begin_colour_pass(encoder, "terrain shading", clear);
        let Some(depth) = &self.depth_bind_group else {
            return;
        };
        let pipeline = match &self.unshadowed_pipeline {
            Some(unshadowed) if !self.shadows => unshadowed,
            _ => &self.pipeline,
        };
        pass.set_pipeline(pipeline);
        for (index, group) in groups.into_iter().enumerate() {
            pass.set_bind_group(index as u32, group, &[]);
        }
        pass.set_bind_group(3, depth, &[]);
        pass.draw(0..GRID_VERTICES, 0..1);
    }
}

fn create_pipeline(
    gpu: &Gpu,
    layout: &wgpu::PipelineLayout,
    object_shadows: bool,
    program: TerrainProgram,
) -> wgpu::RenderPipeline {
    let output = Output::Layer { object_shadows };
    let constants = program.constants(output);
    let module = program.module(&gpu.device);
    gpu.device
        .create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("TerrainShade::pipeline"),
            layout: Some(layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs_resolve"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: Default::default(),
            // The grid lies at depth 0 (the sky's): `Less` passes exactly where the terrain was
            // drawn, and being early (no `discard`) the sky's pixels are never shaded. (Vulkan
            // only: GL lacks `READ_ONLY_DEPTH_STENCIL`, where wgpu counts a read-only attachment
            // sampled in its own pass as a conflict, and GL shades the terrain forward anyway.)
            depth_stencil: Some(wgpu::DepthStencilState {
                format: super::DEPTH_FORMAT,
                depth_write_enabled: Some(false),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs_resolve"),
                compilation_options: wgpu::PipelineCompilationOptions {
                    constants: &constants,
                    ..Default::default()
                },
                targets: &output.targets(),
            }),
            multiview_mask: None,
            cache: None,
        })
}
