//! A camera's projection of world boxes onto the screen, for the frame-depth test: the box's
//! rectangle and nearest depth where it lies wholly in front of the near plane (what the test
//! reads), and the pixels anything inside it may be drawn on where it does not (what the second
//! pass can change).

use glam::{DVec3, Mat4, Vec4};

use crate::camera::Camera;

/// Corner `i`'s sign along each box axis: bit 0 of `i` for x, bit 1 for y, bit 2 for z.
const CORNER_SIGNS: [[f32; 8]; 3] = [
    [-1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0],
    [-1.0, -1.0, 1.0, 1.0, -1.0, -1.0, 1.0, 1.0],
    [-1.0, -1.0, -1.0, -1.0, 1.0, 1.0, 1.0, 1.0],
];

/// One clip component at a box's eight corners, from its value at the centre and each half-axis's.
fn corners(centre: f32, axes: [f32; 3]) -> [f32; 8] {
    let mut out = [0.0; 8];
    for (i, v) in out.iter_mut().enumerate() {
        *v = centre
            + axes[0] * CORNER_SIGNS[0][i]
            + axes[1] * CORNER_SIGNS[1][i]
            + axes[2] * CORNER_SIGNS[2][i];
    }
    out
}

/// A camera's projection of world boxes onto the screen, made once for a whole set of tests (the
/// matrix costs more than a box).
pub struct ScreenProjection {
    clip_from_rel: Mat4,
    eye_m: DVec3,
    near_m: f32,
}

impl ScreenProjection {
    pub fn new(camera: &Camera) -> Self {
        Self {
            clip_from_rel: camera.clip_from_world_rel(),
            eye_m: camera.position_m,
            near_m: camera.near_m,
        }
    }

    /// The box's pixels on a `width` × `height` screen, or `None` where it reaches the near plane
    /// or lies off the screen.
    pub(super) fn rect(
        &self,
        box_min_m: DVec3,
        box_max_m: DVec3,
        width: u32,
        height: u32,
    ) -> Option<ScreenRect> {
        // Corner = centre ± half along each axis, so its clip position is the centre's plus or
        // minus each axis's column: three columns instead of eight products. Each clip component
        // of the eight corners in an array of its own, which the compiler turns into SIMD.
        let centre = ((box_min_m + box_max_m) * 0.5 - self.eye_m).as_vec3();
        let half = ((box_max_m - box_min_m) * 0.5).as_vec3();
        let m = self.clip_from_rel;
        let base = m * centre.extend(1.0);
        let axes: [Vec4; 3] = [m.x_axis * half.x, m.y_axis * half.y, m.z_axis * half.z];
        let component = |c: usize| corners(base[c], [axes[0][c], axes[1][c], axes[2][c]]);
        let (cx, cy, cz, w) = (component(0), component(1), component(2), component(3));
        let finite = |v: &[f32; 8]| v.iter().all(|c| c.is_finite());
        if !(finite(&w) && finite(&cx) && finite(&cy) && finite(&cz)) {
            return None; // a box out of f32's range (or NaN): never hidden
        }
        if w.iter().any(|&w| w <= self.near_m) {
            return None; // reaches the near plane: its projection is unbounded
        }
        let (mut x_lo, mut y_lo) = (f32::INFINITY, f32::INFINITY);
        let (mut x_hi, mut y_hi) = (f32::NEG_INFINITY, f32::NEG_INFINITY);
        let mut nearest = 0.0f32;
        let (half_width, half_height) = (width as f32 * 0.5, height as f32 * 0.5);
        for i in 0..8 {
            // One division a corner, three products (the comparisons' ±1 pixel and the depth
            // margin dwarf the last place this moves).
            let inv_w = 1.0 / w[i];
            let x = (cx[i] * inv_w + 1.0) * half_width;
            let y = (1.0 - cy[i] * inv_w) * half_height;
            // Plain comparisons: the lanes have no NaN (w is checked), so no NaN-aware min.
            x_lo = if x < x_lo { x } else { x_lo };
            x_hi = if x > x_hi { x } else { x_hi };
            y_lo = if y < y_lo { y } else { y_lo };
            y_hi = if y > y_hi { y } else { y_hi };
            let depth = cz[i] * inv_w;
            nearest = if depth > nearest { depth } else { nearest };
        }
        if x_hi < 0.0 || y_hi < 0.0 || x_lo >= width as f32 || y_lo >= height as f32 {
            return None; // off the image: nothing to test against (the frustum keeps these out)
        }
        Some(ScreenRect {
            x0: floor_px(x_lo, width).saturating_sub(1),
            y0: floor_px(y_lo, height).saturating_sub(1),
            x1: (ceil_px(x_hi, width) + 1).min(width - 1),
            y1: (ceil_px(y_hi, height) + 1).min(height - 1),
            nearest_depth: nearest,
        })
    }

