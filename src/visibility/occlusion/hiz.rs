//! Hierarchical depth: each level keeps, per texel, the *farthest* occluder depth of the 2×2 texels
//! below (the minimum in reversed-Z), so testing a box against a few coarse texels is conservative.

use super::raster::DepthBuffer;

/// The pyramid, level 0 being the full occlusion buffer.
#[derive(Clone, Debug, Default)]
pub struct HiZ {
    pub levels: Vec<DepthBuffer>,
}

/// A rectangle of level-0 pixels, inclusive.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PixelRect {
    pub x0: u32,
    pub y0: u32,
    pub x1: u32,
    pub y1: u32,
}

impl HiZ {
    /// Builds every level from `base` down to 1×1.
    pub fn build(base: &DepthBuffer) -> Self {
        let mut levels = vec![base.clone()];
        while let Some(last) = levels.last() {
            if last.width == 1 && last.height == 1 {
                break;
            }
            let (w, h) = (last.width.div_ceil(2), last.height.div_ceil(2));
            let mut next = DepthBuffer::new(w, h);
            for y in 0..h {
                for x in 0..w {
                    let (x0, y0) = (2 * x, 2 * y);
                    let (x1, y1) = ((x0 + 1).min(last.width - 1), (y0 + 1).min(last.height - 1));
                    let farthest = last
                        .at(x0, y0)
                        .min(last.at(x1, y0))
                        .min(last.at(x0, y1))
                        .min(last.at(x1, y1));
                    next.depth[(y * w + x) as usize] = farthest;
                }
            }
            levels.push(next);
        }
        Self { levels }
    }

    /// Farthest occluder depth over `rect`, read from the level where it spans at most 2×2 texels.
    pub fn farthest_over(&self, rect: PixelRect) -> f32 {
        let Some(base) = self.levels.first() else {
            return 0.0;
        };
        let x1 = rect.x1.min(base.width - 1);
        let y1 = rect.y1.min(base.height - 1);
        let (x0, y0) = (rect.x0.min(x1), rect.y0.min(y1));
        let mut level = 0usize;
        while level + 1 < self.levels.len()
            && ((x1 >> level) - (x0 >> level) > 1 || (y1 >> level) - (y0 >> level) > 1)
        {
            level += 1;
        }
        let l = &self.levels[level];
        let mut farthest = f32::INFINITY;
        for y in (y0 >> level)..=(y1 >> level).min(l.height - 1) {
            for x in (x0 >> level)..=(x1 >> level).min(l.width - 1) {
                farthest = farthest.min(l.at(x, y));
            }
        }
        farthest
    }
}
