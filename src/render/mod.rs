//! The renderer: consumes a [`DrawList`] and draws it into any `&TextureView` (window surface or offscreen
//! target), so the window, `render`, `bench` and the tests share one code path. It decides nothing about
//! visibility.

pub mod gpu;
pub mod gpu_data;
pub mod headless;
pub mod instance_buffer;
pub mod mesh_pass;
pub mod overlay;
pub mod shaders;
pub mod target;
pub mod terrain_pass;
pub mod texture_array;

use glam::Vec3;

use crate::camera::Camera;
use crate::scene::{Objects, Scene};
use crate::terrain::Terrain;
use crate::visibility::DrawList;
use gpu::Gpu;
use gpu_data::FrameUniform;
use mesh_pass::MeshPass;
use terrain_pass::{TerrainDebugView, TerrainPass, TextureTooLarge};

/// Depth format: 32-bit float, used reversed (1 near, 0 at infinity) for even precision with distance.
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// Depth state of every opaque pass: reversed-Z (nearer is greater), writing depth.
pub fn reversed_z_depth(format: wgpu::TextureFormat) -> wgpu::DepthStencilState {
    wgpu::DepthStencilState {
        format,
        depth_write_enabled: Some(true),
        depth_compare: Some(wgpu::CompareFunction::Greater),
        stencil: Default::default(),
        bias: Default::default(),
    }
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

/// Light, sky and fog. Units: irradiance and radiance in display-relative linear units (1 ≈ white).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lighting {
    /// Direction towards the sun (normalised on use). Default: 35° above the south-west horizon, a
    /// raking afternoon light that shows relief.
    pub sun_dir: Vec3,
    pub sun_irradiance: Vec3,
    /// Constant sky radiance `L_i` of the ambient term.
    pub sky_radiance: Vec3,
    /// Fog and clear colour: the horizon sky.
    pub fog_color: Vec3,
    /// Fog density at height 0, per metre. Default 2.5e-5: about 22% extinction at 10 km.
    pub fog_density_per_m: f32,
    /// Fog height falloff, per metre. Default 1/1500: fog thins over a typical relief.
    pub fog_falloff_per_m: f32,
    pub exposure: f32,
}

impl Default for Lighting {
    fn default() -> Self {
        Self {
            sun_dir: Vec3::new(-0.55, 0.57, 0.6),
            sun_irradiance: Vec3::new(3.2, 3.0, 2.7),
            sky_radiance: Vec3::new(0.20, 0.26, 0.36),
            fog_color: Vec3::new(0.62, 0.72, 0.85),
            fog_density_per_m: 2.5e-5,
            fog_falloff_per_m: 1.0 / 1500.0,
            exposure: 1.0,
        }
    }
}

/// Per-frame render options.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderOptions {
    pub lighting: Lighting,
    pub debug_view: TerrainDebugView,
    /// Overrides the clear colour (tests use a colour the shading never produces).
    pub clear_color: Option<[f64; 4]>,
    /// Close seams between nodes of different levels. Always on, except in the test that proves the
    /// crack test can see cracks.
    pub stitch_seams: bool,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            lighting: Lighting::default(),
            debug_view: TerrainDebugView::Shaded,
            clear_color: None,
            stitch_seams: true,
        }
    }
}

/// What the GPU was asked to draw this frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RenderStats {
    pub draw_calls: u32,
    pub triangles: u64,
}

/// Could not set up rendering for this terrain.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error(transparent)]
    TextureTooLarge(#[from] TextureTooLarge),
}

/// Long-lived GPU state: pipelines, frame uniforms and size-dependent targets.
pub struct Renderer {
    frame_uniform: wgpu::Buffer,
    frame_bind_group: wgpu::BindGroup,
    terrain: TerrainPass,
    /// Only when the scene has objects.
    mesh: Option<MeshPass>,
    depth: Option<(wgpu::TextureView, (u32, u32))>,
    clear: wgpu::Color,
}

impl Renderer {
    /// A renderer for a bare terrain.
    pub fn new(
        gpu: &Gpu,
        terrain: &Terrain,
        color_format: wgpu::TextureFormat,
    ) -> Result<Self, RenderError> {
        Self::with_objects(gpu, terrain, &Objects::default(), color_format)
    }

    /// A renderer for a scene: terrain, and a mesh pass if it has objects.
    pub fn for_scene(
        gpu: &Gpu,
        scene: &Scene,
        color_format: wgpu::TextureFormat,
    ) -> Result<Self, RenderError> {
        Self::with_objects(gpu, &scene.terrain, &scene.objects, color_format)
    }

    fn with_objects(
        gpu: &Gpu,
        terrain: &Terrain,
        objects: &Objects,
        color_format: wgpu::TextureFormat,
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
        let terrain = TerrainPass::new(gpu, &frame_layout, terrain, color_format, DEPTH_FORMAT)?;
        let mesh = (!objects.models.is_empty())
            .then(|| MeshPass::new(gpu, &frame_layout, objects, color_format, DEPTH_FORMAT));
        Ok(Self {
            frame_uniform,
            frame_bind_group,
            terrain,
            mesh,
            depth: None,
            clear: wgpu::Color::BLACK,
        })
    }

    /// Uploads this frame's data; call before [`Renderer::record`].
    pub fn prepare(
        &mut self,
        gpu: &Gpu,
        terrain: &Terrain,
        camera: &Camera,
        draw_list: &DrawList,
        options: &RenderOptions,
    ) -> RenderStats {
        self.ensure_depth(gpu, camera.viewport_px);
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
        };
        gpu.queue
            .write_buffer(&self.frame_uniform, 0, bytemuck::bytes_of(&uniform));
        self.terrain
            .prepare(gpu, camera, &draw_list.terrain, &terrain.pyramid, options);
        if let Some(mesh) = &mut self.mesh {
            mesh.prepare(gpu, camera, draw_list);
        }
        let [r, g, b, a] = options.clear_color.unwrap_or([
            f64::from(l.fog_color.x),
            f64::from(l.fog_color.y),
            f64::from(l.fog_color.z),
            1.0,
        ]);
        self.clear = wgpu::Color { r, g, b, a };
        RenderStats {
            draw_calls: self.terrain.draw_calls()
                + self.mesh.as_ref().map_or(0, MeshPass::draw_calls),
            triangles: draw_list.triangles(),
        }
    }

    /// Records the frame's passes into `encoder`, drawing into `target`.
    pub fn record(&self, encoder: &mut wgpu::CommandEncoder, target: &wgpu::TextureView) {
        let Some((depth_view, _)) = &self.depth else {
            return;
        };
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("Renderer::main_pass"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: target,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(self.clear),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: depth_view,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(0.0),
                    store: wgpu::StoreOp::Store,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        self.terrain.record(&mut pass, &self.frame_bind_group);
        if let Some(mesh) = &self.mesh {
            mesh.record(&mut pass, &self.frame_bind_group);
        }
    }

    fn ensure_depth(&mut self, gpu: &Gpu, size: (u32, u32)) {
        let size = (size.0.max(1), size.1.max(1));
        if matches!(&self.depth, Some((_, s)) if *s == size) {
            return;
        }
        let texture = gpu.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("Renderer::depth"),
            size: wgpu::Extent3d {
                width: size.0,
                height: size.1,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: DEPTH_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            view_formats: &[],
        });
        self.depth = Some((texture.create_view(&Default::default()), size));
    }
}