    /// The pixels (inclusive, a pixel wider on each side) of a `width` × `height` screen where
    /// anything inside the box may be drawn, or `None` where nothing can. A box reaching the near
    /// plane or behind the eye is cut there first: the GPU clips what is drawn to the near plane,
    /// so only the part in front of it (cut at half the near distance, to be safe) can cover
    /// pixels, and the hull of its corners and of the edges' crossings bounds them.
    pub(super) fn drawn_pixels(
        &self,
        box_min_m: DVec3,
        box_max_m: DVec3,
        width: u32,
        height: u32,
    ) -> Option<[u32; 4]> {
        let m = self.clip_from_rel;
        let corner = |i: usize| {
            let pick = |bit: usize, lo: f64, hi: f64| if i & bit == 0 { lo } else { hi };
            let p = DVec3::new(
                pick(1, box_min_m.x, box_max_m.x),
                pick(2, box_min_m.y, box_max_m.y),
                pick(4, box_min_m.z, box_max_m.z),
            );
            m * (p - self.eye_m).as_vec3().extend(1.0)
        };
        let clip: [Vec4; 8] = std::array::from_fn(corner);
        if clip.iter().any(|c| !c.is_finite()) {
            return Some([0, 0, width - 1, height - 1]); // a box out of f32's range: anywhere
        }
        let cut = self.near_m * 0.5;
        let (mut x_lo, mut y_lo) = (f32::INFINITY, f32::INFINITY);
        let (mut x_hi, mut y_hi) = (f32::NEG_INFINITY, f32::NEG_INFINITY);
        let mut add = |c: Vec4| {
            let x = (c.x / c.w * 0.5 + 0.5) * width as f32;
            let y = (0.5 - c.y / c.w * 0.5) * height as f32;
            (x_lo, x_hi, y_lo, y_hi) = (x_lo.min(x), x_hi.max(x), y_lo.min(y), y_hi.max(y));
        };
        for (i, &c) in clip.iter().enumerate() {
            if c.w >= cut {
                add(c);
            }
            // Each edge once, from its corner with the bit clear, where it crosses the cut.
            for bit in [1, 2, 4] {
                let d = clip[i | bit];
                if i & bit == 0 && (c.w >= cut) != (d.w >= cut) {
                    add(c.lerp(d, (cut - c.w) / (d.w - c.w)));
                }
            }
        }
        // Nothing in front of the cut (the bounds never moved), or all of it off the screen.
        if x_hi < 0.0 || y_hi < 0.0 || x_lo >= width as f32 || y_lo >= height as f32 {
            return None;
        }
        Some([
            floor_px(x_lo, width).saturating_sub(1),
            floor_px(y_lo, height).saturating_sub(1),
            (ceil_px(x_hi, width) + 1).min(width - 1),
            (ceil_px(y_hi, height) + 1).min(height - 1),
        ])
    }
}

/// ⌊v⌋ clamped to `0..size` (`floor` is a library call on baseline x86-64; clamped first, the
/// truncation is the floor).
fn floor_px(v: f32, size: u32) -> u32 {
    v.clamp(0.0, (size - 1) as f32) as u32
}

/// ⌈v⌉ clamped to `0..size`.
fn ceil_px(v: f32, size: u32) -> u32 {
    let clamped = v.clamp(0.0, (size - 1) as f32);
    let t = clamped as u32;
    t + u32::from((t as f32) < clamped)
}

/// A box's pixels (inclusive, clamped to the image, a pixel wider on each side than its projected
/// corners) and its nearest reversed-Z depth.
pub(super) struct ScreenRect {
    pub x0: u32,
    pub y0: u32,
    pub x1: u32,
    pub y1: u32,
    pub nearest_depth: f32,
}

#[cfg(test)]
mod tests {
    use super::super::tests::camera;
    use super::*;
    use glam::Vec4Swizzles;

