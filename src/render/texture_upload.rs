//! A plain 2D texture made from bytes.

use wgpu::util::DeviceExt;

use super::gpu::Gpu;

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
        &wgpu::TextureDescriptor {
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
        },
        wgpu::util::TextureDataOrder::LayerMajor,
        data,
    )
}
