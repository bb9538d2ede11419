//! Shadow stamps on the GPU ([`crate::mesh::shadow_stamp`]): per tree model, a texture array of
//! its level 0's nearest depth along the sun, one layer per captured turn, drawn once per sun with
//! the casters' own cut-outs (`fs_stamp_capture`); and the pass that stamps a tree into a shadow
//! cascade as one quad (`shaders/shadow_stamp.wgsl`).

use wgpu::util::DeviceExt;

use super::gpu::Gpu;
use super::gpu_data::{FrameUniform, MeshInstance};
use super::mesh_pass::MeshPass;
use super::shadow_stamp_pipelines::{capture_pipeline, draw_pipeline, STAMP_FORMAT};
use super::stamp_cache;
use crate::mesh::shadow_stamp::{bucket_yaw, StampFrame, STAMP_BUCKETS, STAMP_TEXELS};
use crate::scene::Objects;
use crate::visibility::shadow::LightFrame;

/// A stamp texel no caster covers (`EMPTY` in `shadow_stamp.wgsl`).
const EMPTY: f64 = u32::MAX as f64;

/// Captured turns drawn in one submission (a CPU rasteriser bins a submission's work at once).
const TURNS_PER_SUBMIT: u32 = 16;

/// One model's stamps.
struct ModelStamps {
    frame: StampFrame,
    /// What they depend on apart from the sun ([`stamp_cache::model_key`]).
    key: u64,
    texture: wgpu::Texture,
    layers: Vec<wgpu::TextureView>,
    uniform: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
}

/// Every tree model's stamps, captured for the sun of [`ShadowStamps::prepare`].
pub struct ShadowStamps {
    models: Vec<Option<ModelStamps>>,
    draw_pipeline: wgpu::RenderPipeline,
    capture_pipeline: wgpu::RenderPipeline,
    capture_frame: (wgpu::Buffer, wgpu::BindGroup),
    /// One instance row per captured turn (the model at the origin, turned).
    turns: wgpu::Buffer,
    depth: wgpu::TextureView,
    /// The light axes the stamps hold, and those the next capture must draw.
    captured: Option<[glam::DVec3; 3]>,
    pending: Option<[glam::DVec3; 3]>,
    rest: SunRest,
}

/// Frames a new sun must stay before its stamps are captured: while a sun slider moves, each step
/// would otherwise pay a capture (seconds on a CPU rasteriser), so the casters draw their mesh
/// levels until the sun rests.
const REST_FRAMES: u32 = 3;

/// Whether this frame's sun has rested long enough to capture stamps for: the first sun at once
/// (`render`, `bench` and a viewer's first frame draw stamps from their first frame), a later one
/// after [`REST_FRAMES`] frames unchanged.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct SunRest {
    seen: Option<[glam::DVec3; 3]>,
    frames: u32,
    any_captured: bool,
}

impl SunRest {
    /// Counts a frame under `axes`; true when stamps may be captured for it.
    fn rested(&mut self, axes: [glam::DVec3; 3]) -> bool {
        if self.seen == Some(axes) {
            self.frames += 1;
        } else {
            self.seen = Some(axes);
            self.frames = 1;
        }
        !self.any_captured || self.frames >= REST_FRAMES
    }
}

