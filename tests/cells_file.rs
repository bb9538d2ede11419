//! Hand-authored cells (`scene::cells_file`): the temple's file is checked against the model itself by
//! ray casts (every unobstructed line of sight between the courtyard and the outdoors must cross a
//! portal that admits it), and bad files are refused with the file, the entry and the line.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use glam::{DVec3, Vec3};
use heritage_lod::mesh::bvh::TriangleBvh;
use heritage_lod::rng::Rng;
use heritage_lod::scene::cpg::{Cpg, Location, OUTDOORS};
use heritage_lod::scene::{bundled_scene_path, load_scene, Scene};

/// Every drawn building triangle of the scene, relative to `origin` (the BVH works in f32).
fn building_bvh(scene: &Scene, origin: DVec3) -> TriangleBvh {
    let mut tris = Vec::new();
    for b in &scene.objects.buildings {
        let mesh = &scene.objects.models[b.instance.model as usize].chain.levels[0].mesh;
        let world = |i: u32| {
            let p = Vec3::from_array(mesh.vertices[i as usize].position);
            (b.instance.to_world(p) - origin).as_vec3()
        };
        for t in mesh.indices.chunks_exact(3) {
            tris.push([world(t[0]), world(t[1]), world(t[2])]);
        }
    }
    TriangleBvh::new(tris)
}

/// Points on the triangles of the parts that portal culling may remove (those inside a cell).
fn points_in_cells(scene: &Scene, rng: &mut Rng, count: usize) -> Vec<(usize, DVec3)> {
    let mut tris = Vec::new();
    for b in &scene.objects.buildings {
        let Some(cell) = b.cell else { continue };
        let mesh = &scene.objects.models[b.instance.model as usize].chain.levels[0].mesh;
        for t in mesh.indices.chunks_exact(3) {
            let p = [t[0], t[1], t[2]].map(|i| {
                b.instance
                    .to_world(Vec3::from_array(mesh.vertices[i as usize].position))
            });
            tris.push((cell, p));
        }
    }
    assert!(!tris.is_empty(), "no part of the temple lies in a cell");
    (0..count)
        .map(|_| {
            let (cell, [a, b, c]) = tris[(rng.next_u64() % tris.len() as u64) as usize];
            let (mut u, mut v) = (rng.range_f64(0.0, 1.0), rng.range_f64(0.0, 1.0));
            if u + v > 1.0 {
                (u, v) = (1.0 - u, 1.0 - v);
            }
            (cell, a + (b - a) * u + (c - a) * v)
        })
        .collect()
}

/// Does the segment from `a` to `b` pass through the box?
fn segment_hits_box(a: DVec3, b: DVec3, lo: DVec3, hi: DVec3) -> bool {
    let d = b - a;
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for k in 0..3 {
        if d[k].abs() < 1e-12 {
            if a[k] < lo[k] || a[k] > hi[k] {
                return false;
            }
            continue;
        }
        let (mut ta, mut tb) = ((lo[k] - a[k]) / d[k], (hi[k] - a[k]) / d[k]);
        if ta > tb {
            std::mem::swap(&mut ta, &mut tb);
        }
        t0 = t0.max(ta);
        t1 = t1.min(tb);
        if t0 > t1 {
            return false;
        }
    }
    true
}

/// True when some portal between the eye's cell and the target's cell admits the eye and lies on
/// the line of sight (the graph here is one cell deep: the courtyard and the outdoors).
fn crosses_a_portal(cpg: &Cpg, eye_cell: usize, eye: DVec3, target_cell: usize, p: DVec3) -> bool {
    cpg.portals.iter().any(|portal| {
        let joins =
            portal.cells == [eye_cell, target_cell] || portal.cells == [target_cell, eye_cell];
        let admitted = portal
            .entry
            .is_none_or(|e| e.cell != target_cell || e.admits(eye));
        joins && admitted && segment_hits_box(eye, p, portal.min_m, portal.max_m)
    })
}

