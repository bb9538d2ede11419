//! Models: glTF import, the procedural tree, LOD chains (and a building's occluders at its level).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};

use std::collections::BTreeSet;

use glam::DVec3;
use heritage_lod::camera::Camera;
use heritage_lod::mesh::distance::point_triangle_distance_sq;
use heritage_lod::mesh::glb_write::write_glb;
use heritage_lod::mesh::gltf_load::load_gltf;
use heritage_lod::mesh::lod::{FoliageLevels, LevelOrigin, LodChain, BUILT_FRACTIONS};
use heritage_lod::mesh::tree_gen::{generate_tree, TreeKind, TreeParams, PAPER_TREE_TRIANGLES};
use heritage_lod::scene::{bundled_scene_path, load_scene};
use heritage_lod::visibility::instance_levels::LevelView;
use heritage_lod::visibility::instances::BatchLevel;
use heritage_lod::visibility::occlusion::{building_occluder_levels, MIN_OCCLUDER_AREA_M2};
use heritage_lod::visibility::{Techniques, Visibility};

fn model(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/models")
        .join(name)
}

#[test]
fn bundled_models_load_with_their_triangle_counts() {
    for (file, triangles) in [
        ("stk_pinetree_a_lod0.glb", 2808),
        ("stk_pinetree_a_lod1.glb", 1176),
        ("stk_pinetree_a_lod2.glb", 87),
        ("pybullet_samurai_monastry.glb", 124_789),
        ("FZK-Haus.glb", 36_406),
    ] {
        let mesh = load_gltf(&model(file)).unwrap();
        assert_eq!(mesh.triangle_count(), triangles, "{file}");
        // None of these files has normals: flat normals were computed, unit length.
        for v in &mesh.vertices {
            let n = glam::Vec3::from_array(v.normal);
            assert!((n.length() - 1.0).abs() < 1e-3, "{file}: normal {n}");
        }
    }
}

#[test]
fn the_pine_keeps_its_alpha_masked_textures() {
    let mesh = load_gltf(&model("stk_pinetree_a_lod0.glb")).unwrap();
    assert_eq!(mesh.textures.len(), 2);
    let masked = mesh
        .vertices
        .iter()
        .filter(|v| (v.material >> 16) & 3 == 1)
        .count();
    assert!(masked > 0, "the branch material is MASK");
    let leaves = &mesh.textures[0];
    assert!(leaves.pixels().any(|p| p[3] < 128) && leaves.pixels().any(|p| p[3] > 128));
}

#[test]
fn the_house_keeps_its_named_parts() {
    let mesh = load_gltf(&model("FZK-Haus.glb")).unwrap();
    assert!(mesh
        .parts
        .iter()
        .any(|p| p.name.starts_with("IfcDoor#17904")));
    assert!(mesh
        .parts
        .iter()
        .any(|p| p.name.starts_with("IfcWallStandardCase")));
    let indexed: u32 = mesh.parts.iter().map(|p| p.index_count).sum();
    assert_eq!(indexed as usize, mesh.indices.len());
}

#[test]
fn a_malformed_glb_is_an_error_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(model("stk_pinetree_a_lod2.glb")).unwrap();
    let truncated = dir.path().join("truncated.glb");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    let garbage = dir.path().join("garbage.glb");
    std::fs::write(&garbage, b"glTF this is not a model").unwrap();
    for path in [truncated, garbage] {
        let e = load_gltf(&path).unwrap_err().to_string();
        assert!(e.contains(&path.display().to_string()), "{e}");
    }
}

#[test]
fn the_procedural_tree_has_the_papers_triangle_count_and_round_trips_through_glb() {
    for kind in [TreeKind::Broadleaf, TreeKind::Conifer] {
        let params = TreeParams {
            kind,
            ..TreeParams::default()
        };
        let tree = generate_tree(&params);
        let t = tree.triangle_count();
        assert!(
            t.abs_diff(u64::from(PAPER_TREE_TRIANGLES)) <= 2,
            "{kind:?}: {t} triangles"
        );
        let b = tree.bounds();
        assert!(b.size().y > 10.0 && b.min.y < 0.0, "{kind:?}: {b:?}");
        assert_eq!(
            generate_tree(&params).vertices,
            tree.vertices,
            "deterministic"
        );

        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("tree.glb");
        write_glb(&tree, &path).unwrap();
        let back = load_gltf(&path).unwrap();
        assert_eq!(back.triangle_count(), t);
        assert_eq!(back.textures.len(), 1);
    }
}

