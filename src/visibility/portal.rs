//! Portal culling over the cell-and-portal graph (Luebke & Georges 1995, screen-space rectangles).
//!
//! From the camera's cell, with the whole screen as its region, the traversal goes through each portal
//! whose projected rectangle overlaps the current region, narrowing the region to the overlap, and
//! stops on empty regions and on cycles (a cell already on the current path). A portal that opens a
//! face of its cell (`Portal::entry`) is not entered from an eye inside that face's plane: a straight
//! line can enter a box only through a face it sees from outside. An object is kept when
//! its projected box overlaps any region its cell was reached with. Objects are clipped at the near
//! plane (the GPU draws nothing nearer); portals just in front of the eye, since sight passes a
//! portal nearer than the near plane too (a camera standing in a doorway). Anything that projects
//! badly (non-finite corners, a portal touching the eye) takes the whole current region, so the
//! result is conservative. A camera in no cell but inside a building turns the stage off.

use glam::{DVec3, Mat4, Vec4};

use crate::camera::Camera;
use crate::scene::cpg::{Cpg, Location, OUTDOORS};

/// Normalised-device rectangle, x and y in [-1, 1].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScreenRect {
    pub x0: f32,
    pub y0: f32,
    pub x1: f32,
    pub y1: f32,
}

impl ScreenRect {
    pub const FULL: ScreenRect = ScreenRect {
        x0: -1.0,
        y0: -1.0,
        x1: 1.0,
        y1: 1.0,
    };

    pub fn intersect(&self, o: &ScreenRect) -> Option<ScreenRect> {
        let r = ScreenRect {
            x0: self.x0.max(o.x0),
            y0: self.y0.max(o.y0),
            x1: self.x1.min(o.x1),
            y1: self.y1.min(o.y1),
        };
        (r.x0 <= r.x1 && r.y0 <= r.y1).then_some(r)
    }

    fn union(&self, o: &ScreenRect) -> ScreenRect {
        ScreenRect {
            x0: self.x0.min(o.x0),
            y0: self.y0.min(o.y0),
            x1: self.x1.max(o.x1),
            y1: self.y1.max(o.y1),
        }
    }
}

/// Where a box lands on screen.
enum Projection {
    /// Wholly behind the near plane: nothing in or through it can be seen.
    Behind,
    /// Did not project to finite coordinates: assume it covers the current region.
    Straddles,
    Rect(ScreenRect),
}

/// The twelve edges of a box, by corner index (bit 0 = x, bit 1 = y, bit 2 = z).
const BOX_EDGES: [(usize, usize); 12] = [
    (0, 1),
    (2, 3),
    (4, 5),
    (6, 7),
    (0, 2),
    (1, 3),
    (4, 6),
    (5, 7),
    (0, 4),
    (1, 5),
    (2, 6),
    (3, 7),
];

/// Portals are clipped this fraction of the near distance in front of the eye. A line of sight in the
/// view crosses a portal nearer than that only if the portal comes that close to the eye (give or
/// take the field of view's slant), and such a portal takes the whole current region.
const PORTAL_CLIP_W: f32 = 1e-3;
/// Most regions kept per cell; beyond it they merge into their bounding rectangle.
const MAX_REGIONS: usize = 16;
/// Deepest portal chain followed.
const MAX_DEPTH: usize = 32;

/// The result of one traversal.
#[derive(Clone, Debug, PartialEq)]
pub struct PortalView {
    pub camera_cell: usize,
    /// Per cell, the screen regions it is seen through (empty: not visible).
    pub regions: Vec<Vec<ScreenRect>>,
    pub portals_visited: u32,
    clip_from_world_rel: Mat4,
    eye_m: DVec3,
    near_m: f32,
    /// How far from the eye the view's slice `0 < w < PORTAL_CLIP_W · near` reaches (its corners):
    /// a portal nearer than this takes the whole current region.
    touch_reach_m: f64,
}

/// Traverses the graph for a camera; `None` when the camera is in no cell (the stage is off).
pub fn traverse(cpg: &Cpg, camera: &Camera) -> Option<PortalView> {
    let Location::Cell(start) = cpg.locate(camera.position_m) else {
        return None;
    };
    let mut view = PortalView {
        camera_cell: start,
        regions: vec![Vec::new(); cpg.cells.len()],
        portals_visited: 0,
        clip_from_world_rel: camera.clip_from_world_rel(),
        eye_m: camera.position_m,
        near_m: camera.near_m,
        touch_reach_m: {
            let t = f64::from(camera.fov_y_rad * 0.5).tan();
            let slant = t * t * (1.0 + f64::from(camera.aspect()).powi(2));
            f64::from(PORTAL_CLIP_W * camera.near_m) * (1.0 + slant).sqrt()
        },
    };
    let mut path = vec![start];
    view.add_region(start, ScreenRect::FULL);
    view.visit(cpg, start, ScreenRect::FULL, &mut path);
    Some(view)
}

impl PortalView {
    fn add_region(&mut self, cell: usize, rect: ScreenRect) {
        let list = &mut self.regions[cell];
        if list.len() < MAX_REGIONS {
            list.push(rect);
        } else if let Some(last) = list.last_mut() {
            *last = last.union(&rect);
        }
    }

