//! A conservative software depth rasteriser for occluders.
//!
//! Depth is reversed-Z (`near / w`: 1 at the near plane, 0 at infinity, 0 = nothing drawn), which is
//! linear in screen space, so a triangle's depth is an exact plane `d = A·x + B·y + C` over its pixels.
//! Conservative in both senses an occlusion test needs:
//! - **coverage**: a pixel is written only when the triangle covers the *whole* pixel square (inner
//!   conservative rasterisation), so a full-resolution pixel inside it is covered for sure;
//! - **depth**: the value written is the *farthest* depth of the triangle over that square (the plane at
//!   the square's farthest corner), so it is never nearer than the true surface anywhere in the pixel.
//!
//! Each row is filled as one span computed from the three edge functions (no per-pixel edge tests);
//! the spans of eight rows are found at once and filled eight pixels per step (AVX2 where the CPU
//! has it, chosen at run time; SSE2 otherwise), with bit-identical results either way.

use glam::{Vec2, Vec4};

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

/// Coverage is shrunk by this many pixels to absorb `f32` rounding of the edge functions.
const COVERAGE_EPSILON_PX: f32 = 1e-3;

impl DepthBuffer {
    pub fn new(width: u32, height: u32) -> Self {
        Self {
            width: width.max(1),
            height: height.max(1),
            depth: vec![0.0; width.max(1) as usize * height.max(1) as usize],
        }
    }

    pub fn clear(&mut self) {
        self.depth.fill(0.0);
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
        self.rasterise(v);
    }

    /// The same code compiled for AVX2: the span fill runs 8 pixels per instruction instead of 4.
    /// Results are bit-identical to the portable build (no FMA: every pixel rounds the same way).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn draw_screen_triangle_avx2(&mut self, v: [ScreenVertex; 3]) {
        self.rasterise(v);
    }

    /// The portable build, whatever the CPU (for tests comparing the two).
    #[doc(hidden)]
    pub fn draw_screen_triangle_portable(&mut self, v: [ScreenVertex; 3]) {
        self.rasterise(v);
    }

    #[inline(always)]
    fn rasterise(&mut self, v: [ScreenVertex; 3]) {
        let [p0, p1, p2] = [v[0].xy, v[1].xy, v[2].xy];
        let area = (p1 - p0).perp_dot(p2 - p0);
        if !area.is_finite() || area.abs() <= 1e-8 {
            return;
        }
        // Edge functions e(p) = a·x + b·y + c, positive inside (for either winding).
        let sign = area.signum();
        let edge = |a: Vec2, b: Vec2| {
            let ea = (a.y - b.y) * sign;
            let eb = (b.x - a.x) * sign;
            let ec = -(ea * a.x + eb * a.y);
            (ea, eb, ec)
        };
        let edges = [edge(p0, p1), edge(p1, p2), edge(p2, p0)];
        // Depth plane d = A·x + B·y + C from the three vertices.
        let (d0, d1, d2) = (v[0].depth, v[1].depth, v[2].depth);
        let inv = 1.0 / area;
        let plane_a = ((d1 - d0) * (p2.y - p0.y) - (d2 - d0) * (p1.y - p0.y)) * inv;
        let plane_b = ((d2 - d0) * (p1.x - p0.x) - (d1 - d0) * (p2.x - p0.x)) * inv;
        let plane_c = d0 - plane_a * p0.x - plane_b * p0.y;
        let depth_floor = d0.min(d1).min(d2);
        // Farthest depth in a pixel square = the plane at its centre minus half of each slope.
        let corner_drop = 0.5 * plane_a.abs() + 0.5 * plane_b.abs();
        // Skipping a triangle only loses occlusion; a non-finite plane would write NaN or ∞.
        if ![plane_a, plane_b, plane_c, depth_floor, corner_drop]
            .iter()
            .all(|v| v.is_finite())
        {
            return;
        }

        let lo = p0.min(p1).min(p2);
        let hi = p0.max(p1).max(p2);
        // Per edge, the bound on pixel-centre x as a linear function of the row's centre y:
        // a·xc + b·yc + c − need ≥ 0  ⇔  xc ≥ (or ≤) k0 + k1·yc. Edges that bound x from the
        // other side stand in as the bounding box, so every row takes three `max` and three `min`;
        // a horizontal edge (a = 0) bounds the rows instead.
        let mut lower = [(lo.x.floor() + 0.5, 0.0f32); 3];
        let mut upper = [(hi.x.ceil() - 0.5, 0.0f32); 3];
        let (mut yc_min, mut yc_max) = (lo.y.floor() + 0.5, hi.y.ceil() - 0.5);
        for (i, &(a, b, c)) in edges.iter().enumerate() {
            let need = 0.5 * a.abs() + 0.5 * b.abs() + COVERAGE_EPSILON_PX * (a.abs() + b.abs());
            let rest0 = c - need;
            if a > 0.0 {
                lower[i] = (-rest0 / a, -b / a);
            } else if a < 0.0 {
                upper[i] = (-rest0 / a, -b / a);
            } else if b > 0.0 {
                yc_min = yc_min.max(-rest0 / b);
            } else if b < 0.0 {
                yc_max = yc_max.min(-rest0 / b);
            }
        }
        // Rows whose centre lies in [yc_min, yc_max] and on the buffer (centres at k + 0.5).
        let y_first = (yc_min - 0.5).ceil().max(0.0);
        let y_last = (yc_max - 0.5).floor().min(self.height as f32 - 1.0);
        let any_rows = y_first <= y_last; // false for NaN too
        if !any_rows {
            return;
        }
        let width = self.width as usize;
        let (xc_lowest, xc_highest) = (0.5, self.width as f32 - 0.5);
        // Spans are found for LANES rows at a time (the bounds vectorise across rows), then filled.
        let (y_first, y_last) = (y_first as usize, y_last as usize);
        for band in (y_first..=y_last).step_by(LANES) {
            let yc: [f32; LANES] = std::array::from_fn(|i| (band + i) as f32 + 0.5);
            let bound = |(k0, k1): (f32, f32), yc: f32| k0 + k1 * yc;
            let first: [f32; LANES] = std::array::from_fn(|i| {
                let x_min = bound(lower[0], yc[i])
                    .max(bound(lower[1], yc[i]))
                    .max(bound(lower[2], yc[i]))
                    .max(xc_lowest);
                (x_min - 0.5).ceil()
            });
            let last: [f32; LANES] = std::array::from_fn(|i| {
                let x_max = bound(upper[0], yc[i])
                    .min(bound(upper[1], yc[i]))
                    .min(bound(upper[2], yc[i]))
                    .min(xc_highest);
                (x_max - 0.5).floor()
            });
            for i in 0..LANES.min(y_last + 1 - band) {
                let (first, last) = (first[i], last[i]);
                let any_pixels = first <= last; // false for NaN too
                if !any_pixels {
                    continue;
                }
                let base = plane_a * (first + 0.5) + plane_b * yc[i] + plane_c - corner_drop;
                let row_start = (band + i) * width;
                fill_span(
                    &mut self.depth[row_start + first as usize..=row_start + last as usize],
                    base,
                    plane_a,
                    depth_floor,
                );
            }
        }
    }
}

