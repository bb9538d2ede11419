//! Texture arrays for models: every layer resized to one size, with a mip chain built on the CPU.
//! Mips of alpha-tested layers keep their coverage (Castaño's alpha-test scaling), so leaf cards do not
//! thin out with distance.

use image::imageops::{resize, FilterType};
use image::RgbaImage;

use super::gpu::Gpu;

/// Largest layer side; bigger textures are scaled down.
pub const MAX_LAYER_SIDE: u32 = 512;
/// The alpha-test threshold the mesh shader uses.
const ALPHA_CUTOFF: u8 = 128;

/// The image and its mips down to 1×1, alpha-coverage preserved.
pub fn mip_chain(image: &RgbaImage) -> Vec<RgbaImage> {
    let mut base = image.clone();
    bleed_colour_into_transparency(&mut base);
    let coverage = coverage(&base, 1.0);
    let masked = coverage > 0.0 && coverage < 1.0;
    let mut chain = vec![base];
    loop {
        let last = chain.last().map_or((1, 1), |m| m.dimensions());
        if last == (1, 1) {
            break;
        }
        let (w, h) = ((last.0 / 2).max(1), (last.1 / 2).max(1));
        let mut mip = resize(&chain[0], w, h, FilterType::Triangle);
        if masked {
            keep_coverage(&mut mip, coverage);
        }
        chain.push(mip);
    }
    chain
}

/// Mips of an atlas (billboard clouds' slots, [`crate::mesh::billboard_cloud`]) by 2 × 2 averages,
/// each from the level above: a mip texel only ever averages texels of the same power-of-two
/// aligned block, so no slot's texels reach another's (a resize from the base, as [`mip_chain`]
/// does, reaches across a slot's 2-texel border from the second mip on). Colour is averaged
/// weighted by alpha; alpha coverage is preserved as in [`mip_chain`].
pub fn atlas_mip_chain(image: &RgbaImage) -> Vec<RgbaImage> {
    let mut base = image.clone();
    bleed_colour_into_transparency(&mut base);
    let coverage = coverage(&base, 1.0);
    let masked = coverage > 0.0 && coverage < 1.0;
    let mut unscaled = base.clone();
    let mut chain = vec![base];
    while unscaled.dimensions() != (1, 1) {
        unscaled = half_by_box(&unscaled);
        let mut mip = unscaled.clone();
        if masked {
            keep_coverage(&mut mip, coverage);
        }
        chain.push(mip);
    }
    chain
}

/// Scales `mip`'s alpha so that the share of its texels passing the alpha test is `coverage`.
fn keep_coverage(mip: &mut RgbaImage, coverage: f32) {
    let scale = coverage_scale(mip, coverage);
    for p in mip.pixels_mut() {
        p[3] = (f32::from(p[3]) * scale).round().min(255.0) as u8;
    }
}

/// Half the size (at least 1), each texel the alpha-weighted mean of its 2 × 2 block.
fn half_by_box(image: &RgbaImage) -> RgbaImage {
    let (w, h) = ((image.width() / 2).max(1), (image.height() / 2).max(1));
    RgbaImage::from_fn(w, h, |x, y| {
        let (mut rgb, mut weight, mut alpha, mut n) = ([0f32; 3], 0f32, 0f32, 0f32);
        let mut plain = [0f32; 3];
        for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
            let (sx, sy) = (
                (2 * x + dx).min(image.width() - 1),
                (2 * y + dy).min(image.height() - 1),
            );
            let p = image.get_pixel(sx, sy);
            let a = f32::from(p[3]);
            for c in 0..3 {
                rgb[c] += f32::from(p[c]) * a;
                plain[c] += f32::from(p[c]);
            }
            weight += a;
            alpha += a;
            n += 1.0;
        }
        let colour = |c: usize| {
            if weight > 0.0 {
                rgb[c] / weight
            } else {
                plain[c] / n
            }
        };
        image::Rgba([
            colour(0).round() as u8,
            colour(1).round() as u8,
            colour(2).round() as u8,
            (alpha / n).round() as u8,
        ])
    })
}

/// Fraction of pixels passing the alpha test after scaling alpha by `scale`.
fn coverage(image: &RgbaImage, scale: f32) -> f32 {
    let n = image
        .pixels()
        .filter(|p| f32::from(p[3]) * scale >= f32::from(ALPHA_CUTOFF))
        .count();
    n as f32 / (image.width() * image.height()).max(1) as f32
}

