//! Offscreen colour target and PNG-ready readback.

use super::gpu::{Gpu, WaitError};

/// Colour format of offscreen targets (the window uses its surface's sRGB format).
pub const OFFSCREEN_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;

/// A single 2D texture of `size` (at least 1×1) to render into.
pub fn target_texture(
    gpu: &Gpu,
    label: &str,
    size: (u32, u32),
    format: wgpu::TextureFormat,
    usage: wgpu::TextureUsages,
    view_formats: &[wgpu::TextureFormat],
) -> wgpu::Texture {
    gpu.device.create_texture(&wgpu::TextureDescriptor {
        label: Some(label),
        size: wgpu::Extent3d {
            width: size.0.max(1),
            height: size.1.max(1),
            depth_or_array_layers: 1,
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage,
        view_formats,
    })
}

/// A colour texture to render into and read back.
pub struct OffscreenTarget {
    pub texture: wgpu::Texture,
    pub view: wgpu::TextureView,
    /// The view the overlay draws into, in [`Gpu::overlay_format`]: the same texture seen as
    /// linear `Rgba8Unorm` where the device can (egui writes gamma-encoded colours, which must not
    /// be encoded again), else the sRGB view itself.
    pub overlay_view: wgpu::TextureView,
    pub size: (u32, u32),
}

impl OffscreenTarget {
    pub fn new(gpu: &Gpu, size: (u32, u32)) -> Self {
        let overlay_format = gpu.overlay_format(OFFSCREEN_FORMAT, false);
        let overlay_formats = gpu.overlay_view_formats(OFFSCREEN_FORMAT, false);
        let texture = target_texture(
            gpu,
            "OffscreenTarget::colour",
            size,
            OFFSCREEN_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            &overlay_formats,
        );
        let view = texture.create_view(&Default::default());
        let overlay_view = texture.create_view(&wgpu::TextureViewDescriptor {
            format: Some(overlay_format),
            ..Default::default()
        });
        Self {
            texture,
            view,
            overlay_view,
            size,
        }
    }

    /// Copies the target to the CPU as tightly packed RGBA8 (sRGB) rows.
    pub fn read_rgba(&self, gpu: &Gpu) -> Result<image::RgbaImage, WaitError> {
        read_texture_rgba(gpu, &self.texture)
    }
}

/// Copies an 8-bit RGBA or BGRA texture (with `COPY_SRC`) to the CPU as RGBA rows, alpha kept for
/// RGBA and set opaque for BGRA (a window surface).
pub fn read_texture_rgba(
    gpu: &Gpu,
    texture: &wgpu::Texture,
) -> Result<image::RgbaImage, WaitError> {
    let (w, h) = (texture.width().max(1), texture.height().max(1));
    let mut pixels = read_texture_bytes(gpu, texture, 4)?;
    if matches!(
        texture.format(),
        wgpu::TextureFormat::Bgra8Unorm | wgpu::TextureFormat::Bgra8UnormSrgb
    ) {
        for px in pixels.chunks_exact_mut(4) {
            px.swap(0, 2);
            px[3] = 255;
        }
    }
    // The length is w·h·4 by construction.
    #[allow(clippy::expect_used)]
    Ok(image::RgbaImage::from_raw(w, h, pixels).expect("w·h·4 bytes"))
}

/// Copies a texture (with `COPY_SRC`, `bytes_per_texel` a texel) to the CPU: its rows in order,
/// without the copy's row padding. Waits for the GPU.
pub fn read_texture_bytes(
    gpu: &Gpu,
    texture: &wgpu::Texture,
    bytes_per_texel: u32,
) -> Result<Vec<u8>, WaitError> {
    let mut encoder = gpu.device.create_command_encoder(&Default::default());
    let copy = TextureReadback::record(gpu, &mut encoder, texture, bytes_per_texel);
    let submission = gpu.queue.submit([encoder.finish()]);
    copy.map();
    copy.read(gpu, submission)
}

/// A texture's copy to the CPU: recorded into an encoder (behind the passes that draw the
/// texture, so it needs no submit of its own), mapped once that encoder is submitted, and read when
/// the GPU has got there.
pub struct TextureReadback {
    buffer: wgpu::Buffer,
    row_bytes: u32,
    padded_row_bytes: u32,
}

impl TextureReadback {
    /// Records the copy of `texture` (with `COPY_SRC`, `bytes_per_texel` a texel) into `encoder`.
    pub fn record(
        gpu: &Gpu,
        encoder: &mut wgpu::CommandEncoder,
        texture: &wgpu::Texture,
        bytes_per_texel: u32,
    ) -> Self {
        let (w, h) = (texture.width().max(1), texture.height().max(1));
        let row_bytes = w * bytes_per_texel;
        let padded_row_bytes = row_bytes.div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT)
            * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let buffer = gpu.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("target::readback"),
            size: u64::from(padded_row_bytes) * u64::from(h),
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        });
        encoder.copy_texture_to_buffer(
            texture.as_image_copy(),
            wgpu::TexelCopyBufferInfo {
                buffer: &buffer,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(padded_row_bytes),
                    rows_per_image: Some(h),
                },
            },
            wgpu::Extent3d {
                width: w,
                height: h,
                depth_or_array_layers: 1,
            },
        );
        Self {
            buffer,
            row_bytes,
            padded_row_bytes,
        }
    }

    /// Asks for the copy to be mapped; call once after the encoder holding it is submitted.
    pub fn map(&self) {
        self.buffer.map_async(wgpu::MapMode::Read, .., |_| {});
    }

    /// The texture's rows, once the GPU has run `submission` (the submit that held the copy;
    /// [`TextureReadback::map`] called after it). Waits for that submission only.
    pub fn read(self, gpu: &Gpu, submission: wgpu::SubmissionIndex) -> Result<Vec<u8>, WaitError> {
        gpu.wait_for(submission)?;
        let rows = self.buffer.size() / u64::from(self.padded_row_bytes);
        let mut bytes = Vec::with_capacity(self.row_bytes as usize * rows as usize);
        {
            // The map was waited for above, so the range is mapped; a failure here is a wgpu bug.
            #[allow(clippy::expect_used)]
            let view = self
                .buffer
                .get_mapped_range(..)
                .expect("buffer mapped by the poll above");
            for row in view.chunks(self.padded_row_bytes as usize) {
                bytes.extend_from_slice(&row[..self.row_bytes as usize]);
            }
        }
        self.buffer.unmap();
        Ok(bytes)
    }
}