/// Lanes per step of the span fill: one AVX2 register of `f32`, two SSE2 ones.
const LANES: usize = 8;

/// `span[k] = max(span[k], max(base + step·k, floor))`, in fixed-width chunks the compiler turns
/// into vector code. Each pixel's depth is computed from its index (not accumulated), so rounding
/// does not drift along a long span, and a pixel gets the same value whichever chunk computes it.
/// That lets the tail be one more full chunk overlapping the last instead of a scalar loop: it is
/// read before the loop writes anything (a load overlapping a just-written chunk would stall on
/// store forwarding) and written after it, with the same values in the lanes both cover.
#[inline(always)]
fn fill_span(span: &mut [f32], base: f32, step: f32, floor: f32) {
    let lane_offsets: [f32; LANES] = std::array::from_fn(|i| i as f32);
    let chunk_update = |current: [f32; LANES], k0: f32| -> [f32; LANES] {
        std::array::from_fn(|l| kept_depth(current[l], base + step * (k0 + lane_offsets[l]), floor))
    };
    let n = span.len();
    let Some(&tail) = span.last_chunk::<LANES>() else {
        for (slot, offset) in span.iter_mut().zip(lane_offsets) {
            *slot = kept_depth(*slot, base + step * offset, floor);
        }
        return;
    };
    let tail = chunk_update(tail, (n - LANES) as f32);
    let mut start = 0;
    while let Some(chunk) = span[start..].first_chunk_mut::<LANES>() {
        *chunk = chunk_update(*chunk, start as f32);
        start += LANES;
    }
    if let Some(chunk) = span.last_chunk_mut::<LANES>() {
        *chunk = tail;
    }
}

/// The value a pixel keeps: the nearer (larger, reversed-Z) of what it has and the triangle's
/// depth clamped to the triangle's farthest vertex.
#[inline(always)]
fn kept_depth(current: f32, depth: f32, floor: f32) -> f32 {
    let clamped = if depth > floor { depth } else { floor };
    // The larger as bit patterns, which orders finite floats like their values where one of them is
    // ≥ +0 (the buffer holds ≥ 0; planes are finite, see `rasterise`): one integer `max` per lane.
    // A compare-select against `current` instead becomes a masked store (`vmaskmovps`), microcoded
    // on AMD Zen; `f32::max` costs two more instructions for NaN, which cannot occur here.
    f32::from_bits(
        (current.to_bits() as i32)
            .max(clamped.to_bits() as i32)
            .cast_unsigned(),
    )
}
