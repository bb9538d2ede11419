//! The shadow casters' index: which casters, levels and clusters a band of new texels draws.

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
                crate::visibility::triangles::draw_triangles(&objects, b.model, b.level, b.cluster)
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
