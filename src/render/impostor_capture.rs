//! Impostor capture: a model's finest level rendered unlit from the side into a texture layer, at
//! load, for the camera-facing quads that stand in for distant trees.

use glam::Mat4;
use wgpu::util::DeviceExt;

use super::gpu::Gpu;
use super::gpu_data::{FrameUniform, MeshInstance};
use super::mesh_data::{impostor_extent, LevelRange, IMPOSTOR_SIZE};
use super::target::OffscreenTarget;
use crate::scene::model::Model;

/// Renders level 0 unlit from the side (looking along −z) with an orthographic camera into an
/// `IMPOSTOR_SIZE`² RGBA image whose alpha is coverage.
#[allow(clippy::too_many_arguments)]
pub(super) fn capture_impostor(
    gpu: &Gpu,
    pipeline: &wgpu::RenderPipeline,
    frame_layout: &wgpu::BindGroupLayout,
    model_bind: &wgpu::BindGroup,
    vertices: &wgpu::Buffer,
    indices: &wgpu::Buffer,
    level: &LevelRange,
    model: &Model,
) -> image::RgbaImage {
    let device = &gpu.device;
    let (frame_bind, distance) = capture_frame(gpu, frame_layout, model);
    let instance = MeshInstance {
        rel_pos_scale: [0.0, 0.0, -distance, 1.0],
        rotation_fade: [1.0, 0.0, 0.0, 1.0],
    };
    let instance_buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("MeshPass::capture_instance"),
        contents: bytemuck::bytes_of(&instance),
        usage: wgpu::BufferUsages::VERTEX,
    });
    let target = OffscreenTarget::new(gpu, (IMPOSTOR_SIZE, IMPOSTOR_SIZE));
    let depth = device.create_texture(&wgpu::TextureDescriptor {
        label: Some("MeshPass::capture_depth"),
        size: wgpu::Extent3d {
            width: IMPOSTOR_SIZE,
            height: IMPOSTOR_SIZE,
            depth_or_array_layers: 1,
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: super::DEPTH_FORMAT,
        usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
        view_formats: &[],
    });
    let depth_view = depth.create_view(&Default::default());
    let mut encoder = device.create_command_encoder(&Default::default());
    {
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("MeshPass::capture_impostor"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &target.view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &depth_view,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(0.0),
                    store: wgpu::StoreOp::Discard,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, &frame_bind, &[]);
        pass.set_bind_group(1, model_bind, &[]);
        pass.set_vertex_buffer(0, vertices.slice(..));
        pass.set_vertex_buffer(1, instance_buffer.slice(..));
        pass.set_index_buffer(indices.slice(..), wgpu::IndexFormat::Uint32);
        pass.draw_indexed(
            level.first_index..level.first_index + level.index_count,
            level.base_vertex,
            0..1,
        );
    }
    gpu.queue.submit([encoder.finish()]);
    match target.read_rgba(gpu) {
        Ok(image) => image,
        Err(e) => {
            log::warn!("impostor capture of {} failed: {e}", model.name);
            image::RgbaImage::new(IMPOSTOR_SIZE, IMPOSTOR_SIZE)
        }
    }
}

/// The capture's frame: an orthographic view of the model's impostor quad from `distance` in
/// front of it (returned with it), unlit.
fn capture_frame(
    gpu: &Gpu,
    frame_layout: &wgpu::BindGroupLayout,
    model: &Model,
) -> (wgpu::BindGroup, f32) {
    let device = &gpu.device;
    let extent = impostor_extent(model);
    let (half, bottom, top) = (
        extent.impostor_half_width,
        extent.impostor_bottom,
        extent.impostor_top,
    );
    let radius = model.bounding_radius().max(0.1);
    let distance = radius * 2.0 + 1.0;
    // Reversed depth: near maps to 1, far to 0.
    let projection = Mat4::orthographic_rh(-half, half, bottom, top, distance + radius + 1.0, 0.1);
    let frame = FrameUniform {
        clip_from_world_rel: projection.to_cols_array_2d(),
        sun_dir: [0.0, 1.0, 0.0],
        exposure: 1.0,
        ..bytemuck::Zeroable::zeroed()
    };
    let frame_buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("MeshPass::capture_frame"),
        contents: bytemuck::bytes_of(&frame),
        usage: wgpu::BufferUsages::UNIFORM,
    });
    let frame_bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("MeshPass::capture_frame_bind_group"),
        layout: frame_layout,
        entries: &[wgpu::BindGroupEntry {
            binding: 0,
            resource: frame_buffer.as_entire_binding(),
        }],
    });
    (frame_bind, distance)
}
