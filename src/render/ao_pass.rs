//! Ambient-occlusion pass: the visibility V of the paper's eq. 3, estimated from the scene depth
//! `min(Ds, Dd)` (eq. 7) by `shaders/ao.wgsl` (horizon-based, GTAO-style), then a depth-aware blur. The
//! result (V, view distance) is read by the colour passes with a depth-aware upsample.

use bytemuck::Zeroable;
use glam::{DVec3, Mat4, Vec3};

use super::gpu::Gpu;
use super::gpu_data::{AoUniform, SkyLightUniform, SkyVolumeGpu, MAX_SKY_VOLUMES};
use super::shaders;
use crate::camera::Camera;
use crate::scene::sky_light::SkyLight;
use crate::settings::{AoQuality, AoSettings};

/// Format of the AO textures: visibility and the view distance it belongs to.
pub const AO_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rg16Float;

/// Largest projected radius, pixels: near surfaces sample at most this far.
const MAX_RADIUS_PX: u32 = 96;

struct Targets {
    size: (u32, u32),
    /// Raw AO, then blurred AO (what the colour passes read).
    raw_view: wgpu::TextureView,
    blurred_view: wgpu::TextureView,
    /// One per depth source (the static layer's Ds, the movers' layer's min(Ds, Dd)).
    ao_bind_groups: Vec<wgpu::BindGroup>,
    blur_bind_group: wgpu::BindGroup,
}

/// Pipelines and size-dependent targets of the AO and blur passes.
pub struct AoPass {
    ao_pipeline: wgpu::RenderPipeline,
    blur_pipeline: wgpu::RenderPipeline,
    uniform: wgpu::Buffer,
    targets: Option<Targets>,
    /// Noise offset of non-deterministic mode, advanced every frame.
    frame_index: u32,
    sky: SkyProbes,
}

/// The scene's baked indoor sky light on the GPU: every volume's probes stacked along z in two 3D
/// textures, read with hardware trilinear filtering, and where each volume lies in the world. A
/// probe's faces are stored multiplied by its usability (0 or 1) and the usability alongside, so
/// the filtered faces over the filtered usability are the trilinear mean over the usable probes
/// alone (`SkyVolume::visibility_at`, in two samples instead of eight loads).
struct SkyProbes {
    /// Faces +x, −x, +y, −y; then +z, −z, usability.
    views: [wgpu::TextureView; 2],
    sampler: wgpu::Sampler,
    uniform: wgpu::Buffer,
    /// Per volume: world position of probe (0, 0, 0), spacing, dims, first z slice.
    placements: Vec<(DVec3, f64, [u32; 3], u32)>,
}

