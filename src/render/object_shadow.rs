//! The sun's object shadow map: trees and buildings drawn depth-only from the sun into one layer per
//! cascade, sampled with filtered comparisons (PCF) by every geometry pass through bind group 2.
//! Leaves are alpha-tested as in the main pass, so crowns cast dappled shadows. A tree within its
//! stamp's error in a cascade is drawn there as one quad through its shadow stamp instead
//! ([`super::shadow_stamps`]). A scene without trees or buildings gets a 1×1 map and no pass.
//!
//! The map is a cache ([`crate::visibility::shadow`]): each layer is a toroidal window of a
//! world-fixed texel grid, and a frame draws only the texels that entered the window since the
//! last — scissored, cleared by a far-plane triangle, then drawn with the casters that touch them.
//! A new sun (or scene) redraws it all.

use super::gpu::Gpu;
use super::gpu_data::{FrameUniform, MeshInstance};
use super::instance_buffer::InstanceBuffer;
use super::mesh_data::{instance_rows, vertex_layouts};
use super::mesh_pass::MeshPass;
use super::shaders;
use super::shadow_stamps::ShadowStamps;
use super::upload_version::UploadVersion;
use crate::camera::Camera;
use crate::scene::Objects;
use crate::visibility::instances::BatchLevel;
use crate::visibility::shadow::{newly_exposed, wrap_pieces, TexelRect, CASCADES, SHADOW_MAP_SIDE};
use crate::visibility::shadow_view::ShadowView;

pub const SHADOW_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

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
        let (layer_views, array_view) =
            super::texture_array::layer_views(&texture, "ShadowMap", CASCADES as u32);
        let sampler = gpu.device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("ShadowMap::sampler"),
            // Toroidal: a window wraps around the map's edges.
            address_mode_u: wgpu::AddressMode::Repeat,
            address_mode_v: wgpu::AddressMode::Repeat,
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

/// A [`CasterDraw`]'s level when it stamps trees ([`ShadowStamps`]): a caster batch's impostor.
const STAMP_LEVEL: u32 = u32::MAX;

/// One instanced draw.
struct CasterDraw {
    model: usize,
    level: u32,
    cluster: Option<u8>,
    instances: std::ops::Range<u32>,
}

/// A rectangle of new texels of one cascade: drawn through its block's projection (the frame
/// uniform `frame` of the pool), scissored to itself.
struct Piece {
    cascade: usize,
    frame: usize,
    /// x, y, width, height in map texels.
    scissor: [u32; 4],
    draws: Vec<CasterDraw>,
}

/// What the map holds (or will, once this frame's pieces are drawn).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Held {
    casters: u64,
    /// Whether the trees were drawn as their stamps (or, while the sun moves, mesh levels).
    stamped: bool,
    windows: [TexelRect; CASCADES],
}

/// What a frame redrew of the shadow cache.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ShadowCacheStats {
    /// The whole map was drawn: first frame, a new sun or a new scene.
    pub full: bool,
    /// Texels drawn, over all cascades, and the share of the map they are.
    pub texels: u64,
    pub fraction: f64,
    /// Caster instances drawn (one in two pieces counts twice).
    pub casters: u32,
}

/// The depth-only pass that draws the casters into the texels each cascade's window gained.
pub struct ShadowCasterPass {
    pipeline: wgpu::RenderPipeline,
    /// For the levels that read the billboard clouds' atlas (scenes with clouds).
    cloud_pipeline: Option<wgpu::RenderPipeline>,
    /// A far-plane triangle: clears the scissored texels before their casters are drawn.
    clear_pipeline: wgpu::RenderPipeline,
    frame_layout: wgpu::BindGroupLayout,
    /// Frame uniforms (a light view each, so the mesh vertex shader serves unchanged), grown as
    /// frames need more pieces.
    frames: Vec<(wgpu::Buffer, wgpu::BindGroup)>,
    instances: InstanceBuffer<MeshInstance>,
    pieces: Vec<Piece>,
    held: Option<Held>,
    planned: Option<Held>,
    upload: UploadVersion,
    /// The trees' shadow stamps (scenes with trees).
    stamps: Option<ShadowStamps>,
}

