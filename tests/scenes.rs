//! Scenes: parsing and its errors, forest placement, instance LOD and culling, movers, camera paths,
//! and headless renders of every bundled scene against small golden images.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;
use std::sync::OnceLock;

use glam::{DVec2, DVec3};
use heritage_lod::camera::Camera;
use heritage_lod::render::gpu::Gpu;
use heritage_lod::render::headless::Headless;
use heritage_lod::render::RenderOptions;
use heritage_lod::scene::camera_path::PATH_GROUND_CLEARANCE_M;
use heritage_lod::scene::forest::slope_deg_at;
use heritage_lod::scene::instance::Instance;
use heritage_lod::scene::{bundled_scene_path, load_scene, Scene, BUNDLED_SCENES};
use heritage_lod::visibility::frustum::{Containment, Frustum};
use heritage_lod::visibility::instance_levels::{choose_levels, drawn_box, LevelView};
use heritage_lod::visibility::instances::{BatchLevel, FADE_BAND};
use heritage_lod::visibility::{build_scene_draw_list, Techniques};

/// The bundled scenes, loaded once for all tests in this file.
fn scenes() -> &'static Vec<(String, Scene)> {
    static SCENES: OnceLock<Vec<(String, Scene)>> = OnceLock::new();
    SCENES.get_or_init(|| {
        BUNDLED_SCENES
            .iter()
            .map(|name| {
                let scene = load_scene(&bundled_scene_path(name))
                    .unwrap_or_else(|e| panic!("bundled scene {name}: {e}"));
                (name.to_string(), scene)
            })
            .collect()
    })
}

fn scene(name: &str) -> &'static Scene {
    &scenes().iter().find(|(n, _)| n == name).unwrap().1
}

/// Cameras along a scene's path.
fn path_cameras(scene: &Scene, count: usize, viewport: (u32, u32)) -> Vec<(f64, Camera)> {
    let path = scene
        .camera_path
        .as_ref()
        .expect("every bundled scene has a path");
    (0..count)
        .map(|i| {
            let t = path.keys[0].t_s + path.duration_s() * i as f64 / (count - 1).max(1) as f64;
            (t, path.camera_at(t, viewport))
        })
        .collect()
}

/// A spline through keys above the ground can dip under a rise between them (Shennongjia's path
/// did, at 41 s); the path keeps the eye above the terrain everywhere, not only at its keys.
#[test]
fn every_bundled_path_keeps_the_eye_above_the_terrain() {
    for (name, s) in scenes() {
        let hm = &s.terrain.heightmap;
        for (t, camera) in path_cameras(s, 3000, (640, 360)) {
            let p = camera.position_m;
            let Some(ground) = hm.height_at_world(p.x, p.z) else {
                continue;
            };
            // Between the path's 0.1 s ground samples the terrain can bulge a little above the
            // interpolated floor: half the clearance is allowed for it.
            assert!(
                p.y >= ground + 0.5 * PATH_GROUND_CLEARANCE_M,
                "{name}: eye {:.2} m above the ground at t = {t:.2} s",
                p.y - ground
            );
        }
    }
}

#[test]
fn every_bundled_scene_loads_with_a_path_and_what_it_promises() {
    for (name, s) in scenes() {
        assert!(s.camera_path.is_some(), "{name}: no camera path");
        assert!(s.start_camera.is_some(), "{name}: no start camera");
        assert!(
            s.terrain.label.contains("real DEM + synthetic detail"),
            "{name}: terrain label {:?}",
            s.terrain.label
        );
    }
    let forest = scene("forest");
    assert_eq!(forest.objects.trees.len(), 1000);
    let full = forest.objects.full_detail_triangles();
    assert!(
        (48_000_000..=50_000_000).contains(&full),
        "forest: {full} triangles at full detail"
    );
    assert!(scene("terrain").objects.models.is_empty());
    assert!(scene("movers").objects.movers.len() >= 24);
    assert!(scene("house").objects.buildings[0].portals.is_some());
    let all = scene("shennongjia");
    assert!(!all.objects.trees.is_empty() && !all.objects.buildings.is_empty());
    assert!(!all.objects.movers.is_empty());
}

