//! Impostor capture: at load, a tree's level 0 rendered unlit along every view of the impostor's
//! grid ([`crate::mesh::impostor_views`]), each into its slot of atlas layers, with its
//! model-space normals in the layer after each colour layer, for the cards that stand in for
//! distant trees.

use glam::{Mat4, Vec3};
use image::RgbaImage;
use wgpu::util::DeviceExt;

use super::gpu::Gpu;
use super::gpu_data::{FrameUniform, MeshInstance};
use super::impostor_cache;
use super::mesh_data::LevelRange;
use super::target::{read_texture_rgba, target_texture, OFFSCREEN_FORMAT};
use crate::mesh::impostor_views::{
    view_basis, view_direction, view_slot, ImpostorCards, COLOUR_LAYERS, LAYER_TEXELS, VIEW_COUNT,
    VIEW_GUTTER, VIEW_INTERIOR,
};
use crate::scene::model::Model;

/// A model's impostor that could not be made (its views captured or held).
#[derive(Debug, thiserror::Error)]
#[error("model {model}: cannot make its impostor: {message}")]
pub struct ImpostorError {
    pub model: String,
    pub message: String,
}

/// Views drawn in one submission.
const VIEWS_PER_SUBMIT: usize = 4;

/// What a capture draws with: the capture pipeline, the frame layout, the model's bind group and
/// buffers.
pub(super) struct CaptureInputs<'a> {
    pub pipeline: &'a wgpu::RenderPipeline,
    pub frame_layout: &'a wgpu::BindGroupLayout,
    pub model_bind: &'a wgpu::BindGroup,
    pub vertices: &'a wgpu::Buffer,
    pub indices: &'a wgpu::Buffer,
    pub level: &'a LevelRange,
}

/// The model's impostor views: from the cache where this adapter captured them before, else
/// captured now (and stored).
pub(super) fn impostor_views(
    gpu: &Gpu,
    inputs: &CaptureInputs,
    model: &Model,
    cards: &ImpostorCards,
) -> Result<Vec<RgbaImage>, String> {
    let path = impostor_cache::cache_path(gpu, model);
    if let Some(views) = path.as_deref().and_then(impostor_cache::read) {
        return Ok(views);
    }
    let started = std::time::Instant::now();
    let views = capture_views(gpu, inputs, cards)?;
    log::debug!(
        "impostor views of {}: captured in {:.2} s",
        model.name,
        started.elapsed().as_secs_f64()
    );
    if let Some(path) = path {
        if let Err(e) = impostor_cache::write(&path, &views) {
            log::debug!("impostor views not stored at {}: {e}", path.display());
        }
    }
    Ok(views)
}

/// The views' atlas layers, colour then normals for each of [`COLOUR_LAYERS`]; `Err` names what
/// failed.
fn capture_views(
    gpu: &Gpu,
    inputs: &CaptureInputs,
    cards: &ImpostorCards,
) -> Result<Vec<RgbaImage>, String> {
    let instance = MeshInstance {
        rel_pos_scale: [0.0, 0.0, 0.0, 1.0],
        rotation_fade: [1.0, 0.0, 0.0, 1.0],
    };
    let instance_buffer = gpu
        .device
        .create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("MeshPass::capture_instance"),
            contents: bytemuck::bytes_of(&instance),
            usage: wgpu::BufferUsages::VERTEX,
        });
    let frames: Vec<wgpu::BindGroup> = (0..VIEW_COUNT)
        .map(|view| view_frame(gpu, inputs.frame_layout, cards, view))
        .collect();
    let mut layers = Vec::new();
    for layer in 0..COLOUR_LAYERS {
        let targets = LayerTargets::new(gpu);
        let views: Vec<u32> = (0..VIEW_COUNT)
            .filter(|&v| view_slot(v).0 == layer)
            .collect();
        // A few views a submission: a CPU rasteriser bins a whole pass's triangles before it
        // draws, and 64 views of a 49 k-triangle tree in one pass held half a gigabyte.
        for (chunk, views) in views.chunks(VIEWS_PER_SUBMIT).enumerate() {
            let mut encoder = gpu.device.create_command_encoder(&Default::default());
            let draw = ViewDraws {
                inputs,
                instances: &instance_buffer,
                frames: &frames,
            };
            draw.record(&mut encoder, &targets, chunk == 0, views);
            gpu.queue.submit([encoder.finish()]);
        }
        for texture in [&targets.colour, &targets.normal] {
            layers.push(read_texture_rgba(gpu, texture).map_err(|e| e.to_string())?);
        }
    }
    Ok(layers)
}

