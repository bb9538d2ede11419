//! The sun's object shadow clipmap (trees and buildings casting on everything; the terrain's own
//! shadows come from the lit-height map): a light-space texel grid fixed in the world, and the
//! window of it each cascade keeps around the camera.
//!
//! **Pay once.** The sun and every caster stand still, so a texel of the grid, once drawn, holds
//! the right depth for as long as the sun does not move. Each cascade's map is a window of
//! [`SHADOW_MAP_SIDE`]² texels centred on the camera (whole texels, so edges never crawl) and
//! addressed toroidally: texel `(i, j)` of the grid lives at `(i mod N, j mod N)` of the map. When
//! the camera moves, only the texels that enter the window are drawn ([`newly_exposed`], split at
//! the map's wrap by [`wrap_pieces`]); turning the camera draws nothing. The depth axis spans the
//! whole scene, so a texel's value does not depend on where the camera was when it was drawn.
//!
//! Which casters fall in a rectangle of the grid, at which level, is
//! [`super::shadow_casters::CasterIndex`]'s job.

use glam::{DVec2, DVec3, IVec2, Mat4, Vec3, Vec4};

/// Half the side of each cascade's window, metres: near detail, then the middle distance. A point
/// uses the finest cascade that covers it.
pub const CASCADE_RADIUS_M: [f64; 2] = [80.0, 330.0];
/// Cascades (layers of the map).
pub const CASCADES: usize = CASCADE_RADIUS_M.len();
/// View distance (m) where object shadows end; they fade out over its last tenth (the terrain's
/// shadows go on to the horizon). Within the last cascade's window in every direction.
pub const OBJECT_SHADOW_FAR_M: f32 = 320.0;
/// Shadow-map texels per side of each cascade.
pub const SHADOW_MAP_SIDE: u32 = 1024;
/// Width of the receivers' shadow filter, texels (a 3×3-texel footprint): a caster level whose error
/// is within it changes a shadow by less than the filter blurs it.
pub const FILTER_TEXELS: f32 = 3.0;

/// Size of one texel of cascade `cascade`, metres.
pub fn texel_m(cascade: usize) -> f64 {
    2.0 * CASCADE_RADIUS_M[cascade] / f64::from(SHADOW_MAP_SIDE)
}

/// The sun's orthographic frame: a light-plane basis and a depth axis over the whole scene.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightFrame {
    /// Unit vector towards the sun.
    pub sun: Vec3,
    right: DVec3,
    /// Light-plane "down": grid rows grow along it, as texture rows do.
    down: DVec3,
    /// Away from the sun: depth grows along it.
    forward: DVec3,
    depth_min_m: f64,
    depth_range_m: f64,
}

impl LightFrame {
    /// The frame for a sun in direction `sun` over a scene inside the box `lo`..`hi`.
    pub fn new(sun: Vec3, lo: DVec3, hi: DVec3) -> Self {
        let forward = -sun.as_dvec3().normalize();
        let helper = if forward.y.abs() > 0.99 {
            DVec3::X
        } else {
            DVec3::Y
        };
        let right = forward.cross(helper).normalize();
        let up = right.cross(forward);
        let depths = (0..8).map(|k| {
            let corner = DVec3::new(
                if k & 1 == 0 { lo.x } else { hi.x },
                if k & 2 == 0 { lo.y } else { hi.y },
                if k & 4 == 0 { lo.z } else { hi.z },
            );
            corner.dot(forward)
        });
        let (min, max) = depths.fold((f64::MAX, f64::MIN), |(a, b), d| (a.min(d), b.max(d)));
        // A metre of slack on each side: nothing sits exactly on the clip planes.
        Self {
            sun,
            right,
            down: -up,
            forward,
            depth_min_m: min - 1.0,
            depth_range_m: (max - min + 2.0).max(1.0),
        }
    }

