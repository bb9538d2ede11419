//! Occlusion culling by eq. 7 of the paper: a candidate is kept when its nearest depth is not behind
//! `min(D_static, D_dynamic)` over its screen footprint.
//!
//! `D_static` is the static occluders: the terrain, kept as an occlusion horizon built from per-cell
//! minimum heights ([`horizon`], [`cells`]), and the opaque triangles of buildings, rasterised, each
//! at the level the frame draws it ([`building_occluder_levels`]): a coarser level's triangles may
//! leave a gap where level 0's would hide what is behind. It is reused while the camera, the
//! terrain selection and the buildings' levels are unchanged. `D_dynamic` holds the movers'
//! triangles; it exists only when the scene has movers and is redrawn every frame. Both are drawn by
//! a conservative rasteriser ([`raster`]) and merged per pixel (the nearer wins); candidates are
//! tested against the horizon and against a farthest-depth pyramid ([`hiz`]), a few texels a box.

pub mod bounds;
pub mod cells;
pub mod hiz;
pub mod horizon;
pub mod raster;

use std::time::Instant;

use glam::{DVec3, Mat4, Vec3, Vec4};

use crate::camera::Camera;
use crate::mesh::Mesh;
use crate::scene::instance::Instance;
use crate::scene::model::ModelRole;
use crate::scene::Objects;
use crate::terrain::select::Selection;
use crate::terrain::Terrain;
use crate::visibility::frustum::{Containment, Frustum};
use crate::visibility::instance_levels::{choose_levels, LevelView};
use bounds::{HeightBounds, HeldBounds, StreamBounds};
use cells::CellPyramid;
use hiz::{HiZ, PixelRect};
use horizon::Horizon;
use raster::{DepthBuffer, MaskedDepth};

/// Default occlusion-buffer width, pixels (the height follows the viewport's aspect).
pub const DEFAULT_WIDTH: u32 = 320;
/// Building triangles smaller than this (m²) are not worth rasterising as occluders (walls, roofs
/// and floors are far bigger; trim and furniture are not).
pub const MIN_OCCLUDER_AREA_M2: f32 = 1.0;
/// A candidate counts as behind only when nearer by less than this relative margin (depth ties).
const DEPTH_TIE: f32 = 1e-5;

/// Per-frame counters and times of the occlusion stage.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct OcclusionStats {
    /// Building the occluders: horizon and rasterisation together.
    pub raster_ms: f64,
    /// Of which the terrain horizon.
    pub horizon_ms: f64,
    pub test_ms: f64,
    pub occluder_triangles: u32,
    /// `D_static` was reused from the previous frame.
    pub static_reused: bool,
    pub dynamic_drawn: bool,
    pub terrain_occluders_used: bool,
    pub terrain_culled: u32,
    pub instances_culled: u32,
}

/// The state kept across frames.
pub struct OcclusionCuller {
    pub width: u32,
    cells: CellPyramid,
    /// Static building occluder triangles of every building at every level, world metres, grouped
    /// by [`OccluderCell`].
    building_triangles: Vec<[DVec3; 3]>,
    building_cells: Vec<OccluderCell>,
    /// Per mover model: its opaque triangles in model space (empty for non-movers).
    mover_triangles: Vec<Vec<[Vec3; 3]>>,
    static_depth: DepthBuffer,
    dynamic_depth: Option<MaskedDepth>,
    hiz: HiZ,
    /// Terrain occlusion, when the camera is above the drawn surface over real data.
    horizon: Option<Horizon>,
    static_key: Option<StaticKey>,
    clip_from_world_rel: Mat4,
    eye_m: DVec3,
}

#[derive(Clone, Debug, PartialEq)]
struct StaticKey {
    camera: Camera,
    width: u32,
    nodes: Vec<crate::terrain::pyramid::NodeId>,
    building_levels: Vec<Option<u32>>,
}