#[test]
fn a_scene_pays_only_for_what_it_has() {
    let cases = [
        ("terrain", "terrain"),
        ("forest", "terrain+trees+shadows"),
        // Movers cast no object shadows: no cascades without trees or buildings.
        ("movers", "terrain+movers"),
        ("shennongjia", "terrain+trees+buildings+movers+shadows"),
    ];
    for (name, stages) in cases {
        let s = scene(name);
        let camera = path_cameras(s, 2, (640, 360))[0].1;
        let list = build_scene_draw_list(s, &camera, &Techniques::default(), 0.0);
        assert_eq!(list.stats.stages.describe(), stages, "{name}");
        if name == "terrain" || name == "movers" {
            assert!(list.shadows.is_none(), "{name}");
            assert_eq!(list.stats.shadow_ms, 0.0);
        }
        if name == "terrain" {
            assert!(list.batches.is_empty());
            assert_eq!(list.stats.instance_select_ms, 0.0);
        }
    }
}

fn write_scene(dir: &Path, name: &str, body: &str) -> std::path::PathBuf {
    let path = dir.join(name);
    let heightmap = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/terrain/jacksboro_fault_dem_403x344.png");
    let text = format!(
        "[terrain]\nheightmap = {:?}\n{body}",
        heightmap.display().to_string()
    );
    std::fs::write(&path, text).unwrap();
    path
}

/// A legal but degenerate scene says what it could not place: an empty group, a mover route and
/// a building footprint that leave the terrain, a camera path that flies off it.
#[test]
fn degenerate_placements_are_warnings() {
    let dir = tempfile::tempdir().unwrap();
    let house = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/models/FZK-Haus.glb");
    // The terrain's north-west corner (sample 0, 0) and a point 2 km inside it.
    let plain = load_scene(&write_scene(dir.path(), "plain.toml", "")).unwrap();
    let corner = plain.terrain.heightmap.origin_m();
    let extent = plain.terrain.heightmap.data_extent_m();
    let (x0, z0) = (corner.x, corner.z);
    let (x_end, z_end) = (x0 + extent.x, z0 + extent.y);
    let (x, z) = (x0 + 2000.0, z0 + 2000.0);
    std::fs::write(
        dir.path().join("off.path.toml"),
        format!("[[key]]\nt_s = 0\nposition_m = [{x}, 2000, {z}]\nyaw_deg = 0\npitch_deg = 0\n\n[[key]]\nt_s = 10\nposition_m = [{}, 2000, {z}]\nyaw_deg = 0\npitch_deg = 0\n", x0 - 1.0e5),
    )
    .unwrap();
    let body = format!(
        "[[forest]]\nprocedural = {{ kind = \"conifer\", triangles = 500 }}\ncount = 0\ncentre_m = [{x}, {z}]\nradius_m = 10\n\
         [[mover]]\nkind = \"walker\"\ncount = 0\nspeed_mps = 1\ncentre_m = [{x}, {z}]\nradius_m = 10\n\
         [[mover]]\nkind = \"cart\"\ncount = 2\nspeed_mps = 1\ncentre_m = [{x0}, {z}]\nradius_m = 300\n\
         [[building]]\nmodel = {:?}\nground_m = [{}, {}]\n",
        house.display().to_string(),
        x_end - 1.0,
        z_end - 1.0,
    );
    let path = write_scene(dir.path(), "degenerate.toml", &body);
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, format!("camera_path = \"off.path.toml\"\n{text}")).unwrap();
    let scene = load_scene(&path).unwrap();
    let w = scene.warnings.join("\n");
    for needle in [
        "[[forest]] 1: count = 0 places no trees",
        "[[mover]] 1: count = 0 places no movers",
        "[[mover]] 2: ",
        "of its route is off the terrain",
        "[[building]] FZK-Haus: ",
        "corners are off the terrain",
        "camera path off.path.toml: ",
        "of its flight is outside the terrain",
    ] {
        assert!(w.contains(needle), "{needle:?} not in {w}");
    }
    assert_eq!(scene.warnings.len(), 5, "{w}");
    assert!(
        scene
            .load_report()
            .iter()
            .filter(|l| l.starts_with("warning: "))
            .count()
            == 5
    );
}

#[test]
fn a_forest_that_places_nothing_says_so_in_the_scenes_warnings() {
    let dir = tempfile::tempdir().unwrap();
    let path = write_scene(
        dir.path(),
        "off_map.toml",
        "[[forest]]\nprocedural = { kind = \"broadleaf\", triangles = 2000 }\ncount = 5\ncentre_m = [1.0e6, 1.0e6]\nradius_m = 10.0\n",
    );
    let scene = load_scene(&path).unwrap();
    assert_eq!(scene.warnings.len(), 1, "{:?}", scene.warnings);
    let w = &scene.warnings[0];
    assert!(
        w.contains("[[forest]] 1: placed 0 of 5 trees") && w.contains("off the terrain"),
        "{w}"
    );
    assert!(scene
        .load_report()
        .iter()
        .any(|l| l == &format!("warning: {w}")));
}

