//! The sun's object shadow map: trees and buildings drawn depth-only from the sun into one layer per
//! cascade ([`crate::visibility::shadow`] places the cascades and picks the casters), sampled with
//! filtered comparisons (PCF) by every geometry pass through bind group 2. Leaves are alpha-tested
//! as in the main pass, so crowns cast dappled shadows. A scene without trees or buildings gets a
//! 1×1 map and no pass.

use super::gpu::Gpu;
use super::gpu_data::{FrameUniform, MeshInstance};
use super::instance_buffer::InstanceBuffer;
use super::mesh_data::{instance_rows, level_key, vertex_layouts};
use super::mesh_pass::MeshPass;
use super::shaders;
use super::timing::{GpuTimer, Pass};
use super::upload_version::UploadVersion;
use crate::camera::Camera;
use crate::visibility::instances::BatchLevel;
use crate::visibility::shadow::{ShadowCasters, CASCADE_FAR_M, SHADOW_MAP_SIDE};

pub const SHADOW_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Cascades (layers of the map).
pub const CASCADES: usize = CASCADE_FAR_M.len();

/// The map's texture, what the receivers bind (group 2, bindings 4 and 5).
pub struct ShadowMap {
    layer_views: Vec<wgpu::TextureView>,
    pub array_view: wgpu::TextureView,
    pub sampler: wgpu::Sampler,
    pub side: u32,
}

impl ShadowMap {
    /// A full-size map when the scene has casters, else a 1×1 one that is never drawn or read.
    pub fn new(gpu: &Gpu, has_casters: bool) -> Self {
        let side = if has_casters { SHADOW_MAP_SIDE } else { 1 };
        let texture = gpu.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("ShadowMap"),
            size: wgpu::Extent3d {
                width: side,
                height: side,
                depth_or_array_layers: super::texture_array::array_layer_count(CASCADES as u32),
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: SHADOW_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
            view_formats: &[],
        });
        let layer_views = (0..CASCADES as u32)
            .map(|layer| {
                texture.create_view(&wgpu::TextureViewDescriptor {
                    label: Some("ShadowMap::layer"),
                    dimension: Some(wgpu::TextureViewDimension::D2),
                    base_array_layer: layer,
                    array_layer_count: Some(1),
                    ..Default::default()
                })
            })
            .collect();
        let array_view = texture.create_view(&wgpu::TextureViewDescriptor {
            label: Some("ShadowMap::array"),
            dimension: Some(wgpu::TextureViewDimension::D2Array),
            ..Default::default()
        });
        let sampler = gpu.device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("ShadowMap::sampler"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            compare: Some(wgpu::CompareFunction::LessEqual),
            ..Default::default()
        });
        Self {
            layer_views,
            array_view,
            sampler,
            side,
        }
    }

    /// Layout entries for the map and its comparison sampler at `binding`, `binding + 1`.
    pub fn layout_entries(binding: u32) -> [wgpu::BindGroupLayoutEntry; 2] {
        [
            wgpu::BindGroupLayoutEntry {
                binding,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Texture {
                    sample_type: wgpu::TextureSampleType::Depth,
                    view_dimension: wgpu::TextureViewDimension::D2Array,
                    multisampled: false,
                },
                count: None,
            },
            wgpu::BindGroupLayoutEntry {
                binding: binding + 1,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Comparison),
                count: None,
            },
        ]
    }

    /// Bind group entries matching [`ShadowMap::layout_entries`].
    pub fn entries(&self, binding: u32) -> [wgpu::BindGroupEntry<'_>; 2] {
        [
            wgpu::BindGroupEntry {
                binding,
                resource: wgpu::BindingResource::TextureView(&self.array_view),
            },
            wgpu::BindGroupEntry {
                binding: binding + 1,
                resource: wgpu::BindingResource::Sampler(&self.sampler),
            },
        ]
    }
}

/// One instanced draw into one cascade.
struct CasterDraw {
    model: usize,
    level: u32,
    instances: std::ops::Range<u32>,
}

/// The depth-only pass that draws the casters into each cascade.
pub struct ShadowCasterPass {
    pipeline: wgpu::RenderPipeline,
    /// Per cascade: its light view as a frame uniform (so the mesh vertex shader serves unchanged).
    frames: Vec<(wgpu::Buffer, wgpu::BindGroup)>,
    instances: InstanceBuffer<MeshInstance>,
    draws: Vec<Vec<CasterDraw>>,
    /// This frame's upload as it is gathered, then its version; the pass is skipped when the
    /// version drawn last is this one.
    snapshot: Vec<u8>,
    upload: UploadVersion,
    drawn_version: Option<u64>,
}

