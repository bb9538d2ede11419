//! Mesh pass: every (model, LOD level) batch of the [`DrawList`] is one instanced draw, or two when some
//! of its instances take the depth pre-pass ([`super::mesh_pipelines`]). Each model's
//! levels share one vertex and one index buffer, one texture array (its textures) and one atlas (its
//! billboard clouds, plus the impostor's views captured from level 0 when the model has them;
//! see [`super::gpu_model`]). Only built when the scene has objects.

use super::gpu::Gpu;
use super::gpu_data::MeshInstance;
use super::gpu_model::GpuModel;
use super::instance_buffer::InstanceBuffer;
use super::left_out::{DrawKind, LeftOut};
use super::mesh_data::{rows_nearest_first, static_snapshot};
use super::mesh_pipelines::{create_pipeline, DepthUse, MeshPipelines, PipelinePair, Program};
use super::target::OFFSCREEN_FORMAT;
use super::upload_version::UploadVersion;
use super::Output;
use crate::camera::Camera;
use crate::scene::Objects;
use crate::visibility::instances::{BatchLevel, InstanceBatch, InstanceDraw};
use crate::visibility::DrawList;

/// Which pass draws a batch.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum DrawGroup {
    /// The static layer's first pass (or only pass): buildings and the trees seen last frame.
    Static,
    /// The movers, into their own layer (Dd), not Ds.
    Movers,
    /// The static layer's second pass: the trees that survived the frame-depth test.
    Late,
}

/// One batch as recorded: which model and level, which instances.
struct DrawRange {
    model: usize,
    level: BatchLevel,
    cluster: Option<u8>,
    instances: std::ops::Range<u32>,
    group: DrawGroup,
    /// Drawn in the depth pre-pass first, then lit with an `Equal` depth test.
    prepassed: bool,
}

/// An instance takes the depth pre-pass when its level has at most this many triangles per pixel its
/// bounding disc covers (see [`super::mesh_pipelines`]). Measured on the forest (lavapipe,
/// 1280×720, path frame 15): the pre-pass makes coarse levels and impostors cheaper and near trees at
/// full detail, with several triangles per pixel, dearer.
const PREPASS_MAX_TRIANGLES_PER_PIXEL: f32 = 1.0;

/// GPU state of all models.
pub struct MeshPass {
    pipelines: MeshPipelines,
    wireframe: bool,
    unshadowed: bool,
    /// Bind group 1 of every mesh pipeline (model uniform, textures, sampler).
    pub(super) model_layout: wgpu::BindGroupLayout,
    models: Vec<GpuModel>,
    /// Per model: used by a mover.
    dynamic_models: Vec<bool>,
    instances: InstanceBuffer<MeshInstance>,
    /// This frame's instance rows, as uploaded.
    rows: Vec<MeshInstance>,
    draws: Vec<DrawRange>,
    /// This frame's instances may take the depth pre-pass.
    prepass: bool,
    /// Kinds of draw this frame leaves out, and the triangles they would have drawn.
    left_out: LeftOut,
    left_out_triangles: u64,
    /// The static draws' uploaded data (when it is unchanged, Ds can be reused).
    static_upload: UploadVersion,
}