#[test]
fn built_chains_shrink_and_their_error_grows() {
    let tree = generate_tree(&TreeParams::default());
    let full = tree.triangle_count() as f32;
    let chain = LodChain::simplified(tree, &BUILT_FRACTIONS, FoliageLevels::ThinnedCards);
    assert_eq!(chain.levels.len(), 4);
    for (i, pair) in chain.levels.windows(2).enumerate() {
        let (a, b) = (&pair[0], &pair[1]);
        assert!(
            b.mesh.triangle_count() < a.mesh.triangle_count(),
            "level {}",
            i + 1
        );
        assert!(b.error_m >= a.error_m, "level {}", i + 1);
        assert!(b.error_m > 0.0);
        let ratio = b.mesh.triangle_count() as f32 / full;
        let want = BUILT_FRACTIONS[i];
        assert!(
            ratio < want * 1.5 && ratio > want * 0.4,
            "level {}: {ratio}",
            i + 1
        );
        println!(
            "level {}: {} triangles, error {:.3} m, {:?}",
            i + 1,
            b.mesh.triangle_count(),
            b.error_m,
            b.origin
        );
    }
}

/// Triangles of a mesh, positions only.
fn triangles_of(mesh: &heritage_lod::mesh::Mesh) -> Vec<[glam::Vec3; 3]> {
    mesh.indices
        .chunks_exact(3)
        .map(|t| [0, 1, 2].map(|k| glam::Vec3::from(mesh.vertices[t[k] as usize].position)))
        .collect()
}

/// Largest distance from `points` random points on `from`'s triangles to `to`'s, by brute force.
fn random_surface_distance(
    from: &heritage_lod::mesh::Mesh,
    to: &heritage_lod::mesh::Mesh,
    points: usize,
) -> f32 {
    let mut rng = heritage_lod::rng::Rng::new(7);
    let (from, to) = (triangles_of(from), triangles_of(to));
    (0..points)
        .map(|_| {
            let t = &from[(rng.next_u64() % from.len() as u64) as usize];
            let (mut u, mut v) = (rng.unit().abs(), rng.unit().abs());
            if u + v > 1.0 {
                (u, v) = (1.0 - u, 1.0 - v);
            }
            let p = t[0] + (t[1] - t[0]) * u + (t[2] - t[0]) * v;
            to.iter()
                .map(|t| point_triangle_distance_sq(p, t))
                .fold(f32::INFINITY, f32::min)
                .sqrt()
        })
        .fold(0.0, f32::max)
}

#[test]
fn a_building_chain_reaches_its_fractions_and_its_errors_hold_at_random_surface_points() {
    let house = load_gltf(&model("FZK-Haus.glb")).unwrap();
    let full = house.triangle_count() as f32;
    let chain = LodChain::building(house);
    assert_eq!(chain.levels.len(), 4, "three coarser levels");
    for (i, pair) in chain.levels.windows(2).enumerate() {
        let (finer, level) = (&pair[0], &pair[1]);
        let ratio = level.mesh.triangle_count() as f32 / full;
        assert!(
            ratio <= BUILT_FRACTIONS[i] * 1.1,
            "level {}: {ratio}",
            i + 1
        );
        assert!(level.error_m >= finer.error_m && level.error_m > 0.0);
        // The error is sampled at vertices, edge midpoints and centroids; random points on
        // either surface come within a few per cent of it (2 % over, at most, when measured).
        let level0 = &chain.levels[0].mesh;
        let random = random_surface_distance(&level.mesh, level0, 400)
            .max(random_surface_distance(level0, &level.mesh, 400));
        assert!(
            random <= level.error_m * 1.1 + 0.01,
            "level {}: random points {random} m from the other surface, error {} m",
            i + 1,
            level.error_m
        );
    }
}

