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
/// `centre_m`, in f32 (a forest of 100,000 trees keeps 64 of these a tree), widened by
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
mod tests {
    use super::*;
    use crate::mesh::lod::LodChain;
    use crate::scene::instance::InstanceGrid;
    use crate::scene::model::{Model, ModelRole};
    use glam::{DVec3, Vec3};

    /// A forest of trees drawn whole (their clusters taken away).
    fn forest() -> (Objects, LightFrame) {
        let (mut objects, frame) = forest_of(2000);
        for clusters in &mut objects.models[0].level_clusters {
            clusters.clear();
        }
        (objects, frame)
    }

    fn forest_of(triangles: u32) -> (Objects, LightFrame) {
        let mesh = crate::mesh::tree_gen::generate_tree(&crate::mesh::tree_gen::TreeParams {
            target_triangles: triangles,
            ..Default::default()
        });
        let model = Model::new("tree", ModelRole::Tree, LodChain::single(mesh));
        let mut objects = Objects::default();
        for k in 0..400 {
            let p = DVec3::new(f64::from(k % 20) * 15.0, 0.0, f64::from(k / 20) * 15.0);
            objects.trees.push(Instance::new(0, &model, p, 0.0, 1.0));
        }
        objects.models.push(model);
        objects.tree_grid = InstanceGrid::build(&objects.trees, crate::scene::TREE_GRID_CELL_M);
        let sun = Vec3::new(-0.55, 0.57, 0.6).normalize();
        let frame = LightFrame::new(
            sun,
            DVec3::new(-100.0, -10.0, -100.0),
            DVec3::new(400.0, 100.0, 400.0),
        );
        (objects, frame)
    }

    #[test]
    fn a_rect_gets_exactly_the_casters_whose_discs_touch_it() {
        let (objects, frame) = forest();
        // Mesh casters: a stamped one's disc is widened by its stamp's error.
        let index = CasterIndex::build_with(&objects, &frame, false);
        assert_eq!(index.len(), 400);
        for cascade in 0..CASCADES {
            let centre = frame.plane_m(DVec3::new(150.0, 0.0, 150.0)) / texel_m(cascade);
            let c = centre.as_ivec2();
            let rect = TexelRect {
                min: c,
                max: c + IVec2::new(7, 300),
            };
            let got: Vec<DVec3> = index
                .in_rect(&frame, cascade, rect, true)
                .iter()
                .flat_map(|b| b.instances.iter().map(|d| d.position_m))
                .collect();
            let expected: Vec<DVec3> = objects
                .trees
                .iter()
                .filter(|t| {
                    let centre = frame.plane_m(t.sphere_centre_m);
                    frame
                        .disc_texels(cascade, centre, f64::from(t.sphere_radius_m))
                        .overlaps(&rect)
                })
                .map(|t| t.position_m)
                .collect();
            assert!(!expected.is_empty() && expected.len() < 400);
            let mut got_sorted = got.clone();
            got_sorted.sort_by(|a, b| a.to_array().partial_cmp(&b.to_array()).unwrap());
            let mut expected_sorted = expected.clone();
            expected_sorted.sort_by(|a, b| a.to_array().partial_cmp(&b.to_array()).unwrap());
            assert_eq!(got_sorted, expected_sorted, "each caster once, none missed");
        }
    }

    /// Whether any of the triangles `indices` of `mesh`, placed as `instance`, covers a texel of
    /// `rect` in `cascade` (their light-plane bounds, a texel wider at the top).
    fn reaches_rect(
        frame: &LightFrame,
        cascade: usize,
        rect: TexelRect,
        instance: &Instance,
        mesh: &crate::mesh::Mesh,
        indices: &[u32],
    ) -> bool {
        let t = texel_m(cascade);
        let turn = glam::Quat::from_rotation_y(instance.yaw_rad);
        let place = |i: u32| {
            let v = Vec3::from_array(mesh.vertices[i as usize].position);
            frame.plane_m(instance.position_m + (turn * (v * instance.scale)).as_dvec3())
        };
        indices.chunks(3).any(|tri| {
            let p: Vec<DVec2> = tri.iter().map(|&i| place(i)).collect();
            let lo = p[0].min(p[1]).min(p[2]) / t;
            let hi = p[0].max(p[1]).max(p[2]) / t;
            let texels = TexelRect {
                min: lo.floor().as_ivec2(),
                max: hi.floor().as_ivec2() + IVec2::ONE,
            };
            texels.overlaps(&rect)
        })
    }

