//! The renderer: consumes a [`DrawList`] and draws it into any `&TextureView` (window surface or offscreen
//! target), so the window, `render`, `bench` and the tests share one code path. It decides nothing about
//! visibility.

pub mod ao_pass;
pub mod composite_pass;
mod depth_reduce;
mod egui_painter;
pub mod exposure_meter;
mod frame_uniforms;
mod fullscreen;
pub mod gpu;
pub mod gpu_data;
mod gpu_model;
mod grid_runs;
pub mod headless;
mod imagery_texture;
mod impostor_cache;
mod impostor_capture;
mod instance_buffer;
pub mod layers;
mod left_out;
pub mod memory;
mod mesh_data;
pub mod mesh_pass;
mod mesh_pipelines;
pub mod object_shadow;
mod options;
mod output;
pub mod overlay;
mod overlay_layer;
mod overlay_widgets;
#[cfg(test)]
mod override_guard_check;
mod pipeline_parts;
pub mod shaders;
mod shadow_stamp_pipelines;
mod shadow_stamps;
pub mod sky;
mod stamp_cache;
mod static_layer;
pub mod sun_shadow;
pub mod target;
mod terrain_bindings;
mod terrain_late;
pub mod terrain_pass;
mod terrain_pipeline;
mod terrain_program;
mod terrain_shade;
pub mod texture_array;
mod texture_upload;
pub mod tile_atlas;
mod tile_slots;
pub mod timing;
#[cfg(test)]
mod uniform_branch_check;
pub mod upload_version;
pub mod upscale;

use glam::Vec3;

use crate::camera::Camera;
use crate::scene::{Objects, Scene};
use crate::terrain::Terrain;
use crate::visibility::frame_depth::FrameDepthOutcome;
use crate::visibility::DrawList;
use ao_pass::AoPass;
use composite_pass::CompositePass;
use frame_uniforms::{composite_uniform, frame_uniform};
pub use fullscreen::{
    fullscreen_pass, fullscreen_pipeline, fullscreen_pipeline_from, fullscreen_pipeline_in,
    pass_over,
};
use gpu::{Gpu, WaitError};
use gpu_data::{AoUniform, FrameUniform};
use layers::FrameLayers;
pub use left_out::{DrawKind, LeftOut};
use mesh_pass::{DrawGroup, MeshPass};
pub use options::{RenderError, RenderOptions, RenderStats};
pub use output::Output;
pub use pipeline_parts::{
    reversed_z_depth, texture_2d_layout_entry, uniform_layout_entry, DEPTH_FORMAT,
};
use sun_shadow::SunShadow;
use terrain_pass::TerrainPass;
use timing::{GpuTimer, Pass, PassTimes};
use upscale::UpscalePass;

/// What this frame's `record` does, decided in `prepare`.
#[derive(Clone, Copy, Debug, Default)]
struct FramePlan {
    /// Redraw the static layer (else it is kept from the last frame).
    static_layer: bool,
    /// Copy the static layer and draw the movers over it.
    movers: bool,
    ao: bool,
    /// The static layer's clear colour.
    clear: wgpu::Color,
    /// The static layer was drawn already, in both its passes (in `prepare`, for the frame-depth
    /// test).
    drawn_in_prepare: bool,
    /// Meter the frame's luminance after the composite.
    meter: bool,
    /// The upscale's filter (the adapter's, for `Auto`), where the frame is drawn below its
    /// target's size.
    upscale: crate::settings::UpscaleFilter,
}

/// Everything the static layer's pixels depend on. The layer is kept while this equals the key it
/// was drawn with.
#[derive(Clone, Copy, Debug, PartialEq)]
struct StaticLayerKey {
    frame: FrameUniform,
    sun_shadow: gpu_data::SunShadowUniform,
    wireframe: bool,
    clear: wgpu::Color,
    /// Upload versions: the terrain's nodes, the static meshes' instances, and (when object
    /// shadows are drawn) the shadow casters the map was drawn from.
    terrain: u64,
    static_meshes: Option<u64>,
    shadow_map: Option<u64>,
    /// The draws left out of the view (`--leave-out`).
    left_out: LeftOut,
    /// Whether leaf cards take the depth pre-pass: no pixel should change with it, which is what a
    /// test compares, so a layer drawn the other way is not the one asked for.
    depth_prepass: bool,
}