/// Per building, the level whose triangles occlude this frame: the level the instance stage draws
/// it at when it draws it whole at one level. `None` while it fades between two levels or into an
/// impostor: its pixels are then dithered between them, and neither level's triangles alone are
/// what the frame shows.
pub fn building_occluder_levels(objects: &Objects, view: &LevelView) -> Vec<Option<u32>> {
    objects
        .buildings
        .iter()
        .map(|b| {
            let model = &objects.models[b.instance.model as usize];
            let choice = choose_levels(model, &b.instance, view);
            choice
                .whole_mesh_level(model.chain.levels.len())
                .map(|l| l as u32)
        })
        .collect()
}

impl OcclusionCuller {
    /// Prepares the occluders of a world: the terrain's cell pyramid, the buildings' opaque triangles
    /// at each of their levels and the movers' models.
    pub fn new(terrain: &Terrain, objects: &Objects, width: u32) -> Self {
        let (mut building_triangles, mut building_cells) = (Vec::new(), Vec::new());
        for (building, b) in objects.buildings.iter().enumerate() {
            let model = &objects.models[b.instance.model as usize];
            for (level, l) in model.chain.levels.iter().enumerate() {
                let tris: Vec<_> = opaque_triangles(&l.mesh, MIN_OCCLUDER_AREA_M2)
                    .iter()
                    .map(|tri| tri.map(|p| b.instance.to_world(p)))
                    .collect();
                let of = OccluderOf {
                    building: building as u32,
                    level: level as u32,
                };
                OccluderCell::group(tris, of, &mut building_triangles, &mut building_cells);
            }
        }
        let mover_triangles = objects
            .models
            .iter()
            .map(|m| {
                if m.role == ModelRole::Mover {
                    opaque_triangles(&m.chain.levels[0].mesh, 0.0)
                } else {
                    Vec::new()
                }
            })
            .collect();
        Self {
            width: width.max(8),
            // A streamed terrain's horizon reads its set's node bounds instead.
            cells: if terrain.stream.is_some() {
                CellPyramid::default()
            } else {
                CellPyramid::build(&terrain.heightmap)
            },
            building_triangles,
            building_cells,
            mover_triangles,
            static_depth: DepthBuffer::new(1, 1),
            dynamic_depth: None,
            hiz: HiZ::default(),
            horizon: None,
            static_key: None,
            clip_from_world_rel: Mat4::IDENTITY,
            eye_m: DVec3::ZERO,
        }
    }

    /// The next [`OcclusionCuller::prepare`] redraws `D_static` whatever the camera.
    pub fn forget_static_occluders(&mut self) {
        self.static_key = None;
    }

    /// Size of the occlusion buffer for a viewport.
    pub fn buffer_size(&self, viewport_px: (u32, u32)) -> (u32, u32) {
        let aspect = viewport_px.1.max(1) as f32 / viewport_px.0.max(1) as f32;
        (
            self.width,
            ((self.width as f32 * aspect).round() as u32).max(1),
        )
    }