    #[test]
    fn a_band_over_a_corner_of_a_large_building_draws_that_corner_only() {
        // A 60 m "building" of a tree's triangles (any mesh of enough triangles will do).
        let mesh = crate::mesh::tree_gen::generate_tree(&crate::mesh::tree_gen::TreeParams {
            target_triangles: 6000,
            ..Default::default()
        });
        let model = Model::new("hall", ModelRole::Building, LodChain::single(mesh.clone()));
        let level = &model.chain.levels[0].mesh;
        assert_eq!(
            level.indices, mesh.indices,
            "the colour pass keeps the level's own order"
        );
        let sorted = model.caster_clusters[0].clone().unwrap();
        assert!(
            model.level_clusters[0].is_empty(),
            "not in parts outside the shadow map"
        );
        assert_eq!(
            model.drawn_clusters(0).len(),
            crate::mesh::clusters::CLUSTERS
        );
        let mut objects = Objects::default();
        let instance = Instance::new(0, &model, DVec3::new(150.0, 0.0, 150.0), 0.3, 4.0);
        objects.buildings.push(crate::scene::Building {
            instance,
            portals: None,
            cell: None,
        });
        objects.models.push(model);
        let sun = Vec3::new(-0.55, 0.57, 0.6).normalize();
        let frame = LightFrame::new(
            sun,
            DVec3::new(-100.0, -10.0, -100.0),
            DVec3::new(400.0, 100.0, 400.0),
        );
        let index = CasterIndex::build_with(&objects, &frame, true);
        let building = &objects.buildings[0].instance;
        for cascade in 0..CASCADES {
            let t = texel_m(cascade);
            let centre = (frame.plane_m(building.sphere_centre_m) / t).as_ivec2();
            let edge = (f64::from(building.sphere_radius_m) * 0.5 / t) as i32;
            // A band 4 texels wide through the building's right half.
            let rect = TexelRect {
                min: centre + IVec2::new(edge, -4 * edge),
                max: centre + IVec2::new(edge + 4, 4 * edge),
            };
            let batches = index.in_rect(&frame, cascade, rect, true);
            let clusters: Vec<u8> = batches.iter().filter_map(|b| b.cluster).collect();
            assert!(
                batches.iter().all(|b| b.cluster.is_some()) && !clusters.is_empty(),
                "cascade {cascade}: drawn in parts, {batches:?}"
            );
            let drawn: u64 = batches
                .iter()
                .map(|b| {
                    crate::visibility::triangles::draw_triangles(
                        &objects, b.model, b.level, b.cluster,
                    )
                })
                .sum();
            let level = batches[0].level;
            let whole = crate::visibility::triangles::draw_triangles(&objects, 0, level, None);
            assert!(
                drawn < whole / 2,
                "cascade {cascade}: {drawn} of {whole} triangles"
            );
            // Every cluster with a triangle over the band is drawn.
            for (k, c) in sorted.clusters.iter().enumerate() {
                let range = c.first_index as usize..(c.first_index + c.index_count) as usize;
                let indices = &sorted.indices[range];
                assert!(
                    !reaches_rect(&frame, cascade, rect, building, &mesh, indices)
                        || clusters.contains(&(k as u8)),
                    "cascade {cascade}: cluster {k} reaches the band, left out"
                );
            }
        }
    }