impl SkyProbes {
    fn new(gpu: &Gpu, light: &SkyLight) -> Self {
        let volumes = &light.volumes[..light.volumes.len().min(MAX_SKY_VOLUMES)];
        let width = volumes.iter().map(|v| v.dims[0]).max().unwrap_or(1);
        let height = volumes.iter().map(|v| v.dims[1]).max().unwrap_or(1);
        let depth = volumes.iter().map(|v| v.dims[2]).sum::<u32>().max(1);
        let count = (width * height * depth) as usize;
        let (mut first, mut second) = (vec![[0u8; 4]; count], vec![[0u8; 4]; count]);
        let mut placements = Vec::new();
        let mut z_offset = 0;
        for v in volumes {
            let [nx, ny, nz] = v.dims;
            for k in 0..nz {
                for j in 0..ny {
                    for i in 0..nx {
                        let p = v.probe(i, j, k);
                        let f = p.faces.map(|x| if p.usable { x } else { 0 });
                        let at = (i + width * (j + height * (k + z_offset))) as usize;
                        first[at] = [f[0], f[1], f[2], f[3]];
                        second[at] = [f[4], f[5], if p.usable { 255 } else { 0 }, 0];
                    }
                }
            }
            placements.push((v.origin_m, v.spacing_m, v.dims, z_offset));
            z_offset += nz;
        }
        let size = wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: depth,
        };
        let upload = |texels: &[[u8; 4]]| {
            let texture = gpu.device.create_texture(&wgpu::TextureDescriptor {
                label: Some("AoPass::sky_probes"),
                size,
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D3,
                format: wgpu::TextureFormat::Rgba8Unorm,
                usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
                view_formats: &[],
            });
            gpu.queue.write_texture(
                texture.as_image_copy(),
                bytemuck::cast_slice(texels),
                wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(width * 4),
                    rows_per_image: Some(height),
                },
                size,
            );
            texture.create_view(&Default::default())
        };
        Self {
            views: [upload(&first), upload(&second)],
            sampler: gpu.device.create_sampler(&wgpu::SamplerDescriptor {
                label: Some("AoPass::sky_sampler"),
                mag_filter: wgpu::FilterMode::Linear,
                min_filter: wgpu::FilterMode::Linear,
                ..Default::default()
            }),
            uniform: gpu.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("AoPass::sky_light"),
                size: std::mem::size_of::<SkyLightUniform>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            placements,
        }
    }

    /// Uploads each volume's grid-from-view transform for `camera`.
    fn prepare(&self, gpu: &Gpu, camera: &Camera) {
        let mut uniform = SkyLightUniform {
            volumes: [SkyVolumeGpu::zeroed(); MAX_SKY_VOLUMES],
            count: self.placements.len() as u32,
            _pad: [0; 3],
        };
        let view_to_world_rel = Mat4::from_quat(camera.orientation());
        for (slot, &(origin_m, spacing_m, dims, z_offset)) in
            uniform.volumes.iter_mut().zip(&self.placements)
        {
            // In f64 first: the camera and the grid may both be kilometres from the world's origin.
            let eye_in_grid = ((camera.position_m - origin_m) / spacing_m).as_vec3();
            let grid_from_view = Mat4::from_translation(eye_in_grid)
                * Mat4::from_scale(Vec3::splat((1.0 / spacing_m) as f32))
                * view_to_world_rel;
            *slot = SkyVolumeGpu {
                grid_from_view: grid_from_view.to_cols_array_2d(),
                dims,
                z_offset,
            };
        }
        gpu.queue
            .write_buffer(&self.uniform, 0, bytemuck::bytes_of(&uniform));
    }
}

impl AoPass {
    pub fn new(gpu: &Gpu, sky_light: &SkyLight) -> Self {
        let device = &gpu.device;
        let module = shaders::AO.module(device);
        Self {
            ao_pipeline: super::fullscreen_pipeline(device, &module, "fs_ao", AO_FORMAT),
            blur_pipeline: super::fullscreen_pipeline(device, &module, "fs_blur", AO_FORMAT),
            uniform: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("AoPass::uniform"),
                size: std::mem::size_of::<AoUniform>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            targets: None,
            frame_index: 0,
            sky: SkyProbes::new(gpu, sky_light),
        }
    }

