//! The renderer: consumes a [`DrawList`] and draws it into any `&TextureView` (window surface or offscreen
//! target), so the window, `render`, `bench` and the tests share one code path. It decides nothing about
//! visibility.

pub mod ao_pass;
pub mod composite_pass;
pub mod gpu;
pub mod gpu_data;
pub mod headless;
mod impostor_capture;
pub mod instance_buffer;
pub mod layers;
pub mod mesh_pass;
mod mesh_pipelines;
pub mod object_shadow;
mod options;
mod output;
pub mod overlay;
pub mod shaders;
pub mod sky;
pub mod sun_shadow;
pub mod target;
pub mod terrain_pass;
pub mod texture_array;
pub mod timing;
pub mod upscale;

use glam::Vec3;

use crate::camera::Camera;
use crate::scene::{Objects, Scene};
use crate::terrain::Terrain;
use crate::visibility::DrawList;
use ao_pass::AoPass;
use composite_pass::CompositePass;
use gpu::{Gpu, WaitError};
use gpu_data::{AoUniform, CompositeUniform, FrameUniform};
use layers::FrameLayers;
use mesh_pass::MeshPass;
pub use options::{Lighting, RenderError, RenderOptions, RenderStats};
pub use output::Output;
use sun_shadow::SunShadow;
use terrain_pass::{TerrainDebugView, TerrainPass};
use timing::{GpuTimer, Pass, PassTimes};
use upscale::UpscalePass;

/// Depth format: 32-bit float, used reversed (1 near, 0 at infinity) for even precision with distance.
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// Depth state of an opaque pass with its own depth: reversed-Z (nearer is greater), writing depth.
pub fn reversed_z_depth(format: wgpu::TextureFormat) -> wgpu::DepthStencilState {
    wgpu::DepthStencilState {
        format,
        depth_write_enabled: Some(true),
        depth_compare: Some(wgpu::CompareFunction::Greater),
        stencil: Default::default(),
        bias: Default::default(),
    }
}

/// A pipeline drawing one full-screen triangle (`vs_fullscreen`) with fragment entry `entry` into one
/// target; its bind group layouts are derived from the shader, each entry point's own bindings only.
pub fn fullscreen_pipeline(
    device: &wgpu::Device,
    module: &wgpu::ShaderModule,
    entry: &str,
    format: wgpu::TextureFormat,
) -> wgpu::RenderPipeline {
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(entry),
        layout: None,
        vertex: wgpu::VertexState {
            module,
            entry_point: Some("vs_fullscreen"),
            compilation_options: Default::default(),
            buffers: &[],
        },
        primitive: Default::default(),
        depth_stencil: None,
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module,
            entry_point: Some(entry),
            compilation_options: Default::default(),
            targets: &[Some(format.into())],
        }),
        multiview_mask: None,
        cache: None,
    })
}

/// A render pass into one colour target, cleared to black, without depth: what the full-screen
/// passes (composite, upscale) draw in.
pub fn fullscreen_pass<'e>(
    encoder: &'e mut wgpu::CommandEncoder,
    label: &str,
    target: &wgpu::TextureView,
    timestamp_writes: Option<wgpu::RenderPassTimestampWrites<'_>>,
) -> wgpu::RenderPass<'e> {
    encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
        label: Some(label),
        color_attachments: &[Some(wgpu::RenderPassColorAttachment {
            view: target,
            depth_slice: None,
            resolve_target: None,
            ops: wgpu::Operations {
                load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                store: wgpu::StoreOp::Store,
            },
        })],
        depth_stencil_attachment: None,
        timestamp_writes,
        occlusion_query_set: None,
        multiview_mask: None,
    })
}

/// A uniform-buffer binding visible to vertex and fragment stages.
pub fn uniform_layout_entry(binding: u32) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

