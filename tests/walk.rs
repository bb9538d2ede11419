//! Walking and flying through the house as scripted input: the camera keeps out of the ground and
//! the walls, goes through the open front door, up the spiral stair, and stops at a wall.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use glam::{DVec3, Vec2};
use heritage_lod::app::fly::FlyInput;
use heritage_lod::app::motion::{
    Motion, Solids, BODY_RADIUS_M, FLY_CLEARANCE_M, MOST_DUCK_M, WALK_EYE_HEIGHT_M,
};
use heritage_lod::camera::Camera;
use heritage_lod::scene::collision::Collider;
use heritage_lod::scene::{bundled_scene_path, load_scene, Scene};

struct House {
    scene: Scene,
    collider: Collider,
    /// The model's origin in the world (its floor slab's top is at y = 0 of the model).
    origin: DVec3,
}

fn house() -> House {
    let scene = load_scene(&bundled_scene_path("house")).unwrap();
    let collider = Collider::for_objects(&scene.objects);
    let origin = scene.objects.buildings[0].instance.position_m;
    House {
        scene,
        collider,
        origin,
    }
}

impl House {
    fn solids(&self) -> Solids<'_> {
        Solids {
            terrain: &self.scene.terrain,
            objects: &self.collider,
        }
    }

    /// A walker standing at model (x, z) on `floor_y` (model), looking along `yaw_deg`.
    fn walker(&self, x: f64, floor_y: f64, z: f64, yaw_deg: f32) -> Camera {
        let eye = self.origin + DVec3::new(x, floor_y + WALK_EYE_HEIGHT_M, z);
        Camera::new(eye, yaw_deg, 0.0, (100, 100))
    }

    /// The eye in model coordinates.
    fn model(&self, camera: &Camera) -> DVec3 {
        camera.position_m - self.origin
    }
}

fn walking() -> Motion {
    Motion {
        walking: true,
        ..Motion::for_extent(1000.0)
    }
}

const FORWARD: FlyInput = FlyInput {
    forward: 1.0,
    right: 0.0,
    up: 0.0,
    fast: false,
    look_px: Vec2::ZERO,
};

/// Walks forward for `seconds` in frames of `dt`.
fn walk_for(house: &House, motion: &Motion, camera: &mut Camera, seconds: f32, dt: f32) {
    for _ in 0..(seconds / dt).round() as usize {
        motion.step(camera, &FORWARD, dt, house.solids());
    }
}

/// Walks toward each model-space waypoint (x, z) in turn, steering at it every frame; returns the
/// walker's feet height (model) after each frame.
fn walk_through(house: &House, camera: &mut Camera, waypoints: &[(f64, f64)]) -> Vec<f64> {
    let motion = walking();
    let mut heights = Vec::new();
    for &(x, z) in waypoints {
        for _ in 0..200 {
            let at = house.model(camera);
            let to = glam::DVec2::new(x - at.x, z - at.z);
            if to.length() < 0.12 {
                break;
            }
            // yaw 0 looks along −z, 90 along +x.
            camera.yaw_rad = (to.x.atan2(-to.y)) as f32;
            motion.step(camera, &FORWARD, 0.05, house.solids());
            heights.push(house.model(camera).y - WALK_EYE_HEIGHT_M);
        }
    }
    heights
}

#[test]
fn a_walker_goes_in_through_the_open_front_door_and_stops_at_the_closed_inner_door() {
    let house = house();
    // Outside the west wall, level with the front door (model x 0.16–0.35, z −5.51 to −4.49),
    // walking east for 10 s: 14 m if nothing stopped it.
    let mut camera = house.walker(-3.0, 0.0, -5.0, 90.0);
    walk_for(&house, &walking(), &mut camera, 10.0, 0.05);
    let at = house.model(&camera);
    assert!(at.x > 1.0, "did not get through the door: {at}");
    // The hall ends at the inner door Innentuer-1 (closed, x 7.41–7.51).
    assert!(
        at.x <= 7.41 - BODY_RADIUS_M + 0.02 && at.x > 6.5,
        "should stand just before the inner door: {at}"
    );
    assert!(at.z > -5.75 && at.z < -4.25, "left the hall: {at}");
    assert!(
        (at.y - WALK_EYE_HEIGHT_M).abs() < 0.05,
        "not on the ground floor: {at}"
    );
}

