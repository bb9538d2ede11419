//! Which trees and buildings cast into a rectangle of a cascade's texel grid
//! ([`super::shadow`]), and at which level: built once per sun, asked per frame for the texels that
//! entered a window.
//!
//! Under an orthographic sun a caster darkens only the texels its bounding sphere projects onto, so
//! a caster is kept for a rectangle exactly when its light-plane disc touches it — wherever the
//! camera is, whatever it looks at — and of a clustered level only the clusters whose light-plane
//! rectangles touch it are drawn (the others have no fragment there). Its level depends on the
//! cascade alone: the coarsest whose error is within the shadow filter's footprint ([`super::shadow::FILTER_TEXELS`] texels), so a
//! texel drawn now equals one drawn from any other view. A tree whose shadow stamp's error fits a
//! cascade's footprint is drawn there as its stamp, one quad ([`crate::mesh::shadow_stamp`]). Movers cast none (they would force a
//! redraw every frame, and with it the static layer).

use std::collections::HashMap;
use std::hash::{Hash, Hasher};

use glam::{DVec2, IVec2};

use super::instances::{BatchLevel, InstanceBatch, InstanceDraw};
use super::shadow::{texel_m, LightFrame, TexelRect, CASCADES, FILTER_TEXELS};
use crate::mesh::clusters::{ClusterMask, CLUSTERS};
use crate::mesh::shadow_stamp::StampFrame;
use crate::scene::instance::{Instance, Placement};
use crate::scene::Objects;

/// The level a stamped caster's batch carries in [`CasterIndex::in_rect`]'s grouping (its batch
/// says [`BatchLevel::Impostor`]: in the shadow map, a tree's impostor is its stamp).
const STAMP_LEVEL: u32 = u32::MAX;

/// Light-plane bucket side, metres: a few trees' widths, so a thin band of new texels visits few.
const BUCKET_M: f64 = 32.0;

struct Caster {
    model: u32,
    draw: InstanceDraw,
    centre_m: DVec2,
    radius_m: f64,
    /// Mesh level per cascade.
    levels: [u32; CASCADES],
    /// Per cascade, whether the caster is drawn as its shadow stamp there (its error fits that
    /// cascade's footprint) instead of `levels`' mesh level.
    stamped: [bool; CASCADES],
    /// For each clustered level among `levels` (once per level), the light-plane rectangle of each
    /// non-empty cluster: a band of new texels draws only the clusters that reach it.
    cluster_rects: Vec<(u32, Vec<ClusterRect>)>,
}

/// A cluster's light-plane rectangle around its placed box's corners: metres from the caster's
/// `centre_m`, in f32 (a forest of 100,000 trees keeps 128 of these a tree), widened by
/// [`RECT_SLACK_M`] so that rounding to f32 cannot narrow it.
struct ClusterRect {
    cluster: u8,
    lo: [f32; 2],
    hi: [f32; 2],
}

/// Far more than f32's rounding of an offset of a few tens of metres (micrometres), far less than
/// a texel's margin ([`LightFrame::rect_texels`]).
const RECT_SLACK_M: f64 = 1e-3;

impl ClusterRect {
    fn texels(&self, frame: &LightFrame, cascade: usize, centre_m: DVec2) -> TexelRect {
        let at = |o: [f32; 2]| centre_m + DVec2::new(f64::from(o[0]), f64::from(o[1]));
        frame.rect_texels(cascade, at(self.lo), at(self.hi))
    }
}

/// The scene's static casters in the light plane of one sun.
pub struct CasterIndex {
    /// A hash of the light frame and every caster (model, place, turn, scale): equal for indexes
    /// of the same casters under the same sun, so a map drawn from one serves the other (two
    /// drivers of one renderer), and different as soon as anything that casts differs.
    id: u64,
    casters: Vec<Caster>,
    buckets: HashMap<IVec2, Vec<u32>>,
}

impl CasterIndex {
    /// Every tree and building of `objects`, placed in `frame`'s light plane.
    pub fn build(objects: &Objects, frame: &LightFrame) -> Self {
        Self::build_with(objects, frame, true)
    }

