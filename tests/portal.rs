//! Portal culling: traversal on hand-built graphs, and the FZK-Haus graph built from its IFC parts.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use glam::DVec3;
use heritage_lod::camera::Camera;
use heritage_lod::scene::cpg::{Cell, Cpg, Location, Portal, OUTDOORS};
use heritage_lod::scene::{bundled_scene_path, load_scene};
use heritage_lod::visibility::portal::traverse;

fn cell(name: &str, lo: [f64; 3], hi: [f64; 3]) -> Cell {
    Cell {
        name: name.into(),
        boxes: vec![(DVec3::from_array(lo), DVec3::from_array(hi))],
    }
}

fn portal(a: usize, b: usize, lo: [f64; 3], hi: [f64; 3]) -> Portal {
    Portal {
        name: format!("{a}-{b}"),
        cells: [a, b],
        min_m: DVec3::from_array(lo),
        max_m: DVec3::from_array(hi),
        entry: None,
    }
}

/// Three rooms in a row along −z (north), 10 m each, doors 2 m wide in the walls between them, and
/// the last room's far door leading outdoors.
fn corridor() -> Cpg {
    let mut g = Cpg::new();
    g.cells.push(cell("A", [0.0, 0.0, -10.0], [10.0, 3.0, 0.0]));
    g.cells
        .push(cell("B", [0.0, 0.0, -20.0], [10.0, 3.0, -10.0]));
    g.cells
        .push(cell("C", [0.0, 0.0, -30.0], [10.0, 3.0, -20.0]));
    g.portals
        .push(portal(1, 2, [4.0, 0.0, -10.1], [6.0, 2.0, -9.9]));
    g.portals
        .push(portal(2, 3, [4.0, 0.0, -20.1], [6.0, 2.0, -19.9]));
    g.portals
        .push(portal(3, OUTDOORS, [4.0, 0.0, -30.1], [6.0, 2.0, -29.9]));
    g.enclosures
        .push((DVec3::new(-0.5, -0.5, -30.5), DVec3::new(10.5, 3.5, 0.5)));
    g
}

fn looking_north(x: f64, z: f64) -> Camera {
    Camera::new(DVec3::new(x, 1.5, z), 0.0, 0.0, (640, 360))
}

#[test]
fn a_chain_of_doors_narrows_the_view_and_reaches_outdoors() {
    let g = corridor();
    let view = traverse(&g, &looking_north(5.0, -2.0)).unwrap();
    assert_eq!(view.camera_cell, 1);
    for c in [1, 2, 3, OUTDOORS] {
        assert!(!view.regions[c].is_empty(), "cell {c} not reached");
    }
    // Straight ahead through all the doors: visible. Far off to the side outdoors: culled.
    assert!(view.visible(
        OUTDOORS,
        DVec3::new(4.5, 0.0, -60.0),
        DVec3::new(5.5, 1.0, -59.0)
    ));
    assert!(!view.visible(
        OUTDOORS,
        DVec3::new(-80.0, 0.0, -60.0),
        DVec3::new(-79.0, 1.0, -59.0)
    ));
    // In room C, a box beside the door line is hidden by the wall between B and C.
    assert!(!view.visible(3, DVec3::new(0.2, 2.5, -21.0), DVec3::new(0.5, 2.9, -20.5)));
}

#[test]
fn cycles_end_and_the_camera_outside_every_cell_sees_in_through_doors() {
    let mut g = corridor();
    // A second door A–C makes a cycle A–B–C–A.
    g.portals
        .push(portal(1, 3, [9.9, 0.0, -9.0], [10.1, 2.0, -1.0]));
    let view = traverse(&g, &looking_north(5.0, -2.0)).unwrap();
    assert!(
        view.portals_visited < 200,
        "the cycle was not cut: {}",
        view.portals_visited
    );
    // Outdoors, looking into the north door from outside.
    let outside = Camera::new(DVec3::new(5.0, 1.5, -40.0), 180.0, 0.0, (640, 360));
    assert_eq!(g.locate(outside.position_m), Location::Cell(OUTDOORS));
    let view = traverse(&g, &outside).unwrap();
    assert!(!view.regions[3].is_empty());
    assert!(view.visible(
        OUTDOORS,
        DVec3::new(-10.0, 0.0, -20.0),
        DVec3::new(-9.0, 1.0, -19.0)
    ));
}

#[test]
fn a_camera_in_a_wall_or_on_a_portal_plane_is_handled_conservatively() {
    let g = corridor();
    // Inside the enclosure but in no cell (in a wall): no portal culling at all.
    assert_eq!(g.locate(DVec3::new(10.2, 1.5, -5.0)), Location::Unknown);
    assert!(traverse(&g, &looking_north(10.2, -5.0)).is_none());
    // Exactly on the door plane between A and B: everything beyond stays visible.
    let view = traverse(&g, &looking_north(5.0, -10.0)).unwrap();
    assert!(view.visible(2, DVec3::new(0.5, 0.0, -19.0), DVec3::new(1.0, 1.0, -18.0)));
}

#[test]
fn a_portal_behind_the_camera_leads_nowhere_visible() {
    let g = corridor();
    // In room B looking south (back towards A) the door to C is behind: C's contents are culled unless
    // they project into view, which they cannot.
    let camera = Camera::new(DVec3::new(5.0, 1.5, -12.0), 180.0, 0.0, (640, 360));
    let view = traverse(&g, &camera).unwrap();
    assert!(!view.visible(3, DVec3::new(1.0, 0.0, -29.0), DVec3::new(9.0, 2.0, -21.0)));
}

