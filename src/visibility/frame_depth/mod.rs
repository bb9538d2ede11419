//! Occlusion against the frame's own depth: the second of two passes, where trees hide trees.
//!
//! The trees and terrain nodes seen last frame (drawn, and not hidden by its final depth) are
//! drawn first (with the buildings); the other nodes wait as trees do (`terrain_nodes`). Their
//! real depth, read back, becomes a farthest-depth pyramid (every alpha-tested leaf as it was
//! drawn, so nothing needs proving solid), and each other tree is tested against it with its box:
//! when
//! every pixel the box could cover already holds something nearer than the box's nearest point, no
//! part of the tree can be seen, and it is not drawn. The survivors are drawn second. The test is
//! conservative, so the image is the one drawing every tree would give; which trees go first only
//! decides how much the second pass saves. A tree is tested in parts too, its clusters
//! ([`crate::mesh::clusters`]): one seen through a gap draws only what the gap shows (`trees`).

use glam::DVec3;

use crate::camera::Camera;

mod projection;
mod terrain_nodes;
mod trees;
pub use projection::ScreenProjection;
pub use terrain_nodes::{NodeBox, SeenNodes, TerrainDeferral};
pub use trees::{
    add_whole_draws, all_deferred, seen_in, test_deferred, FrameDepthOutcome, FrameDepthStats, Seen,
};

/// Depth as the renderer drew it: reversed-Z (1 at the near plane, 0 at infinity and where
/// nothing was drawn), row 0 at the top.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthImage {
    pub width: u32,
    pub height: u32,
    pub depth: Vec<f32>,
}

/// A frame's depth already reduced `level` times: each texel the farthest depth of its
/// 2^level × 2^level block of a `screen`-sized frame (what the GPU's reduction reads back;
/// level 0 is the depth itself).
#[derive(Clone, Debug, PartialEq)]
pub struct ReducedDepth {
    pub image: DepthImage,
    pub level: u32,
    pub screen: (u32, u32),
    /// How far a stored depth may be from the one the same surface would get at another pixel or
    /// in another draw, absolute: 0 where the device stores z/w as computed, more where it
    /// rewrites it ([`IMPRECISE_DEPTH_ERROR`]).
    pub depth_error: f32,
}

/// The absolute error of a stored reversed-Z depth on wgpu's GL backend, which writes clip z as
/// `2z − w` for GL's −1..1 range: with an infinite far plane that cancels to a few units of the
/// last place of 1.0 (≈ 1.2e-7 each) whatever the distance, so far away the relative margin alone
/// no longer covers it. Eight such units, in favour of drawing.
pub const IMPRECISE_DEPTH_ERROR: f32 = 1.0e-6;

impl From<DepthImage> for ReducedDepth {
    fn from(image: DepthImage) -> Self {
        Self {
            screen: (image.width, image.height),
            image,
            level: 0,
            depth_error: 0.0,
        }
    }
}

/// One depth's box test: its pyramid and the camera's projection.
struct DepthTest {
    pyramid: FarthestDepthPyramid,
    view: ScreenProjection,
}

impl DepthTest {
    fn new(depth: ReducedDepth, camera: &Camera) -> Self {
        Self {
            pyramid: FarthestDepthPyramid::new(depth),
            view: ScreenProjection::new(camera),
        }
    }

    fn hides(&self, min_m: DVec3, max_m: DVec3) -> bool {
        self.pyramid.hides(&self.view, min_m, max_m)
    }

    /// The pixels `[x0, y0, x1, y1]` (inclusive) of the screen where anything inside the box may
    /// be drawn; `None` where it cannot show on the screen at all.
    fn pixels(&self, min_m: DVec3, max_m: DVec3) -> Option<[u32; 4]> {
        let (width, height) = self.pyramid.screen;
        self.view.drawn_pixels(min_m, max_m, width, height)
    }
}

/// Each level halves the one below; a texel holds the farthest (smallest reversed-Z) depth of the
/// pixels it covers. It starts at the level its depth was reduced to.
pub struct FarthestDepthPyramid {
    levels: Vec<DepthImage>,
    first_level: u32,
    screen: (u32, u32),
    depth_error: f32,
}

/// Relative margin in favour of drawing: the box's projected depth and the rasterised depth are
/// computed differently (CPU f32 against the GPU's interpolation).
const DEPTH_MARGIN: f32 = 1.0e-4;

/// Texels per axis the test reads at most at its level.
const TEXELS_PER_AXIS: u32 = 16;

impl FarthestDepthPyramid {
    pub fn new(depth: impl Into<ReducedDepth>) -> Self {
        let ReducedDepth {
            image,
            level: first_level,
            screen,
            depth_error,
        } = depth.into();
        let mut levels = vec![image];
        while let Some(last) = levels.last() {
            if last.width <= 1 && last.height <= 1 {
                break;
            }
            let next = halve(last);
            levels.push(next);
        }
        Self {
            levels,
            first_level,
            screen,
            depth_error,
        }
    }