    /// The frame's axes: right and down in the light plane, and forward (away from the sun, the
    /// way depth grows).
    pub fn axes(&self) -> [DVec3; 3] {
        [self.right, self.down, self.forward]
    }

    /// A world point's light-plane coordinates, metres (x right, y down).
    pub fn plane_m(&self, p: DVec3) -> DVec2 {
        DVec2::new(p.dot(self.right), p.dot(self.down))
    }

    /// The grid texels of `cascade` whose squares a disc of `radius_m` about `centre` (light-plane
    /// metres) touches.
    pub fn disc_texels(&self, cascade: usize, centre: DVec2, radius_m: f64) -> TexelRect {
        let t = texel_m(cascade);
        let lo = ((centre - DVec2::splat(radius_m)) / t).floor();
        let hi = ((centre + DVec2::splat(radius_m)) / t).floor() + DVec2::ONE;
        TexelRect {
            min: texel_index(lo),
            max: texel_index(hi),
        }
    }

    /// The light-plane rectangle (metres) around the eight corners of the world box `lo`..`hi`.
    pub fn box_plane_m(&self, lo: DVec3, hi: DVec3) -> (DVec2, DVec2) {
        (0..8).fold(
            (DVec2::INFINITY, DVec2::NEG_INFINITY),
            |(min, max), corner| {
                let pick = |bit: u32, a: f64, b: f64| if corner & bit == 0 { a } else { b };
                let p = DVec3::new(
                    pick(1, lo.x, hi.x),
                    pick(2, lo.y, hi.y),
                    pick(4, lo.z, hi.z),
                );
                let q = self.plane_m(p);
                (min.min(q), max.max(q))
            },
        )
    }

    /// The grid texels of `cascade` a light-plane rectangle `lo_m`..`hi_m` (metres) can reach: the
    /// squares it touches and one more on each side, for the rasteriser's f32 projection.
    pub fn rect_texels(&self, cascade: usize, lo_m: DVec2, hi_m: DVec2) -> TexelRect {
        let t = texel_m(cascade);
        TexelRect {
            min: texel_index((lo_m / t).floor() - DVec2::ONE),
            max: texel_index((hi_m / t).floor() + DVec2::splat(2.0)),
        }
    }

    /// The window of `cascade` around a camera at `camera_m`: the N×N grid texels centred on it.
    pub fn window(&self, cascade: usize, camera_m: DVec3) -> TexelRect {
        let centre = texel_index((self.plane_m(camera_m) / texel_m(cascade)).round());
        let half = (SHADOW_MAP_SIDE / 2) as i32;
        TexelRect {
            min: centre - IVec2::splat(half),
            max: centre + IVec2::splat(half),
        }
    }

    /// Light clip space from camera-relative world (camera at `camera_m`) for `cascade`, with grid
    /// texels `origin`..`origin + N` mapped onto x, y in −1..1 (texel rows downwards, as a
    /// framebuffer's) and the scene's depth onto 0 (sunward) ..1.
    pub fn clip_from_world_rel(&self, cascade: usize, origin: IVec2, camera_m: DVec3) -> Mat4 {
        let side = f64::from(SHADOW_MAP_SIDE);
        let t = texel_m(cascade);
        let scale = 2.0 / (side * t);
        let camera = self.plane_m(camera_m) / t - origin.as_dvec2();
        let row = |axis: DVec3, s: f64, offset: f64| {
            let a = (axis * s).as_vec3();
            Vec4::new(a.x, a.y, a.z, offset as f32)
        };
        let x = row(self.right, scale, 2.0 * camera.x / side - 1.0);
        // Grid rows grow downwards; clip y grows upwards.
        let y = row(self.down, -scale, 1.0 - 2.0 * camera.y / side);
        let depth_offset = (camera_m.dot(self.forward) - self.depth_min_m) / self.depth_range_m;
        let z = row(self.forward, 1.0 / self.depth_range_m, depth_offset);
        Mat4::from_cols(x, y, z, Vec4::W).transpose()
    }
}

