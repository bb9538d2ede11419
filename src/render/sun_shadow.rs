//! GPU side of the terrain's sun shadows: the lit-height map ([`crate::terrain::sun_shadow`]) as an
//! R32Float texture with its camera-relative placement, and the sky table fog fades to: bind group 2
//! of the geometry passes. Rebuilt only when the sun direction changes.

use glam::{DVec3, Vec3};

use super::gpu::Gpu;
use super::gpu_data::SunShadowUniform;
use super::object_shadow::ShadowMap;
use super::sky::SkyLut;
use crate::terrain::sun_shadow::{lit_heights, LitHeights};
use crate::terrain::Terrain;
use crate::visibility::shadow::{texel_m, OBJECT_SHADOW_FAR_M, SHADOW_MAP_SIDE};
use crate::visibility::shadow_view::ShadowView;

/// Largest lit-height map side: 1024² texels, 4 MiB.
const MAX_SIDE: u32 = 1024;

/// The textures bound beside the lit-height map (owned by the renderer).
#[derive(Clone, Copy)]
pub struct Bound<'a> {
    pub sky: &'a SkyLut,
    pub objects: &'a ShadowMap,
}

pub struct SunShadow {
    pub layout: wgpu::BindGroupLayout,
    uniform: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    /// The sun direction the map was built for, and the map's placement.
    built_for: Option<Vec3>,
    map: Option<LitHeights>,
}

impl SunShadow {
    pub fn new(gpu: &Gpu, bound: Bound<'_>) -> Self {
        let device = &gpu.device;
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("SunShadow::layout"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
                super::texture_2d_layout_entry(1, false, wgpu::ShaderStages::FRAGMENT),
                SkyLut::layout_entries(2)[0],
                SkyLut::layout_entries(2)[1],
                ShadowMap::layout_entries(4)[0],
                ShadowMap::layout_entries(4)[1],
                wgpu::BindGroupLayoutEntry {
                    binding: 6,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::NonFiltering),
                    count: None,
                },
            ],
        });
        let uniform = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("SunShadow::uniform"),
            size: std::mem::size_of::<SunShadowUniform>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        // Until a map is built: a 2×2 "always lit" texture.
        let placeholder = LitHeights {
            side: 2,
            origin_m: glam::DVec2::ZERO,
            texel_m: 1.0,
            heights: vec![crate::terrain::sun_shadow::ALWAYS_LIT_M; 4],
            tan_elevation: 0.0,
        };
        let bind_group = Self::bind(gpu, &layout, &uniform, &placeholder, bound);
        Self {
            layout,
            uniform,
            bind_group,
            built_for: None,
            map: None,
        }
    }

    fn bind(
        gpu: &Gpu,
        layout: &wgpu::BindGroupLayout,
        uniform: &wgpu::Buffer,
        map: &LitHeights,
        bound: Bound<'_>,
    ) -> wgpu::BindGroup {
        let texture = super::texture_upload::upload_texture(
            gpu,
            "SunShadow::lit_heights",
            map.side,
            wgpu::TextureFormat::R32Float,
            bytemuck::cast_slice(&map.heights),
        );
        let view = texture.create_view(&Default::default());
        // Gathers read the 2×2 texels around a point in one fetch; clamped at the map's edge.
        let gather_sampler = gpu.device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("SunShadow::gather_sampler"),
            ..Default::default()
        });
        let sky_entries = bound.sky.entries(2);
        let object_entries = bound.objects.entries(4);
        gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("SunShadow::bind_group"),
            layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: uniform.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(&view),
                },
                sky_entries[0].clone(),
                sky_entries[1].clone(),
                object_entries[0].clone(),
                object_entries[1].clone(),
                wgpu::BindGroupEntry {
                    binding: 6,
                    resource: wgpu::BindingResource::Sampler(&gather_sampler),
                },
            ],
        })
    }

    /// Builds the map if the sun moved (or on first use) and uploads this frame's placement. Returns
    /// the uniform (part of what decides whether the static layer can be reused).
    #[allow(clippy::too_many_arguments)]
    pub fn prepare(
        &mut self,
        gpu: &Gpu,
        terrain: &Terrain,
        camera_m: DVec3,
        sun_dir: Vec3,
        enabled: bool,
        bound: Bound<'_>,
        objects: Option<&ShadowView>,
    ) -> SunShadowUniform {
        if enabled && self.built_for != Some(sun_dir) {
            let map = lit_heights(&terrain.heightmap, sun_dir, MAX_SIDE);
            self.bind_group = Self::bind(gpu, &self.layout, &self.uniform, &map, bound);
            self.map = Some(map);
            self.built_for = Some(sun_dir);
        }
        let mut uniform = match (&self.map, enabled) {
            (Some(map), true) => {
                let origin = (map.origin_m - glam::DVec2::new(camera_m.x, camera_m.z)).as_vec2();
                SunShadowUniform {
                    grid_origin_rel_m: [origin.x, origin.y],
                    grid_texel_m: map.texel_m as f32,
                    terrain_shadows: 1,
                    grid_side: map.side as f32,
                    penumbra_half_width_m: (0.75 * map.texel_m as f32 * map.tan_elevation)
                        .max(0.25),
                    ..bytemuck::Zeroable::zeroed()
                }
            }
            _ => SunShadowUniform {
                grid_texel_m: 1.0,
                grid_side: 2.0,
                penumbra_half_width_m: 1.0,
                ..bytemuck::Zeroable::zeroed()
            },
        };
        if let (Some(view), true) = (objects, enabled) {
            let side = SHADOW_MAP_SIDE as i32;
            for (c, window) in view.windows.iter().enumerate() {
                uniform.cascades[c] = view
                    .frame
                    .clip_from_world_rel(c, window.min, camera_m)
                    .to_cols_array_2d();
                let wrapped = window.min.map(|v| v.rem_euclid(side)).as_vec2() / side as f32;
                uniform.cascade_uv_offset[2 * c..2 * c + 2].copy_from_slice(&wrapped.to_array());
                uniform.cascade_texel_m[c] = texel_m(c) as f32;
            }
            uniform.cascade_far_m = OBJECT_SHADOW_FAR_M;
            uniform.object_shadows = 1;
        }
        gpu.queue
            .write_buffer(&self.uniform, 0, bytemuck::bytes_of(&uniform));
        uniform
    }

    pub fn bind_group(&self) -> &wgpu::BindGroup {
        &self.bind_group
    }
}