impl ShadowCasterPass {
    pub fn new(
        gpu: &Gpu,
        frame_layout: &wgpu::BindGroupLayout,
        mesh: &MeshPass,
        objects: &Objects,
    ) -> Self {
        let device = &gpu.device;
        let module = shaders::MESH.module(device);
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("ShadowCasterPass::layout"),
            bind_group_layouts: &[Some(frame_layout), Some(&mesh.model_layout)],
            immediate_size: 0,
        });
        let (plain, cloud) = mesh.mesh_programs();
        let pipeline = caster_pipeline(gpu, &layout, plain);
        let cloud_pipeline = cloud.map(|program| caster_pipeline(gpu, &layout, program));
        let clear_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("ShadowCasterPass::clear_layout"),
            bind_group_layouts: &[],
            immediate_size: 0,
        });
        let clear_pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("ShadowCasterPass::clear"),
            layout: Some(&clear_layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs_far_plane"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: Default::default(),
            depth_stencil: Some(depth_state(wgpu::CompareFunction::Always, 0.0)),
            multisample: Default::default(),
            fragment: None,
            multiview_mask: None,
            cache: None,
        });
        Self {
            pipeline,
            cloud_pipeline,
            clear_pipeline,
            frame_layout: frame_layout.clone(),
            frames: Vec::new(),
            instances: InstanceBuffer::new(gpu, "ShadowCasterPass::instances", 1024),
            pieces: Vec::new(),
            held: None,
            planned: None,
            upload: UploadVersion::default(),
            stamps: ShadowStamps::new(gpu, (frame_layout, SHADOW_FORMAT), mesh, objects),
        }
    }

    /// Plans the pieces this frame must draw (the texels each window gained since what the map
    /// holds, or all of it for a new sun or scene) and uploads their light views and casters; a
    /// new sun captures the trees' stamps first (submitted here, so before the pieces draw).
    pub fn prepare(
        &mut self,
        gpu: &Gpu,
        camera: &Camera,
        view: &ShadowView,
        mesh: &MeshPass,
    ) -> ShadowCacheStats {
        let stamped = self.stamps.as_mut().is_some_and(|stamps| {
            let ready = stamps.prepare(gpu, &view.frame);
            stamps.record_capture(gpu, mesh);
            ready
        });
        let planned = Held {
            casters: view.casters.id(),
            stamped,
            windows: view.windows,
        };
        // Stamps or mesh levels: another map, drawn whole.
        let kept = self
            .held
            .filter(|h| h.casters == planned.casters && h.stamped == planned.stamped);
        let mut data = Vec::new();
        let mut stats = ShadowCacheStats {
            full: kept.is_none(),
            ..Default::default()
        };
        self.pieces.clear();
        for (cascade, window) in view.windows.iter().enumerate() {
            for rect in newly_exposed(kept.map(|h| h.windows[cascade]), *window) {
                for (origin, texels) in wrap_pieces(rect) {
                    let clip = view
                        .frame
                        .clip_from_world_rel(cascade, origin, camera.position_m);
                    let frame = self.frame_slot(gpu, self.pieces.len());
                    let uniform = FrameUniform {
                        clip_from_world_rel: clip.to_cols_array_2d(),
                        ..bytemuck::Zeroable::zeroed()
                    };
                    gpu.queue
                        .write_buffer(&self.frames[frame].0, 0, bytemuck::bytes_of(&uniform));
                    let mut draws = Vec::new();
                    // A caster drawn in clusters appears in several batches: count it once.
                    let mut in_parts = std::collections::HashSet::new();
                    for batch in view.casters.in_rect(&view.frame, cascade, texels, stamped) {
                        let first = data.len() as u32;
                        data.extend(instance_rows(&batch, camera));
                        match batch.cluster {
                            None => stats.casters += batch.instances.len() as u32,
                            Some(_) => {
                                in_parts.extend(batch.instances.iter().map(|d| {
                                    (batch.model, d.position_m.to_array().map(f64::to_bits))
                                }))
                            }
                        }
                        draws.push(CasterDraw {
                            cluster: batch.cluster,
                            model: batch.model as usize,
                            level: match batch.level {
                                BatchLevel::Mesh(l) => l,
                                BatchLevel::Impostor => STAMP_LEVEL,
                            },
                            instances: first..data.len() as u32,
                        });
                    }
                    stats.casters += in_parts.len() as u32;
                    let local = (texels.min - origin).as_uvec2();
                    let size = (texels.max - texels.min).as_uvec2();
                    stats.texels += texels.texels();
                    self.pieces.push(Piece {
                        cascade,
                        frame,
                        scissor: [local.x, local.y, size.x, size.y],
                        draws,
                    });
                }
            }
        }
        let map_texels = u64::from(SHADOW_MAP_SIDE).pow(2) * CASCADES as u64;
        stats.fraction = stats.texels as f64 / map_texels as f64;
        self.instances.write(gpu, &data);
        let mut key: Vec<i32> = planned
            .windows
            .iter()
            .flat_map(|w| [w.min.x, w.min.y, w.max.x, w.max.y])
            .collect();
        key.extend(bytemuck::cast_slice::<u64, i32>(&[planned.casters]));
        key.push(i32::from(planned.stamped));
        self.upload.record(bytemuck::cast_slice(&key).to_vec());
        self.planned = Some(planned);
        stats
    }

    /// The `index`th frame uniform, created when the pool is smaller.
    fn frame_slot(&mut self, gpu: &Gpu, index: usize) -> usize {
        while self.frames.len() <= index {
            let buffer = gpu.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("ShadowCasterPass::frame"),
                size: std::mem::size_of::<FrameUniform>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let bind_group = gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("ShadowCasterPass::frame_bind_group"),
                layout: &self.frame_layout,
                entries: &[wgpu::BindGroupEntry {
                    binding: 0,
                    resource: buffer.as_entire_binding(),
                }],
            });
            self.frames.push((buffer, bind_group));
        }
        index
    }

    /// The version of what the map holds once this frame's pieces are drawn (part of the static
    /// layer's key: the layer is shaded with it).
    pub fn upload_version(&self) -> u64 {
        self.upload.current()
    }

    /// Whether this frame has texels to draw.
    pub fn pending(&self) -> bool {
        !self.pieces.is_empty()
    }

    /// Draws this frame's pieces into their layers of `map`, timed by `timestamps` (the frame's
    /// [`super::timing::Pass::Shadow`] writes; ask for them only when [`Self::pending`]).
    pub fn record(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        map: &ShadowMap,
        mesh: &MeshPass,
        mut timestamps: Option<wgpu::RenderPassTimestampWrites<'_>>,
    ) {
        self.held = self.planned;
        if self.pieces.is_empty() {
            return;
        }
        let cascades: Vec<usize> = (0..CASCADES)
            .filter(|c| self.pieces.iter().any(|p| p.cascade == *c))
            .collect();
        for (k, &cascade) in cascades.iter().enumerate() {
            let Some(view) = map.layer_views.get(cascade) else {
                continue;
            };
            // One timestamp pair over all cascades: begin in the first pass, end in the last.
            let writes = timestamps
                .as_mut()
                .map(|t| wgpu::RenderPassTimestampWrites {
                    query_set: t.query_set,
                    beginning_of_pass_write_index: if k == 0 {
                        t.beginning_of_pass_write_index
                    } else {
                        None
                    },
                    end_of_pass_write_index: if k + 1 == cascades.len() {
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
                        load: wgpu::LoadOp::Load,
                        store: wgpu::StoreOp::Store,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: writes,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_vertex_buffer(1, self.instances.slice());
            for piece in self.pieces.iter().filter(|p| p.cascade == cascade) {
                let [x, y, w, h] = piece.scissor;
                pass.set_scissor_rect(x, y, w, h);
                pass.set_pipeline(&self.clear_pipeline);
                pass.draw(0..3, 0..1);
                pass.set_bind_group(0, &self.frames[piece.frame].1, &[]);
                for d in &piece.draws {
                    if d.level == STAMP_LEVEL {
                        if let Some(stamps) = &self.stamps {
                            stamps.draw(&mut pass, d.model, d.instances.clone());
                        }
                        continue;
                    }
                    let reads_atlas = mesh.level_reads_atlas(d.model, d.level);
                    pass.set_pipeline(super::mesh_pipelines::for_level(
                        &self.pipeline,
                        self.cloud_pipeline.as_ref(),
                        reads_atlas,
                    ));
                    mesh.draw_level(&mut pass, d.model, d.level, d.cluster, d.instances.clone());
                }
            }
        }
    }
}

/// The casters' depth-only pipeline for one mesh program (with or without the atlas code).
fn caster_pipeline(
    gpu: &Gpu,
    layout: &wgpu::PipelineLayout,
    program: super::mesh_pipelines::Program,
) -> wgpu::RenderPipeline {
    let device = &gpu.device;
    let module = shaders::MESH.module(device);
    let [vertex_layout, instance_layout] = vertex_layouts();
    let buffers = [Some(vertex_layout), Some(instance_layout)];
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(match program {
            super::mesh_pipelines::Program::Mesh {
                billboard_clouds: true,
            } => "ShadowCasterPass::pipeline (clouds)",
            _ => "ShadowCasterPass::pipeline",
        }),
        layout: Some(layout),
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
        // Slope-scaled bias against acne on surfaces lit at grazing angles.
        depth_stencil: Some(depth_state(wgpu::CompareFunction::LessEqual, 1.5)),
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module: &module,
            entry_point: Some("fs_shadow"),
            compilation_options: wgpu::PipelineCompilationOptions {
                constants: &program.constants(),
                ..Default::default()
            },
            targets: &[],
        }),
        multiview_mask: None,
        cache: None,
    })
}

fn depth_state(compare: wgpu::CompareFunction, slope_scale: f32) -> wgpu::DepthStencilState {
    wgpu::DepthStencilState {
        format: SHADOW_FORMAT,
        depth_write_enabled: Some(true),
        depth_compare: Some(compare),
        stencil: Default::default(),
        bias: wgpu::DepthBiasState {
            constant: 0,
            slope_scale,
            clamp: 0.0,
        },
    }
}
