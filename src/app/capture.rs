//! Screenshots and camera-path recordings from the viewer: files with timestamped names that never
//! replace an existing file.

use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use anyhow::{Context, Result};

use crate::render::gpu::Gpu;
use crate::render::target::read_texture_rgba;

/// `PREFIX-YYYYMMDD-HHMMSS` for now (UTC).
pub fn timestamp_stem(prefix: &str) -> String {
    let secs = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (y, m, d) = civil_from_days((secs / 86_400) as i64);
    let t = secs % 86_400;
    format!(
        "{prefix}-{y:04}{m:02}{d:02}-{:02}{:02}{:02}",
        t / 3600,
        t / 60 % 60,
        t % 60
    )
}

/// `DIR/PREFIX-YYYYMMDD-HHMMSS.EXT` (UTC), with `-2`, `-3`, … added until the name is free.
pub fn timestamped_path(dir: &Path, prefix: &str, ext: &str) -> PathBuf {
    let stem = timestamp_stem(prefix);
    let mut path = dir.join(format!("{stem}.{ext}"));
    let mut n = 2;
    while path.exists() {
        path = dir.join(format!("{stem}-{n}.{ext}"));
        n += 1;
    }
    path
}

/// Gregorian date of a day count since 1970-01-01 (Howard Hinnant's algorithm).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (yoe + era * 400 + i64::from(m <= 2), m, d)
}

/// Where a frame that is to be saved is drawn when the window's surface cannot be copied (GL
/// surfaces offer no `COPY_SRC`): a texture of the surface's format and size that can, shown on
/// the surface by a blit in the same encoder.
pub struct ShotTarget {
    pub texture: wgpu::Texture,
    pub view: wgpu::TextureView,
    /// In the overlay's format (see [`Gpu::overlay_format`]).
    pub overlay_view: wgpu::TextureView,
}

impl ShotTarget {
    pub fn new(
        gpu: &Gpu,
        config: &wgpu::SurfaceConfiguration,
        overlay_format: wgpu::TextureFormat,
    ) -> Self {
        let texture = gpu.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("screenshot target"),
            size: wgpu::Extent3d {
                width: config.width.max(1),
                height: config.height.max(1),
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: config.format,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT
                | wgpu::TextureUsages::COPY_SRC
                | wgpu::TextureUsages::TEXTURE_BINDING,
            view_formats: &config.view_formats,
        });
        Self {
            view: texture.create_view(&Default::default()),
            overlay_view: texture.create_view(&wgpu::TextureViewDescriptor {
                format: Some(overlay_format),
                ..Default::default()
            }),
            texture,
        }
    }

    /// Records the drawn frame's blit onto the surface's view (same size, so texel for texel).
    pub fn show_on(&self, gpu: &Gpu, encoder: &mut wgpu::CommandEncoder, surface: &SurfaceView) {
        wgpu::util::TextureBlitter::new(&gpu.device, surface.format).copy(
            &gpu.device,
            encoder,
            &self.view,
            &surface.view,
        );
    }
}

/// A surface texture's view with its format.
pub struct SurfaceView {
    pub view: wgpu::TextureView,
    pub format: wgpu::TextureFormat,
}

/// Copies a surface texture about to be presented (configured with `COPY_SRC`) into an image.
pub fn read_surface(gpu: &Gpu, texture: &wgpu::Texture) -> Result<image::RgbaImage> {
    let mut img = read_texture_rgba(gpu, texture).context("waiting for the screenshot copy")?;
    for p in img.pixels_mut() {
        p[3] = 255; // a surface's alpha means nothing on screen
    }
    Ok(img)
}

#[cfg(test)]
mod tests {
    use super::civil_from_days;

    #[test]
    fn day_counts_become_dates() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(20_434), (2025, 12, 12));
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
    }
}