#[test]
fn bad_scenes_name_the_file_the_line_and_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ("wrong_type.toml", "[[forest]]\nprocedural = { kind = \"broadleaf\" }\ncount = \"many\"\ncentre_m = [0.0, 0.0]\nradius_m = 10.0\n", vec!["line 5", "count"]),
        ("unknown_key.toml", "[[forest]]\nprocedural = { kind = \"broadleaf\" }\ncount = 3\ncentre_m = [0.0, 0.0]\nradius_m = 10.0\ncolour = 3\n", vec!["line 8", "colour"]),
        ("negative.toml", "[[forest]]\nprocedural = { kind = \"broadleaf\" }\ncount = -4\ncentre_m = [0.0, 0.0]\nradius_m = 10.0\n", vec!["line 5", "count"]),
        ("both_models.toml", "[[forest]]\nmodel = \"a.glb\"\nprocedural = { kind = \"conifer\" }\ncount = 3\ncentre_m = [0.0, 0.0]\nradius_m = 10.0\n", vec!["[[forest]] 1", "model"]),
        ("bad_kind.toml", "[[mover]]\nkind = \"dragon\"\ncount = 1\nspeed_mps = 1.0\ncentre_m = [0.0, 0.0]\nradius_m = 5.0\n", vec!["line 4", "dragon"]),
        ("bad_ao.toml", "[shading]\nao = \"extreme\"\n", vec!["line 4", "extreme"]),
        ("bad_radius.toml", "[shading]\nao_radius_m = -2.0\n", vec!["line 4", "shading.ao_radius_m", "-2", "above 0, at most 1000 m"]),
        ("huge_upsample.toml", "[terrain.upsample]\nside = 65537\n", vec!["line 4", "over the budget", "8193"]),
        ("no_triangles.toml", "[[forest]]\nprocedural = { kind = \"broadleaf\", triangles = 0 }\ncount = 3\ncentre_m = [0.0, 0.0]\nradius_m = 10.0\n", vec!["line 4", "forest.procedural.triangles", "= 0", "100 to 1,000,000 triangles"]),
        ("inf_birds.toml", "[[mover]]\nkind = \"bird\"\ncount = 1\nspeed_mps = 1.0\nabove_ground_m = inf\ncentre_m = [0.0, 0.0]\nradius_m = 5.0\n", vec!["line 7", "mover.above_ground_m", "inf", "-1000 to 10,000 m"]),
    ];
    for (file, body, needles) in cases {
        let path = write_scene(dir.path(), file, body);
        let message = match load_scene(&path) {
            Ok(_) => panic!("{file}: loaded"),
            Err(e) => e.to_string(),
        };
        assert!(
            message.contains(&path.display().to_string()),
            "{file}: {message}"
        );
        for n in needles {
            assert!(message.contains(n), "{file}: {message:?} lacks {n:?}");
        }
    }
    // A zero sun direction (a top-level key, before [terrain]).
    let zero_sun = dir.path().join("zero_sun.toml");
    let dem = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/terrain/jacksboro_fault_dem_403x344.png");
    std::fs::write(
        &zero_sun,
        format!(
            "sun_direction = [0.0, 0.0, 0.0]\n[terrain]\nheightmap = {:?}\n",
            dem.display().to_string()
        ),
    )
    .unwrap();
    let message = load_scene(&zero_sun).err().unwrap().to_string();
    assert!(
        message.contains("zero_sun.toml")
            && message.contains("line 1")
            && message.contains("sun_direction")
            && message.contains("zero vector"),
        "{message}"
    );
    // A missing model names the scene and the model file.
    let path = write_scene(
        dir.path(),
        "missing.toml",
        "[[building]]\nmodel = \"no_such_house.glb\"\nground_m = [1000.0, 1000.0]\n",
    );
    let message = load_scene(&path).err().unwrap().to_string();
    assert!(
        message.contains("missing.toml") && message.contains("no_such_house.glb"),
        "{message}"
    );
}

