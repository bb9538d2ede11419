//! Exposure metering for the viewer's eye adaptation: `fs_meter` (composite.wgsl) writes the mean log2
//! luminance of 2 × 2 samples in each block of the frame into a small target, which is copied into one of a few
//! readback buffers and read a frame or two later, never waiting for the GPU. The frame's mean log
//! luminance (the log of its geometric-mean luminance) is what the eye adapts to.

use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::Arc;

use super::gpu::Gpu;

/// The meter's target, texels: 64 × 36 blocks of 20 × 20 pixels at 1280 × 720. A row of 64 texels
/// is 256 bytes, the copy alignment wgpu asks for.
pub const METER_SIZE: (u32, u32) = (64, 36);
/// 8-bit, renderable on every backend (GL drivers may not render to float targets): each texel's
/// mean log2 luminance L is stored as (L − LOG2_MIN) / LOG2_SPAN, as `fs_meter` writes it, a step
/// of 0.08 stops that the mean over 2304 blocks smooths out.
const FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
pub const LOG2_MIN: f32 = -16.0;
pub const LOG2_SPAN: f32 = 20.0;
const BYTES: u64 = (METER_SIZE.0 * METER_SIZE.1 * 4) as u64;
/// Readback buffers in flight (a slow adapter may hold two frames).
const SLOTS: usize = 3;

const WAITING: u8 = 0;
const MAPPED: u8 = 1;
const FAILED: u8 = 2;

enum Slot {
    Free,
    /// Its copy is recorded; map it after the submit.
    Recorded(u64),
    Mapping(u64, Arc<AtomicU8>),
}

pub struct ExposureMeter {
    target: wgpu::Texture,
    pub view: wgpu::TextureView,
    buffers: Vec<(wgpu::Buffer, Slot)>,
    frame: u64,
}

impl ExposureMeter {
    pub fn new(gpu: &Gpu) -> Self {
        let target = gpu.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("ExposureMeter::target"),
            size: wgpu::Extent3d {
                width: METER_SIZE.0,
                height: METER_SIZE.1,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        });
        let buffers = (0..SLOTS)
            .map(|_| {
                let buffer = gpu.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("ExposureMeter::readback"),
                    size: BYTES,
                    usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
                    mapped_at_creation: false,
                });
                (buffer, Slot::Free)
            })
            .collect();
        Self {
            view: target.create_view(&Default::default()),
            target,
            buffers,
            frame: 0,
        }
    }

    pub const FORMAT: wgpu::TextureFormat = FORMAT;

    /// Records the copy of the meter's target (drawn just before) into a free readback buffer; a
    /// frame whose buffers are all still in flight is not metered.
    pub fn record_copy(&mut self, encoder: &mut wgpu::CommandEncoder) {
        self.frame += 1;
        let Some((buffer, slot)) = self
            .buffers
            .iter_mut()
            .find(|(_, s)| matches!(s, Slot::Free))
        else {
            return;
        };
        encoder.copy_texture_to_buffer(
            self.target.as_image_copy(),
            wgpu::TexelCopyBufferInfo {
                buffer,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(METER_SIZE.0 * 4),
                    rows_per_image: Some(METER_SIZE.1),
                },
            },
            wgpu::Extent3d {
                width: METER_SIZE.0,
                height: METER_SIZE.1,
                depth_or_array_layers: 1,
            },
        );
        *slot = Slot::Recorded(self.frame);
    }

    /// The newest metered frame's mean log2 luminance, if one has arrived since the last call; never
    /// waits. Call after submitting the encoder given to [`ExposureMeter::record_copy`].
    pub fn poll(&mut self, gpu: &Gpu) -> Option<f32> {
        for (buffer, slot) in &mut self.buffers {
            if let Slot::Recorded(frame) = *slot {
                let done = Arc::new(AtomicU8::new(WAITING));
                let flag = done.clone();
                buffer.map_async(wgpu::MapMode::Read, .., move |r| {
                    flag.store(if r.is_ok() { MAPPED } else { FAILED }, Ordering::Release);
                });
                *slot = Slot::Mapping(frame, done);
            }
        }
        let _ = gpu.device.poll(wgpu::PollType::Poll);
        let mut newest: Option<(u64, f32)> = None;
        for (buffer, slot) in &mut self.buffers {
            let Slot::Mapping(frame, done) = slot else {
                continue;
            };
            match done.load(Ordering::Acquire) {
                MAPPED => {}
                FAILED => {
                    *slot = Slot::Free;
                    continue;
                }
                _ => continue,
            }
            let frame = *frame;
            let mean = match buffer.get_mapped_range(..) {
                Ok(view) => mean_log(&view),
                Err(_) => None,
            };
            buffer.unmap();
            *slot = Slot::Free;
            if let Some(m) = mean.filter(|_| newest.is_none_or(|(f, _)| f < frame)) {
                newest = Some((frame, m));
            }
        }
        newest.map(|(_, m)| m)
    }
}

/// The mean log2 luminance of the blocks (their red bytes, RGBA texels).
fn mean_log(texels: &[u8]) -> Option<f32> {
    let n = texels.len() / 4;
    let sum: f32 = texels.chunks_exact(4).map(|t| f32::from(t[0])).sum();
    (n > 0).then(|| sum / n as f32 / 255.0 * LOG2_SPAN + LOG2_MIN)
}

#[cfg(test)]
mod tests {
    #[test]
    fn block_bytes_decode_to_the_mean_log_luminance() {
        // Two blocks at L = −16 and L = 4 (0 and 255): their mean is −6.
        let texels = [0, 9, 9, 255, 255, 0, 0, 255];
        assert_eq!(super::mean_log(&texels), Some(-6.0));
        assert_eq!(super::mean_log(&[]), None);
    }
}