    /// [`CasterIndex::build`], with trees' stamps or (`stamps` false) their mesh levels only.
    fn build_with(objects: &Objects, frame: &LightFrame, stamps: bool) -> Self {
        let footprints =
            std::array::from_fn::<f64, CASCADES, _>(|c| texel_m(c) * f64::from(FILTER_TEXELS));
        let all = objects
            .trees
            .iter()
            .chain(objects.buildings.iter().map(|b| &b.instance));
        let stamps: Vec<Option<StampFrame>> = objects
            .models
            .iter()
            .map(|m| m.shadow_stamp().filter(|_| stamps))
            .collect();
        let casters: Vec<Caster> = all
            .map(|i| caster(objects, i, frame, (&footprints, &stamps)))
            .collect();
        let mut buckets: HashMap<IVec2, Vec<u32>> = HashMap::new();
        for (index, c) in casters.iter().enumerate() {
            let (lo, hi) = bucket_span(c.centre_m, c.radius_m);
            for y in lo.y..=hi.y {
                for x in lo.x..=hi.x {
                    buckets
                        .entry(IVec2::new(x, y))
                        .or_default()
                        .push(index as u32);
                }
            }
        }
        Self {
            id: content_id(frame, &casters),
            casters,
            buckets,
        }
    }

    pub fn id(&self) -> u64 {
        self.id
    }

    pub fn len(&self) -> usize {
        self.casters.len()
    }

    pub fn is_empty(&self) -> bool {
        self.casters.is_empty()
    }

    /// The casters whose shadows can fall on `rect` of `cascade`'s grid, batched by (model,
    /// level, cluster) in a stable order: a clustered caster only partly over `rect` draws the
    /// clusters whose light-plane rectangles touch it (the others cannot reach a texel of it), and
    /// one that none of them touch not at all. With `stamps`, a tree stamped in `cascade` comes
    /// back whole in a batch whose level is [`BatchLevel::Impostor`]: in the shadow map, that
    /// means its stamp (without, its mesh level, as while a sun slider moves).
    pub fn in_rect(
        &self,
        frame: &LightFrame,
        cascade: usize,
        rect: TexelRect,
        stamps: bool,
    ) -> Vec<InstanceBatch> {
        if rect.is_empty() {
            return Vec::new();
        }
        let t = texel_m(cascade);
        let lo_m = rect.min.as_dvec2() * t;
        let hi_m = rect.max.as_dvec2() * t;
        let (lo, _) = bucket_span(lo_m, 0.0);
        let (hi, _) = bucket_span(hi_m, 0.0);
        let mut found: Vec<u32> = Vec::new();
        for y in lo.y..=hi.y {
            for x in lo.x..=hi.x {
                if let Some(list) = self.buckets.get(&IVec2::new(x, y)) {
                    found.extend(list.iter().copied().filter(|&i| {
                        let c = &self.casters[i as usize];
                        frame
                            .disc_texels(cascade, c.centre_m, c.radius_m)
                            .overlaps(&rect)
                    }));
                }
            }
        }
        found.sort_unstable();
        found.dedup();
        type Key = (u32, u32, Option<u8>);
        let mut groups: std::collections::BTreeMap<Key, Vec<InstanceDraw>> = Default::default();
        for i in found {
            let c = &self.casters[i as usize];
            if stamps && c.stamped[cascade] {
                groups
                    .entry((c.model, STAMP_LEVEL, None))
                    .or_default()
                    .push(c.draw);
                continue;
            }
            let level = c.levels[cascade];
            let clusters = c
                .cluster_rects
                .iter()
                .find(|(l, _)| *l == level)
                .map_or(&[][..], |(_, rects)| rects.as_slice());
            let touching: ClusterMask = clusters
                .iter()
                .filter(|k| k.texels(frame, cascade, c.centre_m).overlaps(&rect))
                .fold(0, |mask, k| mask | 1 << k.cluster);
            let whole = clusters.is_empty() || touching.count_ones() as usize == clusters.len();
            let parts = (0..CLUSTERS as u8)
                .filter(|k| !whole && touching & 1 << k != 0)
                .map(Some);
            for part in std::iter::once(None).filter(|_| whole).chain(parts) {
                groups
                    .entry((c.model, level, part))
                    .or_default()
                    .push(c.draw);
            }
        }
        groups
            .into_iter()
            .map(|((model, level, cluster), instances)| InstanceBatch {
                cluster,
                model,
                level: if level == STAMP_LEVEL {
                    BatchLevel::Impostor
                } else {
                    BatchLevel::Mesh(level)
                },
                instances,
            })
            .collect()
    }
}

