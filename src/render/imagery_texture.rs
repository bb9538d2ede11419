//! The draped imagery as a mip-mapped sRGB texture. Mips are averaged in linear light on the CPU
//! (a 2×2 box per level; odd sides take the last row or column once more), so distant ground keeps
//! its mean colour instead of darkening as an sRGB average would.

use glam::DVec2;

use super::gpu::Gpu;
use crate::terrain::imagery::Imagery;

/// The texture and what the terrain shader needs to place it.
pub struct ImageryTexture {
    pub view: wgpu::TextureView,
    /// Local metres of the image's north-west corner and the reciprocal of its size; `None`: no
    /// imagery (a 1×1 transparent texture is bound).
    pub placement: Option<(DVec2, DVec2)>,
}

fn srgb_to_linear(v: u8) -> f32 {
    let c = f32::from(v) / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

fn linear_to_srgb(c: f32) -> u8 {
    let c = c.clamp(0.0, 1.0);
    let s = if c <= 0.003_130_8 {
        c * 12.92
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0 + 0.5) as u8
}

/// The next level: half size (rounded up), each texel the linear-light mean of its 2×2 block;
/// alpha averaged as coverage.
fn half_level(rgba: &[u8], w: u32, h: u32, lut: &[f32; 256]) -> (Vec<u8>, u32, u32) {
    let (nw, nh) = (w.div_ceil(2).max(1), h.div_ceil(2).max(1));
    let mut out = Vec::with_capacity((nw * nh * 4) as usize);
    for y in 0..nh {
        for x in 0..nw {
            let mut sum = [0.0f32; 4];
            for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                let (sx, sy) = ((2 * x + dx).min(w - 1), (2 * y + dy).min(h - 1));
                let p = &rgba[((sy * w + sx) * 4) as usize..][..4];
                for c in 0..3 {
                    sum[c] += lut[p[c] as usize];
                }
                sum[3] += f32::from(p[3]) / 255.0;
            }
            out.extend([
                linear_to_srgb(sum[0] / 4.0),
                linear_to_srgb(sum[1] / 4.0),
                linear_to_srgb(sum[2] / 4.0),
                (sum[3] / 4.0 * 255.0 + 0.5) as u8,
            ]);
        }
    }
    (out, nw, nh)
}

/// Every mip level, full size first.
fn mip_chain(imagery: &Imagery) -> Vec<(Vec<u8>, u32, u32)> {
    let lut: [f32; 256] = std::array::from_fn(|i| srgb_to_linear(i as u8));
    let mut levels = vec![(imagery.rgba.clone(), imagery.width, imagery.height)];
    while let Some((data, w, h)) = levels.last() {
        if *w == 1 && *h == 1 {
            break;
        }
        let next = half_level(data, *w, *h, &lut);
        levels.push(next);
    }
    levels
}

fn create(gpu: &Gpu, levels: &[(Vec<u8>, u32, u32)]) -> wgpu::Texture {
    let (_, w, h) = levels[0];
    let texture = gpu.device.create_texture(&wgpu::TextureDescriptor {
        label: Some("TerrainPass::imagery"),
        size: wgpu::Extent3d {
            width: w,
            height: h,
            depth_or_array_layers: 1,
        },
        mip_level_count: levels.len() as u32,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: wgpu::TextureFormat::Rgba8UnormSrgb,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    for (level, (data, lw, lh)) in levels.iter().enumerate() {
        gpu.queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture: &texture,
                mip_level: level as u32,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            data,
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(lw * 4),
                rows_per_image: Some(*lh),
            },
            wgpu::Extent3d {
                width: *lw,
                height: *lh,
                depth_or_array_layers: 1,
            },
        );
    }
    texture
}

impl ImageryTexture {
    /// Uploads `imagery` (halved first while over the adapter's texture limit), or a transparent
    /// texel when there is none.
    pub fn new(gpu: &Gpu, imagery: Option<&Imagery>) -> Self {
        let max = gpu.device.limits().max_texture_dimension_2d;
        let Some(imagery) = imagery else {
            let texture = create(gpu, &[(vec![0; 4], 1, 1)]);
            return Self {
                view: texture.create_view(&Default::default()),
                placement: None,
            };
        };
        let mut levels = mip_chain(imagery);
        let skipped = levels
            .iter()
            .take_while(|(_, w, h)| *w > max || *h > max)
            .count();
        if skipped > 0 {
            log::warn!(
                "{}: {}×{} imagery is over this adapter's {max}-texel limit; drawn from its {}×{} level",
                imagery.path.display(),
                imagery.width,
                imagery.height,
                levels[skipped].1,
                levels[skipped].2
            );
            levels.drain(..skipped);
        }
        let texture = create(gpu, &levels);
        let size = imagery.max_m - imagery.min_m;
        Self {
            view: texture.create_view(&Default::default()),
            placement: Some((imagery.min_m, DVec2::ONE / size)),
        }
    }
}