/// A rectangle of one cascade's texel grid, `max` exclusive.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct TexelRect {
    pub min: IVec2,
    pub max: IVec2,
}

impl TexelRect {
    pub fn is_empty(&self) -> bool {
        self.max.x <= self.min.x || self.max.y <= self.min.y
    }

    pub fn intersect(&self, other: &TexelRect) -> TexelRect {
        TexelRect {
            min: self.min.max(other.min),
            max: self.max.min(other.max),
        }
    }

    pub fn overlaps(&self, other: &TexelRect) -> bool {
        !self.intersect(other).is_empty()
    }

    pub fn texels(&self) -> u64 {
        if self.is_empty() {
            0
        } else {
            let size = (self.max - self.min).as_i64vec2();
            (size.x * size.y) as u64
        }
    }
}

/// The texels of window `new` that window `old` did not hold (all of it when there was none or
/// they do not overlap): at most two rectangles, a band of columns and a band of rows.
pub fn newly_exposed(old: Option<TexelRect>, new: TexelRect) -> Vec<TexelRect> {
    let Some(old) = old.filter(|o| o.overlaps(&new)) else {
        return vec![new];
    };
    let mut rects = Vec::new();
    // Columns of `new` outside `old`, over the full height.
    let (mut x0, mut x1) = (new.min.x, new.max.x);
    if new.min.x < old.min.x {
        rects.push(TexelRect {
            min: new.min,
            max: IVec2::new(old.min.x, new.max.y),
        });
        x0 = old.min.x;
    }
    if new.max.x > old.max.x {
        rects.push(TexelRect {
            min: IVec2::new(old.max.x, new.min.y),
            max: new.max,
        });
        x1 = old.max.x;
    }
    // Rows outside `old` within the remaining columns.
    if new.min.y < old.min.y {
        rects.push(TexelRect {
            min: IVec2::new(x0, new.min.y),
            max: IVec2::new(x1, old.min.y),
        });
    }
    if new.max.y > old.max.y {
        rects.push(TexelRect {
            min: IVec2::new(x0, old.max.y),
            max: IVec2::new(x1, new.max.y),
        });
    }
    rects.retain(|r| !r.is_empty());
    rects
}

/// `rect` split where the map wraps: pieces that each lie in one N×N block of the grid, with that
/// block's first texel (a multiple of N). A piece is drawn through its block's projection, so its
/// texels land at `texel − origin` of the map.
pub fn wrap_pieces(rect: TexelRect) -> Vec<(IVec2, TexelRect)> {
    let n = SHADOW_MAP_SIDE as i32;
    let mut pieces = Vec::new();
    let block = |v: i32| v.div_euclid(n) * n;
    let mut y = rect.min.y;
    while y < rect.max.y {
        let y_end = (block(y) + n).min(rect.max.y);
        let mut x = rect.min.x;
        while x < rect.max.x {
            let x_end = (block(x) + n).min(rect.max.x);
            pieces.push((
                IVec2::new(block(x), block(y)),
                TexelRect {
                    min: IVec2::new(x, y),
                    max: IVec2::new(x_end, y_end),
                },
            ));
            x = x_end;
        }
        y = y_end;
    }
    pieces
}