#[test]
fn trees_sit_on_the_ground_off_steep_slopes_and_outside_buildings() {
    let s = scene("shennongjia");
    let hm = &s.terrain.heightmap;
    let footprints: Vec<(DVec2, DVec2)> = s
        .objects
        .buildings
        .iter()
        .map(|b| {
            let (lo, hi) = b.instance.box_m();
            (DVec2::new(lo.x, lo.z), DVec2::new(hi.x, hi.z))
        })
        .collect();
    for t in &s.objects.trees {
        let ground = hm.height_at_world(t.position_m.x, t.position_m.z).unwrap();
        assert!(
            (t.position_m.y - ground).abs() < 1e-3,
            "tree at {:?} is off the ground",
            t.position_m
        );
        let slope = slope_deg_at(hm, t.position_m.x, t.position_m.z).unwrap();
        assert!(slope <= 35.0 + 1e-9, "tree on a {slope:.1}° slope");
        let p = DVec2::new(t.position_m.x, t.position_m.z);
        // The building's bounding sphere box is larger than its footprint; the trunk must at least be
        // outside the footprint proper, which lies inside it.
        for (i, b) in s.objects.buildings.iter().enumerate() {
            let model = &s.objects.models[b.instance.model as usize];
            let bb = model.chain.bounds;
            let local = p - DVec2::new(b.instance.position_m.x, b.instance.position_m.z);
            let inside = local.x >= f64::from(bb.min.x)
                && local.x <= f64::from(bb.max.x)
                && local.y >= f64::from(bb.min.z)
                && local.y <= f64::from(bb.max.z);
            assert!(
                !inside,
                "tree at {p:?} inside building {i} ({:?})",
                footprints[i]
            );
        }
    }
    // Same seed, same forest.
    let again = load_scene(&bundled_scene_path("temple")).unwrap();
    assert_eq!(again.objects.trees, scene("temple").objects.trees);
}

#[test]
fn chosen_levels_stay_within_tau_and_the_grid_culls_like_brute_force() {
    let s = scene("shennongjia");
    // Per model, the corners of the box around every vertex of every level; and every vertex lies in
    // the bounding sphere, so the nearest distance to either bounds every drawn point.
    let all_levels_corners: Vec<Vec<glam::Vec3>> = s
        .objects
        .models
        .iter()
        .map(|m| {
            let points = m.chain.levels.iter().flat_map(|l| &l.mesh.vertices);
            for v in points.clone() {
                let off = (glam::Vec3::from(v.position) - m.bounds_centre()).length();
                assert!(
                    off <= m.bounding_radius() * 1.0001 + 1e-5,
                    "{}: outside its sphere",
                    m.name
                );
            }
            let (lo, hi) = points.fold(
                (
                    glam::Vec3::splat(f32::INFINITY),
                    glam::Vec3::splat(f32::NEG_INFINITY),
                ),
                |(lo, hi), v| (lo.min(v.position.into()), hi.max(v.position.into())),
            );
            (0..8)
                .map(|i| {
                    glam::Vec3::select(glam::BVec3::new(i & 1 == 0, i & 2 == 0, i & 4 == 0), lo, hi)
                })
                .collect()
        })
        .collect();
    for tau in [0.5f32, 1.0, 4.0] {
        let techniques = Techniques {
            tau_px: tau,
            ..Techniques::default()
        };
        for (t, camera) in path_cameras(s, 8, (640, 360)) {
            let list = build_scene_draw_list(s, &camera, &techniques, t);
            assert!(
                list.stats.instances.max_error_px <= tau * 1.0001,
                "τ {tau}: instance error {} px",
                list.stats.instances.max_error_px
            );
            // Check each mesh batch directly.
            let ppr = camera.pixels_per_radian();
            for b in &list.batches {
                let BatchLevel::Mesh(level) = b.level else {
                    continue;
                };
                let model = &s.objects.models[b.model as usize];
                for i in &b.instances {
                    let inst = s
                        .objects
                        .trees
                        .iter()
                        .chain(s.objects.buildings.iter().map(|b| &b.instance))
                        .find(|x| x.position_m == i.position_m);
                    let Some(inst) = inst else { continue }; // movers
                                                             // Nearest distance to the box around every vertex of every level, turned
                                                             // (computed here from the vertices): no drawn point is nearer.
                    let mut lo = DVec3::splat(f64::INFINITY);
                    let mut hi = DVec3::splat(f64::NEG_INFINITY);
                    for p in &all_levels_corners[b.model as usize] {
                        let w = inst.to_world(*p);
                        lo = lo.min(w);
                        hi = hi.max(w);
                    }
                    let nearest = (lo - camera.position_m).max(camera.position_m - hi);
                    let to_sphere = (inst.sphere_centre_m - camera.position_m).length()
                        - f64::from(inst.sphere_radius_m);
                    let d = nearest
                        .max(DVec3::ZERO)
                        .length()
                        .max(to_sphere)
                        .max(f64::from(camera.near_m)) as f32;
                    let e = model.chain.levels[level as usize].error_m * inst.scale * ppr / d;
                    assert!(
                        e <= tau * 1.001,
                        "τ {tau}: level {level} of {} at {e} px",
                        model.name
                    );
                }
            }
            // Grid culling keeps exactly the trees a per-tree test keeps (each instance boxed by
            // the levels it is drawn at, as the instance stage boxes it).
            let frustum =
                Frustum::from_clip_from_world_rel(camera.clip_from_world_rel(), camera.position_m);
            let view = LevelView::new(&camera, true, tau, FADE_BAND);
            let outside = |i: &Instance| {
                let model = &s.objects.models[i.model as usize];
                let (lo, hi) = drawn_box(model, i, &choose_levels(model, i, &view));
                frustum.classify_aabb(lo, hi) == Containment::Outside
            };
            let brute = s.objects.trees.iter().filter(|i| !outside(i)).count() as u32;
            let culled_trees =
                list.stats.instances.frustum_culled - count_culled_non_trees(s, &outside, t);
            assert_eq!(
                s.objects.trees.len() as u32 - culled_trees,
                brute,
                "grid and brute force disagree"
            );
        }
    }
}