impl MeshPass {
    pub fn new(
        gpu: &Gpu,
        frame_layout: &wgpu::BindGroupLayout,
        shadow_layout: &wgpu::BindGroupLayout,
        objects: &Objects,
        depth_format: wgpu::TextureFormat,
        object_shadows: bool,
    ) -> Result<Self, super::RenderError> {
        let device = &gpu.device;
        let model_layout = model_layout(device);
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("MeshPass::pipeline_layout"),
            bind_group_layouts: &[Some(frame_layout), Some(&model_layout), Some(shadow_layout)],
            immediate_size: 0,
        });
        // The unlit capture reads no shadows.
        let capture_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("MeshPass::capture_pipeline_layout"),
            bind_group_layouts: &[Some(frame_layout), Some(&model_layout)],
            immediate_size: 0,
        });
        let fill = wgpu::PolygonMode::Fill;
        let lit = Output::Layer { object_shadows };
        let billboard_clouds = objects.models.iter().any(|m| !m.chain.atlas.is_empty());
        let pipelines = MeshPipelines::new(gpu, layout, depth_format, lit, billboard_clouds);
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("MeshPass::sampler"),
            address_mode_u: wgpu::AddressMode::Repeat,
            address_mode_v: wgpu::AddressMode::Repeat,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            mipmap_filter: wgpu::MipmapFilterMode::Linear,
            ..Default::default()
        });
        let capture = objects
            .models
            .iter()
            .any(|m| m.impostor_cards().is_some())
            .then(|| {
                let pipeline = create_pipeline(
                    gpu,
                    &capture_layout,
                    depth_format,
                    Output::Capture(OFFSCREEN_FORMAT),
                    Program::Mesh { billboard_clouds },
                    fill,
                    DepthUse::Own,
                );
                (pipeline, frame_layout)
            });
        let models = objects
            .models
            .iter()
            .map(|model| GpuModel::upload(gpu, model, &model_layout, &sampler, capture.as_ref()))
            .collect::<Result<Vec<_>, _>>()?;
        let mut dynamic_models = vec![false; models.len()];
        for mover in &objects.movers {
            if let Some(d) = dynamic_models.get_mut(mover.model as usize) {
                *d = true;
            }
        }
        Ok(Self {
            pipelines,
            wireframe: false,
            unshadowed: false,
            model_layout,
            models,
            dynamic_models,
            instances: InstanceBuffer::new(gpu, "MeshPass::instances", 1024),
            rows: Vec::new(),
            draws: Vec::new(),
            prepass: true,
            left_out: LeftOut::NONE,
            left_out_triangles: 0,
            static_upload: UploadVersion::default(),
        })
    }

    /// Uploads this frame's instances, camera-relative (computed in f64), nearest first per batch;
    /// static batches first, then movers'.
    pub fn prepare(
        &mut self,
        gpu: &Gpu,
        camera: &Camera,
        draw_list: &DrawList,
        options: &super::RenderOptions,
    ) {
        self.unshadowed = self.pipelines.shadows_compiled_in() && !options.shadows;
        self.wireframe = options.wireframe && gpu.supports_wireframe();
        self.pipelines.ensure(gpu, self.unshadowed, self.wireframe);
        self.prepass = options.depth_prepass && !self.wireframe;
        self.left_out = options.left_out;
        self.left_out_triangles = 0;
        self.rows.clear();
        self.draws.clear();
        let mut batches: Vec<_> = draw_list
            .batches
            .iter()
            .map(|b| {
                let group = if self.is_dynamic(b.model as usize) {
                    DrawGroup::Movers
                } else {
                    DrawGroup::Static
                };
                (group, b)
            })
            .collect();
        batches.sort_by_key(|(group, _)| *group);
        for (group, batch) in batches {
            self.add_draws(group, batch, camera);
        }
        let snapshot = static_snapshot(draw_list, camera, |m| self.is_dynamic(m));
        self.static_upload.record(snapshot);
        self.instances.write(gpu, &self.rows);
    }

    /// Adds the second pass's batches (the frame-depth test's survivors) after this frame's
    /// [`MeshPass::prepare`].
    pub fn prepare_late(&mut self, gpu: &Gpu, camera: &Camera, batches: &[InstanceBatch]) {
        for batch in batches {
            self.add_draws(DrawGroup::Late, batch, camera);
        }
        self.instances.write(gpu, &self.rows);
    }

    /// Appends a batch's instance rows and its draws (pre-passed and not).
    fn add_draws(&mut self, group: DrawGroup, batch: &InstanceBatch, camera: &Camera) {
        if batch.cluster.is_some()
            && self.draw_triangles(batch.model, batch.level, batch.cluster) == 0
        {
            return; // a cluster empty at this level (one of a cross-fading pair)
        }
        if self.left_out.contains(self.draw_kind(group, batch)) {
            let each = self.draw_triangles(batch.model, batch.level, batch.cluster);
            self.left_out_triangles += each * batch.instances.len() as u64;
            return;
        }
        let prepass = self.prepass;
        let (prepassed, own): (Vec<&InstanceDraw>, Vec<&InstanceDraw>) = batch
            .instances
            .iter()
            .partition(|i| prepass && self.takes_prepass(batch, i, camera));
        for (prepassed, instances) in [(true, prepassed), (false, own)] {
            if instances.is_empty() {
                continue;
            }
            let first = self.rows.len() as u32;
            self.rows
                .extend(rows_nearest_first(instances.into_iter(), camera));
            let draw = DrawRange {
                model: batch.model as usize,
                level: batch.level,
                cluster: batch.cluster,
                instances: first..self.rows.len() as u32,
                group,
                prepassed,
            };
            self.draws.push(draw);
        }
    }

    /// Whether an instance of a batch takes the pre-pass: it is drawn with alpha-tested cards (an
    /// impostor, or a model with leaf cards), whose overlapping layers the pre-pass keeps from being
    /// lit, and has few enough triangles per pixel it may cover for that to pay. Other models
    /// (buildings, glass) keep one pass: a pre-pass would turn their coplanar faces (a roof's edge, a
    /// window in its wall) from first-drawn-wins into last-drawn-wins (measured: 179 pixels along the
    /// house's roof at 640×360).
    fn takes_prepass(
        &self,
        batch: &InstanceBatch,
        instance: &InstanceDraw,
        camera: &Camera,
    ) -> bool {
        let Some(model) = self.models.get(batch.model as usize) else {
            return false;
        };
        let triangles = match batch.level {
            BatchLevel::Impostor => 2.0,
            BatchLevel::Mesh(_) if !model.has_cards => return false,
            BatchLevel::Mesh(level) => model
                .level(level)
                .map_or(0.0, |l| l.index_count as f32 / 3.0),
        };
        triangles
            <= PREPASS_MAX_TRIANGLES_PER_PIXEL * covered_pixels(instance, camera, model.radius)
    }

    /// Which `--leave-out` kind a batch is.
    fn draw_kind(&self, group: DrawGroup, batch: &InstanceBatch) -> DrawKind {
        let is_tree = self
            .models
            .get(batch.model as usize)
            .is_some_and(|m| m.is_tree);
        DrawKind::of(batch.level, is_tree, group == DrawGroup::Movers)
    }

    /// Triangles this frame's left-out draws would have drawn.
    pub fn left_out_triangles(&self) -> u64 {
        self.left_out_triangles
    }

    fn is_dynamic(&self, model: usize) -> bool {
        self.dynamic_models.get(model).copied().unwrap_or(false)
    }

    /// Triangles one instance of `model` draws at `level`, whole or only its `cluster` (an
    /// impostor is one quad).
    pub fn draw_triangles(&self, model: u32, level: BatchLevel, cluster: Option<u8>) -> u64 {
        match level {
            BatchLevel::Impostor => 2,
            BatchLevel::Mesh(l) => self
                .models
                .get(model as usize)
                .and_then(|m| m.level(l))
                .map_or(0, |r| u64::from(r.indices(cluster).1 / 3)),
        }
    }

    /// Whether any mover is drawn this frame.
    pub fn has_dynamic_draws(&self) -> bool {
        self.draws.iter().any(|d| d.group == DrawGroup::Movers)
    }

    /// The version of the static draws' upload: equal to an earlier frame's exactly when they
    /// show the same instances at the same levels, however split between the passes and into
    /// clusters (positions are camera-relative, so any camera move counts as a change).
    pub fn static_upload_version(&self) -> u64 {
        self.static_upload.current()
    }

    /// Records the depth pre-pass of a group's batches that take it: record it before the terrain,
    /// and [`MeshPass::record`] after.
    pub fn record_prepass(
        &self,
        pass: &mut wgpu::RenderPass<'_>,
        frame_bind_group: &wgpu::BindGroup,
        shadow_bind_group: &wgpu::BindGroup,
        group: DrawGroup,
    ) {
        let draws = self
            .draws
            .iter()
            .filter(|d| d.group == group && d.prepassed);
        let prepass = self.pipelines.prepass();
        self.record_draws(pass, frame_bind_group, shadow_bind_group, draws, |_| {
            prepass
        });
    }

    /// Records one lit draw per batch of a group.
    pub fn record(
        &self,
        pass: &mut wgpu::RenderPass<'_>,
        frame_bind_group: &wgpu::BindGroup,
        shadow_bind_group: &wgpu::BindGroup,
        group: DrawGroup,
    ) {
        let draws = self.draws.iter().filter(|d| d.group == group);
        let pipelines = |draw: &DrawRange| {
            let depth_use = if draw.prepassed {
                DepthUse::AfterPrepass
            } else {
                DepthUse::Own
            };
            self.pipelines
                .lit(depth_use, self.unshadowed, self.wireframe)
        };
        self.record_draws(pass, frame_bind_group, shadow_bind_group, draws, pipelines);
    }

    fn record_draws<'d, 'p>(
        &'p self,
        pass: &mut wgpu::RenderPass<'_>,
        frame_bind_group: &wgpu::BindGroup,
        shadow_bind_group: &wgpu::BindGroup,
        draws: impl Iterator<Item = &'d DrawRange>,
        pipelines: impl Fn(&DrawRange) -> &'p PipelinePair,
    ) {
        let mut draws = draws.peekable();
        if draws.peek().is_none() {
            return;
        }
        pass.push_debug_group("MeshPass");
        pass.set_bind_group(0, frame_bind_group, &[]);
        pass.set_bind_group(2, shadow_bind_group, &[]);
        for draw in draws {
            let Some(model) = self.models.get(draw.model) else {
                continue;
            };
            pass.set_bind_group(1, &model.bind_group, &[]);
            match draw.level {
                BatchLevel::Mesh(level) => {
                    pass.set_pipeline(pipelines(draw).mesh(model.level_reads_atlas(level)));
                    pass.set_vertex_buffer(1, self.instances.slice());
                    let instances = draw.instances.clone();
                    self.draw_level(pass, draw.model, level, draw.cluster, instances);
                }
                BatchLevel::Impostor => {
                    pass.set_pipeline(&pipelines(draw).impostor);
                    pass.set_vertex_buffer(0, self.instances.slice());
                    pass.draw(0..6, draw.instances.clone());
                }
            }
        }
        pass.pop_debug_group();
    }

    /// Draws mesh level `level` of model `model` (its geometry and bind group 1), whole or only its
    /// `cluster`, for `instances` of the instance buffer bound at vertex slot 1. The coarsest level
    /// stands in for a level the model lacks.
    pub(super) fn draw_level(
        &self,
        pass: &mut wgpu::RenderPass<'_>,
        model: usize,
        level: u32,
        cluster: Option<u8>,
        instances: std::ops::Range<u32>,
    ) {
        let Some(model) = self.models.get(model) else {
            return;
        };
        let Some(range) = model.level(level) else {
            return;
        };
        pass.set_bind_group(1, &model.bind_group, &[]);
        pass.set_vertex_buffer(0, model.vertices.slice(..));
        pass.set_index_buffer(model.indices.slice(..), wgpu::IndexFormat::Uint32);
        let (first, count) = range.indices(cluster);
        pass.draw_indexed(first..first + count, range.base_vertex, instances);
    }

    /// The programs of model levels (not impostors) other passes drawing models with mesh.wgsl
    /// build pipelines for: without the atlas code, and with it where some model has clouds.
    pub(super) fn mesh_programs(&self) -> (Program, Option<Program>) {
        let cloud = self
            .pipelines
            .has_billboard_clouds()
            .then_some(Program::Mesh {
                billboard_clouds: true,
            });
        let plain = Program::Mesh {
            billboard_clouds: false,
        };
        (plain, cloud)
    }

    /// Whether mesh level `level` of model `model` reads the billboard clouds' atlas.
    pub(super) fn level_reads_atlas(&self, model: usize, level: u32) -> bool {
        self.models
            .get(model)
            .is_some_and(|m| m.level_reads_atlas(level))
    }

    /// Draw calls this frame.
    pub fn draw_calls(&self) -> u32 {
        self.draws.len() as u32
    }

    /// Instances drawn with the depth pre-pass this frame.
    pub fn prepassed_instances(&self) -> u32 {
        self.draws
            .iter()
            .filter(|d| d.prepassed)
            .map(|d| d.instances.len() as u32)
            .sum()
    }
}

/// Pixels the bounding disc of an instance covers, at most the whole viewport: an upper bound on
/// what it can shade, for [`MeshPass::takes_prepass`].
fn covered_pixels(instance: &InstanceDraw, camera: &Camera, radius: f32) -> f32 {
    let r = radius * instance.scale;
    let distance = ((instance.position_m - camera.position_m).length() as f32).max(r);
    let r_px = r * camera.pixels_per_radian() / distance.max(camera.near_m);
    let viewport = camera.viewport_px.0 as f32 * camera.viewport_px.1 as f32;
    (std::f32::consts::PI * r_px * r_px).min(viewport)
}

/// The mesh pass's bind group 1: the model uniform, its texture array, their sampler and its
/// billboard clouds' atlas (a white layer when it has none).
fn model_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("MeshPass::model_layout"),
        entries: &[
            super::uniform_layout_entry(0),
            super::texture_array::array_entry(1),
            wgpu::BindGroupLayoutEntry {
                binding: 2,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                count: None,
            },
            super::texture_array::array_entry(3),
        ],
    })
}