    /// Whether everything drawn over the box's screen rectangle is nearer than the box: then
    /// nothing inside it can be seen. Boxes reaching behind the near plane are never hidden.
    pub fn hides(&self, view: &ScreenProjection, box_min_m: DVec3, box_max_m: DVec3) -> bool {
        let (width, height) = self.screen;
        let Some(rect) = view.rect(box_min_m, box_max_m, width, height) else {
            return false;
        };
        // The coarsest level at which the rectangle spans at most a few texels per axis (or the
        // first there is, which spans fewer).
        let mut level = self.first_level;
        while (rect.x1 >> level) - (rect.x0 >> level) + 1 > TEXELS_PER_AXIS
            || (rect.y1 >> level) - (rect.y0 >> level) + 1 > TEXELS_PER_AXIS
        {
            level += 1;
        }
        let Some(image) = self.levels.get((level - self.first_level) as usize) else {
            return false;
        };
        // Hidden when every texel is nearer than the box: the first one that is not decides.
        let box_depth = rect.nearest_depth * (1.0 + DEPTH_MARGIN) + self.depth_error;
        if box_depth.is_nan() {
            return false; // the comparisons below would call it hidden
        }
        let (x0, x1) = (rect.x0 >> level, (rect.x1 >> level).min(image.width - 1));
        for y in (rect.y0 >> level)..=(rect.y1 >> level).min(image.height - 1) {
            let row = (y * image.width) as usize;
            let texels = &image.depth[row + x0 as usize..=row + x1 as usize];
            // A row at a time with no branch per texel (SIMD): a visible box usually shows in its
            // first row, a hidden one reads every texel anyway.
            if texels
                .iter()
                .fold(false, |shows, &d| shows | (box_depth >= d))
            {
                return false;
            }
        }
        true
    }
}

/// `image` reduced `levels` times on the CPU: what the GPU's reduction computes (tests compare them).
pub fn reduce(image: DepthImage, levels: u32) -> ReducedDepth {
    let screen = (image.width, image.height);
    let mut image = image;
    for _ in 0..levels {
        image = halve(&image);
    }
    ReducedDepth {
        image,
        level: levels,
        screen,
        depth_error: 0.0,
    }
}

