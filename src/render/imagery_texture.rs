//! The draped imagery as a mip-mapped sRGB texture array. Mips are averaged in linear light on the
//! CPU (a 2×2 box per level; odd sides take the last row or column once more), so distant ground
//! keeps its mean colour instead of darkening as an sRGB average would.
//!
//! An image over the adapter's texture side is split into square tiles, one array layer each,
//! every tile carrying a border of its neighbours' texels so bilinear filtering never sees a seam;
//! tile origins and borders are multiples of 8, so mip levels 0–3 equal the untiled image's
//! exactly (coarser levels, seen only far away, may differ at tile edges).

use glam::DVec2;

use super::gpu::Gpu;
use super::texture_array::{array_view, srgb_array, write_level};
use crate::terrain::imagery::Imagery;

/// The texture and what the terrain shader needs to place it.
pub struct ImageryTexture {
    pub view: wgpu::TextureView,
    /// Local metres of the image's north-west corner and the reciprocal of its size; `None`: no
    /// imagery (a 1×1 transparent texture is bound).
    pub placement: Option<(DVec2, DVec2)>,
    pub tiling: Tiling,
}

/// How the image lies in the array: texel (x, y) of the image is in tile (x / content, y /
/// content), at `border + x mod content` within it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tiling {
    /// The image's size in texels.
    pub image: (u32, u32),
    /// Each layer's size; the whole image when untiled.
    pub tile: (u32, u32),
    /// Image texels per tile step (tile minus two borders).
    pub content: (u32, u32),
    pub border: u32,
    pub tiles: (u32, u32),
}

/// Caps the tile side below the adapter's limit (tests, and adapters whose limit is optimistic).
pub const TILE_ENV: &str = "HERITAGE_LOD_IMAGERY_TILE";

impl Tiling {
    /// One layer when the image fits `max_side`, else square tiles of `max_side` with borders.
    pub fn for_image(width: u32, height: u32, max_side: u32) -> Self {
        if width <= max_side && height <= max_side {
            return Self {
                image: (width, height),
                tile: (width, height),
                content: (width, height),
                border: 0,
                tiles: (1, 1),
            };
        }
        // Multiples of 8 keep tile origins on the first three mip levels' texel grid.
        let side = (max_side / 8 * 8).max(32);
        let border = (side / 4).min(16) / 8 * 8;
        let content = side - 2 * border;
        Self {
            image: (width, height),
            tile: (side, side),
            content: (content, content),
            border,
            tiles: (width.div_ceil(content), height.div_ceil(content)),
        }
    }

    /// The RGBA texels of tile (tx, ty), edges clamped to the image.
    fn tile_texels(&self, rgba: &[u8], tx: u32, ty: u32) -> Vec<u8> {
        let (w, h) = self.image;
        let (tw, th) = self.tile;
        let x0 = i64::from(tx * self.content.0) - i64::from(self.border);
        let y0 = i64::from(ty * self.content.1) - i64::from(self.border);
        let mut out = Vec::with_capacity((tw * th * 4) as usize);
        for y in 0..i64::from(th) {
            let sy = (y0 + y).clamp(0, i64::from(h) - 1) as usize;
            for x in 0..i64::from(tw) {
                let sx = (x0 + x).clamp(0, i64::from(w) - 1) as usize;
                out.extend_from_slice(&rgba[(sy * w as usize + sx) * 4..][..4]);
            }
        }
        out
    }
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
                crate::srgb::from_linear(sum[0] / 4.0),
                crate::srgb::from_linear(sum[1] / 4.0),
                crate::srgb::from_linear(sum[2] / 4.0),
                (sum[3] / 4.0 * 255.0 + 0.5) as u8,
            ]);
        }
    }
    (out, nw, nh)
}

/// Every mip level of one layer, full size first.
fn mip_chain(rgba: Vec<u8>, width: u32, height: u32) -> Vec<(Vec<u8>, u32, u32)> {
    let lut = crate::srgb::to_linear_table();
    let mut levels = vec![(rgba, width, height)];
    while let Some((data, w, h)) = levels.last() {
        if *w == 1 && *h == 1 {
            break;
        }
        let next = half_level(data, *w, *h, &lut);
        levels.push(next);
    }
    levels
}

