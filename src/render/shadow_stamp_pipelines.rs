//! The shadow stamps' two pipelines ([`super::shadow_stamps`]): level 0 drawn along the sun into
//! a turn's layer, and a tree stamped into a shadow cascade as one quad.

use super::gpu::Gpu;
use super::mesh_data::vertex_layouts;
use super::mesh_pass::MeshPass;
use super::shaders;

/// A stamp texel: the bits of the f32 depth along the sun, 0..1 over the stamp's ± half side
/// (`EMPTY`: nothing there). An integer format, since GL cannot render into `R32Float`.
pub(super) const STAMP_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Uint;

/// Level 0 with the casters' cut-outs, its nearest depth as colour.
pub(super) fn capture_pipeline(
    gpu: &Gpu,
    (frame_layout, depth_format): (&wgpu::BindGroupLayout, wgpu::TextureFormat),
    mesh: &MeshPass,
) -> wgpu::RenderPipeline {
    let device = &gpu.device;
    let module = shaders::MESH.module(device);
    let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("ShadowStamps::capture_layout"),
        bind_group_layouts: &[Some(frame_layout), Some(&mesh.model_layout)],
        immediate_size: 0,
    });
    let [vertex_layout, instance_layout] = vertex_layouts();
    let buffers = [Some(vertex_layout), Some(instance_layout)];
    let (plain, _) = mesh.mesh_programs();
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("ShadowStamps::capture"),
        layout: Some(&layout),
        vertex: wgpu::VertexState {
            module: &module,
            entry_point: Some("vs_main"),
            compilation_options: Default::default(),
            buffers: &buffers,
        },
        primitive: wgpu::PrimitiveState {
            cull_mode: None,
            ..Default::default()
        },
        depth_stencil: Some(wgpu::DepthStencilState {
            format: depth_format,
            depth_write_enabled: Some(true),
            depth_compare: Some(wgpu::CompareFunction::Less),
            stencil: Default::default(),
            bias: Default::default(),
        }),
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module: &module,
            entry_point: Some("fs_stamp_capture"),
            compilation_options: wgpu::PipelineCompilationOptions {
                constants: &plain.constants(),
                ..Default::default()
            },
            targets: &[Some(STAMP_FORMAT.into())],
        }),
        multiview_mask: None,
        cache: None,
    })
}

/// One quad per tree into a cascade, each texel at its stamped depth.
pub(super) fn draw_pipeline(
    gpu: &Gpu,
    (frame_layout, depth_format): (&wgpu::BindGroupLayout, wgpu::TextureFormat),
    stamp_layout: &wgpu::BindGroupLayout,
) -> wgpu::RenderPipeline {
    let device = &gpu.device;
    let module = shaders::SHADOW_STAMP.module(device);
    let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("ShadowStamps::draw_layout"),
        bind_group_layouts: &[Some(frame_layout), Some(stamp_layout)],
        immediate_size: 0,
    });
    let [_, instance_layout] = vertex_layouts();
    let buffers = [None, Some(instance_layout)];
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("ShadowStamps::draw"),
        layout: Some(&layout),
        vertex: wgpu::VertexState {
            module: &module,
            entry_point: Some("vs_stamp"),
            compilation_options: Default::default(),
            buffers: &buffers,
        },
        primitive: wgpu::PrimitiveState {
            topology: wgpu::PrimitiveTopology::TriangleStrip,
            cull_mode: None,
            ..Default::default()
        },
        depth_stencil: Some(wgpu::DepthStencilState {
            format: depth_format,
            depth_write_enabled: Some(true),
            depth_compare: Some(wgpu::CompareFunction::LessEqual),
            stencil: Default::default(),
            bias: Default::default(),
        }),
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module: &module,
            entry_point: Some("fs_stamp"),
            compilation_options: Default::default(),
            targets: &[],
        }),
        multiview_mask: None,
        cache: None,
    })
}