#[test]
fn a_walker_stops_at_a_wall_and_slides_along_it() {
    let house = house();
    // In the hall, facing the wall Wand-Int-ERDG-5 (z −4.25 to −4.01, x 0.30–3.80) to the south.
    let mut camera = house.walker(2.0, 0.0, -5.0, 180.0);
    walk_for(&house, &walking(), &mut camera, 5.0, 0.05);
    let at = house.model(&camera);
    let stop = -4.25 - BODY_RADIUS_M;
    assert!(at.z <= stop + 0.02 && at.z > stop - 0.1, "{at}");
    assert!(
        (at.x - 2.0).abs() < 0.05,
        "walking straight at it does not slide: {at}"
    );
    // Half towards the wall, half along it (east): it slides east and stays off the wall.
    camera.yaw_rad = 135f32.to_radians();
    walk_for(&house, &walking(), &mut camera, 1.0, 0.05);
    let slid = house.model(&camera);
    assert!(
        slid.x > at.x + 0.5,
        "did not slide along the wall: {at} → {slid}"
    );
    assert!(slid.z <= stop + 0.03, "went into the wall: {slid}");
}

#[test]
fn a_walker_climbs_the_spiral_stair_to_the_upper_floor() {
    let house = house();
    // The Wendeltreppe turns about (7.41, −3.05): treads from 0.18 m on its west side, south, east,
    // to 2.65 m on its north side; the upper floor's slab is at 2.70 m west of x = 7.44.
    let mut camera = house.walker(6.76, 0.0, -3.6, 180.0);
    let heights = walk_through(
        &house,
        &mut camera,
        &[
            (6.80, -3.05),
            (6.85, -2.75),
            (7.05, -2.5),
            (7.35, -2.45),
            (7.7, -2.55),
            (8.0, -2.8),
            (8.12, -3.1),
            (8.05, -3.4),
            (7.8, -3.65),
            (7.3, -3.75),
            (6.8, -3.75),
        ],
    );
    let feet = house.model(&camera).y - WALK_EYE_HEIGHT_M;
    assert!(
        (feet - 2.70).abs() < 0.03,
        "feet at {feet} m, not on the upper floor"
    );
    // Never down by a riser (0.176 m; a foot may find a stringer's slope between treads), never
    // up by more than a step.
    for pair in heights.windows(2) {
        assert!(
            pair[1] >= pair[0] - 0.1 && pair[1] - pair[0] <= 0.45,
            "a step down or a jump on the way up: {pair:?}"
        );
    }
}

#[test]
fn a_walker_ducks_under_the_slab_edge_over_the_stair() {
    let house = house();
    // Standing on the tread at 1.06 m under the upper floor's edge (slab bottom 2.50 m): 1.44 m
    // of head room, so the eye comes down, but not by more than a step.
    let mut camera = house.walker(7.2, 1.06, -2.5, 90.0);
    Motion { ..walking() }.step(&mut camera, &FlyInput::default(), 0.05, house.solids());
    let eye = house.model(&camera).y;
    assert!(
        (1.06 + WALK_EYE_HEIGHT_M - MOST_DUCK_M - 1e-3..2.5).contains(&eye),
        "eye {eye}"
    );
}

#[test]
fn flying_never_goes_under_the_terrain_or_through_a_wall_unless_ghost() {
    let house = house();
    let hm = &house.scene.terrain.heightmap;
    let motion = Motion::for_extent(20_000.0);
    // Dive at the ground west of the house at full speed for 20 s.
    let mut camera = Camera::new(
        house.origin + DVec3::new(-40.0, 60.0, 30.0),
        200.0,
        -70.0,
        (100, 100),
    );
    let dive = FlyInput {
        forward: 1.0,
        fast: true,
        ..FlyInput::default()
    };
    for frame in 0..400 {
        motion.step(&mut camera, &dive, 0.05, house.solids());
        let p = camera.position_m;
        let ground = hm.height_at_world(p.x, p.z).unwrap();
        assert!(
            p.y >= ground + FLY_CLEARANCE_M - 1e-6,
            "under the ground at frame {frame}: {p}"
        );
    }
    // Fly east into the west wall (model x 0–0.30) away from its door, at 1.5 m.
    let start = DVec3::new(-3.0, 1.5, -2.0);
    let mut camera = Camera::new(house.origin + start, 90.0, 0.0, (100, 100));
    for _ in 0..100 {
        motion.step(&mut camera, &FORWARD, 0.05, house.solids());
    }
    let at = house.model(&camera);
    // It stops a body's radius short of the first surface ahead (the wall, or a window's glass
    // set into it).
    let ahead = house
        .collider
        .first_hit(camera.position_m, DVec3::X, 2.0)
        .expect("the wall is ahead")
        .0;
    assert!(
        (ahead - BODY_RADIUS_M).abs() < 0.02 && at.x < 0.3,
        "{at}, {ahead} m from the wall"
    );
    let ghost = Motion {
        ghost: true,
        ..motion
    };
    for _ in 0..100 {
        ghost.step(&mut camera, &FORWARD, 0.05, house.solids());
    }
    assert!(house.model(&camera).x > 3.0, "ghost mode passes through");
}