    /// Draws this frame's occluders and builds the pyramid. `building_levels` are
    /// [`building_occluder_levels`] for this frame, `movers` this frame's mover poses.
    pub fn prepare(
        &mut self,
        terrain: &Terrain,
        selection: &Selection,
        camera: &Camera,
        building_levels: Vec<Option<u32>>,
        movers: &[Instance],
    ) -> OcclusionStats {
        let start = Instant::now();
        let mut stats = OcclusionStats::default();
        let (w, h) = self.buffer_size(camera.viewport_px);
        self.clip_from_world_rel = camera.clip_from_world_rel();
        self.eye_m = camera.position_m;
        let key = StaticKey {
            camera: *camera,
            width: self.width,
            nodes: selection.nodes.iter().map(|n| n.id).collect(),
            building_levels,
        };
        if self.static_key.as_ref() == Some(&key) {
            stats.static_reused = true;
        } else {
            let horizon_start = Instant::now();
            self.horizon = self.terrain_horizon(terrain, selection, camera);
            stats.terrain_occluders_used = self.horizon.is_some();
            stats.horizon_ms = horizon_start.elapsed().as_secs_f64() * 1e3;
            stats.occluder_triangles += self.draw_buildings(w, h, &key.building_levels);
            self.static_key = Some(key);
        }
        if stats.static_reused && movers.is_empty() {
            // Nothing changed since the last frame: the pyramid stands.
            stats.raster_ms = start.elapsed().as_secs_f64() * 1e3;
            return stats;
        }
        let mut combined = self.static_depth.clone();
        if !movers.is_empty() {
            let mut dynamic = MaskedDepth::new(w, h);
            // In view only, nearest first, as the buildings.
            let eye = self.eye_m;
            let frustum = Frustum::from_clip_from_world_rel(self.clip_from_world_rel, eye);
            let mut nearest_first: Vec<&Instance> = movers
                .iter()
                .filter(|m| {
                    let (lo, hi) = m.box_m();
                    frustum.classify_aabb(lo, hi) != Containment::Outside
                })
                .collect();
            nearest_first.sort_unstable_by(|a, b| {
                let distance = |m: &Instance| (m.sphere_centre_m - eye).length_squared();
                distance(a).total_cmp(&distance(b))
            });
            for m in nearest_first {
                let Some(tris) = self.mover_triangles.get(m.model as usize) else {
                    continue;
                };
                for tri in tris {
                    let clip = tri.map(|p| self.to_clip(m.to_world(p)));
                    dynamic.draw_clip_triangle(clip);
                }
                stats.occluder_triangles += tris.len() as u32;
            }
            dynamic.merge_into(&mut combined);
            self.dynamic_depth = Some(dynamic);
            stats.dynamic_drawn = true;
        }
        self.hiz = HiZ::build(&combined);
        stats.raster_ms = start.elapsed().as_secs_f64() * 1e3;
        stats
    }

    /// Rasterises the building occluders into `D_static`, nearest cells first (the blocks' layer
    /// heuristic keeps more of what comes first), split over both cores when there are many (each
    /// half into its own buffer, merged per pixel after).
    /// Returns how many triangles it drew (those of groups in view). `levels`: each building's
    /// occluding level, if any.
    fn draw_buildings(&mut self, w: u32, h: u32, levels: &[Option<u32>]) -> u32 {
        let (m, eye) = (self.clip_from_world_rel, self.eye_m);
        // Groups wholly outside the view draw nothing: skip them before any triangle set-up.
        let frustum = Frustum::from_clip_from_world_rel(m, eye);
        let mut cells: Vec<&OccluderCell> = self
            .building_cells
            .iter()
            .filter(|c| levels.get(c.of.building as usize) == Some(&Some(c.of.level)))
            .filter(|c| frustum.classify_aabb(c.min_m, c.max_m) != Containment::Outside)
            .collect();
        cells.sort_unstable_by(|a, b| {
            let (da, db) = (
                (a.centre_m - eye).length_squared(),
                (b.centre_m - eye).length_squared(),
            );
            da.total_cmp(&db)
        });
        let tris = &self.building_triangles;
        let draw = |cells: &[&OccluderCell]| {
            let mut buffer = MaskedDepth::new(w, h);
            for tri in cells.iter().flat_map(|c| &tris[c.triangles.clone()]) {
                buffer.draw_clip_triangle(tri.map(|p| m * (p - eye).as_vec3().extend(1.0)));
            }
            buffer
        };
        let drawn: usize = cells.iter().map(|c| c.triangles.len()).sum();
        if drawn < 2000 {
            self.static_depth = draw(&cells).resolve();
            return drawn as u32;
        }
        // Alternate cells between the halves, so both start near the eye and share the work.
        let half = |parity: usize| -> Vec<&OccluderCell> {
            cells.iter().skip(parity).step_by(2).copied().collect()
        };
        let (even, odd) = (half(0), half(1));
        let (first, second) = rayon::join(|| draw(&even), || draw(&odd));
        self.static_depth = first.resolve();
        second.merge_into(&mut self.static_depth);
        drawn as u32
    }