/// Alpha scale that makes `image` cover `target`, by bisection.
fn coverage_scale(image: &RgbaImage, target: f32) -> f32 {
    let (mut lo, mut hi) = (0.0f32, 8.0f32);
    for _ in 0..16 {
        let mid = 0.5 * (lo + hi);
        if coverage(image, mid) < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Transparent pixels take the mean colour of the opaque ones, so filtering does not pull dark
/// (usually black) borders into the visible edge.
fn bleed_colour_into_transparency(image: &mut RgbaImage) {
    let (mut sum, mut n) = ([0u64; 3], 0u64);
    for p in image.pixels().filter(|p| p[3] >= ALPHA_CUTOFF) {
        for c in 0..3 {
            sum[c] += u64::from(p[c]);
        }
        n += 1;
    }
    if n == 0 {
        return;
    }
    let mean = sum.map(|s| (s / n) as u8);
    for p in image.pixels_mut().filter(|p| p[3] < ALPHA_CUTOFF / 2) {
        p[0] = mean[0];
        p[1] = mean[1];
        p[2] = mean[2];
    }
}

/// The layers to allocate for a 2D array of `layers` square layers: at least `layers`, and a
/// count GL's backend takes for an array. wgpu's GL backend picks a texture's GL target from its
/// layer count when it is created: 1 layer makes it `TEXTURE_2D`, a multiple of 6 on a square
/// texture a cube map, and neither can then be bound as `texture_2d_array`. The extra layer is
/// never written or read.
pub fn array_layer_count(layers: u32) -> u32 {
    if layers <= 1 {
        2
    } else if layers.is_multiple_of(6) {
        layers + 1
    } else {
        layers
    }
}

/// An empty `Rgba8UnormSrgb` 2D array of `layers` layers of `width × height` with `levels` mips,
/// allocated with the layer count GL takes for an array ([`array_layer_count`]).
pub fn srgb_array(
    gpu: &Gpu,
    label: &str,
    size: (u32, u32),
    layers: u32,
    levels: u32,
) -> wgpu::Texture {
    gpu.device.create_texture(&wgpu::TextureDescriptor {
        label: Some(label),
        size: wgpu::Extent3d {
            width: size.0,
            height: size.1,
            depth_or_array_layers: array_layer_count(layers),
        },
        mip_level_count: levels,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: wgpu::TextureFormat::Rgba8UnormSrgb,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    })
}

/// Writes one mip `level` of one `layer`: `rgba` is `width × height` tightly packed texels.
pub fn write_level(
    gpu: &Gpu,
    texture: &wgpu::Texture,
    (layer, level): (u32, u32),
    rgba: &[u8],
    (width, height): (u32, u32),
) {
    gpu.queue.write_texture(
        wgpu::TexelCopyTextureInfo {
            texture,
            mip_level: level,
            origin: wgpu::Origin3d {
                x: 0,
                y: 0,
                z: layer,
            },
            aspect: wgpu::TextureAspect::All,
        },
        rgba,
        wgpu::TexelCopyBufferLayout {
            offset: 0,
            bytes_per_row: Some(width * 4),
            rows_per_image: Some(height),
        },
        wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        },
    );
}

/// A view of the whole texture as a 2D array.
pub fn array_view(texture: &wgpu::Texture) -> wgpu::TextureView {
    texture.create_view(&wgpu::TextureViewDescriptor {
        dimension: Some(wgpu::TextureViewDimension::D2Array),
        ..Default::default()
    })
}

/// A fragment-stage binding of a filterable 2D array texture.
pub fn array_entry(binding: u32) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::FRAGMENT,
        ty: wgpu::BindingType::Texture {
            sample_type: wgpu::TextureSampleType::Float { filterable: true },
            view_dimension: wgpu::TextureViewDimension::D2Array,
            multisampled: false,
        },
        count: None,
    }
}

/// Uploads mip chains as one `Rgba8UnormSrgb` 2D array (layers resized to the largest side, capped at
/// [`MAX_LAYER_SIDE`]). No layers: one white layer, so untextured models bind the same way.
pub fn upload_array(gpu: &Gpu, label: &str, chains: &[Vec<RgbaImage>]) -> wgpu::TextureView {
    let white = [mip_chain(&RgbaImage::from_pixel(
        4,
        4,
        image::Rgba([255; 4]),
    ))];
    let chains = if chains.is_empty() {
        &white[..]
    } else {
        chains
    };
    let side = chains
        .iter()
        .filter_map(|c| c.first())
        .map(|i| i.width().max(i.height()))
        .max()
        .unwrap_or(4)
        .clamp(1, MAX_LAYER_SIDE)
        .next_power_of_two()
        .min(MAX_LAYER_SIDE);
    let levels = side.ilog2() + 1;
    let texture = srgb_array(gpu, label, (side, side), chains.len() as u32, levels);
    for (layer, chain) in chains.iter().enumerate() {
        // Re-derive the chain at the array's size when the source differs.
        let resized;
        let chain = match chain.first() {
            Some(first) if first.dimensions() != (side, side) => {
                resized = mip_chain(&resize(first, side, side, FilterType::Triangle));
                &resized
            }
            _ => chain,
        };
        for (level, mip) in chain.iter().enumerate().take(levels as usize) {
            write_level(
                gpu,
                &texture,
                (layer as u32, level as u32),
                mip.as_raw(),
                mip.dimensions(),
            );
        }
    }
    array_view(&texture)
}

/// Views of each of the first `layers` layers of `texture` (for drawing into one) and of them all
/// as an array (for reading them).
pub fn layer_views(
    texture: &wgpu::Texture,
    label: &str,
    layers: u32,
) -> (Vec<wgpu::TextureView>, wgpu::TextureView) {
    let single = (0..layers)
        .map(|layer| {
            texture.create_view(&wgpu::TextureViewDescriptor {
                label: Some(label),
                dimension: Some(wgpu::TextureViewDimension::D2),
                base_array_layer: layer,
                array_layer_count: Some(1),
                ..Default::default()
            })
        })
        .collect();
    let array = texture.create_view(&wgpu::TextureViewDescriptor {
        label: Some(label),
        dimension: Some(wgpu::TextureViewDimension::D2Array),
        ..Default::default()
    });
    (single, array)
}

#[cfg(test)]
mod tests {
    use super::array_layer_count;

    #[test]
    fn array_layer_counts_are_never_a_single_layer_or_a_cube_multiple() {
        assert_eq!(array_layer_count(0), 2);
        assert_eq!(array_layer_count(1), 2);
        assert_eq!(array_layer_count(2), 2);
        assert_eq!(array_layer_count(6), 7);
        assert_eq!(array_layer_count(12), 13);
        for n in 0..100 {
            let c = array_layer_count(n);
            assert!(c >= n.max(2) && !c.is_multiple_of(6), "{n} → {c}");
        }
    }
}