fn count_culled_non_trees(s: &Scene, outside: &dyn Fn(&Instance) -> bool, t: f64) -> u32 {
    let movers = s.objects.mover_instances(t, &s.terrain.heightmap);
    s.objects
        .buildings
        .iter()
        .map(|b| &b.instance)
        .chain(movers.iter())
        .filter(|i| outside(i))
        .count() as u32
}

#[test]
fn fading_instances_cover_each_pixel_once() {
    let s = scene("forest");
    for (t, camera) in path_cameras(s, 6, (640, 360)) {
        let list = build_scene_draw_list(s, &camera, &Techniques::default(), t);
        // Every instance's fade ranges, over all batches, tile [0, 1) exactly.
        let mut ranges: std::collections::HashMap<[u64; 3], Vec<[f32; 2]>> = Default::default();
        for b in &list.batches {
            for i in &b.instances {
                ranges
                    .entry(i.position_m.to_array().map(f64::to_bits))
                    .or_default()
                    .push(i.fade);
            }
        }
        for (_, mut r) in ranges {
            r.sort_by(|a, b| a[0].total_cmp(&b[0]));
            assert_eq!(r[0][0], 0.0);
            assert_eq!(r[r.len() - 1][1], 1.0);
            for pair in r.windows(2) {
                assert_eq!(pair[0][1], pair[1][0], "gap or overlap in {r:?}");
            }
        }
    }
}

#[test]
fn the_fade_band_sets_how_many_trees_are_drawn_twice_and_the_bound_holds_at_every_band() {
    let s = scene("forest");
    let cameras = path_cameras(s, 6, (640, 360));
    let mut fading_at = Vec::new();
    for band in [0.0f32, 0.1, 0.3] {
        let techniques = Techniques {
            fade_band: band,
            ..Techniques::default()
        };
        let (mut fading, mut triangles, mut in_two_meshes) = (0u32, 0u64, 0usize);
        for (t, camera) in &cameras {
            let list = build_scene_draw_list(s, camera, &techniques, *t);
            assert!(list.stats.instances.max_error_px <= techniques.tau_px * 1.0001);
            fading += list.stats.instances.fading;
            triangles += list.stats.instance_triangles;
            // Instances drawn in two mesh levels (the impostor fade has its own, fixed band).
            let mut meshes: std::collections::HashMap<[u64; 3], u32> = Default::default();
            for b in list
                .batches
                .iter()
                .filter(|b| b.level != BatchLevel::Impostor)
            {
                for i in &b.instances {
                    *meshes
                        .entry(i.position_m.to_array().map(f64::to_bits))
                        .or_default() += 1;
                }
            }
            in_two_meshes += meshes.values().filter(|&&n| n > 1).count();
        }
        fading_at.push((band, fading, triangles));
        if band == 0.0 {
            assert_eq!(in_two_meshes, 0, "a band of 0 fades no mesh level");
        } else {
            assert!(in_two_meshes > 0, "band {band}: no mesh level fades");
        }
    }
    for pair in fading_at.windows(2) {
        assert!(
            pair[0].1 < pair[1].1 && pair[0].2 < pair[1].2,
            "a wider band fades more trees and draws more triangles: {fading_at:?}"
        );
    }
}