#[test]
fn speeds_follow_the_height_and_the_mode_and_scroll_changes_the_current_one() {
    let mut motion = Motion::for_extent(20_000.0);
    assert!((motion.fly_speed_mps(Some(300.0)) - 150.0).abs() < 1e-9);
    assert!(
        (motion.fly_speed_mps(Some(1.7)) - 2.0).abs() < 1e-9,
        "the slowest flight"
    );
    assert!(
        (motion.fly_speed_mps(Some(1e6)) - 1000.0).abs() < 1e-9,
        "capped by the scene's size"
    );
    motion.walking = true;
    assert!(
        (motion.walk_speed_mps() - 1.4).abs() < 1e-6,
        "a person's pace"
    );
    motion.change_speed(2.0);
    assert!((motion.walk_speed_mps() - 1.4 * 1.5625).abs() < 1e-5);
    assert_eq!(motion.fly_factor, 1.0, "walking's speed is its own");
    motion.walking = false;
    motion.change_speed(-1.0);
    assert!((motion.fly_speed_mps(Some(300.0)) - 120.0).abs() < 1e-4);
}

#[test]
fn a_walker_follows_the_terrain_around_the_house() {
    let house = house();
    let hm = &house.scene.terrain.heightmap;
    // From high above a slope, walk in circles: the eye comes down to the ground and follows it.
    let mut camera = Camera::new(
        house.origin + DVec3::new(60.0, 2000.0, 60.0),
        0.0,
        -20.0,
        (100, 100),
    );
    let motion = walking();
    for step in 0..400 {
        let input = FlyInput {
            forward: 1.0,
            fast: true,
            look_px: Vec2::new(if step % 50 == 0 { 80.0 } else { 0.0 }, 0.0),
            ..FlyInput::default()
        };
        motion.step(&mut camera, &input, 0.1, house.solids());
        let p = camera.position_m;
        let ground = hm.height_at_world(p.x, p.z).unwrap();
        assert!(
            p.y >= ground + WALK_EYE_HEIGHT_M - 0.4 - 1e-6,
            "eye below the terrain at step {step}"
        );
        assert!(
            p.y < ground + WALK_EYE_HEIGHT_M + 0.5,
            "floating at step {step}: {p}"
        );
    }
}

#[test]
fn a_walker_stops_at_a_tree_trunk_and_a_ghost_flies_through_it() {
    let scene = load_scene(&bundled_scene_path("forest")).unwrap();
    let collider = Collider::for_objects(&scene.objects);
    assert_eq!(collider.trunks().len(), scene.objects.trees.len());
    let solids = Solids {
        terrain: &scene.terrain,
        objects: &collider,
    };
    let trunk = collider.trunks()[0];
    assert!(
        (0.1..1.0).contains(&trunk.radius_m),
        "a broadleaf's trunk: {trunk:?}"
    );
    let (x, z) = (trunk.centre_m.x - 3.0, trunk.centre_m.y);
    let ground = scene.terrain.heightmap.height_at_world(x, z).unwrap();
    let mut camera = Camera::new(
        DVec3::new(x, ground + WALK_EYE_HEIGHT_M, z),
        90.0,
        0.0,
        (100, 100),
    );
    for _ in 0..100 {
        walking().step(&mut camera, &FORWARD, 0.05, solids);
    }
    let gap = trunk.centre_m.x - camera.position_m.x;
    assert!(
        gap >= trunk.radius_m + BODY_RADIUS_M - 0.03 && gap < trunk.radius_m + BODY_RADIUS_M + 0.2,
        "stopped {gap} m from the trunk's axis (radius {})",
        trunk.radius_m
    );
    // Flying at the same height stops there too; a ghost passes.
    let flying = Motion::for_extent(20_000.0);
    let mut camera = Camera::new(DVec3::new(x, ground + 1.2, z), 90.0, 0.0, (100, 100));
    for _ in 0..40 {
        flying.step(&mut camera, &FORWARD, 0.05, solids);
    }
    assert!(
        camera.position_m.x < trunk.centre_m.x - trunk.radius_m,
        "flew into the trunk"
    );
    let ghost = Motion {
        ghost: true,
        ..flying
    };
    for _ in 0..40 {
        ghost.step(&mut camera, &FORWARD, 0.05, solids);
    }
    assert!(
        camera.position_m.x > trunk.centre_m.x + trunk.radius_m,
        "a ghost passes"
    );
}