    /// Debug images of the occluders for the last prepared view, grey = nearer (log scale), black =
    /// nothing: `static` (buildings), `dynamic` (movers, if any), `horizon` (where the terrain horizon
    /// hides the ray) and `combined` (what candidates are tested against).
    pub fn debug_images(&self, camera: &Camera) -> Vec<(&'static str, image::GrayImage)> {
        let (w, h) = (self.static_depth.width, self.static_depth.height);
        let mut horizon = DepthBuffer::new(w, h);
        if let Some(hz) = &self.horizon {
            let inverse = self.clip_from_world_rel.inverse();
            for y in 0..h {
                for x in 0..w {
                    let ndc = glam::Vec2::new(
                        (x as f32 + 0.5) / w as f32 * 2.0 - 1.0,
                        1.0 - (y as f32 + 0.5) / h as f32 * 2.0,
                    );
                    let p = inverse * Vec4::new(ndc.x, ndc.y, 1.0, 1.0);
                    let dir = (p.truncate() / p.w).normalize_or_zero();
                    if let Some(r) = hz.hidden_beyond_m(dir) {
                        let flat = dir.x.hypot(dir.z).max(1e-6);
                        let along = r as f32 / flat;
                        horizon.depth[(y * w + x) as usize] = (camera.near_m / along).min(1.0);
                    }
                }
            }
        }
        let mut out = vec![("static", to_gray(&self.static_depth))];
        if let Some(d) = &self.dynamic_depth {
            out.push(("dynamic", to_gray(&d.resolve())));
        }
        out.push(("horizon", to_gray(&horizon)));
        if let Some(c) = self.hiz.levels.first() {
            let mut combined = c.clone();
            combined.merge_nearest(&horizon);
            out.push(("combined", to_gray(&combined)));
        }
        out
    }

    fn to_clip(&self, p: DVec3) -> Vec4 {
        self.clip_from_world_rel * (p - self.eye_m).as_vec3().extend(1.0)
    }

    /// The terrain's horizon for this camera, when occluders are allowed (no nulls inside the data)
    /// and the camera is above the drawn surface. A streamed terrain's comes from its set's node
    /// bounds, measured on the full-resolution surface it draws (never from the coarser samples
    /// held here, which could hide what that surface shows).
    fn terrain_horizon(
        &self,
        terrain: &Terrain,
        selection: &Selection,
        camera: &Camera,
    ) -> Option<Horizon> {
        match &terrain.stream {
            Some(s) if s.set.index.data_nulls == Some(0) => {
                let bounds = StreamBounds::new(s);
                horizon_over(&bounds, &s.set.pyramid, selection, camera)
            }
            Some(_) => None,
            None if self.cells.usable => {
                let bounds = HeldBounds {
                    cells: &self.cells,
                    heightmap: &terrain.heightmap,
                };
                horizon_over(&bounds, &terrain.pyramid, selection, camera)
            }
            None => None,
        }
    }