impl ShadowStamps {
    /// Stamps for the tree models of `objects`, or `None` when it has none; `depth_format`: the
    /// shadow map's.
    pub fn new(
        gpu: &Gpu,
        (frame_layout, depth_format): (&wgpu::BindGroupLayout, wgpu::TextureFormat),
        mesh: &MeshPass,
        objects: &Objects,
    ) -> Option<Self> {
        let frames: Vec<Option<(StampFrame, u64)>> = objects
            .models
            .iter()
            .map(|m| {
                let frame = m.shadow_stamp()?;
                Some((frame, stamp_cache::model_key(gpu, m, &frame)))
            })
            .collect();
        if frames.iter().all(Option::is_none) {
            return None;
        }
        let device = &gpu.device;
        let stamp_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("ShadowStamps::layout"),
            entries: &[
                super::pipeline_parts::uniform_layout_entry(0),
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Uint,
                        view_dimension: wgpu::TextureViewDimension::D2Array,
                        multisampled: false,
                    },
                    count: None,
                },
            ],
        });
        let models = frames
            .into_iter()
            .map(|f| f.map(|(frame, key)| model_stamps(gpu, &stamp_layout, frame, key)))
            .collect();
        let capture_frame = frame_buffer(gpu, frame_layout);
        let turns: Vec<MeshInstance> = (0..STAMP_BUCKETS)
            .map(|b| {
                let (s, c) = bucket_yaw(b).sin_cos();
                MeshInstance {
                    rel_pos_scale: [0.0, 0.0, 0.0, 1.0],
                    rotation_fade: [c, s, 0.0, 1.0],
                }
            })
            .collect();
        let turns = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("ShadowStamps::turns"),
            contents: bytemuck::cast_slice(&turns),
            usage: wgpu::BufferUsages::VERTEX,
        });
        let depth = super::target::target_texture(
            gpu,
            "ShadowStamps::depth",
            (STAMP_TEXELS, STAMP_TEXELS),
            depth_format,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
            &[],
        )
        .create_view(&Default::default());
        Some(Self {
            models,
            draw_pipeline: draw_pipeline(gpu, (frame_layout, depth_format), &stamp_layout),
            capture_pipeline: capture_pipeline(gpu, (frame_layout, depth_format), mesh),
            capture_frame,
            turns,
            depth,
            captured: None,
            pending: None,
            rest: SunRest::default(),
        })
    }

    /// Readies the stamps for `light`'s sun and says whether the casters draw them this frame: a
    /// new sun that has rested ([`SunRest`]) rewrites each model's axes and asks
    /// [`Self::record_capture`] to draw its turns again; one still moving is cast by mesh levels.
    pub fn prepare(&mut self, gpu: &Gpu, light: &LightFrame) -> bool {
        let axes = light.axes();
        let rested = self.rest.rested(axes);
        if self.captured == Some(axes) {
            self.pending = None;
            return true;
        }
        if !rested {
            self.pending = None;
            return false;
        }
        self.pending = Some(axes);
        self.rest.any_captured = true;
        for m in self.models.iter().flatten() {
            gpu.queue.write_buffer(
                &m.uniform,
                0,
                bytemuck::bytes_of(&stamp_uniform(&m.frame, axes)),
            );
        }
        true
    }

    /// Fills every model's turns when [`Self::prepare`] found a new sun: from the cache where
    /// this adapter captured them before, else drawn now ([`Self::capture`]) and stored.
    pub fn record_capture(&mut self, gpu: &Gpu, mesh: &MeshPass) {
        let Some(axes) = self.pending.take() else {
            return;
        };
        for (model, stamps) in self.models.iter().enumerate() {
            let Some(stamps) = stamps else {
                continue;
            };
            let path = stamp_cache::cache_path(stamps.key, axes);
            if let Some(bytes) = path.as_deref().and_then(stamp_cache::read) {
                write_stamps(gpu, &stamps.texture, &bytes);
                continue;
            }
            let started = std::time::Instant::now();
            self.capture(gpu, mesh, (model, stamps), axes);
            let Some(path) = path else {
                continue;
            };
            match read_stamps(gpu, &stamps.texture) {
                Ok(bytes) => {
                    log::debug!(
                        "shadow stamps of model {model}: captured in {:.2} s",
                        started.elapsed().as_secs_f64()
                    );
                    if let Err(e) = stamp_cache::write(&path, &bytes) {
                        log::debug!("shadow stamps not stored at {}: {e}", path.display());
                    }
                }
                Err(e) => log::debug!("shadow stamps not read back for the cache: {e}"),
            }
        }
        self.captured = Some(axes);
    }

    /// Draws level 0 along the sun into each turn's layer, in submissions of
    /// [`TURNS_PER_SUBMIT`].
    fn capture(
        &self,
        gpu: &Gpu,
        mesh: &MeshPass,
        (model, stamps): (usize, &ModelStamps),
        axes: [glam::DVec3; 3],
    ) {
        let uniform = FrameUniform {
            clip_from_world_rel: capture_clip(&stamps.frame, axes).to_cols_array_2d(),
            ..bytemuck::Zeroable::zeroed()
        };
        gpu.queue
            .write_buffer(&self.capture_frame.0, 0, bytemuck::bytes_of(&uniform));
        for first in (0..STAMP_BUCKETS).step_by(TURNS_PER_SUBMIT as usize) {
            let mut encoder = gpu.device.create_command_encoder(&Default::default());
            for turn in first..(first + TURNS_PER_SUBMIT).min(STAMP_BUCKETS) {
                self.capture_turn(&mut encoder, mesh, (model, stamps), turn);
            }
            gpu.queue.submit([encoder.finish()]);
        }
    }

    fn capture_turn(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        mesh: &MeshPass,
        (model, stamps): (usize, &ModelStamps),
        turn: u32,
    ) {
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("ShadowStamps::capture"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &stamps.layers[turn as usize],
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color {
                        r: EMPTY,
                        g: 0.0,
                        b: 0.0,
                        a: 0.0,
                    }),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &self.depth,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Discard,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_pipeline(&self.capture_pipeline);
        pass.set_bind_group(0, &self.capture_frame.1, &[]);
        pass.set_vertex_buffer(1, self.turns.slice(..));
        mesh.draw_level(&mut pass, model, 0, None, turn..turn + 1);
    }

    /// Stamps `instances` (rows of the pass's bound instance buffer, slot 1) of `model`.
    pub fn draw(
        &self,
        pass: &mut wgpu::RenderPass<'_>,
        model: usize,
        instances: std::ops::Range<u32>,
    ) {
        let Some(Some(stamps)) = self.models.get(model) else {
            return;
        };
        pass.set_pipeline(&self.draw_pipeline);
        pass.set_bind_group(1, &stamps.bind_group, &[]);
        pass.draw(0..4, instances);
    }
}

