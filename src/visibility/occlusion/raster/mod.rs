//! A conservative software depth rasteriser for occluders, after Intel's Masked Occlusion Culling
//! (Andersson et al. 2015): the screen is cut into 8×4-pixel blocks, and a triangle updates a block's
//! 32-bit coverage mask and two depths instead of writing every pixel.
//!
//! Depth is reversed-Z (`near / w`: 1 at the near plane, 0 at infinity, 0 = nothing drawn), which is
//! linear in screen space, so a triangle's depth is an exact plane `d = A·x + B·y + C`. Conservative in
//! both senses an occlusion test needs:
//! - **coverage**: a pixel joins a triangle's mask only when the triangle covers the *whole* pixel
//!   square (inner conservative rasterisation);
//! - **depth**: a triangle brings to a block the *farthest* depth of its plane over the rectangle of
//!   pixels it covers there (clamped to its farthest vertex), never nearer than the surface.
//!
//! Per block, `reference` is a depth every pixel's occluders reach, and `working` one that the pixels
//! in `coverage` reach: a layer being assembled from triangles. When the layer's mask becomes full it
//! is folded into the reference. A triangle much nearer than the layer starts a new one (MOC's
//! heuristic), which loses some precision, never conservativeness: every update keeps both
//! statements true. [`MaskedDepth::resolve`] turns the blocks into per-pixel depths for the
//! pyramid: `max(reference, working)` on covered pixels, `reference` elsewhere.
//!
//! Blocks are stored by tiles of 4×2 blocks (32×8 pixels, MOC's tile). Per band of eight rows, each
//! row's covered pixels are found as a span from the three edge functions, eight rows at once; then
//! each tile the band touches takes one vector step: eight blocks' masks, depths and updates (AVX2
//! where the CPU has it, chosen at run time; SSE2 otherwise), with bit-identical results either way.

#[cfg(target_arch = "x86_64")]
mod avx2;
mod kernel;

use glam::{Vec2, Vec4};
use kernel::{Kernel, TileRow, Triangle};

/// A reversed-Z depth buffer, row-major, `0.0` where nothing is drawn.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthBuffer {
    pub width: u32,
    pub height: u32,
    pub depth: Vec<f32>,
}

/// Screen-space vertex: pixel coordinates (x right, y down, pixel centres at +0.5) and depth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScreenVertex {
    pub xy: Vec2,
    pub depth: f32,
}

/// Block size in pixels: one byte of the mask per row.
pub const BLOCK_W: usize = 8;
pub const BLOCK_H: usize = 4;
/// Tile size in pixels: 4×2 blocks, one vector step.
const TILE_W: usize = 4 * BLOCK_W;
const TILE_H: usize = 2 * BLOCK_H;
/// Blocks per tile, and rows whose spans are found at once (a tile's height).
const LANES: usize = 8;
/// The depth of an empty working layer: the identity of `min`.
const EMPTY_LAYER: f32 = 1.0;
/// Stands in for "no pixel" in a row's span (far off any buffer, small enough not to overflow).
const NO_SPAN: i32 = 1 << 24;

impl DepthBuffer {
    pub fn new(width: u32, height: u32) -> Self {
        Self {
            width: width.max(1),
            height: height.max(1),
            depth: vec![0.0; width.max(1) as usize * height.max(1) as usize],
        }
    }

    pub fn at(&self, x: u32, y: u32) -> f32 {
        self.depth[y as usize * self.width as usize + x as usize]
    }

    /// Keeps, per pixel, the nearer of the two buffers (eq. 7's `min(D_static, D_dynamic)` in
    /// conventional depth is the max in reversed-Z).
    pub fn merge_nearest(&mut self, other: &DepthBuffer) {
        for (a, b) in self.depth.iter_mut().zip(&other.depth) {
            *a = a.max(*b);
        }
    }
}

/// The occluder buffer the rasteriser draws into: per 8×4 block, a reference depth, a working
/// layer's depth and its coverage mask (see the module comment), stored tile by tile: block `(c, h)`
/// of a tile (column 0–3, row 0–1) is lane `4h + c`.
#[derive(Clone, Debug)]
pub struct MaskedDepth {
    width: u32,
    height: u32,
    tiles_x: usize,
    tile_rows: usize,
    reference: Vec<f32>,
    working: Vec<f32>,
    coverage: Vec<u32>,
}

impl MaskedDepth {
    pub fn new(width: u32, height: u32) -> Self {
        let (width, height) = (width.max(1), height.max(1));
        let tiles_x = (width as usize).div_ceil(TILE_W);
        let tile_rows = (height as usize).div_ceil(TILE_H);
        let blocks = tiles_x * tile_rows * LANES;
        Self {
            width,
            height,
            tiles_x,
            tile_rows,
            reference: vec![0.0; blocks],
            working: vec![EMPTY_LAYER; blocks],
            coverage: vec![0; blocks],
        }
    }

    pub fn clear(&mut self) {
        self.reference.fill(0.0);
        self.working.fill(EMPTY_LAYER);
        self.coverage.fill(0);
    }

    /// The per-pixel depths the blocks guarantee.
    pub fn resolve(&self) -> DepthBuffer {
        let mut out = DepthBuffer::new(self.width, self.height);
        self.merge_into(&mut out);
        out
    }