/// A texture array of `layers`, each a mip chain of the same sizes.
fn create(gpu: &Gpu, layers: &[Vec<(Vec<u8>, u32, u32)>]) -> wgpu::Texture {
    let (_, w, h) = layers[0][0];
    let texture = srgb_array(
        gpu,
        "TerrainPass::imagery",
        (w, h),
        layers.len() as u32,
        layers[0].len() as u32,
    );
    for (layer, levels) in layers.iter().enumerate() {
        for (level, (data, lw, lh)) in levels.iter().enumerate() {
            write_level(
                gpu,
                &texture,
                (layer as u32, level as u32),
                data,
                (*lw, *lh),
            );
        }
    }
    texture
}

impl ImageryTexture {
    /// Uploads `imagery`, tiled where it is over the adapter's texture side (or `TILE_ENV`'s), or a
    /// transparent texel when there is none.
    pub fn new(gpu: &Gpu, imagery: Option<&Imagery>) -> Self {
        let limits = gpu.device.limits();
        let cap = std::env::var(TILE_ENV)
            .ok()
            .and_then(|v| v.parse::<u32>().ok());
        let max = cap.map_or(limits.max_texture_dimension_2d, |c| {
            c.min(limits.max_texture_dimension_2d)
        });
        let Some(imagery) = imagery else {
            let texture = create(gpu, &[vec![(vec![0; 4], 1, 1)]]);
            return Self {
                view: array_view(&texture),
                placement: None,
                tiling: Tiling::for_image(1, 1, 1),
            };
        };
        let tiling = Tiling::for_image(imagery.width, imagery.height, max);
        let count = tiling.tiles.0 * tiling.tiles.1;
        if count > limits.max_texture_array_layers {
            log::warn!(
                "{}: {}×{} imagery needs {count} tiles of {}², over this adapter's {} layers; it is not drawn",
                imagery.path.display(),
                imagery.width,
                imagery.height,
                tiling.tile.0,
                limits.max_texture_array_layers
            );
            return Self::new(gpu, None);
        }
        if count > 1 {
            eprintln!(
                "imagery {}: {}×{} texels, over the {max}-texel texture side: {count} tiles of {}² with {}-texel borders",
                imagery.path.display(),
                imagery.width,
                imagery.height,
                tiling.tile.0,
                tiling.border
            );
        }
        let layers: Vec<_> = (0..tiling.tiles.1)
            .flat_map(|ty| (0..tiling.tiles.0).map(move |tx| (tx, ty)))
            .map(|(tx, ty)| {
                let texels = if count == 1 {
                    imagery.rgba.clone()
                } else {
                    tiling.tile_texels(&imagery.rgba, tx, ty)
                };
                mip_chain(texels, tiling.tile.0, tiling.tile.1)
            })
            .collect();
        let texture = create(gpu, &layers);
        let size = imagery.max_m - imagery.min_m;
        Self {
            view: array_view(&texture),
            placement: Some((imagery.min_m, DVec2::ONE / size)),
            tiling,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tiles_cover_the_image_with_borders_on_the_mip_grid() {
        let t = Tiling::for_image(100, 40, 128);
        assert_eq!((t.tiles, t.border), ((1, 1), 0));
        let t = Tiling::for_image(1000, 300, 128);
        assert_eq!(t.tile, (128, 128));
        assert_eq!(t.border, 16);
        assert_eq!(t.content, (96, 96));
        assert_eq!(t.tiles, (11, 4));
        assert_eq!(t.content.0 % 8 + t.border % 8, 0);
        // A tile's texels are the image's, shifted by its origin, clamped at the edges.
        let (w, h) = (40u32, 40u32);
        let rgba: Vec<u8> = (0..w * h)
            .flat_map(|i| [(i % w) as u8, (i / w) as u8, 0, 255])
            .collect();
        let t = Tiling::for_image(w, h, 32);
        assert_eq!(
            (t.tile, t.border, t.content, t.tiles),
            ((32, 32), 8, (16, 16), (3, 3))
        );
        let tile = t.tile_texels(&rgba, 1, 2);
        let at = |x: usize, y: usize| [tile[(y * 32 + x) * 4], tile[(y * 32 + x) * 4 + 1]];
        assert_eq!(
            at(8, 8),
            [16, 32],
            "the tile's content starts at image (16, 32)"
        );
        assert_eq!(at(0, 0), [8, 24], "its border holds the neighbours' texels");
        assert_eq!(at(31, 31), [39, 39], "clamped past the image's edge");
    }
}