/// Everything the AO target depends on: its parameters, the depth it reads, and that depth's
/// content. Never kept in a frame with movers (their depth is redrawn every frame).
#[derive(Clone, Copy, Debug, PartialEq)]
struct AoKey {
    uniform: AoUniform,
    /// 0: the static layer's depth; 1: the movers' layer's.
    depth_source: usize,
    static_layer: StaticLayerKey,
}

/// What the size-dependent targets were made for.
#[derive(Clone, Copy, Debug, PartialEq)]
struct TargetsKey {
    size: (u32, u32),
    ao_quality: crate::settings::AoQuality,
}

/// Long-lived GPU state: pipelines, frame uniforms and size-dependent targets.
///
/// A frame: the static layer (terrain, trees, buildings → colour, ambient, Ds), redrawn only when the
/// camera or the static world changed; when movers are drawn, a copy of it with the movers added
/// (depth min(Ds, Dd)); AO from that depth and its blur (skipped when neither depth nor settings
/// changed); then the composite, colour + ambient · V, into the target.
pub struct Renderer {
    frame_uniform: wgpu::Buffer,
    frame_bind_group: wgpu::BindGroup,
    terrain: TerrainPass,
    /// Only when the scene has objects.
    mesh: Option<MeshPass>,
    ao: AoPass,
    composite: CompositePass,
    upscale: UpscalePass,
    sun_shadow: SunShadow,
    /// The sky table (background and fog colour), rewritten when the sun moves.
    sky: sky::SkyLut,
    /// Trees' and buildings' shadows: the map, and the pass drawing them (scenes with casters only).
    shadow_map: object_shadow::ShadowMap,
    casters: Option<object_shadow::ShadowCasterPass>,
    /// Whether this frame's geometry reads the object shadow map.
    object_shadows: bool,
    timer: GpuTimer,
    /// Only a scene with movers gets a movers' layer.
    scene_has_movers: bool,
    layers: Option<FrameLayers>,
    plan: FramePlan,
    /// What the static layer holds; `None` when it holds nothing reusable.
    static_layer_key: Option<StaticLayerKey>,
    /// What the AO target holds; `None` when nothing reusable.
    ao_key: Option<AoKey>,
    targets_key: Option<TargetsKey>,
    /// What the frame-depth test decided this frame, if it ran.
    frame_depth: Option<FrameDepthOutcome>,
    /// Made the first time the frame-depth test reads depth back.
    depth_reducer: Option<depth_reduce::DepthReducer>,
    final_depth: static_layer::FinalDepth,
    /// Made the first time a frame asks for metering.
    exposure_meter: Option<exposure_meter::ExposureMeter>,
}

impl Renderer {
    /// A renderer for a bare terrain, drawing into targets of `target_format`.
    pub fn new(
        gpu: &Gpu,
        terrain: &Terrain,
        target_format: wgpu::TextureFormat,
    ) -> Result<Self, RenderError> {
        Self::with_objects(gpu, terrain, &Objects::default(), target_format)
    }

    /// A renderer for a scene: terrain, and a mesh pass if it has objects.
    pub fn for_scene(
        gpu: &Gpu,
        scene: &Scene,
        target_format: wgpu::TextureFormat,
    ) -> Result<Self, RenderError> {
        Self::with_objects(gpu, &scene.terrain, &scene.objects, target_format)
    }