#[test]
fn the_temple_simplifies_across_its_texture_seams() {
    // Hundreds of pieces, each with its own seams: without collapses across them meshopt stops at
    // 96 % of the triangles.
    let temple = load_gltf(&model("pybullet_samurai_monastry.glb")).unwrap();
    let full = temple.triangle_count() as f32;
    let chain = LodChain::building(temple);
    let level1 = chain.levels[1].mesh.triangle_count() as f32;
    assert!(
        level1 <= full * BUILT_FRACTIONS[0] * 1.1,
        "{level1} of {full}"
    );
    assert_eq!(chain.levels[1].origin, LevelOrigin::Simplified);
}

/// Opaque triangles of at least `MIN_OCCLUDER_AREA_M2` (model space): a level's eq. 7 occluders.
fn occluder_triangles(mesh: &heritage_lod::mesh::Mesh) -> u32 {
    let area = |t: &[glam::Vec3; 3]| 0.5 * (t[1] - t[0]).cross(t[2] - t[0]).length();
    mesh.indices
        .chunks_exact(3)
        .filter(|t| {
            t.iter()
                .all(|&i| mesh.vertices[i as usize].material >> 16 & 3 == 0)
        })
        .zip(triangles_of(mesh))
        .filter(|(_, t)| area(t) >= MIN_OCCLUDER_AREA_M2)
        .count() as u32
}

#[test]
fn a_building_occludes_with_the_level_it_is_drawn_at_and_not_while_it_fades() {
    // Eq. 7's building occluders must be what the frame draws: a coarser level's triangles in
    // level 0's place could hide what the coarser level shows. A camera flies out from the
    // temple, looking at it, with every occluder in view beyond a few hundred metres.
    let scene = load_scene(&bundled_scene_path("temple")).unwrap();
    let objects = &scene.objects;
    let shell = objects
        .buildings
        .iter()
        .position(|b| {
            objects.models[b.instance.model as usize]
                .name
                .ends_with("shell")
        })
        .unwrap();
    let (lo, hi) = objects.buildings[shell].instance.box_m();
    let centre = (lo + hi) * 0.5;
    let techniques = Techniques::parse("lod+eq7", 4.0).unwrap();
    let (mut whole, mut fading, mut counted) = (BTreeSet::new(), 0, 0);
    let mut distance = 10.0;
    while distance < 4000.0 {
        let eye = DVec3::new(hi.x + distance, hi.y + 10.0, centre.z);
        let pitch = -((eye.y - centre.y) / (eye.x - centre.x))
            .atan()
            .to_degrees() as f32;
        let camera = Camera::new(eye, -90.0, pitch, (640, 360));
        let list = Visibility::default().build_for_scene(&scene, &camera, &techniques, 0.0);
        let view = LevelView::new(&camera, true, techniques.tau_px, techniques.fade_band);
        let levels = building_occluder_levels(objects, &view);
        let model = objects.buildings[shell].instance.model;
        let drawn: Vec<_> = list.batches.iter().filter(|b| b.model == model).collect();
        match drawn[..] {
            [b] if b.instances[0].fade == [0.0, 1.0] => {
                let BatchLevel::Mesh(level) = b.level else {
                    panic!("a building has no impostor")
                };
                assert_eq!(levels[shell], Some(level), "{distance} m");
                whole.insert(level);
            }
            [_, _] => {
                assert_eq!(levels[shell], None, "{distance} m: fading");
                fading += 1;
            }
            _ => panic!("{distance} m: the shell drawn in {} batches", drawn.len()),
        }
        if distance > 400.0 {
            // What the culler rasterised: each building's occluders at its level, none fading.
            let want: u32 = objects
                .buildings
                .iter()
                .zip(&levels)
                .filter_map(|(b, level)| {
                    let chain = &objects.models[b.instance.model as usize].chain;
                    level.map(|l| occluder_triangles(&chain.levels[l as usize].mesh))
                })
                .sum();
            assert_eq!(
                list.stats.occlusion.occluder_triangles, want,
                "{distance} m"
            );
            counted += 1;
        }
        distance *= 1.02;
    }
    assert_eq!(
        whole.len(),
        4,
        "every level drawn whole somewhere: {whole:?}"
    );
    assert!(
        fading > 0 && counted > 10,
        "{fading} fading, {counted} counted"
    );

    // The same camera at another τ draws other levels: the static occluders are redrawn.
    let camera = Camera::new(
        DVec3::new(hi.x + 600.0, hi.y + 10.0, centre.z),
        -90.0,
        -3.0,
        (640, 360),
    );
    let mut visibility = Visibility::default();
    let reused = |v: &mut Visibility, tau: f32| {
        let t = Techniques::parse("lod+eq7", tau).unwrap();
        v.build_for_scene(&scene, &camera, &t, 0.0)
            .stats
            .occlusion
            .static_reused
    };
    assert!(!reused(&mut visibility, 1.0));
    assert!(
        reused(&mut visibility, 1.0),
        "an unchanged view keeps D_static"
    );
    assert!(!reused(&mut visibility, 16.0), "new levels redraw it");
}