    /// Eq. 7: true when the box is wholly behind the nearer of the two depth buffers over its
    /// footprint. Boxes reaching the near plane or behind the camera are never occluded.
    pub fn is_occluded(&self, min_m: DVec3, max_m: DVec3) -> bool {
        if self.horizon.as_ref().is_some_and(|h| h.hides(min_m, max_m)) {
            return true;
        }
        if self.building_triangles.is_empty() && self.dynamic_depth.is_none() {
            return false; // nothing rasterised
        }
        let Some(base) = self.hiz.levels.first() else {
            return false;
        };
        let (w, h) = (base.width as f32, base.height as f32);
        let (mut lo_x, mut lo_y, mut hi_x, mut hi_y) = (f32::MAX, f32::MAX, f32::MIN, f32::MIN);
        let mut nearest = 0.0f32;
        for i in 0..8 {
            let p = DVec3::new(
                if i & 1 == 0 { min_m.x } else { max_m.x },
                if i & 2 == 0 { min_m.y } else { max_m.y },
                if i & 4 == 0 { min_m.z } else { max_m.z },
            );
            let c = self.to_clip(p);
            if c.w <= 0.0 || c.z >= c.w {
                return false;
            }
            let inv = 1.0 / c.w;
            let (x, y) = ((c.x * inv * 0.5 + 0.5) * w, (0.5 - c.y * inv * 0.5) * h);
            lo_x = lo_x.min(x);
            hi_x = hi_x.max(x);
            lo_y = lo_y.min(y);
            hi_y = hi_y.max(y);
            nearest = nearest.max(c.z * inv);
        }
        if !(lo_x.is_finite() && hi_x.is_finite() && lo_y.is_finite() && hi_y.is_finite()) {
            return false;
        }
        if hi_x < 0.0 || hi_y < 0.0 || lo_x >= w || lo_y >= h {
            return false; // off-screen: the frustum test's business, not ours
        }
        let rect = PixelRect {
            x0: lo_x.floor().max(0.0) as u32,
            y0: lo_y.floor().max(0.0) as u32,
            x1: (hi_x.floor().max(0.0) as u32).min(base.width - 1),
            y1: (hi_y.floor().max(0.0) as u32).min(base.height - 1),
        };
        // Partly off-screen boxes are judged on their on-screen part only; the rest is not drawn.
        let farthest = self.hiz.farthest_over(rect);
        nearest * (1.0 + DEPTH_TIE) < farthest
    }
}

/// Which building and level occluder triangles are of.
#[derive(Clone, Copy, Debug, PartialEq)]
struct OccluderOf {
    building: u32,
    level: u32,
}

/// A group of a building level's occluder triangles, for drawing them roughly front to back: the
/// building's footprint is cut into `OCCLUDER_GRID`² cells by triangle centroid.
#[derive(Clone, Debug)]
struct OccluderCell {
    of: OccluderOf,
    /// The mean of the triangles' centroids.
    centre_m: DVec3,
    /// The box of the triangles' vertices.
    min_m: DVec3,
    max_m: DVec3,
    triangles: std::ops::Range<usize>,
}

const OCCLUDER_GRID: usize = 4;

impl OccluderCell {
    /// Appends `tris` to `all`, grouped by cell, and the cells to `cells`.
    fn group(
        tris: Vec<[DVec3; 3]>,
        of: OccluderOf,
        all: &mut Vec<[DVec3; 3]>,
        cells: &mut Vec<OccluderCell>,
    ) {
        let centroid = |t: &[DVec3; 3]| (t[0] + t[1] + t[2]) / 3.0;
        let (lo, hi) = tris.iter().fold((DVec3::MAX, DVec3::MIN), |(lo, hi), t| {
            (lo.min(centroid(t)), hi.max(centroid(t)))
        });
        let size = (hi - lo).max(DVec3::splat(1e-9));
        let cell_of = |t: &[DVec3; 3]| {
            let f = (centroid(t) - lo) / size * OCCLUDER_GRID as f64;
            let index = |v: f64| (v.max(0.0) as usize).min(OCCLUDER_GRID - 1);
            index(f.z) * OCCLUDER_GRID + index(f.x)
        };
        let mut by_cell = vec![Vec::new(); OCCLUDER_GRID * OCCLUDER_GRID];
        for t in tris {
            by_cell[cell_of(&t)].push(t);
        }
        for group in by_cell.into_iter().filter(|g| !g.is_empty()) {
            let centre_m = group.iter().map(centroid).sum::<DVec3>() / group.len() as f64;
            let (min_m, max_m) = group
                .iter()
                .flatten()
                .fold((DVec3::MAX, DVec3::MIN), |(lo, hi), &p| {
                    (lo.min(p), hi.max(p))
                });
            let start = all.len();
            all.extend(group);
            cells.push(OccluderCell {
                of,
                centre_m,
                min_m,
                max_m,
                triangles: start..all.len(),
            });
        }
    }
}