impl ShadowCasterPass {
    pub fn new(gpu: &Gpu, frame_layout: &wgpu::BindGroupLayout, mesh: &MeshPass) -> Self {
        let device = &gpu.device;
        let module = shaders::MESH.module(device);
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("ShadowCasterPass::layout"),
            bind_group_layouts: &[Some(frame_layout), Some(&mesh.model_layout)],
            immediate_size: 0,
        });
        let [vertex_layout, instance_layout] = vertex_layouts();
        let buffers = [Some(vertex_layout), Some(instance_layout)];
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("ShadowCasterPass::pipeline"),
            layout: Some(&layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &buffers,
            },
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::TriangleList,
                cull_mode: None,
                ..Default::default()
            },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: SHADOW_FORMAT,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::LessEqual),
                stencil: Default::default(),
                // Slope-scaled bias against acne on surfaces lit at grazing angles.
                bias: wgpu::DepthBiasState {
                    constant: 0,
                    slope_scale: 1.5,
                    clamp: 0.0,
                },
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs_shadow"),
                compilation_options: Default::default(),
                targets: &[],
            }),
            multiview_mask: None,
            cache: None,
        });
        let frames = (0..CASCADES)
            .map(|_| {
                let buffer = device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("ShadowCasterPass::frame"),
                    size: std::mem::size_of::<FrameUniform>() as u64,
                    usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                });
                let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some("ShadowCasterPass::frame_bind_group"),
                    layout: frame_layout,
                    entries: &[wgpu::BindGroupEntry {
                        binding: 0,
                        resource: buffer.as_entire_binding(),
                    }],
                });
                (buffer, bind_group)
            })
            .collect();
        Self {
            pipeline,
            frames,
            instances: InstanceBuffer::new(gpu, "ShadowCasterPass::instances", 1024),
            draws: Vec::new(),
            snapshot: Vec::new(),
            upload: UploadVersion::default(),
            drawn_version: None,
        }
    }

    /// Uploads the casters of each cascade (camera-relative) and their light views; the pass runs
    /// only when they differ from what the map already holds.
    pub fn prepare(&mut self, gpu: &Gpu, camera: &Camera, casters: &ShadowCasters) {
        let mut data = Vec::new();
        self.draws.clear();
        self.snapshot.clear();
        for (cascade, (batches, (buffer, _))) in casters
            .cascades
            .iter()
            .zip(casters.batches.iter().zip(&self.frames))
        {
            let frame = FrameUniform {
                clip_from_world_rel: cascade.clip_from_world_rel.to_cols_array_2d(),
                ..bytemuck::Zeroable::zeroed()
            };
            gpu.queue
                .write_buffer(buffer, 0, bytemuck::bytes_of(&frame));
            self.snapshot
                .extend_from_slice(bytemuck::bytes_of(&frame.clip_from_world_rel));
            let mut draws = Vec::new();
            for batch in batches {
                let first = data.len() as u32;
                data.extend(instance_rows(batch, camera));
                // An impostor is a camera-facing card: its shadow comes from the coarsest mesh.
                let level = match batch.level {
                    BatchLevel::Mesh(l) => l,
                    BatchLevel::Impostor => u32::MAX,
                };
                self.snapshot.extend_from_slice(bytemuck::cast_slice(&[
                    batch.model as u64,
                    level_key(batch.level),
                ]));
                self.snapshot
                    .extend_from_slice(bytemuck::cast_slice(&data[first as usize..]));
                draws.push(CasterDraw {
                    model: batch.model as usize,
                    level,
                    instances: first..data.len() as u32,
                });
            }
            self.draws.push(draws);
        }
        self.instances.write(gpu, &data);
        self.upload.record(std::mem::take(&mut self.snapshot));
    }

    /// Whether this frame redraws the map (and with it, the static layer that receives it).
    pub fn pending(&self) -> bool {
        self.drawn_version != Some(self.upload.current())
    }

    /// The version of the casters uploaded this frame (what the map will hold once drawn).
    pub fn upload_version(&self) -> u64 {
        self.upload.current()
    }

    /// Draws every cascade's casters into its layer of `map`, if anything changed.
    pub fn record(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        map: &ShadowMap,
        mesh: &MeshPass,
        timer: &mut GpuTimer,
    ) {
        if !self.pending() {
            return;
        }
        let mut timestamps = timer.writes(Pass::Shadow);
        let last = self.draws.len().saturating_sub(1);
        for (i, (draws, (_, frame_bg))) in self.draws.iter().zip(&self.frames).enumerate() {
            let Some(view) = map.layer_views.get(i) else {
                continue;
            };
            // One timestamp pair over all cascades: begin in the first pass, end in the last.
            let writes = timestamps
                .as_mut()
                .map(|t| wgpu::RenderPassTimestampWrites {
                    query_set: t.query_set,
                    beginning_of_pass_write_index: if i == 0 {
                        t.beginning_of_pass_write_index
                    } else {
                        None
                    },
                    end_of_pass_write_index: if i == last {
                        t.end_of_pass_write_index
                    } else {
                        None
                    },
                });
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("ShadowCasterPass::cascade"),
                color_attachments: &[],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Store,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: writes,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, frame_bg, &[]);
            pass.set_vertex_buffer(1, self.instances.slice());
            for d in draws {
                mesh.draw_level(&mut pass, d.model, d.level, d.instances.clone());
            }
        }
        self.drawn_version = Some(self.upload.current());
    }
}