/// The next level: each texel the farthest of the (up to) four below it.
fn halve(image: &DepthImage) -> DepthImage {
    let (w, h) = (image.width.div_ceil(2), image.height.div_ceil(2));
    let mut depth = Vec::with_capacity((w * h) as usize);
    for y in 0..h {
        let (y0, y1) = (2 * y, (2 * y + 1).min(image.height - 1));
        for x in 0..w {
            let (x0, x1) = (2 * x, (2 * x + 1).min(image.width - 1));
            let at = |x: u32, y: u32| image.depth[(y * image.width + x) as usize];
            depth.push(at(x0, y0).min(at(x1, y0)).min(at(x0, y1)).min(at(x1, y1)));
        }
    }
    DepthImage {
        width: w,
        height: h,
        depth,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    pub(super) fn camera() -> Camera {
        // At the origin looking north (−z), 90° field of view.
        let mut c = Camera::new(DVec3::ZERO, 0.0, 0.0, (64, 64));
        c.fov_y_rad = std::f32::consts::FRAC_PI_2;
        c
    }

    /// The reversed-Z depth of a surface `distance` metres ahead, as the renderer writes it.
    pub(super) fn depth_at(camera: &Camera, distance: f32) -> f32 {
        let clip = camera.clip_from_world_rel() * glam::Vec4::new(0.0, 0.0, -distance, 1.0);
        clip.z / clip.w
    }

    pub(super) fn wall(camera: &Camera, distance: f32) -> DepthImage {
        DepthImage {
            width: 64,
            height: 64,
            depth: vec![depth_at(camera, distance); 64 * 64],
        }
    }

    pub(super) fn cube(centre_z: f64, half: f64) -> (DVec3, DVec3) {
        (
            DVec3::new(-half, -half, centre_z - half),
            DVec3::new(half, half, centre_z + half),
        )
    }

    #[test]
    fn a_box_behind_a_wall_is_hidden_and_one_in_front_is_not() {
        let c = camera();
        let pyramid = FarthestDepthPyramid::new(wall(&c, 20.0));
        let (lo, hi) = cube(-40.0, 2.0);
        assert!(pyramid.hides(&ScreenProjection::new(&c), lo, hi));
        let (lo, hi) = cube(-10.0, 2.0);
        assert!(!pyramid.hides(&ScreenProjection::new(&c), lo, hi));
        // Straddling the wall: its near face is in front.
        let (lo, hi) = cube(-20.0, 2.0);
        assert!(!pyramid.hides(&ScreenProjection::new(&c), lo, hi));
    }

    #[test]
    fn one_pixel_of_sky_behind_the_box_keeps_it() {
        let c = camera();
        let mut image = wall(&c, 20.0);
        // The box projects around the image centre; one pixel there saw nothing.
        image.depth[32 * 64 + 32] = 0.0;
        let pyramid = FarthestDepthPyramid::new(image);
        let (lo, hi) = cube(-40.0, 2.0);
        assert!(!pyramid.hides(&ScreenProjection::new(&c), lo, hi));
        // A box elsewhere is still hidden.
        let (lo, hi) = (DVec3::new(20.0, 20.0, -42.0), DVec3::new(24.0, 24.0, -38.0));
        assert!(pyramid.hides(&ScreenProjection::new(&c), lo, hi));
    }

    #[test]
    fn an_imprecise_depth_keeps_a_far_box_just_behind_a_wall() {
        let c = camera();
        // 2 km away, the box's nearest face 1 m behind the wall: about 5e-8 apart in depth.
        let (lo, hi) = cube(-2003.0, 2.0);
        let exact = FarthestDepthPyramid::new(wall(&c, 2000.0));
        assert!(exact.hides(&ScreenProjection::new(&c), lo, hi));
        let imprecise = FarthestDepthPyramid::new(ReducedDepth {
            depth_error: IMPRECISE_DEPTH_ERROR,
            ..wall(&c, 2000.0).into()
        });
        assert!(!imprecise.hides(&ScreenProjection::new(&c), lo, hi));
        // Near, the same gap is far above the error.
        let near_wall = FarthestDepthPyramid::new(ReducedDepth {
            depth_error: IMPRECISE_DEPTH_ERROR,
            ..wall(&c, 20.0).into()
        });
        let (lo, hi) = cube(-23.0, 2.0);
        assert!(near_wall.hides(&ScreenProjection::new(&c), lo, hi));
    }

    #[test]
    fn a_box_reaching_the_near_plane_is_never_hidden() {
        let c = camera();
        let pyramid = FarthestDepthPyramid::new(wall(&c, 0.5));
        let (lo, hi) = cube(0.0, 1.0);
        assert!(!pyramid.hides(&ScreenProjection::new(&c), lo, hi));
    }

    #[test]
    fn odd_sizes_keep_every_pixel_in_the_coarse_levels() {
        let image = DepthImage {
            width: 5,
            height: 3,
            depth: (0..15).map(|i| 1.0 - i as f32 / 100.0).collect(),
        };
        let pyramid = FarthestDepthPyramid::new(image);
        let top = pyramid.levels.last().unwrap();
        assert_eq!((top.width, top.height), (1, 1));
        assert!((top.depth[0] - 0.86).abs() < 1e-6, "{}", top.depth[0]);
    }

    #[test]
    fn a_pyramid_from_reduced_depth_hides_only_what_the_full_one_hides() {
        let c = camera();
        // Surfaces 10–17 m away, with single pixels of sky in the left quarter.
        let depth = (0..64 * 64)
            .map(|i| {
                let (x, y) = (i % 64, i / 64);
                let sky = x < 16 && (x * 7 + y * 13) % 23 == 0;
                if sky {
                    0.0
                } else {
                    depth_at(&c, 10.0 + ((x + y) % 8) as f32)
                }
            })
            .collect();
        let image = DepthImage {
            width: 64,
            height: 64,
            depth,
        };
        let full = FarthestDepthPyramid::new(image.clone());
        let reduced = FarthestDepthPyramid::new(ReducedDepth {
            image: halve(&halve(&image)),
            level: 2,
            screen: (64, 64),
            depth_error: 0.0,
        });
        let view = ScreenProjection::new(&c);
        let (mut hidden, mut coarse_hidden, mut coarse_kept) = (0, 0, 0);
        for step in 0..2000 {
            let x = f64::from(step % 41) - 20.0;
            let y = f64::from((step / 41) % 7) * 4.0 - 12.0;
            let half = 0.25 + f64::from(step % 5) * 2.5;
            let z = -30.0 - f64::from(step % 13) * 3.0;
            let (lo, hi) = (
                DVec3::new(x - half, y - half, z - half),
                DVec3::new(x + half, y + half, z + half),
            );
            let (f, r) = (full.hides(&view, lo, hi), reduced.hides(&view, lo, hi));
            assert!(
                !r || f,
                "the reduced pyramid hid a box the full one keeps: {lo} {hi}"
            );
            hidden += u32::from(r);
            // Where the full pyramid reads level 2 or coarser anyway, both read the same texels.
            if let Some(rect) = view.rect(lo, hi, 64, 64) {
                if (rect.x1 >> 1) - (rect.x0 >> 1) + 1 > TEXELS_PER_AXIS
                    || (rect.y1 >> 1) - (rect.y0 >> 1) + 1 > TEXELS_PER_AXIS
                {
                    assert_eq!(f, r, "{lo} {hi}");
                    coarse_hidden += u32::from(r);
                    coarse_kept += u32::from(!r);
                }
            }
        }
        assert!(
            hidden > 100 && coarse_hidden > 10 && coarse_kept > 10,
            "{hidden} hidden; coarse boxes {coarse_hidden} hidden, {coarse_kept} kept"
        );
    }
}