    fn visit(&mut self, cpg: &Cpg, cell: usize, region: ScreenRect, path: &mut Vec<usize>) {
        if path.len() > MAX_DEPTH {
            return;
        }
        for portal in &cpg.portals {
            let other = match portal.cells {
                [a, b] if a == cell => b,
                [a, b] if b == cell => a,
                _ => continue,
            };
            if path.contains(&other) {
                continue;
            }
            if portal
                .entry
                .is_some_and(|e| e.cell == other && !e.admits(self.eye_m))
            {
                continue; // a face seen from inside its cell: sight leaves through it, never enters
            }
            self.portals_visited += 1;
            // Sight passes a portal wherever it crosses it, nearer than the near plane too: clip
            // at a sliver in front of the eye, not at the near plane (a camera standing in a
            // doorway still sees through it).
            let clip_w = PORTAL_CLIP_W * self.near_m;
            let projected = if self.touches(portal.min_m, portal.max_m) {
                region
            } else {
                match self.project(portal.min_m, portal.max_m, clip_w) {
                    Projection::Behind => continue, // nothing is seen through it
                    Projection::Straddles => region,
                    Projection::Rect(r) => r,
                }
            };
            let Some(narrowed) = region.intersect(&projected) else {
                continue;
            };
            self.add_region(other, narrowed);
            path.push(other);
            self.visit(cpg, other, narrowed, path);
            path.pop();
        }
    }

    /// Screen rectangle of the part of a box at view depth `w ≥ clip_w`: its corners there, and
    /// where its edges cross that plane (exact, so a box beside the camera is not "everywhere").
    fn project(&self, min_m: DVec3, max_m: DVec3, clip_w: f32) -> Projection {
        let corners: [Vec4; 8] = std::array::from_fn(|i| {
            let p = DVec3::new(
                if i & 1 == 0 { min_m.x } else { max_m.x },
                if i & 2 == 0 { min_m.y } else { max_m.y },
                if i & 4 == 0 { min_m.z } else { max_m.z },
            );
            self.clip_from_world_rel * (p - self.eye_m).as_vec3().extend(1.0)
        });
        let near = clip_w;
        let mut r = ScreenRect {
            x0: f32::MAX,
            y0: f32::MAX,
            x1: f32::MIN,
            y1: f32::MIN,
        };
        let mut any = false;
        let mut add = |c: Vec4| -> bool {
            let (x, y) = (c.x / c.w, c.y / c.w);
            if !(x.is_finite() && y.is_finite()) {
                return false;
            }
            r.x0 = r.x0.min(x);
            r.y0 = r.y0.min(y);
            r.x1 = r.x1.max(x);
            r.y1 = r.y1.max(y);
            any = true;
            true
        };
        for c in &corners {
            if c.w >= near && !add(*c) {
                return Projection::Straddles;
            }
        }
        for (a, b) in BOX_EDGES {
            let (ca, cb) = (corners[a], corners[b]);
            if (ca.w >= near) != (cb.w >= near) {
                let t = (near - ca.w) / (cb.w - ca.w);
                if !add(ca + (cb - ca) * t) {
                    return Projection::Straddles;
                }
            }
        }
        if any {
            Projection::Rect(r)
        } else {
            Projection::Behind
        }
    }

    /// True when the box comes within [`PortalView::touch_reach_m`] of the eye.
    fn touches(&self, min_m: DVec3, max_m: DVec3) -> bool {
        let nearest = self.eye_m.clamp(min_m, max_m);
        let far_enough = nearest.distance(self.eye_m) > self.touch_reach_m;
        !far_enough // true for NaN too
    }

    /// True when a box in `cell` may be visible.
    pub fn visible(&self, cell: usize, min_m: DVec3, max_m: DVec3) -> bool {
        let regions = &self.regions[cell.min(self.regions.len() - 1)];
        if regions.is_empty() {
            return false;
        }
        match self.project(min_m, max_m, self.near_m) {
            Projection::Behind => false,
            Projection::Straddles => true,
            Projection::Rect(r) => regions.iter().any(|g| g.intersect(&r).is_some()),
        }
    }

    /// True when the outdoors is seen through the whole screen (nothing outdoors can be culled).
    pub fn outdoors_unrestricted(&self) -> bool {
        self.camera_cell == OUTDOORS
    }

    /// Debug image: each cell's regions outlined (a colour per cell), on black.
    pub fn debug_image(&self, size: (u32, u32)) -> image::RgbImage {
        let (w, h) = (size.0.max(1), size.1.max(1));
        let mut img = image::RgbImage::new(w, h);
        for (cell, regions) in self.regions.iter().enumerate() {
            let hue = crate::rng::mix64(cell as u64 + 1);
            let colour = image::Rgb([
                (hue & 0xff) as u8 | 0x40,
                ((hue >> 8) & 0xff) as u8 | 0x40,
                ((hue >> 16) & 0xff) as u8 | 0x40,
            ]);
            for r in regions {
                let px = |x: f32| {
                    (((x * 0.5 + 0.5) * w as f32) as i64).clamp(0, i64::from(w) - 1) as u32
                };
                let py = |y: f32| {
                    (((0.5 - y * 0.5) * h as f32) as i64).clamp(0, i64::from(h) - 1) as u32
                };
                let (x0, x1, y0, y1) = (px(r.x0), px(r.x1), py(r.y1), py(r.y0));
                for x in x0..=x1 {
                    img.put_pixel(x, y0, colour);
                    img.put_pixel(x, y1, colour);
                }
                for y in y0..=y1 {
                    img.put_pixel(x0, y, colour);
                    img.put_pixel(x1, y, colour);
                }
            }
        }
        img
    }
}