    fn with_objects(
        gpu: &Gpu,
        terrain: &Terrain,
        objects: &Objects,
        target_format: wgpu::TextureFormat,
    ) -> Result<Self, RenderError> {
        let device = &gpu.device;
        let frame_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("Renderer::frame_layout"),
            entries: &[uniform_layout_entry(0)],
        });
        let frame_uniform = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("Renderer::frame_uniform"),
            size: std::mem::size_of::<FrameUniform>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let frame_bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("Renderer::frame_bind_group"),
            layout: &frame_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: frame_uniform.as_entire_binding(),
            }],
        });
        let sky = sky::SkyLut::new(gpu);
        let has_casters = !objects.trees.is_empty() || !objects.buildings.is_empty();
        let shadow_map = object_shadow::ShadowMap::new(gpu, has_casters);
        let sun_shadow = SunShadow::new(
            gpu,
            sun_shadow::Bound {
                sky: &sky,
                objects: &shadow_map,
            },
        );
        let terrain = TerrainPass::new(
            gpu,
            &frame_layout,
            &sun_shadow.layout,
            terrain,
            DEPTH_FORMAT,
            has_casters,
        )?;
        let mesh = (!objects.models.is_empty())
            .then(|| {
                MeshPass::new(
                    gpu,
                    &frame_layout,
                    &sun_shadow.layout,
                    objects,
                    DEPTH_FORMAT,
                    has_casters,
                )
            })
            .transpose()?;
        let casters = mesh
            .as_ref()
            .filter(|_| has_casters)
            .map(|m| object_shadow::ShadowCasterPass::new(gpu, &frame_layout, m, objects));
        Ok(Self {
            shadow_map,
            casters,
            object_shadows: false,
            frame_uniform,
            frame_bind_group,
            terrain,
            mesh,
            ao: AoPass::new(gpu, &objects.sky_light),
            composite: CompositePass::new(gpu, target_format),
            upscale: UpscalePass::new(gpu, target_format),
            sun_shadow,
            sky,
            timer: GpuTimer::new(gpu),
            scene_has_movers: !objects.movers.is_empty(),
            layers: None,
            plan: FramePlan::default(),
            static_layer_key: None,
            ao_key: None,
            targets_key: None,
            frame_depth: None,
            depth_reducer: None,
            final_depth: Default::default(),
            exposure_meter: None,
        })
    }

    /// Uploads this frame's data and decides which passes must run; call before
    /// [`Renderer::record`].
    pub fn prepare(
        &mut self,
        gpu: &Gpu,
        terrain: &Terrain,
        camera: &Camera,
        draw_list: &DrawList,
        options: &RenderOptions,
    ) -> RenderStats {
        self.timer.begin_frame();
        self.ensure_targets(gpu, camera.viewport_px, options.ao.quality);
        let viewport = (camera.viewport_px.0.max(1), camera.viewport_px.1.max(1));
        // The upscale pass holds an intermediate exactly when this frame is drawn below the
        // target's size; `record` composites into it then.
        if options.output_size.is_some_and(|s| s != viewport) {
            self.upscale.ensure_source(gpu, viewport);
        } else {
            self.upscale.release();
        }
        let sun = draw_list.sun_dir.normalize_or(Vec3::Y);
        let frame = frame_uniform(terrain, camera, &options.lighting, sun);
        gpu.queue
            .write_buffer(&self.frame_uniform, 0, bytemuck::bytes_of(&frame));
        self.sky.prepare(gpu, sun);
        let (sun_shadow, shadow_cache) =
            self.prepare_shadows(gpu, terrain, camera, draw_list, options, sun);
        self.terrain.prepare(
            gpu,
            camera,
            &draw_list.terrain,
            &draw_list.terrain_deferral,
            terrain,
            options,
        );
        if let Some(mesh) = &mut self.mesh {
            mesh.prepare(gpu, camera, draw_list, options);
        }
        let l = &options.lighting;
        let [r, g, b, a] = options.clear_color.unwrap_or([
            f64::from(l.fog_color.x),
            f64::from(l.fog_color.y),
            f64::from(l.fog_color.z),
            1.0,
        ]);
        let static_key = StaticLayerKey {
            frame,
            sun_shadow,
            wireframe: options.wireframe,
            clear: wgpu::Color { r, g, b, a },
            terrain: self.terrain.upload_version(),
            static_meshes: self.mesh.as_ref().map(MeshPass::static_upload_version),
            left_out: options.left_out,
            depth_prepass: options.depth_prepass,
            shadow_map: self
                .casters
                .as_ref()
                .filter(|_| self.object_shadows)
                .map(object_shadow::ShadowCasterPass::upload_version),
        };
        let static_reused = self.static_layer_key == Some(static_key);
        self.static_layer_key = Some(static_key);
        self.plan = FramePlan {
            static_layer: !static_reused,
            movers: self.mesh.as_ref().is_some_and(MeshPass::has_dynamic_draws),
            ao: false,
            clear: static_key.clear,
            drawn_in_prepare: false,
            meter: options.meter_exposure,
            upscale: gpu.upscale_filter(options.upscale),
        };
        if self.plan.meter && self.exposure_meter.is_none() {
            self.exposure_meter = Some(exposure_meter::ExposureMeter::new(gpu));
        }
        self.frame_depth = None;
        let carried_ms = self.final_depth.begin_frame();
        let waiting =
            !draw_list.deferred.is_empty() || !draw_list.terrain_deferral.deferred.is_empty();
        if self.plan.static_layer && waiting {
            self.prepare_second_pass(gpu, camera, draw_list, carried_ms);
        }
        let ao_enabled = options.ao.enabled() && !options.wireframe;
        self.plan.ao = ao_enabled && self.prepare_ao(gpu, camera, options, static_key);
        if !ao_enabled {
            self.ao_key = None;
        }
        self.composite
            .prepare(gpu, &composite_uniform(camera, options, sun, ao_enabled));
        let ao_reused = ao_enabled && !self.plan.ao;
        self.frame_stats(draw_list, shadow_cache, static_reused, ao_reused)
    }

    /// What this frame draws: its draw calls, and its triangles less those the frame-depth test
    /// culled and those left out (`RenderOptions::left_out`).
    fn frame_stats(
        &self,
        draw_list: &DrawList,
        shadow_cache: Option<object_shadow::ShadowCacheStats>,
        static_layer_reused: bool,
        ao_reused: bool,
    ) -> RenderStats {
        let frame_depth = self.frame_depth.as_ref().map(|o| o.stats);
        let left_out_triangles = self.mesh.as_ref().map_or(0, MeshPass::left_out_triangles);
        RenderStats {
            draw_calls: self.terrain.draw_calls()
                + self.mesh.as_ref().map_or(0, MeshPass::draw_calls),
            prepassed_instances: self.mesh.as_ref().map_or(0, MeshPass::prepassed_instances),
            left_out_triangles,
            triangles: draw_list.triangles()
                - frame_depth.map_or(0, |f| f.culled_triangles)
                - left_out_triangles,
            frame_depth,
            shadow_cache,
            static_layer_reused,
            ao_reused,
            tile_atlas: self.terrain.tile_atlas_stats(),
        }
    }

    /// The terrain's sun shadows and the object shadow casters for this frame; returns the
    /// shadows' uniform and what the shadow cache redraws.
    fn prepare_shadows(
        &mut self,
        gpu: &Gpu,
        terrain: &Terrain,
        camera: &Camera,
        draw_list: &DrawList,
        options: &RenderOptions,
        sun: Vec3,
    ) -> (
        gpu_data::SunShadowUniform,
        Option<object_shadow::ShadowCacheStats>,
    ) {
        let view = draw_list.shadows.as_ref().filter(|_| options.shadows);
        self.object_shadows = false;
        let mut cache = None;
        if let (Some(pass), Some(v), Some(mesh)) = (&mut self.casters, view, &self.mesh) {
            cache = Some(pass.prepare(gpu, camera, v, mesh));
            self.object_shadows = true;
        }
        let uniform = self.sun_shadow.prepare(
            gpu,
            terrain,
            camera.position_m,
            sun,
            options.shadows,
            sun_shadow::Bound {
                sky: &self.sky,
                objects: &self.shadow_map,
            },
            view.filter(|_| self.object_shadows),
        );
        (uniform, cache)
    }

    /// Uploads the AO parameters; returns whether the AO must be redrawn (else its target holds
    /// this frame's AO already).
    fn prepare_ao(
        &mut self,
        gpu: &Gpu,
        camera: &Camera,
        options: &RenderOptions,
        static_layer: StaticLayerKey,
    ) -> bool {
        let key = AoKey {
            uniform: self.ao.prepare(gpu, camera, &options.ao),
            depth_source: usize::from(self.plan.movers),
            static_layer,
        };
        let reused = !self.plan.movers && self.ao_key == Some(key);
        self.ao_key = Some(key);
        !reused
    }

    /// Records the frame's passes into `encoder`, drawing into `target`. Call
    /// [`Renderer::finish`] after any passes recorded into the same target afterwards (the overlay).
    pub fn record(&mut self, encoder: &mut wgpu::CommandEncoder, target: &wgpu::TextureView) {
        if self.plan.static_layer && !self.plan.drawn_in_prepare {
            // One pass: the first pass's draws and (untested) any deferred ones after them.
            self.record_first_pass(encoder, true);
        }
        let Some(layers) = &self.layers else {
            return;
        };
        let mover_layer = layers.mover_layer.as_ref().filter(|_| self.plan.movers);
        if let (Some(layer), Some(mesh)) = (mover_layer, &self.mesh) {
            layers.copy_static_to_movers(encoder);
            let mut pass =
                layer.begin_pass(encoder, "movers", None, self.timer.writes(Pass::Movers));
            layers.record_static_copy(&mut pass);
            let shadow = self.sun_shadow.bind_group();
            mesh.record_prepass(&mut pass, &self.frame_bind_group, shadow, DrawGroup::Movers);
            mesh.record(&mut pass, &self.frame_bind_group, shadow, DrawGroup::Movers);
        }
        let source = usize::from(mover_layer.is_some());
        if self.plan.ao {
            self.ao.record(encoder, &mut self.timer, source);
        }
        match self.upscale.source_view() {
            Some(scaled) => {
                self.composite
                    .record(encoder, scaled, source, self.timer.writes(Pass::Composite));
                self.upscale.record(
                    encoder,
                    target,
                    self.plan.upscale,
                    self.timer.writes(Pass::Upscale),
                );
            }
            None => {
                self.composite
                    .record(encoder, target, source, self.timer.writes(Pass::Composite));
            }
        }
        if let Some(meter) = self.exposure_meter.as_mut().filter(|_| self.plan.meter) {
            let timestamps = self.timer.writes(Pass::Meter);
            self.composite
                .record_meter(encoder, meter, source, timestamps);
        }
    }

    /// The mean log2 luminance of the newest metered frame the GPU has finished since the last
    /// call, before the eye's adaptation; never waits.
    pub fn poll_exposure(&mut self, gpu: &Gpu) -> Option<f32> {
        self.exposure_meter.as_mut()?.poll(gpu)
    }

    /// Forgets what the last frame drew, so the next one draws every pass even for the same camera
    /// (a benchmark's first measured frame must not reuse its warm-up's static layer).
    pub fn forget_last_frame(&mut self) {
        self.static_layer_key = None;
        self.ao_key = None;
    }

    /// Timestamp writes for the overlay's pass, recorded after [`Renderer::record`].
    pub fn overlay_timestamps(&mut self) -> Option<wgpu::RenderPassTimestampWrites<'_>> {
        self.timer.writes(Pass::Overlay)
    }

    /// The overlay did not use the timestamps of [`Renderer::overlay_timestamps`].
    pub fn overlay_not_timed(&mut self) {
        self.timer.forget(Pass::Overlay);
    }

    /// Ends the frame's recording (resolves its timestamps).
    pub fn finish(&mut self, encoder: &mut wgpu::CommandEncoder) {
        self.timer.resolve(encoder);
    }

    /// GPU time of each pass of the last finished frame; waits for the GPU.
    pub fn read_pass_times(&mut self, gpu: &Gpu) -> Result<PassTimes, WaitError> {
        self.timer.read(gpu)
    }

    /// GPU time of each pass of the newest frame the GPU has finished since the last call, if any;
    /// never waits (the viewer, so that CPU and GPU overlap).
    pub fn poll_pass_times(&mut self, gpu: &Gpu) -> Option<PassTimes> {
        self.timer.poll(gpu)
    }

    fn ensure_targets(
        &mut self,
        gpu: &Gpu,
        size: (u32, u32),
        ao_quality: crate::settings::AoQuality,
    ) {
        let key = TargetsKey {
            size: (size.0.max(1), size.1.max(1)),
            ao_quality,
        };
        if self.targets_key == Some(key) {
            return;
        }
        if self.targets_key.is_none_or(|k| k.size != key.size) {
            self.layers = Some(FrameLayers::new(gpu, key.size, self.scene_has_movers));
            self.static_layer_key = None;
            if let Some(reducer) = &mut self.depth_reducer {
                reducer.forget_target();
            }
        }
        let Some(layers) = &self.layers else {
            return;
        };
        self.terrain
            .bind_depth(gpu, &layers.static_layer.depth_view, layers.size);
        let depth_views: Vec<&wgpu::TextureView> = std::iter::once(&layers.static_layer)
            .chain(layers.mover_layer.as_ref())
            .map(|l| &l.depth_view)
            .collect();
        self.ao.resize(gpu, key.size, ao_quality, &depth_views);
        if let Some(ao) = self.ao.output_view() {
            self.composite.rebind(gpu, layers, ao, &self.sky);
        }
        self.targets_key = Some(key);
        self.ao_key = None;
    }
}