#[test]
fn the_house_graph_has_its_rooms_doors_and_windows() {
    let scene = load_scene(&bundled_scene_path("house")).unwrap();
    let g = scene
        .objects
        .cpg
        .as_ref()
        .expect("the house scene has cells");
    assert_eq!(g.cells.len(), 1 + 7, "outdoors + 7 rooms");
    assert!(g.portals.len() >= 16, "{} portals", g.portals.len());
    let b = &scene.objects.buildings[0].instance;
    // The hall (Flur) spans x 0.3..7.41, z −5.75..−4.01 in the model.
    let hall = b.position_m + DVec3::new(2.0, 1.5, -5.0);
    let Location::Cell(c) = g.locate(hall) else {
        panic!("the hall is in no cell")
    };
    assert!(
        g.cells[c].name.starts_with("IfcSpace#199794"),
        "{}",
        g.cells[c].name
    );
    let camera = Camera::new(hall, 90.0, 0.0, (640, 360));
    let view = traverse(g, &camera).unwrap();
    assert!(
        !view.regions[OUTDOORS].is_empty(),
        "the front door should show the outdoors"
    );
    // From the hall most of the outdoors is out of every opening's sight.
    let techniques = heritage_lod::visibility::Techniques {
        portal: true,
        ..Default::default()
    };
    let list = heritage_lod::visibility::build_scene_draw_list(&scene, &camera, &techniques, 0.0);
    assert!(list.stats.stages.portal);
    assert_eq!(list.stats.camera_cell, Some(c));
    assert!(
        list.stats.portal_terrain_culled * 4
            > list.stats.portal_terrain_culled + list.stats.terrain_nodes,
        "only {} of {} terrain nodes culled",
        list.stats.portal_terrain_culled,
        list.stats.portal_terrain_culled + list.stats.terrain_nodes
    );
}

#[test]
fn a_face_portal_is_entered_only_from_outside_its_face() {
    // A walled yard open to the sky: the sky portal lies in the yard's top face (+y).
    let mut g = Cpg::new();
    g.cells
        .push(cell("yard", [0.0, 0.0, -20.0], [20.0, 30.0, 0.0]));
    let mut sky = portal(1, OUTDOORS, [0.0, 29.9, -20.0], [20.0, 30.0, 0.0]);
    sky.entry = Some(heritage_lod::scene::cpg::Entry {
        cell: 1,
        normal: DVec3::Y,
        offset: 30.0,
    });
    g.portals.push(sky);
    let inside = (DVec3::new(9.0, 1.0, -11.0), DVec3::new(11.0, 3.0, -9.0));
    // From below the top face (outside the yard, beside it), looking across: the sky portal's box
    // is on screen, but sight cannot enter the yard downwards through it from below.
    let low = Camera::new(DVec3::new(10.0, 20.0, 40.0), 0.0, -20.0, (640, 360));
    let view = traverse(&g, &low).unwrap();
    assert_eq!(view.camera_cell, OUTDOORS);
    assert!(
        view.regions[1].is_empty(),
        "entered the yard from below its top face"
    );
    assert!(!view.visible(1, inside.0, inside.1));
    // Without the face, the same box would let it in (the region rule alone is weaker).
    let mut open = g.clone();
    open.portals[0].entry = None;
    assert!(!traverse(&open, &low).unwrap().regions[1].is_empty());
    // From above the top face: seen into, and the box on the yard floor is visible.
    let high = Camera::new(DVec3::new(10.0, 60.0, 5.0), 0.0, -75.0, (640, 360));
    let view = traverse(&g, &high).unwrap();
    assert!(view.visible(1, inside.0, inside.1));
    // From inside, sight leaves through the face: the outdoors above is reached.
    let up = Camera::new(DVec3::new(10.0, 2.0, -10.0), 0.0, 60.0, (640, 360));
    let view = traverse(&g, &up).unwrap();
    assert_eq!(view.camera_cell, 1);
    assert!(!view.regions[OUTDOORS].is_empty());
}

#[test]
fn a_camera_in_a_doorway_nearer_than_the_near_plane_still_sees_through_it() {
    // A door 4 cm thick, and the eye 3 cm in front of it: the whole door box lies nearer than the
    // near plane (10 cm), yet every line of sight through the doorway crosses it.
    let mut g = Cpg::new();
    g.cells.push(cell("A", [0.0, 0.0, -10.0], [10.0, 3.0, 0.0]));
    g.cells
        .push(cell("B", [0.0, 0.0, -20.0], [10.0, 3.0, -10.04]));
    g.portals
        .push(portal(1, 2, [4.0, 0.0, -10.04], [6.0, 2.5, -10.0]));
    g.enclosures
        .push((DVec3::new(-0.5, -0.5, -20.5), DVec3::new(10.5, 3.5, 0.5)));
    for eye_z in [-9.97, -9.99, -9.9999] {
        let camera = Camera::new(DVec3::new(5.0, 1.5, eye_z), 0.0, 0.0, (640, 360));
        assert!(camera.near_m >= 0.05);
        let view = traverse(&g, &camera).unwrap();
        assert!(
            view.visible(2, DVec3::new(4.5, 0.5, -15.0), DVec3::new(5.5, 1.5, -14.0)),
            "eye at z = {eye_z}: the room behind the door was culled"
        );
    }
}