    /// (Re)creates the AO targets for a full-resolution `size`, and a bind group for each depth view
    /// the AO may read.
    pub fn resize(
        &mut self,
        gpu: &Gpu,
        size: (u32, u32),
        quality: AoQuality,
        depth_views: &[&wgpu::TextureView],
    ) {
        let scale = quality.params().pixels_per_texel;
        let ao_size = (size.0.div_ceil(scale).max(1), size.1.div_ceil(scale).max(1));
        let device = &gpu.device;
        let texture = |label: &str| {
            device
                .create_texture(&wgpu::TextureDescriptor {
                    label: Some(label),
                    size: wgpu::Extent3d {
                        width: ao_size.0,
                        height: ao_size.1,
                        depth_or_array_layers: 1,
                    },
                    mip_level_count: 1,
                    sample_count: 1,
                    dimension: wgpu::TextureDimension::D2,
                    format: AO_FORMAT,
                    usage: wgpu::TextureUsages::RENDER_ATTACHMENT
                        | wgpu::TextureUsages::TEXTURE_BINDING
                        | wgpu::TextureUsages::COPY_SRC,
                    view_formats: &[],
                })
                .create_view(&Default::default())
        };
        let raw_view = texture("AoPass::raw");
        let blurred_view = texture("AoPass::blurred");
        let ao_layout = self.ao_pipeline.get_bind_group_layout(0);
        let ao_bind_groups = depth_views
            .iter()
            .map(|depth| {
                device.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some("AoPass::ao_bind_group"),
                    layout: &ao_layout,
                    entries: &[
                        wgpu::BindGroupEntry {
                            binding: 0,
                            resource: self.uniform.as_entire_binding(),
                        },
                        wgpu::BindGroupEntry {
                            binding: 1,
                            resource: wgpu::BindingResource::TextureView(depth),
                        },
                        wgpu::BindGroupEntry {
                            binding: 2,
                            resource: self.sky.uniform.as_entire_binding(),
                        },
                        wgpu::BindGroupEntry {
                            binding: 4,
                            resource: wgpu::BindingResource::TextureView(&self.sky.views[0]),
                        },
                        wgpu::BindGroupEntry {
                            binding: 5,
                            resource: wgpu::BindingResource::TextureView(&self.sky.views[1]),
                        },
                        wgpu::BindGroupEntry {
                            binding: 6,
                            resource: wgpu::BindingResource::Sampler(&self.sky.sampler),
                        },
                    ],
                })
            })
            .collect();
        let blur_bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("AoPass::blur_bind_group"),
            layout: &self.blur_pipeline.get_bind_group_layout(0),
            entries: &[wgpu::BindGroupEntry {
                binding: 3,
                resource: wgpu::BindingResource::TextureView(&raw_view),
            }],
        });
        self.targets = Some(Targets {
            size: ao_size,
            raw_view,
            blurred_view,
            ao_bind_groups,
            blur_bind_group,
        });
    }

    /// The blurred AO the colour passes read (after [`AoPass::resize`]).
    pub fn output_view(&self) -> Option<&wgpu::TextureView> {
        self.targets.as_ref().map(|t| &t.blurred_view)
    }

    /// Size of the AO textures.
    pub fn size(&self) -> Option<(u32, u32)> {
        self.targets.as_ref().map(|t| t.size)
    }

    /// Uploads this frame's parameters. Returns the uniform, whose change means the AO must be redrawn.
    pub fn prepare(&mut self, gpu: &Gpu, camera: &Camera, settings: &AoSettings) -> AoUniform {
        let crate::settings::AoParams {
            pixels_per_texel: scale,
            slices,
            steps_per_side: steps,
        } = settings.quality.params();
        let projection = camera.clip_from_view();
        let (w, h) = (
            camera.viewport_px.0.max(1) as f32,
            camera.viewport_px.1.max(1) as f32,
        );
        if !settings.deterministic {
            self.frame_index = self.frame_index.wrapping_add(1);
        }
        let noise = if settings.deterministic {
            0.0
        } else {
            (self.frame_index % 64) as f32
        };
        let uniform = AoUniform {
            p00: projection.x_axis.x,
            p11: projection.y_axis.y,
            near_m: camera.near_m,
            radius_m: settings.radius_m.max(1e-3),
            screen_px: [w, h],
            pixels_per_texel: scale as f32,
            noise_offset: noise,
            slices,
            steps_per_side: steps,
            max_radius_px: MAX_RADIUS_PX,
            sky_light_on: u32::from(settings.portal_sky && !self.sky.placements.is_empty()),
        };
        self.sky.prepare(gpu, camera);
        gpu.queue
            .write_buffer(&self.uniform, 0, bytemuck::bytes_of(&uniform));
        uniform
    }

    /// Records the AO pass, reading depth view `depth` of those given to `resize`, and its blur
    /// (`timer` gives each its timestamp writes).
    pub fn record(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        timer: &mut super::timing::GpuTimer,
        depth: usize,
    ) {
        let Some(t) = &self.targets else {
            return;
        };
        let Some(ao_bind_group) = t.ao_bind_groups.get(depth) else {
            return;
        };
        let steps = [
            (
                super::timing::Pass::Ao,
                &self.ao_pipeline,
                ao_bind_group,
                &t.raw_view,
            ),
            (
                super::timing::Pass::AoBlur,
                &self.blur_pipeline,
                &t.blur_bind_group,
                &t.blurred_view,
            ),
        ];
        for (pass_kind, pipeline, bind_group, target) in steps {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some(pass_kind.name()),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: target,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color::WHITE),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: None,
                timestamp_writes: timer.writes(pass_kind),
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, bind_group, &[]);
            pass.draw(0..3, 0..1);
        }
    }
}
