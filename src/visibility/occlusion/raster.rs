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
//! Each row is filled as one span computed from the three edge functions (no per-pixel edge tests).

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

        let lo = p0.min(p1).min(p2);
        let hi = p0.max(p1).max(p2);
        let y_start = lo.y.floor().max(0.0) as i64;
        let y_end = (hi.y.ceil() as i64).min(i64::from(self.height));
        let width = i64::from(self.width);
        // Per edge, the bound on pixel-centre x as a linear function of the row's centre y:
        // a·xc + b·yc + c − need ≥ 0  ⇔  xc ≥ (or ≤) k0 + k1·yc.
        let mut lower: [(f32, f32); 3] = [(f32::NEG_INFINITY, 0.0); 3];
        let mut upper: [(f32, f32); 3] = [(f32::INFINITY, 0.0); 3];
        let mut flat: [(f32, f32); 3] = [(0.0, 0.0); 3]; // b·yc + (c − need) ≥ 0 when a = 0
        let (mut n_lower, mut n_upper, mut n_flat) = (0, 0, 0);
        for &(a, b, c) in &edges {
            let need = 0.5 * a.abs() + 0.5 * b.abs() + COVERAGE_EPSILON_PX * (a.abs() + b.abs());
            let rest0 = c - need;
            if a > 0.0 {
                lower[n_lower] = (-rest0 / a, -b / a);
                n_lower += 1;
            } else if a < 0.0 {
                upper[n_upper] = (-rest0 / a, -b / a);
                n_upper += 1;
            } else {
                flat[n_flat] = (rest0, b);
                n_flat += 1;
            }
        }
        for y in y_start..y_end {
            let yc = y as f32 + 0.5;
            if flat[..n_flat].iter().any(|&(r, b)| b * yc + r < 0.0) {
                continue;
            }
            let mut x_min = lo.x.floor() + 0.5;
            let mut x_max = hi.x.ceil() - 0.5;
            for &(k0, k1) in &lower[..n_lower] {
                x_min = x_min.max(k0 + k1 * yc);
            }
            for &(k0, k1) in &upper[..n_upper] {
                x_max = x_max.min(k0 + k1 * yc);
            }
            // Centres are at k + 0.5.
            let first = ((x_min - 0.5).ceil() as i64).max(0);
            let last = ((x_max - 0.5).floor() as i64).min(width - 1);
            if first > last {
                continue;
            }
            let row = &mut self.depth[(y * width) as usize..((y + 1) * width) as usize];
            let base = plane_a * (first as f32 + 0.5) + plane_b * yc + plane_c - corner_drop;
            // Compare-selects (not NaN-aware `max`) so the compiler vectorises the span.
            let span = &mut row[first as usize..=last as usize];
            let mut k = 0.0f32;
            for slot in span.iter_mut() {
                let d = base + plane_a * k;
                let farthest = if d > depth_floor { d } else { depth_floor };
                *slot = if farthest > *slot { farthest } else { *slot };
                k += 1.0;
            }
        }
    }
}
