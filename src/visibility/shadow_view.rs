//! The object shadows' view of a frame: the sun's light frame, its caster index (built once per
//! sun and scene, [`super::shadow_casters`]) and each cascade's window around the camera.

use std::sync::Arc;

use glam::{DVec3, Vec3};

use super::shadow::{LightFrame, TexelRect, CASCADES};
use super::shadow_casters::CasterIndex;
use crate::scene::Objects;
use crate::terrain::heightmap::Heightmap;

/// What the renderer needs for this frame's object shadows: the sun's frame, the casters, and
/// each cascade's window around the camera.
#[derive(Clone)]
pub struct ShadowView {
    pub frame: LightFrame,
    pub casters: Arc<CasterIndex>,
    pub windows: [TexelRect; CASCADES],
}

impl std::fmt::Debug for ShadowView {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ShadowView")
            .field("frame", &self.frame)
            .field("casters", &self.casters.len())
            .field("windows", &self.windows)
            .finish()
    }
}

/// The index of the last sun and scene, kept while neither changes.
#[derive(Default)]
pub struct ShadowCache {
    built: Option<(CacheKey, LightFrame, Arc<CasterIndex>)>,
}

/// The sun, and which trees and buildings (by address and count: a scene's objects do not change
/// in place).
#[derive(Clone, Copy, PartialEq)]
struct CacheKey {
    sun: [u32; 3],
    trees: (usize, usize),
    buildings: (usize, usize),
}

impl ShadowCache {
    /// This frame's shadow view; builds the index when the sun or the scene changed.
    pub fn view(
        &mut self,
        heightmap: &Heightmap,
        objects: &Objects,
        sun: Vec3,
        camera_m: DVec3,
    ) -> ShadowView {
        let key = CacheKey {
            sun: sun.to_array().map(f32::to_bits),
            trees: (objects.trees.as_ptr() as usize, objects.trees.len()),
            buildings: (objects.buildings.as_ptr() as usize, objects.buildings.len()),
        };
        let (frame, casters) = match &self.built {
            Some((k, frame, index)) if *k == key => (*frame, index.clone()),
            _ => {
                let (lo, hi) = scene_box(heightmap, objects);
                let frame = LightFrame::new(sun, lo, hi);
                let index = Arc::new(CasterIndex::build(objects, &frame));
                self.built = Some((key, frame, index.clone()));
                (frame, index)
            }
        };
        ShadowView {
            frame,
            casters,
            windows: std::array::from_fn(|c| frame.window(c, camera_m)),
        }
    }
}

/// A box around the terrain and every caster: the receivers and casters the depth axis must hold.
fn scene_box(heightmap: &Heightmap, objects: &Objects) -> (DVec3, DVec3) {
    let (w, h) = heightmap.data_size();
    let (low, high) = heightmap.height_range_m();
    let a = heightmap.world_position(0.0, 0.0, f64::from(low));
    let b = heightmap.world_position(
        f64::from(w.saturating_sub(1)),
        f64::from(h.saturating_sub(1)),
        f64::from(high),
    );
    let (mut lo, mut hi) = (a.min(b), a.max(b));
    let instances = objects
        .trees
        .iter()
        .chain(objects.buildings.iter().map(|b| &b.instance));
    for i in instances {
        lo = lo.min(i.box_min_m);
        hi = hi.max(i.box_max_m);
    }
    (lo, hi)
}