/// One atlas layer's capture targets: colour, normals and a depth buffer.
struct LayerTargets {
    colour: wgpu::Texture,
    normal: wgpu::Texture,
    views: [wgpu::TextureView; 3],
}

impl LayerTargets {
    fn new(gpu: &Gpu) -> Self {
        let side = (LAYER_TEXELS, LAYER_TEXELS);
        let usage = wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC;
        let colour = target_texture(
            gpu,
            "MeshPass::capture_colour",
            side,
            OFFSCREEN_FORMAT,
            usage,
            &[],
        );
        let normal = target_texture(
            gpu,
            "MeshPass::capture_normal",
            side,
            OFFSCREEN_FORMAT,
            usage,
            &[],
        );
        let depth = target_texture(
            gpu,
            "MeshPass::capture_depth",
            side,
            super::DEPTH_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
            &[],
        );
        let views = [&colour, &normal, &depth].map(|t| t.create_view(&Default::default()));
        Self {
            colour,
            normal,
            views,
        }
    }
}

/// What each view's draw binds.
struct ViewDraws<'a> {
    inputs: &'a CaptureInputs<'a>,
    instances: &'a wgpu::Buffer,
    frames: &'a [wgpu::BindGroup],
}

impl ViewDraws<'_> {
    /// Records `views` into their slots of `targets`, clearing the layer first when `first`.
    fn record(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        targets: &LayerTargets,
        first: bool,
        views: &[u32],
    ) {
        let load = |clear| {
            if first {
                wgpu::LoadOp::Clear(clear)
            } else {
                wgpu::LoadOp::Load
            }
        };
        let attachment = |view| {
            Some(wgpu::RenderPassColorAttachment {
                view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: load(wgpu::Color::TRANSPARENT),
                    store: wgpu::StoreOp::Store,
                },
            })
        };
        let [colour, normal, depth] = &targets.views;
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("MeshPass::capture_views"),
            color_attachments: &[attachment(colour), attachment(normal)],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: depth,
                depth_ops: Some(wgpu::Operations {
                    load: if first {
                        wgpu::LoadOp::Clear(0.0)
                    } else {
                        wgpu::LoadOp::Load
                    },
                    store: wgpu::StoreOp::Store,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        let inputs = self.inputs;
        pass.set_pipeline(inputs.pipeline);
        pass.set_bind_group(1, inputs.model_bind, &[]);
        pass.set_vertex_buffer(0, inputs.vertices.slice(..));
        pass.set_vertex_buffer(1, self.instances.slice(..));
        pass.set_index_buffer(inputs.indices.slice(..), wgpu::IndexFormat::Uint32);
        let level = inputs.level;
        for &view in views {
            // The view inside its slot's gutter.
            let [x, y] = view_slot(view).1.map(|t| (t + VIEW_GUTTER) as f32);
            let texels = VIEW_INTERIOR as f32;
            pass.set_viewport(x, y, texels, texels, 0.0, 1.0);
            pass.set_bind_group(0, &self.frames[view as usize], &[]);
            pass.draw_indexed(
                level.first_index..level.first_index + level.index_count,
                level.base_vertex,
                0..1,
            );
        }
    }
}

/// The frame of one view: an orthographic camera looking back along the view's direction at the
/// cards' centre, framing the view's card, unlit.
fn view_frame(
    gpu: &Gpu,
    frame_layout: &wgpu::BindGroupLayout,
    cards: &ImpostorCards,
    view: u32,
) -> wgpu::BindGroup {
    let d = view_direction(view);
    let (_, up) = view_basis(d);
    let distance = cards.radius + 1.0;
    let eye = cards.centre + d * distance;
    let look = Mat4::look_at_rh(eye, cards.centre, up);
    let [left, right, bottom, top] = cards.rects[view as usize];
    // Reversed depth: near maps to 1, far to 0.
    let projection =
        Mat4::orthographic_rh(left, right, bottom, top, distance + cards.radius + 1.0, 0.1);
    let frame = FrameUniform {
        clip_from_world_rel: (projection * look).to_cols_array_2d(),
        sun_dir: Vec3::Y.into(),
        exposure: 1.0,
        ..bytemuck::Zeroable::zeroed()
    };
    let buffer = gpu
        .device
        .create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("MeshPass::capture_frame"),
            contents: bytemuck::bytes_of(&frame),
            usage: wgpu::BufferUsages::UNIFORM,
        });
    gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("MeshPass::capture_frame_bind_group"),
        layout: frame_layout,
        entries: &[wgpu::BindGroupEntry {
            binding: 0,
            resource: buffer.as_entire_binding(),
        }],
    })
}