#[test]
fn movers_are_a_pure_function_of_time() {
    let s = scene("movers");
    let hm = &s.terrain.heightmap;
    let a = s.objects.mover_instances(12.5, hm);
    assert_eq!(a, s.objects.mover_instances(12.5, hm));
    let b = s.objects.mover_instances(13.5, hm);
    let moved = a
        .iter()
        .zip(&b)
        .filter(|(x, y)| x.position_m.distance(y.position_m) > 0.5)
        .count();
    assert_eq!(moved, a.len(), "every mover moves within a second");
    for m in &a {
        assert!(m.position_m.is_finite());
    }
}

#[test]
fn camera_paths_pass_through_their_keys() {
    let s = scene("house");
    let path = s.camera_path.as_ref().unwrap();
    for k in &path.keys {
        let c = path.camera_at(k.t_s, (64, 36));
        assert!(c.position_m.distance(k.position_m) < 1e-6);
        assert!((c.yaw_rad.to_degrees() - k.yaw_deg).abs() < 1e-3);
    }
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(
        &bad,
        "[[key]]\nt_s = 1.0\nposition_m = [0.0, nan, 0.0]\nyaw_deg = 0.0\npitch_deg = 0.0\n",
    )
    .unwrap();
    let e = heritage_lod::scene::camera_path::CameraPath::load(&bad, &s.terrain.heightmap)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("bad.toml") && e.contains("line 3") && e.contains("`key.position_m` has nan"),
        "{e}"
    );
}

// ---- Headless renders against golden images -----------------------------------------------------

const GOLDEN_SIZE: (u32, u32) = (160, 90);
/// Tolerance against the golden image (both at 160×90, box-filtered down from the 640×360 render):
/// mean absolute difference ≤ 1.5/255 per channel and at most 1% of pixels off by more than 24/255.
/// Small rasteriser or driver differences move single edge pixels; a wrong scene moves many.
const MEAN_TOLERANCE: f64 = 1.5;
const OUTLIER_TOLERANCE: u8 = 24;
const OUTLIER_FRACTION: f64 = 0.01;

fn golden_path(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("tests/golden/{name}.png"))
}