/// Reversed-Z depth as grey: log scale from 1e-6 (black) to 1 (white); nothing drawn is black.
fn to_gray(d: &DepthBuffer) -> image::GrayImage {
    image::GrayImage::from_fn(d.width, d.height, |x, y| {
        let v = d.at(x, y);
        let g = if v > 0.0 {
            (1.0 - v.max(1e-6).ln() / 1e-6f32.ln()).clamp(0.0, 1.0) * 235.0 + 20.0
        } else {
            0.0
        };
        image::Luma([g as u8])
    })
}

/// Opaque triangles of a mesh with at least `min_area_m2` of area, model space.
fn opaque_triangles(mesh: &Mesh, min_area_m2: f32) -> Vec<[Vec3; 3]> {
    mesh.indices
        .chunks_exact(3)
        .filter_map(|t| {
            let v = [t[0], t[1], t[2]].map(|i| mesh.vertices[i as usize]);
            if v.iter().any(|v| (v.material >> 16) & 3 != 0) {
                return None; // alpha-tested or transparent: not a solid occluder
            }
            let p = v.map(|v| Vec3::from_array(v.position));
            let area = 0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length();
            (area >= min_area_m2).then_some(p)
        })
        .collect()
}

/// The horizon over `bounds` when the camera is above the surface `selection` draws of `pyramid`.
fn horizon_over(
    bounds: &impl HeightBounds,
    pyramid: &crate::terrain::pyramid::Pyramid,
    selection: &Selection,
    camera: &Camera,
) -> Option<Horizon> {
    camera_above_terrain(bounds, pyramid, selection, camera).then(|| {
        Horizon::build(
            camera.position_m,
            bounds,
            pyramid,
            selection,
            horizon::view_azimuths(camera),
        )
    })
}

/// True when the camera is over the data rectangle and above the drawn surface there: above every
/// sample the drawn triangle under it can interpolate (the node's stride, widened where a
/// neighbour is coarser, around the camera's grid point).
fn camera_above_terrain(
    bounds: &impl HeightBounds,
    pyramid: &crate::terrain::pyramid::Pyramid,
    selection: &Selection,
    camera: &Camera,
) -> bool {
    let grid = bounds.grid();
    let local = camera.position_m - grid.origin_m;
    let (gx, gz) = (local.x / grid.spacing_m.x, local.z / grid.spacing_m.y);
    let (w, h) = grid.data_size;
    if !(gx >= 0.0 && gz >= 0.0 && gx <= f64::from(w - 1) && gz <= f64::from(h - 1)) {
        return false;
    }
    let under = selection.nodes.iter().find(|n| {
        let (x0, z0) = pyramid.origin_sample(n.id);
        let size = f64::from(pyramid.node_size(n.id.depth));
        gx >= f64::from(x0)
            && gx <= f64::from(x0) + size
            && gz >= f64::from(z0)
            && gz <= f64::from(z0) + size
    });
    let Some(under) = under else {
        // The node under the camera was frustum-culled, so the camera lies outside its box;
        // above the leaf it covers, it is above that box too (and above anything drawn there).
        let leaf = pyramid.leaf_depth();
        let size = f64::from(pyramid.node_size(leaf));
        let id = crate::terrain::pyramid::NodeId {
            depth: leaf,
            x: (gx / size) as u32,
            z: (gz / size) as u32,
        };
        let b = pyramid.bounds(id);
        return !b.is_empty() && local.y > f64::from(b.max_m);
    };
    let reach = under.sample_reach(pyramid);
    let clamp = |v: f64, hi: u32| (v.max(0.0) as u32).min(hi - 1);
    let x0 = clamp(gx - f64::from(reach), w);
    let x1 = clamp(gx + f64::from(reach) + 1.0, w);
    let z0 = clamp(gz - f64::from(reach), h);
    let z1 = clamp(gz + f64::from(reach) + 1.0, h);
    bounds
        .max_over(x0, z0, x1, z1)
        .is_some_and(|top| local.y > f64::from(top))
}