#[test]
fn the_authored_pine_chain_has_measured_growing_errors() {
    let meshes = [
        "stk_pinetree_a_lod0.glb",
        "stk_pinetree_a_lod1.glb",
        "stk_pinetree_a_lod2.glb",
    ]
    .map(|f| load_gltf(&model(f)).unwrap());
    let chain = LodChain::authored(meshes.to_vec());
    assert_eq!(chain.levels.len(), 3);
    assert_eq!(chain.textures.len(), 2 + 2 + 1);
    assert_eq!(chain.levels[0].error_m, 0.0);
    assert!(chain.levels[1].error_m > 0.0);
    assert!(chain.levels[2].error_m >= chain.levels[1].error_m);
    assert!(chain.levels[1..]
        .iter()
        .all(|l| l.origin == LevelOrigin::Authored));
    // Choosing: far away the coarsest level, close up level 0, never above τ.
    for metres_to_px in [0.01f32, 0.1, 1.0, 10.0, 100.0] {
        let level = chain.choose_level(metres_to_px, 1.0);
        let e = chain.levels[level].error_m * metres_to_px;
        assert!(
            level == 0 || e <= 1.0,
            "{metres_to_px}: level {level} error {e} px"
        );
    }
    assert_eq!(chain.choose_level(1e-6, 1.0), 2);
    assert_eq!(chain.choose_level(1e6, 1.0), 0);
    println!(
        "pine errors: {:?}",
        chain.levels.iter().map(|l| l.error_m).collect::<Vec<_>>()
    );
}

/// Splits a `.glb` into its JSON and binary chunks.
fn glb_parts(bytes: &[u8]) -> (serde_json::Value, Vec<u8>) {
    let json_len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    let json = serde_json::from_slice(&bytes[20..20 + json_len]).unwrap();
    let bin_at = 20 + json_len;
    let bin_len = u32::from_le_bytes(bytes[bin_at..bin_at + 4].try_into().unwrap()) as usize;
    (json, bytes[bin_at + 8..bin_at + 8 + bin_len].to_vec())
}

/// Joins JSON and binary chunks into a `.glb`.
fn glb_join(json: &serde_json::Value, bin: &[u8]) -> Vec<u8> {
    let mut text = json.to_string().into_bytes();
    while !text.len().is_multiple_of(4) {
        text.push(b' ');
    }
    heritage_lod::mesh::glb_write::glb_container(&text, bin)
}

