//! Plain 2D textures made from bytes, and a heightmap's packed normals filled a band at a time.

use wgpu::util::DeviceExt;

use super::gpu::Gpu;
use crate::terrain::heightmap::Heightmap;
use crate::terrain::normals::packed_normal_rows;

/// Rows of normals computed and written at once: 16 MiB of texels at 1024 a side.
const NORMAL_BAND_TEXELS: u32 = 1 << 22;

/// A heightmap's packed normals (`Rgba8Snorm`, w = concavity) as a `side²` texture, computed and
/// written a band of rows at a time, so the whole grid's normals are never held in RAM.
pub(super) fn normals_texture(gpu: &Gpu, label: &str, heightmap: &Heightmap) -> wgpu::Texture {
    let side = heightmap.side();
    let texture = gpu.device.create_texture(&sampled_square(
        label,
        side,
        wgpu::TextureFormat::Rgba8Snorm,
    ));
    let band = (NORMAL_BAND_TEXELS / side).max(1);
    for first in (0..side).step_by(band as usize) {
        let rows = first..(first + band).min(side);
        let texels = packed_normal_rows(heightmap, rows.clone());
        gpu.queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture: &texture,
                mip_level: 0,
                origin: wgpu::Origin3d {
                    x: 0,
                    y: first,
                    z: 0,
                },
                aspect: wgpu::TextureAspect::All,
            },
            bytemuck::cast_slice(&texels),
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(side * 4),
                rows_per_image: Some(rows.len() as u32),
            },
            wgpu::Extent3d {
                width: side,
                height: rows.len() as u32,
                depth_or_array_layers: 1,
            },
        );
    }
    texture
}

/// A `side`² texture of `format` filled with `data`, for sampling.
pub(super) fn upload_texture(
    gpu: &Gpu,
    label: &str,
    side: u32,
    format: wgpu::TextureFormat,
    data: &[u8],
) -> wgpu::Texture {
    gpu.device.create_texture_with_data(
        &gpu.queue,
        &sampled_square(label, side, format),
        wgpu::util::TextureDataOrder::LayerMajor,
        data,
    )
}

/// A `side²` 2D texture of `format` that is sampled and written to.
pub(super) fn sampled_square(
    label: &str,
    side: u32,
    format: wgpu::TextureFormat,
) -> wgpu::TextureDescriptor<'_> {
    wgpu::TextureDescriptor {
        label: Some(label),
        size: wgpu::Extent3d {
            width: side,
            height: side,
            depth_or_array_layers: 1,
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    }
}