fn content_id(frame: &LightFrame, casters: &[Caster]) -> u64 {
    let mut hasher = std::collections::hash_map::DefaultHasher::new();
    format!("{frame:?}").hash(&mut hasher);
    for c in casters {
        (c.model, c.levels, c.stamped).hash(&mut hasher);
        c.draw
            .position_m
            .to_array()
            .map(f64::to_bits)
            .hash(&mut hasher);
        [c.draw.yaw_rad, c.draw.scale]
            .map(f32::to_bits)
            .hash(&mut hasher);
    }
    hasher.finish()
}

fn caster(
    objects: &Objects,
    instance: &Instance,
    frame: &LightFrame,
    (footprints, stamps): (&[f64; CASCADES], &[Option<StampFrame>]),
) -> Caster {
    let model = &objects.models[instance.model as usize];
    let scale = f64::from(instance.scale);
    let levels = footprints.map(|f| model.chain.choose_level((scale / f) as f32, 1.0) as u32);
    let stamp = stamps.get(instance.model as usize).copied().flatten();
    let stamped = footprints.map(|f| stamp.is_some_and(|s| f64::from(s.error()) * scale <= f));
    let placement = Placement::new(instance.position_m, instance.yaw_rad, instance.scale);
    let centre_m = frame.plane_m(instance.sphere_centre_m);
    let offset = |p: DVec2| [p.x as f32, p.y as f32];
    let mut cluster_rects: Vec<(u32, Vec<ClusterRect>)> = Vec::new();
    // Every cascade's mesh level, stamped or not: a sun still moving casts mesh levels.
    for level in levels {
        let clusters = model.drawn_clusters(level as usize);
        if clusters.is_empty() || cluster_rects.iter().any(|(l, _)| *l == level) {
            continue;
        }
        let rects = clusters
            .iter()
            .enumerate()
            .filter(|(_, k)| !k.bounds.is_empty())
            .map(|(index, k)| {
                let (lo, hi) = placement.world_box(k.bounds);
                let (lo_m, hi_m) = frame.box_plane_m(lo, hi);
                ClusterRect {
                    cluster: index as u8,
                    lo: offset(lo_m - centre_m - DVec2::splat(RECT_SLACK_M)),
                    hi: offset(hi_m - centre_m + DVec2::splat(RECT_SLACK_M)),
                }
            })
            .collect();
        cluster_rects.push((level, rects));
    }
    Caster {
        model: instance.model,
        draw: InstanceDraw {
            position_m: instance.position_m,
            yaw_rad: instance.yaw_rad,
            scale: instance.scale,
            fade: [0.0, 1.0],
        },
        centre_m,
        // A stamp shows the tree turned by up to half a step, resampled: its texels can lie that
        // much outside the turned tree's sphere.
        radius_m: f64::from(instance.sphere_radius_m)
            + stamp
                .filter(|_| stamped.contains(&true))
                .map_or(0.0, |s| f64::from(s.error()) * scale),
        levels,
        stamped,
        cluster_rects,
    }
}

/// The buckets a disc of `radius_m` about `centre_m` touches: first and last, inclusive.
fn bucket_span(centre_m: DVec2, radius_m: f64) -> (IVec2, IVec2) {
    let lo = ((centre_m - DVec2::splat(radius_m)) / BUCKET_M)
        .floor()
        .as_ivec2();
    let hi = ((centre_m + DVec2::splat(radius_m)) / BUCKET_M)
        .floor()
        .as_ivec2();
    (lo, hi)
}

#[cfg(test)]
mod tests;