    /// Keeps, per pixel of `out`, the nearer of its depth and the one the blocks guarantee
    /// ([`Self::resolve`] is this into an empty buffer). `out` must be this buffer's size.
    pub fn merge_into(&self, out: &mut DepthBuffer) {
        #[cfg(target_arch = "x86_64")]
        let avx2 = std::arch::is_x86_feature_detected!("avx2");
        #[cfg(not(target_arch = "x86_64"))]
        let avx2 = false;
        self.merge_rows(out, avx2);
    }

    /// [`Self::resolve`] by the portable code, whatever the CPU (for tests comparing the two).
    #[doc(hidden)]
    pub fn resolve_portable(&self) -> DepthBuffer {
        let mut out = DepthBuffer::new(self.width, self.height);
        self.merge_rows(&mut out, false);
        out
    }

    fn merge_rows(&self, out: &mut DepthBuffer, avx2: bool) {
        if (out.width, out.height) != (self.width, self.height) {
            debug_assert!(false, "merging buffers of different sizes");
            return;
        }
        for (y, row) in out.depth.chunks_exact_mut(self.width as usize).enumerate() {
            let tiles =
                (y / TILE_H) * self.tiles_x * LANES..(y / TILE_H + 1) * self.tiles_x * LANES;
            let blocks = kernel::BlockRow {
                reference: &self.reference[tiles.clone()],
                working: &self.working[tiles.clone()],
                coverage: &self.coverage[tiles],
                lane_row: (y % TILE_H) / BLOCK_H * 4,
                shift: (y % BLOCK_H) * BLOCK_W,
            };
            #[cfg(target_arch = "x86_64")]
            if avx2 {
                // SAFETY: callers pass `avx2` only when the CPU has it.
                unsafe { avx2::merge_row(&blocks, row) };
                continue;
            }
            #[cfg(not(target_arch = "x86_64"))]
            let _ = avx2;
            kernel::merge_row(&blocks, row);
        }
    }

    /// Rasterises a clip-space triangle (wgpu clip space, reversed-Z: `z ≤ w` in front of the near
    /// plane), clipping it against the near plane first.
    pub fn draw_clip_triangle(&mut self, clip: [Vec4; 3]) {
        // Sutherland–Hodgman against w − z ≥ 0 (in front of the near plane).
        let mut poly: [Vec4; 4] = [Vec4::ZERO; 4];
        let mut n = 0;
        for i in 0..3 {
            let (a, b) = (clip[i], clip[(i + 1) % 3]);
            let (da, db) = (a.w - a.z, b.w - b.z);
            if da >= 0.0 {
                poly[n] = a;
                n += 1;
            }
            if (da >= 0.0) != (db >= 0.0) {
                let t = da / (da - db);
                poly[n] = a + (b - a) * t;
                n += 1;
            }
        }
        if n < 3 {
            return;
        }
        let (w, h) = (self.width as f32, self.height as f32);
        let to_screen = |c: Vec4| -> Option<ScreenVertex> {
            if c.w <= 0.0 {
                return None;
            }
            let inv = 1.0 / c.w;
            Some(ScreenVertex {
                xy: Vec2::new((c.x * inv * 0.5 + 0.5) * w, (0.5 - c.y * inv * 0.5) * h),
                depth: (c.z * inv).clamp(0.0, 1.0),
            })
        };
        let mut s = [ScreenVertex {
            xy: Vec2::ZERO,
            depth: 0.0,
        }; 4];
        for i in 0..n {
            match to_screen(poly[i]) {
                Some(v) => s[i] = v,
                None => return,
            }
        }
        self.draw_screen_triangle([s[0], s[1], s[2]]);
        if n == 4 {
            self.draw_screen_triangle([s[0], s[2], s[3]]);
        }
    }

    /// Rasterises a screen-space triangle conservatively (see the module comment). Either winding.
    pub fn draw_screen_triangle(&mut self, v: [ScreenVertex; 3]) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2, checked just above.
            unsafe { self.draw_screen_triangle_avx2(v) };
            return;
        }
        self.draw_screen_triangle_portable(v);
    }

    /// The AVX2 kernels: eight rows' spans, and eight blocks' masks, depths and updates, per step.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn draw_screen_triangle_avx2(&mut self, v: [ScreenVertex; 3]) {
        self.rasterise::<avx2::Avx2>(v);
    }

    /// The portable kernels, whatever the CPU. Bit-identical to AVX2 (tests compare them): the same
    /// operations in the same order, `min`/`max` with the vector instructions' NaN rule, no FMA.
    #[doc(hidden)]
    pub fn draw_screen_triangle_portable(&mut self, v: [ScreenVertex; 3]) {
        self.rasterise::<kernel::Portable>(v);
    }

    #[inline(always)]
    fn rasterise<K: Kernel>(&mut self, v: [ScreenVertex; 3]) {
        let Some(t) = Triangle::set_up(v, self.width, self.height) else {
            return;
        };
        // Bands of one tile row, aligned to the tiles.
        for band_y in (t.y_first - t.y_first % TILE_H..=t.y_last).step_by(TILE_H) {
            let tile_row = band_y / TILE_H;
            if tile_row >= self.tile_rows {
                break;
            }
            let at = tile_row * self.tiles_x * LANES..(tile_row + 1) * self.tiles_x * LANES;
            let tiles = TileRow {
                reference: &mut self.reference[at.clone()],
                working: &mut self.working[at.clone()],
                coverage: &mut self.coverage[at],
            };
            // SAFETY: `K` is `Avx2` only inside `draw_screen_triangle_avx2`, which needs AVX2.
            unsafe { K::draw_band(&t, band_y, tiles) };
        }
    }
}