#[test]
fn glbs_with_bad_indices_or_nan_positions_are_errors_not_panics() {
    let tree = generate_tree(&TreeParams {
        target_triangles: 600,
        ..TreeParams::default()
    });
    let (json, bin) = glb_parts(&heritage_lod::mesh::glb_write::glb_bytes(&tree));
    let dir = tempfile::tempdir().unwrap();

    // Indices beyond the vertex count: shrink the first POSITION accessor.
    let mut few = json.clone();
    let pos = few["meshes"][0]["primitives"][0]["attributes"]["POSITION"]
        .as_u64()
        .unwrap() as usize;
    few["accessors"][pos]["count"] = serde_json::json!(3);
    let path = dir.path().join("bad_indices.glb");
    std::fs::write(&path, glb_join(&few, &bin)).unwrap();
    let e = load_gltf(&path).unwrap_err().to_string();
    assert!(
        e.contains("bad_indices.glb") && e.contains("out of range"),
        "{e}"
    );

    // An accessor pointing at a buffer view that does not exist.
    let mut dangling = json.clone();
    dangling["accessors"][pos]["bufferView"] = serde_json::json!(999);
    let path = dir.path().join("dangling.glb");
    std::fs::write(&path, glb_join(&dangling, &bin)).unwrap();
    let e = load_gltf(&path).unwrap_err().to_string();
    assert!(e.contains("dangling.glb"), "{e}");

    // A NaN vertex position.
    let view = json["accessors"][pos]["bufferView"].as_u64().unwrap() as usize;
    let offset = json["bufferViews"][view]["byteOffset"].as_u64().unwrap() as usize;
    let mut nan_bin = bin.clone();
    nan_bin[offset..offset + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    let path = dir.path().join("nan.glb");
    std::fs::write(&path, glb_join(&json, &nan_bin)).unwrap();
    let e = load_gltf(&path).unwrap_err().to_string();
    assert!(e.contains("nan.glb") && e.contains("non-finite"), "{e}");
}

/// Every input the fuzzers (`fuzz/`) crashed on, kept as a regression test: each must be an error
/// naming its file, not a panic.
#[test]
fn inputs_the_fuzzers_crashed_on_are_errors() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz_regressions");
    let mut tried = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if name.starts_with("gltf-") {
            tried += 1;
            let err = heritage_lod::mesh::gltf_load::load_gltf(&path)
                .err()
                .unwrap_or_else(|| panic!("{name} loaded"));
            assert!(err.to_string().contains(&name), "{err}");
        }
    }
    assert!(
        tried >= 1,
        "no regression inputs found in {}",
        dir.display()
    );
}

#[test]
fn billboard_cloud_chains_are_coarser_than_thinned_ones_at_a_smaller_error() {
    let tree = generate_tree(&TreeParams::default());
    let thinned = LodChain::simplified(tree.clone(), &BUILT_FRACTIONS, FoliageLevels::ThinnedCards);
    let clouds = LodChain::simplified(tree, &BUILT_FRACTIONS, FoliageLevels::BillboardClouds);
    assert_eq!(clouds.levels.len(), 4);
    for (i, pair) in clouds.levels.windows(2).enumerate() {
        assert!(pair[1].mesh.triangle_count() < pair[0].mesh.triangle_count());
        assert!(pair[1].error_m >= pair[0].error_m && pair[1].error_m > 0.0);
        let t = &thinned.levels[i + 1];
        let c = &pair[1];
        println!(
            "level {}: thinned {} triangles, {:.3} m; clouds {} triangles, {:.3} m",
            i + 1,
            t.mesh.triangle_count(),
            t.error_m,
            c.mesh.triangle_count(),
            c.error_m
        );
        if i == 0 {
            // Level 1 keeps thinned cards (CLOUD_EPSILON_SHARES).
            assert_eq!(c.origin, t.origin);
            assert_eq!(c.mesh.triangle_count(), t.mesh.triangle_count());
        } else {
            let (ct, tt) = (c.mesh.triangle_count(), t.mesh.triangle_count());
            assert!(ct * 2 < tt, "level {}: {ct} against {tt}", i + 1);
            assert!(c.error_m < t.error_m, "level {}", i + 1);
        }
    }
    // Every cloud atlas layer is a colour layer and its normals; the model's own textures are as
    // before (so level 0 draws as it did).
    assert!(!clouds.atlas.is_empty() && clouds.atlas.len().is_multiple_of(2));
    assert!(thinned.atlas.is_empty());
    assert_eq!(clouds.textures, thinned.textures);
}