/// The layout of a model's stamps in bytes: rows of [`STAMP_TEXELS`] texels of 4 bytes (a
/// multiple of the copy alignment), turn after turn.
fn stamp_layout() -> wgpu::TexelCopyBufferLayout {
    wgpu::TexelCopyBufferLayout {
        offset: 0,
        bytes_per_row: Some(STAMP_TEXELS * 4),
        rows_per_image: Some(STAMP_TEXELS),
    }
}

fn stamp_extent() -> wgpu::Extent3d {
    wgpu::Extent3d {
        width: STAMP_TEXELS,
        height: STAMP_TEXELS,
        depth_or_array_layers: STAMP_BUCKETS,
    }
}

/// Uploads stamps read from the cache.
fn write_stamps(gpu: &Gpu, texture: &wgpu::Texture, bytes: &[u8]) {
    gpu.queue.write_texture(
        texture.as_image_copy(),
        bytes,
        stamp_layout(),
        stamp_extent(),
    );
}

/// A model's captured stamps, for the cache (waits for the GPU).
fn read_stamps(gpu: &Gpu, texture: &wgpu::Texture) -> Result<Vec<u8>, super::gpu::WaitError> {
    let buffer = gpu.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("ShadowStamps::readback"),
        size: stamp_cache::STAMP_BYTES as u64,
        usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
        mapped_at_creation: false,
    });
    let mut encoder = gpu.device.create_command_encoder(&Default::default());
    encoder.copy_texture_to_buffer(
        texture.as_image_copy(),
        wgpu::TexelCopyBufferInfo {
            buffer: &buffer,
            layout: stamp_layout(),
        },
        stamp_extent(),
    );
    let submission = gpu.queue.submit([encoder.finish()]);
    buffer.map_async(wgpu::MapMode::Read, .., |_| {});
    gpu.wait_for(submission)?;
    // The map was waited for above, so the range is mapped; a failure here is a wgpu bug.
    #[allow(clippy::expect_used)]
    let bytes = buffer
        .get_mapped_range(..)
        .expect("mapped after the wait")
        .to_vec();
    Ok(bytes)
}

fn model_stamps(
    gpu: &Gpu,
    layout: &wgpu::BindGroupLayout,
    frame: StampFrame,
    key: u64,
) -> ModelStamps {
    let texture = gpu.device.create_texture(&wgpu::TextureDescriptor {
        label: Some("ShadowStamps::stamps"),
        size: wgpu::Extent3d {
            width: STAMP_TEXELS,
            height: STAMP_TEXELS,
            depth_or_array_layers: super::texture_array::array_layer_count(STAMP_BUCKETS),
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: STAMP_FORMAT,
        usage: wgpu::TextureUsages::RENDER_ATTACHMENT
            | wgpu::TextureUsages::TEXTURE_BINDING
            | wgpu::TextureUsages::COPY_SRC
            | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    let (layers, array) =
        super::texture_array::layer_views(&texture, "ShadowStamps::turns", STAMP_BUCKETS);
    let uniform = gpu.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("ShadowStamps::uniform"),
        size: std::mem::size_of::<StampUniform>() as u64,
        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let bind_group = gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("ShadowStamps::bind_group"),
        layout,
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: uniform.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: wgpu::BindingResource::TextureView(&array),
            },
        ],
    });
    ModelStamps {
        frame,
        key,
        texture,
        layers,
        uniform,
        bind_group,
    }
}

/// `Stamp` in `shadow_stamp.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct StampUniform {
    right_half: [f32; 4],
    down_centre: [f32; 4],
    forward: [f32; 4],
}

fn stamp_uniform(frame: &StampFrame, [right, down, forward]: [glam::DVec3; 3]) -> StampUniform {
    let v = |a: glam::DVec3, w: f32| [a.x as f32, a.y as f32, a.z as f32, w];
    StampUniform {
        right_half: v(right, frame.half_extent),
        down_centre: v(down, frame.centre_y),
        forward: v(forward, 0.0),
    }
}