    #[test]
    fn a_thin_rect_draws_every_cluster_whose_triangles_reach_it_and_leaves_others_out() {
        let (objects, frame) = forest_of(6000);
        let model = &objects.models[0];
        let clusters = &model.level_clusters[0];
        assert_eq!(clusters.len(), crate::mesh::clusters::CLUSTERS, "clustered");
        // Mesh levels, as a tree too large for its stamp casts.
        let index = CasterIndex::build_with(&objects, &frame, false);
        let mesh = &model.chain.levels[0].mesh;
        for cascade in 0..CASCADES {
            let t = texel_m(cascade);
            let centre = (frame.plane_m(DVec3::new(150.0, 0.0, 150.0)) / t).as_ivec2();
            let rect = TexelRect {
                min: centre,
                max: centre + IVec2::new(4, 400),
            };
            let batches = index.in_rect(&frame, cascade, rect, true);
            let key = |p: DVec3| p.to_array().map(f64::to_bits);
            let drawn = |tree: &Instance, k: usize| {
                batches.iter().any(|b| {
                    (b.cluster.is_none() || b.cluster == Some(k as u8))
                        && b.instances
                            .iter()
                            .any(|d| key(d.position_m) == key(tree.position_m))
                })
            };
            // Only trees whose disc touches the rect count: the others were never candidates.
            let (mut reaching, mut left_out) = (0, 0);
            for tree in objects.trees.iter().filter(|tree| {
                let centre = frame.plane_m(tree.sphere_centre_m);
                frame
                    .disc_texels(cascade, centre, f64::from(tree.sphere_radius_m))
                    .overlaps(&rect)
            }) {
                for (k, cluster) in clusters.iter().enumerate() {
                    let first = cluster.first_index as usize;
                    let indices = &mesh.indices[first..first + cluster.index_count as usize];
                    let reaches = reaches_rect(&frame, cascade, rect, tree, mesh, indices);
                    match (reaches, drawn(tree, k)) {
                        (true, false) => {
                            panic!("cascade {cascade}: cluster {k} reaches the rect, left out")
                        }
                        (true, true) => reaching += 1,
                        (false, false) if cluster.index_count > 0 => left_out += 1,
                        _ => {}
                    }
                }
            }
            assert!(
                reaching > 0,
                "cascade {cascade}: the rect crosses some trees"
            );
            assert!(
                left_out > 0,
                "cascade {cascade}: clusters of trees over the rect that cannot reach it are not drawn"
            );
            assert!(
                batches.iter().any(|b| b.cluster.is_some()),
                "cascade {cascade}: some tree is drawn in parts"
            );
        }
    }

    #[test]
    fn a_tree_within_its_stamps_error_casts_its_stamp_and_a_larger_one_its_mesh() {
        let (mut objects, frame) = forest_of(6000);
        let stamp = objects.models[0].shadow_stamp().unwrap();
        // Scaled so that the stamp's error passes the near cascade's footprint, not the far's.
        let near = texel_m(0) * f64::from(FILTER_TEXELS);
        let far = texel_m(1) * f64::from(FILTER_TEXELS);
        let big = (1.5 * near / f64::from(stamp.error())) as f32;
        assert!(
            f64::from(stamp.error() * big) < far,
            "the test needs a scale between"
        );
        let at = objects.trees[0].position_m;
        objects.trees[0] = Instance::new(0, &objects.models[0], at, 0.0, big);
        let index = CasterIndex::build(&objects, &frame);
        let stamped = &index.casters[1];
        let widened = f64::from(objects.trees[1].sphere_radius_m) + f64::from(stamp.error());
        assert!(
            (stamped.radius_m - widened).abs() < 1e-9,
            "a stamp's disc takes its error in"
        );
        for cascade in 0..CASCADES {
            let all = TexelRect {
                min: IVec2::splat(-100_000),
                max: IVec2::splat(100_000),
            };
            let batches = index.in_rect(&frame, cascade, all, true);
            let stamped: usize = batches
                .iter()
                .filter(|b| b.level == BatchLevel::Impostor)
                .map(|b| b.instances.len())
                .sum();
            assert!(
                batches
                    .iter()
                    .filter(|b| b.level == BatchLevel::Impostor)
                    .all(|b| b.cluster.is_none()),
                "a stamp is one quad"
            );
            let expected = if cascade == 0 { 399 } else { 400 };
            assert_eq!(stamped, expected, "cascade {cascade}");
            // While the sun moves, every tree casts its mesh level.
            let meshes = index.in_rect(&frame, cascade, all, false);
            assert!(meshes.iter().all(|b| b.level != BatchLevel::Impostor));
            let cast: usize = meshes
                .iter()
                .filter(|b| b.cluster.is_none())
                .map(|b| b.instances.len())
                .sum();
            assert_eq!(cast, 400, "cascade {cascade}: every tree, whole");
        }
        assert_ne!(
            index.id(),
            CasterIndex::build_with(&objects, &frame, false).id(),
            "stamps or meshes: another map"
        );
    }

    #[test]
    fn the_id_names_the_casters_and_the_sun() {
        let (mut objects, frame) = forest();
        let id = CasterIndex::build(&objects, &frame).id();
        assert_eq!(
            id,
            CasterIndex::build(&objects, &frame).id(),
            "same casters, same sun"
        );
        let other_sun = LightFrame::new(
            Vec3::new(0.3, 0.8, 0.1).normalize(),
            DVec3::new(-100.0, -10.0, -100.0),
            DVec3::new(400.0, 100.0, 400.0),
        );
        assert_ne!(id, CasterIndex::build(&objects, &other_sun).id());
        objects.trees[17].position_m.x += 0.5;
        assert_ne!(
            id,
            CasterIndex::build(&objects, &frame).id(),
            "a tree moved"
        );
    }
}