/// A texel coordinate as an index, clamped to ±2^30 so that windows and rects around it never
/// overflow (a camera 10^9 m out saturates here instead; nothing near it casts a shadow).
fn texel_index(t: DVec2) -> IVec2 {
    let limit = f64::from(1 << 30);
    t.clamp(DVec2::splat(-limit), DVec2::splat(limit))
        .as_ivec2()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame() -> LightFrame {
        let sun = Vec3::new(-0.55, 0.57, 0.6).normalize();
        LightFrame::new(
            sun,
            DVec3::new(-3000.0, 0.0, -3000.0),
            DVec3::new(3000.0, 1500.0, 3000.0),
        )
    }

    #[test]
    fn a_world_point_maps_to_the_same_map_texel_and_depth_from_any_camera() {
        let f = frame();
        let p = DVec3::new(123.4, 456.7, -89.1);
        let n = f64::from(SHADOW_MAP_SIDE);
        for cascade in 0..CASCADES {
            let texel_of = |camera: DVec3| {
                let window = f.window(cascade, camera);
                let m = f.clip_from_world_rel(cascade, window.min, camera);
                let clip = m * (p - camera).as_vec3().extend(1.0);
                let grid = DVec2::new(
                    f64::from(clip.x * 0.5 + 0.5) * n,
                    f64::from(0.5 - clip.y * 0.5) * n,
                ) + window.min.as_dvec2();
                (grid, clip.z)
            };
            let (a, za) = texel_of(DVec3::new(100.0, 400.0, -50.0));
            let (b, zb) = texel_of(DVec3::new(160.3, 420.0, -7.7));
            assert!((a - b).abs().max_element() < 1e-2, "{a} vs {b}");
            assert!((za - zb).abs() < 1e-6 && (0.0..=1.0).contains(&za));
        }
    }

    #[test]
    fn the_window_keeps_the_camera_at_its_centre_and_moves_by_whole_texels() {
        let f = frame();
        let camera = DVec3::new(10.0, 300.0, 20.0);
        for cascade in 0..CASCADES {
            let w = f.window(cascade, camera);
            let m = f.clip_from_world_rel(cascade, w.min, camera);
            let clip = m * Vec4::W;
            assert!(clip.x.abs() < 2.0 / SHADOW_MAP_SIDE as f32, "{clip}");
            assert!(clip.y.abs() < 2.0 / SHADOW_MAP_SIDE as f32, "{clip}");
            assert_eq!(w.texels(), u64::from(SHADOW_MAP_SIDE).pow(2));
        }
    }

    #[test]
    fn newly_exposed_texels_are_exactly_the_new_window_minus_the_old() {
        let n = SHADOW_MAP_SIDE as i32;
        let old = TexelRect {
            min: IVec2::new(-5, 7),
            max: IVec2::new(-5 + n, 7 + n),
        };
        for shift in [
            IVec2::new(3, 0),
            IVec2::new(-2, 9),
            IVec2::new(0, -4),
            IVec2::ZERO,
        ] {
            let new = TexelRect {
                min: old.min + shift,
                max: old.max + shift,
            };
            let rects = newly_exposed(Some(old), new);
            let total: u64 = rects.iter().map(TexelRect::texels).sum();
            assert_eq!(total, new.texels() - new.intersect(&old).texels());
            for (i, r) in rects.iter().enumerate() {
                assert!(!r.overlaps(&old) && r.intersect(&new) == *r);
                assert!(rects[i + 1..].iter().all(|s| !s.overlaps(r)));
            }
        }
        let far = TexelRect {
            min: old.min + IVec2::splat(2 * n),
            max: old.max + IVec2::splat(2 * n),
        };
        assert_eq!(newly_exposed(Some(old), far), vec![far]);
        assert_eq!(newly_exposed(None, old), vec![old]);
    }

    #[test]
    fn wrap_pieces_cover_the_rect_once_each_within_one_block() {
        let n = SHADOW_MAP_SIDE as i32;
        let rect = TexelRect {
            min: IVec2::new(-10, n - 3),
            max: IVec2::new(n - 10, 2 * n - 3),
        };
        let pieces = wrap_pieces(rect);
        assert_eq!(pieces.len(), 4);
        let total: u64 = pieces.iter().map(|(_, p)| p.texels()).sum();
        assert_eq!(total, rect.texels());
        for (origin, piece) in &pieces {
            assert_eq!(origin.x.rem_euclid(n), 0);
            let local = (piece.min - *origin, piece.max - *origin);
            assert!(local.0.min_element() >= 0 && local.1.max_element() <= n);
        }
    }
}