/// Clip space of a capture: the model at the origin (turned by its instance row), its stamp's
/// square onto x, y in −1..1 (rows downwards, as the stamp pass reads them) and its ± half side
/// along `forward` onto depth 0..1.
fn capture_clip(frame: &StampFrame, [right, down, forward]: [glam::DVec3; 3]) -> glam::Mat4 {
    let h = f64::from(frame.half_extent);
    let centre = glam::DVec3::new(0.0, f64::from(frame.centre_y), 0.0);
    let row = |axis: glam::DVec3, k: f64, add: f64| {
        glam::DVec4::new(
            axis.x * k,
            axis.y * k,
            axis.z * k,
            add - centre.dot(axis) * k,
        )
    };
    let rows = [
        row(right, 1.0 / h, 0.0),
        row(down, -1.0 / h, 0.0),
        row(forward, 0.5 / h, 0.5),
        glam::DVec4::W,
    ];
    glam::DMat4::from_cols(rows[0], rows[1], rows[2], rows[3])
        .transpose()
        .as_mat4()
}

fn frame_buffer(gpu: &Gpu, layout: &wgpu::BindGroupLayout) -> (wgpu::Buffer, wgpu::BindGroup) {
    let buffer = gpu.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("ShadowStamps::capture_frame"),
        size: std::mem::size_of::<FrameUniform>() as u64,
        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let bind_group = gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("ShadowStamps::capture_frame"),
        layout,
        entries: &[wgpu::BindGroupEntry {
            binding: 0,
            resource: buffer.as_entire_binding(),
        }],
    });
    (buffer, bind_group)
}

#[cfg(test)]
mod tests {
    use super::super::shaders;
    use super::*;

    #[test]
    fn the_first_sun_is_stamped_at_once_and_a_later_one_once_it_rests() {
        let sun = |k: f64| {
            [
                glam::DVec3::new(k, 0.0, 0.0),
                glam::DVec3::Y,
                glam::DVec3::Z,
            ]
        };
        let mut rest = SunRest::default();
        assert!(rest.rested(sun(0.0)), "the first frame");
        rest.any_captured = true;
        // A slider dragged: every frame another sun, none captured.
        for k in 1..6 {
            assert!(!rest.rested(sun(f64::from(k))));
        }
        // It stops: captured on the third frame under the same sun.
        let stopped: Vec<bool> = (0..4).map(|_| rest.rested(sun(9.0))).collect();
        assert_eq!(stopped, [false, false, true, true]);
    }

    #[test]
    fn the_shader_takes_the_stamps_grid_rust_captures() {
        let code = shaders::SHADOW_STAMP.code;
        assert!(code.contains(&format!("const BUCKETS: i32 = {STAMP_BUCKETS};")));
        assert!(code.contains(&format!("const TEXELS: f32 = {STAMP_TEXELS}.0;")));
        assert!(code.contains(&format!("const EMPTY: u32 = 0x{:x}u;", EMPTY as u32)));
    }

    #[test]
    fn a_point_captured_is_found_where_the_stamp_pass_puts_it() {
        let frame = StampFrame {
            centre_y: 6.0,
            half_extent: 9.0,
            axis_radius: 5.0,
        };
        let light = crate::visibility::shadow::LightFrame::new(
            glam::Vec3::new(-0.55, 0.57, 0.6).normalize(),
            glam::DVec3::splat(-50.0),
            glam::DVec3::splat(50.0),
        );
        let [right, down, forward] = light.axes();
        let clip = capture_clip(&frame, light.axes()).as_dmat4();
        for p in [
            glam::DVec3::new(1.0, 2.0, 3.0),
            glam::DVec3::new(-4.0, 11.0, 0.5),
            glam::DVec3::new(0.0, 6.0, 0.0),
        ] {
            let c = clip * p.extend(1.0);
            // The framebuffer's texel coordinates (rows downwards) and the stored depth.
            let (u, v, z) = ((c.x + 1.0) / 2.0, (1.0 - c.y) / 2.0, c.z);
            // `vs_stamp` and `fs_stamp` at scale 1, the instance at the origin.
            let centre = glam::DVec3::new(0.0, f64::from(frame.centre_y), 0.0);
            let h = f64::from(frame.half_extent);
            let back = centre
                + (right * (2.0 * u - 1.0) + down * (2.0 * v - 1.0)) * h
                + forward * (z * 2.0 - 1.0) * h;
            // The capture's matrix is f32.
            assert!((back - p).length() < 1e-5, "{p} came back at {back}");
            assert!(
                (0.0..=1.0).contains(&z) && (0.0..=1.0).contains(&u) && (0.0..=1.0).contains(&v)
            );
        }
    }
}