#[test]
fn every_line_of_sight_into_or_out_of_the_temple_courtyard_crosses_a_portal() {
    let scene = load_scene(&bundled_scene_path("temple")).unwrap();
    let cpg = scene.objects.cpg.as_ref().expect("the temple has cells");
    let site = scene.objects.buildings[0].instance.position_m;
    let bvh = building_bvh(&scene, site);
    let hm = &scene.terrain.heightmap;
    let ground = |x: f64, z: f64| hm.height_at_world(x, z).unwrap_or(site.y);
    let mut rng = Rng::new(3);
    let courtyard = cpg
        .cells
        .iter()
        .position(|c| c.name == "courtyard")
        .unwrap();
    let (clo, chi) = cpg.cells[courtyard].boxes[0];

    // Eyes outdoors: half close to the walls and low, half anywhere within 150 m up to 80 m high.
    let mut outside_eyes = Vec::new();
    while outside_eyes.len() < 1000 {
        let near = outside_eyes.len() % 2 == 0;
        let reach = if near { 60.0 } else { 150.0 };
        let x = site.x + rng.range_f64(-reach, reach);
        let z = site.z + rng.range_f64(-reach, reach);
        let y = ground(x, z) + rng.range_f64(0.3, if near { 15.0 } else { 80.0 });
        let eye = DVec3::new(x, y, z);
        if cpg.locate(eye) == Location::Cell(OUTDOORS) {
            outside_eyes.push(eye);
        }
    }
    // Eyes in the courtyard (anywhere in its box above the ground), and outdoor points all around.
    let mut inside_eyes = Vec::new();
    while inside_eyes.len() < 500 {
        let p = DVec3::new(
            rng.range_f64(clo.x, chi.x),
            rng.range_f64(site.y + 0.3, chi.y),
            rng.range_f64(clo.z, chi.z),
        );
        if cpg.locate(p) == Location::Cell(courtyard) {
            inside_eyes.push(p);
        }
    }
    let mut outdoor_points = Vec::new();
    while outdoor_points.len() < 600 {
        let x = site.x + rng.range_f64(-250.0, 250.0);
        let z = site.z + rng.range_f64(-250.0, 250.0);
        let p = DVec3::new(x, ground(x, z) + rng.range_f64(0.0, 30.0), z);
        if cpg.locate(p) == Location::Cell(OUTDOORS) {
            outdoor_points.push(p);
        }
    }
    let in_cells = points_in_cells(&scene, &mut rng, 600);

    let mut tested = 0u32;
    let mut clear = 0u32;
    let mut leaks = Vec::new();
    let mut check = |eye: DVec3, eye_cell: usize, p: DVec3, p_cell: usize| {
        tested += 1;
        let d = (p - eye).as_vec3();
        let len = d.length();
        // Stop short of the target's own surface.
        if bvh.any_hit((eye - site).as_vec3(), d / len, len - 0.01) {
            return;
        }
        clear += 1;
        if !crosses_a_portal(cpg, eye_cell, eye, p_cell, p) && leaks.len() < 12 {
            leaks.push(format!(
                "eye {:.2?} -> {:.2?} (model space)",
                (eye - site).to_array(),
                (p - site).to_array()
            ));
        }
    };
    for &eye in &outside_eyes {
        for &(cell, p) in &in_cells {
            check(eye, OUTDOORS, p, cell);
        }
    }
    for &eye in &inside_eyes {
        for &p in &outdoor_points {
            check(eye, courtyard, p, OUTDOORS);
        }
    }
    eprintln!(
        "{tested} lines of sight, {clear} unobstructed, {} leaks",
        leaks.len()
    );
    assert!(
        clear > 10_000,
        "only {clear} of {tested} lines of sight are clear: the check checks little"
    );
    assert!(
        leaks.is_empty(),
        "lines of sight crossing no portal:\n{}",
        leaks.join("\n")
    );
}

fn scene_with_cells(dir: &std::path::Path, cells: &str, extra: &str) -> std::path::PathBuf {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let cells_path = dir.join("hall.cells.toml");
    std::fs::write(&cells_path, cells).unwrap();
    let scene = dir.join("scene.toml");
    let text = format!(
        "[terrain]\nheightmap = {:?}\n[[building]]\nmodel = {:?}\nground_m = [2000.0, 2000.0]\ncells = {:?}\n{extra}",
        root.join("assets/terrain/jacksboro_fault_dem_403x344.png").display().to_string(),
        root.join("assets/models/pybullet_samurai_monastry.glb").display().to_string(),
        cells_path.display().to_string(),
    );
    std::fs::write(&scene, text).unwrap();
    scene
}

#[test]
fn bad_cells_files_name_the_file_the_entry_and_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let cell = "[[cell]]\nname = \"court\"\nbox = [[0.0, 0.0, 0.0], [10.0, 5.0, 10.0]]\n";
    let cases: [(&str, String, &str, Vec<&str>); 7] = [
        ("syntax", "[[cell]]\nname = \"court\"\nbox = [[0.0, 0.0, 0.0], [1.0, 1.0]]\n".into(), "", vec!["line 3", "box"]),
        ("unknown key", format!("{cell}[[portal]]\nname = \"door\"\ncell = \"court\"\nbox = [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]\nwidth = 2\n"), "", vec!["line 8", "width"]),
        ("no such cell", format!("{cell}[[portal]]\nname = \"door\"\ncell = \"hall\"\nbox = [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]\n"), "", vec!["[[portal]] 1 (door)", "no cell named \"hall\""]),
        ("bad face", format!("{cell}[[portal]]\nname = \"door\"\ncell = \"court\"\nface = \"+w\"\nbox = [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]\n"), "", vec!["[[portal]] 1 (door)", "\"+w\""]),
        ("inverted box", "[[cell]]\nname = \"court\"\nbox = [[0.0, 6.0, 0.0], [10.0, 5.0, 10.0]]\n".into(), "", vec!["[[cell]] 1 (court)", "min above max"]),
        ("no cells", "".into(), "", vec!["no [[cell]]"]),
        ("both kinds", cell.into(), "portals = \"x.json\"\n", vec!["[[building]] 1", "give at most one of `portals`, `cells`"]),
    ];
    for (label, cells, extra, needles) in cases {
        let path = scene_with_cells(dir.path(), &cells, extra);
        let message = match load_scene(&path) {
            Ok(_) => panic!("{label}: loaded"),
            Err(e) => format!("{e:#}"),
        };
        for n in needles {
            assert!(message.contains(n), "{label}: {message:?} lacks {n:?}");
        }
        if label != "both kinds" {
            assert!(message.contains("hall.cells.toml"), "{label}: {message}");
        }
    }
    // A missing cells file names itself.
    let path = scene_with_cells(dir.path(), cell, "");
    std::fs::remove_file(dir.path().join("hall.cells.toml")).unwrap();
    let message = format!("{:#}", load_scene(&path).err().unwrap());
    assert!(
        message.contains("hall.cells.toml") && message.contains("cannot read"),
        "{message}"
    );
}