    #[test]
    fn a_box_projects_onto_the_rectangle_of_its_turned_corners() {
        let mut c = camera();
        c.position_m = DVec3::new(1200.0, 35.0, -800.0);
        c.yaw_rad = 0.7;
        c.pitch_rad = -0.2;
        let view = ScreenProjection::new(&c);
        let m = c.clip_from_world_rel();
        let mut rng = crate::rng::Rng::new(99);
        let mut next = || rng.range_f64(0.0, 1.0);
        let mut compared = 0;
        for i in 0..500 {
            // Boxes of 0.5–40 m from a few metres to 2 km ahead of the camera.
            let reach = if i % 2 == 0 { 30.0 } else { 2000.0 };
            let ahead = c.forward().as_dvec3() * (5.0 + next() * reach);
            let offset = DVec3::new(next(), next(), next()) * 40.0 - 20.0;
            let centre = c.position_m + ahead + offset;
            let half = DVec3::new(next(), next(), next()) * 20.0 + 0.25;
            let (lo, hi) = (centre - half, centre + half);
            let Some(rect) = view.rect(lo, hi, 64, 64) else {
                continue;
            };
            // Each corner projected on its own.
            let (mut x0, mut y0) = (f32::MAX, f32::MAX);
            let (mut x1, mut y1, mut near) = (f32::MIN, f32::MIN, 0.0f32);
            for k in 0..8 {
                let pick = |bit: usize, a: f64, b: f64| if k & bit == 0 { a } else { b };
                let corner = DVec3::new(
                    pick(1, lo.x, hi.x),
                    pick(2, lo.y, hi.y),
                    pick(4, lo.z, hi.z),
                );
                let clip = m * (corner - c.position_m).as_vec3().extend(1.0);
                let ndc = clip.xyz() / clip.w;
                let (x, y) = ((ndc.x * 0.5 + 0.5) * 64.0, (0.5 - ndc.y * 0.5) * 64.0);
                (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
                near = near.max(ndc.z);
            }
            let clamp = |v: f32| v.clamp(0.0, 63.0) as u32;
            // The rectangle is a pixel wider than the corners on each side: it must hold theirs.
            assert!(
                rect.x0 <= clamp(x0.floor()) && rect.x1 >= clamp(x1.ceil()),
                "{lo} {hi}"
            );
            assert!(
                rect.y0 <= clamp(y0.floor()) && rect.y1 >= clamp(y1.ceil()),
                "{lo} {hi}"
            );
            assert!(
                (rect.nearest_depth - near).abs() <= near * 1e-5,
                "{lo} {hi}"
            );
            compared += 1;
        }
        assert!(compared > 100, "{compared} boxes on screen");
    }

    #[test]
    fn a_boxs_drawn_pixels_hold_every_point_of_it_in_front_of_the_near_plane() {
        let mut c = camera();
        c.position_m = DVec3::new(10.0, 2.0, -5.0);
        c.yaw_rad = 0.4;
        c.pitch_rad = -0.3;
        let view = ScreenProjection::new(&c);
        let m = c.clip_from_world_rel();
        let mut rng = crate::rng::Rng::new(7);
        let mut next = || rng.range_f64(0.0, 1.0);
        let (mut cut, mut cut_smaller, mut behind) = (0, 0, 0);
        for i in 0..400 {
            // Boxes of 0.2–8 m within 6 m of the eye, many reaching behind it, and every other
            // one of 2–30 cm within 40 cm ahead of it, across the near plane (0.1 m).
            let (centre, half) = if i % 2 == 0 {
                let centre = c.position_m + (DVec3::new(next(), next(), next()) * 2.0 - 1.0) * 6.0;
                (centre, DVec3::new(next(), next(), next()) * 4.0 + 0.1)
            } else {
                let ahead = c.forward().as_dvec3() * next() * 0.4;
                let aside = (DVec3::new(next(), next(), next()) - 0.5) * 0.1;
                let half = DVec3::new(next(), next(), next()) * 0.14 + 0.01;
                (c.position_m + ahead + aside, half)
            };
            let (lo, hi) = (centre - half, centre + half);
            let pixels = view.drawn_pixels(lo, hi, 64, 64);
            let mut in_front = 0;
            for k in 0..300 {
                // Every other point on an edge of the box, where a hull that missed a corner or
                // a crossing of the near plane would show.
                let mut f = [next(), next(), next()];
                if k % 2 == 0 {
                    let axis = k / 2 % 3;
                    f[axis] = f[axis].round();
                    f[(axis + 1) % 3] = f[(axis + 1) % 3].round();
                }
                let p = lo + (hi - lo) * DVec3::from(f);
                let clip = m * (p - c.position_m).as_vec3().extend(1.0);
                if clip.w < c.near_m {
                    continue; // clipped away by the GPU
                }
                let (x, y) = (
                    (clip.x / clip.w * 0.5 + 0.5) * 64.0,
                    (0.5 - clip.y / clip.w * 0.5) * 64.0,
                );
                if !(0.0..64.0).contains(&x) || !(0.0..64.0).contains(&y) {
                    continue; // off the screen
                }
                in_front += 1;
                let [x0, y0, x1, y1] = pixels.expect("a box with a point on the screen");
                let (px, py) = (x as u32, y as u32);
                assert!(
                    (x0..=x1).contains(&px) && (y0..=y1).contains(&py),
                    "{lo} {hi}: ({px}, {py}) outside {pixels:?}"
                );
            }
            if view.rect(lo, hi, 64, 64).is_none() {
                match pixels {
                    Some([x0, y0, x1, y1]) => {
                        cut += 1;
                        cut_smaller += usize::from((x1 - x0 + 1) * (y1 - y0 + 1) < 64 * 64);
                    }
                    None if in_front == 0 => behind += 1,
                    None => {}
                }
            }
        }
        assert!(
            cut > 50 && cut_smaller > 20 && behind > 5,
            "{cut} cut at the near plane ({cut_smaller} to less than the screen), {behind} with nothing in front"
        );
    }

    #[test]
    fn pixel_floors_and_ceilings_are_clamped_to_the_screen() {
        for (v, floor, ceil) in [
            (-3.5, 0, 0),
            (0.0, 0, 0),
            (2.0, 2, 2),
            (2.25, 2, 3),
            (63.0, 63, 63),
            (63.5, 63, 63),
            (f32::INFINITY, 63, 63),
            (f32::NEG_INFINITY, 0, 0),
        ] {
            assert_eq!((floor_px(v, 64), ceil_px(v, 64)), (floor, ceil), "{v}");
        }
    }
}