/// What this frame's `record` does, decided in `prepare`.
#[derive(Clone, Copy, Debug, Default)]
struct FramePlan {
    /// Redraw the static layer (else it is kept from the last frame).
    static_layer: bool,
    /// Copy the static layer and draw the movers over it.
    movers: bool,
    ao: bool,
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
    /// The shadow placement the static layer was drawn with.
    static_layer_shadow: Option<gpu_data::SunShadowUniform>,
    static_layer_wireframe: bool,
    timer: GpuTimer,
    /// Only a scene with movers gets a movers' layer.
    scene_has_movers: bool,
    layers: Option<FrameLayers>,
    clear: wgpu::Color,
    plan: FramePlan,
    /// The frame uniform the static layer was drawn with; `None` when it holds nothing reusable.
    static_layer_frame: Option<FrameUniform>,
    /// The AO uniform and depth source of the AO currently in its target.
    ao_state: Option<(AoUniform, usize)>,
    ao_quality: ao_pass::AoQuality,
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
        let mesh = (!objects.models.is_empty()).then(|| {
            MeshPass::new(
                gpu,
                &frame_layout,
                &sun_shadow.layout,
                objects,
                DEPTH_FORMAT,
                has_casters,
            )
        });
        let casters = mesh
            .as_ref()
            .filter(|_| has_casters)
            .map(|m| object_shadow::ShadowCasterPass::new(gpu, &frame_layout, m));
        Ok(Self {
            shadow_map,
            casters,
            object_shadows: false,
            frame_uniform,
            frame_bind_group,
            terrain,
            mesh,
            ao: AoPass::new(gpu),
            composite: CompositePass::new(gpu, target_format),
            upscale: UpscalePass::new(gpu, target_format),
            sun_shadow,
            sky,
            static_layer_shadow: None,
            static_layer_wireframe: false,
            timer: GpuTimer::new(gpu),
            scene_has_movers: !objects.movers.is_empty(),
            layers: None,
            clear: wgpu::Color::BLACK,
            plan: FramePlan::default(),
            static_layer_frame: None,
            ao_state: None,
            ao_quality: ao_pass::AoQuality::default(),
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
        self.ensure_targets(gpu, camera.viewport_px, options.ao.quality);
        let viewport = (camera.viewport_px.0.max(1), camera.viewport_px.1.max(1));
        // The upscale pass holds an intermediate exactly when this frame is drawn below the
        // target's size; `record` composites into it then.
        if options.output_size.is_some_and(|s| s != viewport) {
            self.upscale.ensure_source(gpu, viewport);
        } else {
            self.upscale.release();
        }
        let l = &options.lighting;
        let (w, h) = (
            camera.viewport_px.0.max(1) as f32,
            camera.viewport_px.1.max(1) as f32,
        );
        let camera_height = (camera.position_m.y - terrain.heightmap.origin_m().y) as f32;
        let sun = l.sun_dir.normalize_or(Vec3::Y);
        let uniform = FrameUniform {
            clip_from_world_rel: camera.clip_from_world_rel().to_cols_array_2d(),
            sun_dir: sun.extend(0.0).to_array(),
            sun_irradiance: l.sun_irradiance.extend(0.0).to_array(),
            sky_radiance: l.sky_radiance.extend(0.0).to_array(),
            fog_color: l.fog_color.extend(l.fog_density_per_m).to_array(),
            fog_params: [l.fog_falloff_per_m, camera_height, l.exposure, 0.0],
            viewport: [w, h, 1.0 / w, 1.0 / h],
            depth_params: [camera.near_m, 0.0, 0.0, 0.0],
        };
        gpu.queue
            .write_buffer(&self.frame_uniform, 0, bytemuck::bytes_of(&uniform));
        self.sky.prepare(gpu, sun);
        // Object shadows need casters chosen for this sun (the draw list's); none rather than wrong.
        let casters = draw_list
            .shadow_casters
            .as_ref()
            .filter(|c| options.shadows && (c.sun_dir - sun).length() < 1e-4);
        self.object_shadows = false;
        if let (Some(pass), Some(c)) = (&mut self.casters, casters) {
            pass.prepare(gpu, camera, c);
            self.object_shadows = true;
        }
        let shadow = self.sun_shadow.prepare(
            gpu,
            terrain,
            camera.position_m,
            sun,
            options.shadows,
            sun_shadow::Bound {
                sky: &self.sky,
                objects: &self.shadow_map,
            },
            casters.filter(|_| self.object_shadows),
        );
        let shadow_map_redrawn = self.object_shadows
            && self
                .casters
                .as_ref()
                .is_some_and(object_shadow::ShadowCasterPass::pending);
        self.terrain
            .prepare(gpu, camera, &draw_list.terrain, &terrain.pyramid, options);
        if let Some(mesh) = &mut self.mesh {
            mesh.prepare(gpu, camera, draw_list, options);
        }
        let [r, g, b, a] = options.clear_color.unwrap_or([
            f64::from(l.fog_color.x),
            f64::from(l.fog_color.y),
            f64::from(l.fog_color.z),
            1.0,
        ]);
        let clear = wgpu::Color { r, g, b, a };
        let static_unchanged = self.terrain.unchanged()
            && self.mesh.as_ref().is_none_or(MeshPass::static_unchanged)
            && self.static_layer_frame == Some(uniform)
            && self.static_layer_shadow == Some(shadow)
            && self.static_layer_wireframe == options.wireframe
            && !shadow_map_redrawn
            && self.clear == clear;
        self.static_layer_wireframe = options.wireframe;
        self.static_layer_shadow = Some(shadow);
        self.clear = clear;
        self.plan.static_layer = !static_unchanged;
        self.plan.movers = self.mesh.as_ref().is_some_and(MeshPass::has_dynamic_draws);
        self.static_layer_frame = Some(uniform);
        let depth_source = usize::from(self.plan.movers);
        self.plan.ao = false;
        let ao_enabled = options.ao.enabled && !options.wireframe;
        if ao_enabled {
            let ao_uniform = self.ao.prepare(gpu, camera, &options.ao);
            let ao_unchanged = static_unchanged
                && !self.plan.movers
                && self.ao_state == Some((ao_uniform, depth_source));
            self.plan.ao = !ao_unchanged;
            self.ao_state = Some((ao_uniform, depth_source));
        } else {
            self.ao_state = None;
        }
        let (ao_scale, _, _) = options.ao.quality.params();
        self.composite.prepare(
            gpu,
            &CompositeUniform {
                world_rel_from_clip: camera.clip_from_world_rel().inverse().to_cols_array_2d(),
                sun_dir: sun
                    .extend(if options.clear_color.is_none() {
                        1.0
                    } else {
                        0.0
                    })
                    .to_array(),
                params: [
                    camera.near_m,
                    ao_scale as f32,
                    if ao_enabled { 1.0 } else { 0.0 },
                    if options.debug_view == TerrainDebugView::AmbientOcclusion {
                        1.0
                    } else {
                        0.0
                    },
                ],
            },
        );
        RenderStats {
            draw_calls: self.terrain.draw_calls()
                + self.mesh.as_ref().map_or(0, MeshPass::draw_calls),
            triangles: draw_list.triangles(),
            static_layer_reused: static_unchanged,
            ao_reused: ao_enabled && !self.plan.ao,
        }
    }

    /// Records the frame's passes into `encoder`, drawing into `target`. Call
    /// [`Renderer::finish`] after any passes recorded into the same target afterwards (the overlay).
    pub fn record(&mut self, encoder: &mut wgpu::CommandEncoder, target: &wgpu::TextureView) {
        self.timer.begin_frame();
        let Some(layers) = &self.layers else {
            return;
        };
        if self.plan.static_layer && self.object_shadows {
            if let (Some(casters), Some(mesh)) = (&mut self.casters, &self.mesh) {
                casters.record(encoder, &self.shadow_map, mesh, &mut self.timer);
            }
        }
        if self.plan.static_layer {
            let mut pass = layers.static_layer.begin_pass(
                encoder,
                "static layer",
                Some(self.clear),
                self.timer.writes(Pass::Static),
            );
            let shadow = self.sun_shadow.bind_group();
            if let Some(mesh) = &self.mesh {
                mesh.record_prepass(&mut pass, &self.frame_bind_group, shadow, false);
            }
            self.terrain
                .record(&mut pass, &self.frame_bind_group, shadow);
            if let Some(mesh) = &self.mesh {
                mesh.record(&mut pass, &self.frame_bind_group, shadow, false);
            }
        }
        let mover_layer = layers.mover_layer.as_ref().filter(|_| self.plan.movers);
        if let (Some(layer), Some(mesh)) = (mover_layer, &self.mesh) {
            layers.copy_static_to_movers(encoder);
            let mut pass =
                layer.begin_pass(encoder, "movers", None, self.timer.writes(Pass::Movers));
            layers.record_static_copy(&mut pass);
            let shadow = self.sun_shadow.bind_group();
            mesh.record_prepass(&mut pass, &self.frame_bind_group, shadow, true);
            mesh.record(&mut pass, &self.frame_bind_group, shadow, true);
        }
        let source = usize::from(mover_layer.is_some());
        if self.plan.ao {
            self.ao.record(encoder, &mut self.timer, source);
        }
        match self.upscale.source_view() {
            Some(scaled) => {
                self.composite
                    .record(encoder, scaled, source, self.timer.writes(Pass::Composite));
                self.upscale
                    .record(encoder, target, self.timer.writes(Pass::Upscale));
            }
            None => {
                self.composite
                    .record(encoder, target, source, self.timer.writes(Pass::Composite));
            }
        }
    }

    /// Forgets what the last frame drew, so the next one draws every pass even for the same camera
    /// (a benchmark's first measured frame must not reuse its warm-up's static layer).
    pub fn forget_last_frame(&mut self) {
        self.static_layer_frame = None;
        self.ao_state = None;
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

    fn ensure_targets(&mut self, gpu: &Gpu, size: (u32, u32), quality: ao_pass::AoQuality) {
        let size = (size.0.max(1), size.1.max(1));
        let layers_fit = self.layers.as_ref().is_some_and(|d| d.size == size);
        if !layers_fit {
            self.layers = Some(FrameLayers::new(gpu, size, self.scene_has_movers));
            self.static_layer_frame = None;
        }
        if layers_fit && self.ao_quality == quality && self.ao.size().is_some() {
            return;
        }
        let Some(layers) = &self.layers else {
            return;
        };
        let depth_views: Vec<&wgpu::TextureView> = std::iter::once(&layers.static_layer)
            .chain(layers.mover_layer.as_ref())
            .map(|l| &l.depth_view)
            .collect();
        self.ao.resize(gpu, size, quality, &depth_views);
        if let Some(ao) = self.ao.output_view() {
            self.composite.rebind(gpu, layers, ao, &self.sky);
        }
        self.ao_quality = quality;
        self.ao_state = None;
    }
}