/// `--leave-out` prices a kind of draw by leaving it out: each kind removes exactly the triangles
/// of its batches (counted here from the draw list, the model's role and the level), the image
/// changes with them, and the kinds together are every instanced draw.
#[test]
fn leaving_out_a_kind_of_draw_removes_its_triangles_and_the_kinds_cover_every_draw() {
    use heritage_lod::render::gpu::Gpu;
    use heritage_lod::render::headless::Headless;
    use heritage_lod::render::{DrawKind, LeftOut, RenderOptions};
    use heritage_lod::scene::model::ModelRole;
    use heritage_lod::visibility::draw_triangles;
    let gpu = Gpu::headless().unwrap_or_else(|e| panic!("GPU tests need an adapter: {e}"));
    // Each scene at mid-path, at τ, has these kinds in view (the temple's coarse pines, between
    // its near trees and its impostors, stand behind a ridge there; the forest's are in view).
    for (name, tau, in_view) in [
        (
            "temple",
            8.0,
            &[
                DrawKind::Buildings,
                DrawKind::NearTrees,
                DrawKind::Impostors,
            ][..],
        ),
        (
            "forest",
            4.0,
            &[DrawKind::NearTrees, DrawKind::FarTrees][..],
        ),
        ("movers", 8.0, &[DrawKind::Movers][..]),
    ] {
        let scene = load_scene(&bundled_scene_path(name)).unwrap();
        let path = scene.camera_path.as_ref().unwrap();
        let t = path.keys[0].t_s + path.duration_s() * 0.5;
        let camera = path.camera_at(t, (640, 360));
        let techniques = Techniques::parse("lod", tau).unwrap();
        let list = Visibility::default().build_for_scene(&scene, &camera, &techniques, t);
        let expected = |kind: DrawKind| -> u64 {
            list.batches
                .iter()
                .filter(|b| {
                    let role = scene.objects.models[b.model as usize].role;
                    let moving = role == ModelRole::Mover;
                    DrawKind::of(b.level, role == ModelRole::Tree, moving) == kind
                })
                .map(|b| {
                    let each = draw_triangles(&scene.objects, b.model, b.level, b.cluster);
                    each * b.instances.len() as u64
                })
                .sum()
        };
        let mut headless = Headless::for_scene(&gpu, &scene).unwrap();
        let mut render = |left_out: &str| {
            let options = RenderOptions {
                left_out: LeftOut::parse(left_out).unwrap(),
                ..RenderOptions::default()
            };
            headless
                .render_image(&gpu, &scene.terrain, &camera, &list, &options)
                .unwrap()
        };
        let (full, full_stats) = render("");
        assert_eq!(full_stats.left_out_triangles, 0);
        for kind in DrawKind::ALL {
            let (image, stats) = render(kind.name());
            assert_eq!(
                stats.left_out_triangles,
                expected(kind),
                "{name}: {}",
                kind.name()
            );
            assert!(!stats.static_layer_reused, "{name}: {}", kind.name());
            let changed = image.pixels().zip(full.pixels()).any(|(a, b)| a != b);
            assert!(
                !changed || stats.left_out_triangles > 0,
                "{name}: the image changed with nothing of {} left out",
                kind.name()
            );
            if in_view.contains(&kind) {
                assert!(
                    changed && stats.left_out_triangles > 0,
                    "{name}: {} left out, the image lost nothing ({} triangles)",
                    kind.name(),
                    stats.left_out_triangles
                );
            }
        }
        let every: Vec<_> = DrawKind::ALL.iter().map(|k| k.name()).collect();
        let (_, none_drawn) = render(&every.join(","));
        assert_eq!(
            none_drawn.triangles, list.stats.terrain_triangles,
            "{name}: the kinds cover every instanced draw"
        );
    }
}
