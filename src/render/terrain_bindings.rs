//! Group 1 of the terrain pipelines: the uniform, the heights and normals (one texture each, or a
//! streamed terrain's tile atlas and page table), the imagery and the samplers.

use super::gpu::Gpu;
use super::gpu_data::gpu_heights;
use super::texture_upload::{normals_texture, upload_texture};
use super::tile_atlas::TileAtlas;
use crate::terrain::heightmap::Heightmap;

/// Where group 1 finds the heights and normals.
#[derive(Clone, Copy)]
enum Heights {
    /// One 2D texture each.
    Grid,
    /// Texture arrays of tiles, and the page table (binding 6).
    Tiles,
}

fn terrain_layout(device: &wgpu::Device, heights: Heights) -> wgpu::BindGroupLayout {
    let dimension = match heights {
        Heights::Grid => wgpu::TextureViewDimension::D2,
        Heights::Tiles => wgpu::TextureViewDimension::D2Array,
    };
    let texture = |binding, sample_type| wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
        ty: wgpu::BindingType::Texture {
            sample_type,
            view_dimension: dimension,
            multisampled: false,
        },
        count: None,
    };
    let sampler = |binding| wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::FRAGMENT,
        ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
        count: None,
    };
    let mut entries = vec![
        super::uniform_layout_entry(0),
        texture(1, wgpu::TextureSampleType::Float { filterable: false }),
        texture(2, wgpu::TextureSampleType::Float { filterable: true }),
        sampler(3),
        super::texture_array::array_entry(4),
        sampler(5),
    ];
    if let Heights::Tiles = heights {
        entries.push(wgpu::BindGroupLayoutEntry {
            binding: 6,
            visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
            ty: wgpu::BindingType::Texture {
                sample_type: wgpu::TextureSampleType::Uint,
                view_dimension: wgpu::TextureViewDimension::D2,
                multisampled: false,
            },
            count: None,
        });
        entries.push(super::texture_2d_layout_entry(
            7,
            true,
            wgpu::ShaderStages::FRAGMENT,
        ));
    }
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("TerrainPass::layout"),
        entries: &entries,
    })
}

/// Group 1 over the given height and normal views (and page table, for tiles).
fn bind_group(
    gpu: &Gpu,
    layout: &wgpu::BindGroupLayout,
    uniform: &wgpu::Buffer,
    views: [&wgpu::TextureView; 2],
    pages_and_proxy: Option<[&wgpu::TextureView; 2]>,
    imagery: &wgpu::TextureView,
) -> wgpu::BindGroup {
    let device = &gpu.device;
    let normal_sampler = device.create_sampler(&wgpu::SamplerDescriptor {
        label: Some("TerrainPass::normal_sampler"),
        mag_filter: wgpu::FilterMode::Linear,
        min_filter: wgpu::FilterMode::Linear,
        ..Default::default()
    });
    let imagery_sampler = device.create_sampler(&wgpu::SamplerDescriptor {
        label: Some("TerrainPass::imagery_sampler"),
        mag_filter: wgpu::FilterMode::Linear,
        min_filter: wgpu::FilterMode::Linear,
        mipmap_filter: wgpu::MipmapFilterMode::Linear,
        ..Default::default()
    });
    let view = |binding, view| wgpu::BindGroupEntry {
        binding,
        resource: wgpu::BindingResource::TextureView(view),
    };
    let mut entries = vec![
        wgpu::BindGroupEntry {
            binding: 0,
            resource: uniform.as_entire_binding(),
        },
        view(1, views[0]),
        view(2, views[1]),
        wgpu::BindGroupEntry {
            binding: 3,
            resource: wgpu::BindingResource::Sampler(&normal_sampler),
        },
        view(4, imagery),
        wgpu::BindGroupEntry {
            binding: 5,
            resource: wgpu::BindingResource::Sampler(&imagery_sampler),
        },
    ];
    if let Some([pages, proxy_normals]) = pages_and_proxy {
        entries.push(view(6, pages));
        entries.push(view(7, proxy_normals));
    }
    device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("TerrainPass::bind_group"),
        layout,
        entries: &entries,
    })
}

/// Group 1 of a terrain held whole: its heights (nulls as the sentinel) and packed normals.
pub(super) fn heightmap_bind_group(
    gpu: &Gpu,
    heightmap: &Heightmap,
    uniform: &wgpu::Buffer,
    imagery: &wgpu::TextureView,
) -> (wgpu::BindGroupLayout, wgpu::BindGroup) {
    let side = heightmap.side();
    let heights = gpu_heights(heightmap.raw_heights());
    let heights_tex = upload_texture(
        gpu,
        "TerrainPass::heights",
        side,
        wgpu::TextureFormat::R32Float,
        bytemuck::cast_slice(&heights),
    );
    let normals_tex = normals_texture(gpu, "TerrainPass::normals", heightmap);
    let heights_view = heights_tex.create_view(&Default::default());
    let normals_view = normals_tex.create_view(&Default::default());
    let views = [&heights_view, &normals_view];
    let layout = terrain_layout(&gpu.device, Heights::Grid);
    let group = bind_group(gpu, &layout, uniform, views, None, imagery);
    (layout, group)
}

/// The layout of a streamed terrain's group 1.
pub(super) fn tile_atlas_layout(gpu: &Gpu) -> wgpu::BindGroupLayout {
    terrain_layout(&gpu.device, Heights::Tiles)
}

/// Group 1 of a streamed terrain: its tile atlas, page table and the normals of the level held
/// whole (made again whenever the atlas grows).
pub(super) fn tile_atlas_bind_group(
    gpu: &Gpu,
    layout: &wgpu::BindGroupLayout,
    atlas: &TileAtlas,
    uniform: &wgpu::Buffer,
    imagery: &wgpu::TextureView,
) -> wgpu::BindGroup {
    let views = [&atlas.slots.heights_view, &atlas.slots.normals_view];
    let extra = Some([&atlas.pages_view, &atlas.proxy_normals_view]);
    bind_group(gpu, layout, uniform, views, extra, imagery)
}