#[test]
fn every_scene_renders_non_uniform_deterministic_and_like_its_golden_image() {
    let gpu = Gpu::headless().unwrap_or_else(|e| panic!("GPU tests need an adapter: {e}"));
    let bless = std::env::var_os("HERITAGE_LOD_BLESS").is_some();
    let mut failures = Vec::new();
    for (name, s) in scenes() {
        let (t, camera) = path_cameras(s, 5, (640, 360))[2];
        let list = build_scene_draw_list(s, &camera, &Techniques::default(), t);
        let options = RenderOptions::default();
        let mut headless = Headless::for_scene(&gpu, s).unwrap();
        let (first, _) = headless
            .render_image(&gpu, &s.terrain, &camera, &list, &options)
            .unwrap();
        let (second, _) = headless
            .render_image(&gpu, &s.terrain, &camera, &list, &options)
            .unwrap();
        assert!(first == second, "{name}: two renders of one frame differ");
        let distinct: std::collections::HashSet<[u8; 4]> = first.pixels().map(|p| p.0).collect();
        assert!(
            distinct.len() > 500,
            "{name}: only {} colours",
            distinct.len()
        );
        let small = image::imageops::resize(
            &first,
            GOLDEN_SIZE.0,
            GOLDEN_SIZE.1,
            image::imageops::FilterType::Triangle,
        );
        let golden = golden_path(name);
        if bless {
            std::fs::create_dir_all(golden.parent().unwrap()).unwrap();
            small.save(&golden).unwrap();
            continue;
        }
        let want = image::open(&golden)
            .unwrap_or_else(|e| {
                panic!("{}: {e} (HERITAGE_LOD_BLESS=1 writes it)", golden.display())
            })
            .to_rgba8();
        let (mut sum, mut outliers) = (0u64, 0u64);
        for (a, b) in small.pixels().zip(want.pixels()) {
            for c in 0..3 {
                let d = a[c].abs_diff(b[c]);
                sum += u64::from(d);
                if d > OUTLIER_TOLERANCE {
                    outliers += 1;
                }
            }
        }
        let n = f64::from(GOLDEN_SIZE.0 * GOLDEN_SIZE.1 * 3);
        let (mean, fraction) = (sum as f64 / n, outliers as f64 / n);
        // Shown with --nocapture: how close this backend comes to the goldens (made on Vulkan).
        eprintln!(
            "{name} on {}: mean diff {mean:.3}/255, {:.3}% outliers",
            gpu.describe(),
            fraction * 100.0
        );
        if mean > MEAN_TOLERANCE || fraction > OUTLIER_FRACTION {
            let out = std::env::temp_dir().join(format!("heritage-lod-{name}-actual.png"));
            small.save(&out).unwrap();
            failures.push(format!(
                "{name}: mean diff {mean:.2}/255, {:.2}% outliers (actual written to {})",
                fraction * 100.0,
                out.display()
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn the_world_position_of_a_tree_matches_its_instance_transform() {
    let s = scene("temple");
    let t = &s.objects.trees[0];
    let model = &s.objects.models[t.model as usize];
    let top = t.to_world(glam::Vec3::new(0.0, model.chain.bounds.max.y, 0.0));
    assert!((top.y - t.position_m.y - f64::from(model.chain.bounds.max.y * t.scale)).abs() < 1e-3);
    assert_eq!(
        DVec3::new(top.x, 0.0, top.z),
        DVec3::new(t.position_m.x, 0.0, t.position_m.z)
    );
}

#[test]
fn a_scenes_shading_settings_apply_and_the_command_line_overrides_them() {
    use heritage_lod::settings::AoQuality;
    use heritage_lod::view_settings::scene_render_options;
    let dir = tempfile::tempdir().unwrap();
    let path = write_scene(
        dir.path(),
        "shading.toml",
        "[shading]\nao = \"high\"\nao_radius_m = 16.0\nshadows = false\n",
    );
    let scene = load_scene(&path).unwrap();
    let from_scene = scene_render_options(&scene, None, None);
    assert!(from_scene.ao.enabled());
    assert_eq!(from_scene.ao.quality, AoQuality::High);
    assert_eq!(from_scene.ao.radius_m, 16.0);
    assert!(!from_scene.shadows);
    let overridden = scene_render_options(&scene, Some(AoQuality::Off), Some(4.0));
    assert!(!overridden.ao.enabled());
    assert_eq!(overridden.ao.radius_m, 4.0);
    // A scene without [shading] gets the defaults.
    let plain = write_scene(dir.path(), "plain.toml", "");
    let defaults = scene_render_options(&load_scene(&plain).unwrap(), None, None);
    assert_eq!(defaults.ao, heritage_lod::settings::AoSettings::default());
    assert!(defaults.shadows);
}

/// Pixels of a pre-passed render that may differ from the one-pass render: exact depth ties (see
/// `render::mesh_pipelines`), 0.01 % of the image. Measured: 1 pixel off by more than 8/255 on the
/// forest frame below, 8 on a Shennongjia frame at 1280×720.
const PREPASS_TIE_FRACTION: f64 = 1e-4;

#[test]
fn the_depth_prepass_changes_which_fragments_are_lit_not_the_image() {
    let gpu = Gpu::headless().unwrap_or_else(|e| panic!("GPU tests need an adapter: {e}"));
    for (name, s) in scenes() {
        if s.objects.models.is_empty() {
            continue;
        }
        // τ = 8 px: coarse levels and impostors, the instances the pre-pass is for.
        let techniques = Techniques {
            tau_px: 8.0,
            ..Techniques::default()
        };
        let mut headless = Headless::for_scene(&gpu, s).unwrap();
        let mut prepassed_somewhere = false;
        for (t, camera) in path_cameras(s, 3, (640, 360)) {
            let list = build_scene_draw_list(s, &camera, &techniques, t);
            let mut options = RenderOptions::default();
            let (with, with_stats) = headless
                .render_image(&gpu, &s.terrain, &camera, &list, &options)
                .unwrap();
            options.depth_prepass = false;
            let (without, without_stats) = headless
                .render_image(&gpu, &s.terrain, &camera, &list, &options)
                .unwrap();
            assert_eq!(without_stats.prepassed_instances, 0);
            assert!(
                !without_stats.static_layer_reused,
                "{name}: the layer was not redrawn"
            );
            prepassed_somewhere |= with_stats.prepassed_instances > 0;
            let off = with
                .pixels()
                .zip(without.pixels())
                .filter(|(a, b)| a.0.iter().zip(b.0).any(|(x, y)| x.abs_diff(y) > 8))
                .count();
            let allowed = (PREPASS_TIE_FRACTION * f64::from(with.width() * with.height())).ceil();
            assert!(
                off as f64 <= allowed,
                "{name} at t = {t:.1} s: {off} pixels differ with the depth pre-pass (at most {allowed})"
            );
        }
        if name == "forest" {
            assert!(prepassed_somewhere, "forest: no instance took the pre-pass");
        }
    }
}

/// Renders `scene` at `camera` after flying there through `before` (each drawn as a frame), with
/// a renderer of its own; returns the last image and what its shadow cache redrew.
fn render_after_flight(
    gpu: &Gpu,
    scene: &Scene,
    before: &[(f64, Camera)],
    (t, camera): (f64, Camera),
) -> (
    image::RgbaImage,
    Option<heritage_lod::render::object_shadow::ShadowCacheStats>,
) {
    let mut headless = Headless::for_scene(gpu, scene).unwrap();
    let mut visibility = heritage_lod::visibility::Visibility::default();
    let options = RenderOptions::default();
    let mut draw = |t: f64, camera: &Camera| {
        let list = visibility.build_for_scene(scene, camera, &Techniques::default(), t);
        headless
            .render_image(gpu, &scene.terrain, camera, &list, &options)
            .unwrap()
    };
    for (t, camera) in before {
        draw(*t, camera);
    }
    let (image, frame) = draw(t, &camera);
    (image, frame.shadow_cache)
}

/// The object shadow map is a cache: flown to a view, it redraws only the texels the windows
/// gained, and the frame is the frame a fresh renderer draws there; a new sun redraws it all.
#[test]
fn a_shadow_cache_flown_to_a_view_draws_what_a_fresh_one_draws_there() {
    let gpu = Gpu::headless().unwrap_or_else(|e| panic!("GPU tests need an adapter: {e}"));
    for name in ["forest", "temple"] {
        let s = scene(name);
        let path = s.camera_path.as_ref().unwrap();
        let t = path.keys[0].t_s + 0.5 * path.duration_s();
        let at = |t: f64| (t, path.camera_at(t, (640, 360)));
        let (fresh, fresh_stats) = render_after_flight(&gpu, s, &[], at(t));
        let fresh_stats = fresh_stats.expect("a scene with casters has a shadow cache");
        assert!(fresh_stats.full && (fresh_stats.fraction - 1.0).abs() < 1e-9);
        let flight: Vec<_> = (1..=4).rev().map(|k| at(t - 0.25 * f64::from(k))).collect();
        let (flown, flown_stats) = render_after_flight(&gpu, s, &flight, at(t));
        let flown_stats = flown_stats.unwrap();
        assert!(!flown_stats.full, "{name}: {flown_stats:?}");
        assert!(
            flown_stats.fraction < 0.25,
            "{name}: a quarter-second step redrew {:.1} % of the map",
            100.0 * flown_stats.fraction
        );
        let error = heritage_lod::bench::image_error::image_error(&fresh, &flown).unwrap();
        eprintln!("{name}: flown vs fresh {error:?}, flown redrew {flown_stats:?}");
        assert!(
            error.visible_fraction < 1e-4 && error.flip_mean < 1e-3,
            "{name}: the flown cache changed the frame: {error:?}"
        );
        // A new sun: everything is redrawn, by mesh levels while the sun may still be moving, and
        // with the trees' stamps again (redrawn whole) once it has rested three frames: that frame
        // is the new sun's as a fresh renderer draws it.
        let mut moved = s.clone();
        moved.sun_direction = Some(glam::Vec3::new(0.6, 0.5, -0.3).normalize());
        let (fresh_new_sun, _) = render_after_flight(&gpu, &moved, &[], at(t));
        let mut visibility = heritage_lod::visibility::Visibility::default();
        let mut headless = Headless::for_scene(&gpu, s).unwrap();
        let options = RenderOptions::default();
        let mut frames = Vec::new();
        for scene in [s, &moved, &moved, &moved] {
            let (t, camera) = at(t);
            let list = visibility.build_for_scene(scene, &camera, &Techniques::default(), t);
            frames.push(
                headless
                    .render_image(&gpu, &scene.terrain, &camera, &list, &options)
                    .unwrap(),
            );
        }
        let full: Vec<bool> = frames
            .iter()
            .map(|(_, f)| f.shadow_cache.unwrap().full)
            .collect();
        assert_eq!(
            full,
            [true, true, false, true],
            "{name}: the sun moved, then rested"
        );
        let (image, _) = frames.pop().unwrap();
        let error = heritage_lod::bench::image_error::image_error(&fresh_new_sun, &image).unwrap();
        assert!(error.visible_fraction < 1e-4, "{name}: {error:?}");
        assert!(
            heritage_lod::bench::image_error::image_error(&fresh, &image)
                .unwrap()
                .visible_fraction
                > 0.01,
            "{name}: the new sun's shadows fall elsewhere"
        );
    }
}
