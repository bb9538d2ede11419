//! The viewer's camera moving through the scene: a speed that fits where it is (height above the
//! ground when flying, a person's pace when walking) and collisions with the terrain, the
//! buildings' triangles and the trees' trunks, so a newcomer never ends up under the ground or
//! inside a wall. Pure functions of the input, the elapsed time and the scene, so scripted walks can
//! test them.

use glam::{DVec3, Vec2};

use super::fly::{update, FlyInput, FlySettings};
use crate::camera::Camera;
use crate::scene::collision::Collider;
use crate::terrain::Terrain;

/// Eye height above the floor when walking, metres: a standing adult.
pub const WALK_EYE_HEIGHT_M: f64 = 1.7;
/// Walking pace, metres per second, and how much faster Shift runs.
pub const WALK_SPEED_MPS: f32 = 1.4;
pub const RUN_FACTOR: f32 = 2.5;
/// A step this high or lower is climbed (a stair's riser, a kerb); a higher edge is a wall.
pub const STEP_UP_M: f64 = 0.45;
/// Heights above the feet at which walls and furniture stop a walker (knee to chest). Above that the
/// walker ducks: under a low ceiling (a stair's slab edge) the eye comes down to at most
/// [`MOST_DUCK_M`] less than standing, so the feet are still found on the next frame.
const BODY_HEIGHTS_M: [f64; 3] = [STEP_UP_M + 0.01, 0.75, 1.1];
/// How far below a ceiling the eye stays, and how far at most the walker ducks.
const HEAD_ROOM_M: f64 = 0.15;
pub const MOST_DUCK_M: f64 = 0.4;
/// How far from the body's axis a foot finds the floor, metres.
const FOOT_REACH_M: f64 = 0.15;
/// How close the eye (or the walker's body axis) comes to a wall, metres.
pub const BODY_RADIUS_M: f64 = 0.25;
/// The flying eye stays this far above the terrain surface, metres.
pub const FLY_CLEARANCE_M: f64 = 1.0;
/// Below this cosine between the motion and a surface's normal, the body's clearance from it is
/// not kept whole (a ray along the motion would have to reach too far).
const GRAZING_COSINE: f64 = 0.3;
/// A walker's step is cut into pieces no longer than this, metres, so no wall is stepped through.
const SUBSTEP_M: f64 = 0.1;
/// Flying speed per metre of height above the ground, per second (150 m/s at 300 m, as before
/// it followed the height), and the slowest flight.
const FLY_SPEED_PER_M_HEIGHT: f64 = 0.5;
const FLY_MIN_MPS: f64 = 2.0;

/// What a scroll notch or +/− multiplies a speed by.
pub const SPEED_STEP: f32 = 1.25;

/// The scene's solid parts.
#[derive(Clone, Copy)]
pub struct Solids<'a> {
    /// The ground (a streamed terrain's from its finest loaded tiles).
    pub terrain: &'a Terrain,
    /// The buildings' triangles and the trees' trunks.
    pub objects: &'a Collider,
}

impl Solids<'_> {
    /// The terrain's height under (x, z); `None` off its data.
    fn terrain_m(&self, at: DVec3) -> Option<f64> {
        self.terrain.ground_height_m(at.x, at.z)
    }

    /// Height of the ground under `at`: the highest building surface below it within `depth_m`, or
    /// the terrain, whichever is higher.
    fn ground_m(&self, at: DVec3, depth_m: f64) -> Option<f64> {
        let floor = self.objects.floor_below(at, depth_m);
        match (floor, self.terrain_m(at)) {
            (Some(f), Some(t)) => Some(f.max(t)),
            (f, t) => f.or(t),
        }
    }
}

/// How the camera moves: mode, the user's speed factors and the scene's speed cap.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motion {
    /// G: walk on the ground and the floors instead of flying.
    pub walking: bool,
    /// C: fly through everything.
    pub ghost: bool,
    /// The user's factors on the flying and walking speeds (scroll, +/−).
    pub fly_factor: f32,
    pub walk_factor: f32,
    /// The fastest flight before Shift, metres per second: a twentieth of the scene's extent.
    pub max_fly_mps: f64,
    pub look_rad_per_px: f32,
}

impl Motion {
    /// For a scene `extent_m` across.
    pub fn for_extent(extent_m: f64) -> Self {
        Self {
            walking: false,
            ghost: false,
            fly_factor: 1.0,
            walk_factor: 1.0,
            max_fly_mps: (extent_m / 20.0).max(FLY_MIN_MPS * 5.0),
            look_rad_per_px: FlySettings::default().look_rad_per_px,
        }
    }

    /// Flying speed at `height_m` above the ground (unknown: the cap), metres per second.
    pub fn fly_speed_mps(&self, height_m: Option<f64>) -> f64 {
        let base = height_m.map_or(self.max_fly_mps, |h| {
            (h * FLY_SPEED_PER_M_HEIGHT).clamp(FLY_MIN_MPS, self.max_fly_mps)
        });
        base * f64::from(self.fly_factor)
    }

    pub fn walk_speed_mps(&self) -> f64 {
        f64::from(WALK_SPEED_MPS * self.walk_factor)
    }

    /// Scroll or +/−: the current mode's speed times [`SPEED_STEP`]^`notches`.
    pub fn change_speed(&mut self, notches: f32) {
        let factor = if self.walking {
            &mut self.walk_factor
        } else {
            &mut self.fly_factor
        };
        *factor = (*factor * SPEED_STEP.powf(notches)).clamp(1e-3, 1e3);
    }

    /// The speed now, metres per second, for the status line.
    pub fn speed_now_mps(&self, camera: &Camera, solids: Solids<'_>) -> f64 {
        if self.walking {
            self.walk_speed_mps()
        } else {
            self.fly_speed_mps(height_above_ground_m(camera.position_m, solids))
        }
    }

    /// Advances the camera by `dt_s` seconds of input, in the current mode.
    pub fn step(&self, camera: &mut Camera, input: &FlyInput, dt_s: f32, solids: Solids<'_>) {
        if self.walking {
            self.walk(camera, input, dt_s, solids);
        } else {
            self.fly(camera, input, dt_s, solids);
        }
    }

    fn fly(&self, camera: &mut Camera, input: &FlyInput, dt_s: f32, solids: Solids<'_>) {
        let before = camera.position_m;
        let speed = self.fly_speed_mps(height_above_ground_m(before, solids));
        let settings = FlySettings {
            speed_mps: speed as f32,
            look_rad_per_px: self.look_rad_per_px,
        };
        update(camera, input, &settings, dt_s);
        if self.ghost {
            return;
        }
        let wanted = camera.position_m - before;
        let mut at = slide(before, wanted, |at, dir, max| {
            solids.objects.first_hit(at, dir, max)
        });
        if let Some(ground) = solids.terrain_m(at) {
            at.y = at.y.max(ground + FLY_CLEARANCE_M);
        }
        camera.position_m = at;
    }

    fn walk(&self, camera: &mut Camera, input: &FlyInput, dt_s: f32, solids: Solids<'_>) {
        // Turn as when flying, then move on the level along the view's heading.
        let turn = FlyInput {
            forward: 0.0,
            right: 0.0,
            up: 0.0,
            ..*input
        };
        let look = FlySettings {
            speed_mps: 0.0,
            look_rad_per_px: self.look_rad_per_px,
        };
        update(camera, &turn, &look, dt_s);
        let heading = Vec2::new(camera.forward().x, camera.forward().z).normalize_or_zero();
        let right = Vec2::new(-heading.y, heading.x);
        let flat = (heading * input.forward + right * input.right).normalize_or_zero();
        let run = if input.fast { RUN_FACTOR } else { 1.0 };
        let distance = self.walk_speed_mps() * f64::from(run) * f64::from(dt_s.max(0.0));
        // Standing where the mode was switched on (or the path left off): come down to the floor.
        // A ducking eye is lower than a standing one by less than a step, so the floor found is
        // the one stood on.
        let mut feet = settle(camera.position_m - DVec3::Y * WALK_EYE_HEIGHT_M, solids);
        let pieces = (distance / SUBSTEP_M).ceil().max(1.0) as usize;
        let piece =
            DVec3::new(f64::from(flat.x), 0.0, f64::from(flat.y)) * (distance / pieces as f64);
        if piece != DVec3::ZERO {
            for _ in 0..pieces {
                feet = settle(
                    slide(feet, piece, |at, dir, max| body_hit(at, dir, max, solids)),
                    solids,
                );
            }
        }
        camera.position_m = feet + DVec3::Y * eye_height_m(feet, solids);
    }
}

/// The eye's height above `feet`: standing, or ducking under a ceiling lower than that.
fn eye_height_m(feet: DVec3, solids: Solids<'_>) -> f64 {
    let from = feet + DVec3::Y * (WALK_EYE_HEIGHT_M - MOST_DUCK_M - HEAD_ROOM_M);
    let ceiling = solids
        .objects
        .first_hit(from, DVec3::Y, MOST_DUCK_M + 2.0 * HEAD_ROOM_M);
    match ceiling {
        Some((t, _)) => (from.y + t - HEAD_ROOM_M - feet.y)
            .clamp(WALK_EYE_HEIGHT_M - MOST_DUCK_M, WALK_EYE_HEIGHT_M),
        None => WALK_EYE_HEIGHT_M,
    }
}

/// Feet moved onto the ground under them: up a step of at most [`STEP_UP_M`], or down to whatever
/// is below. A foot's length around the feet counts, so a walker steps over a gap narrower than
/// that (between a stair's last tread and the landing) instead of dropping into it.
fn settle(feet: DVec3, solids: Solids<'_>) -> DVec3 {
    let probe = feet + DVec3::Y * STEP_UP_M;
    let r = FOOT_REACH_M;
    let ground = [
        DVec3::ZERO,
        DVec3::X * r,
        DVec3::X * -r,
        DVec3::Z * r,
        DVec3::Z * -r,
    ]
    .into_iter()
    .filter_map(|offset| solids.ground_m(probe + offset, 1e5))
    .max_by(f64::total_cmp);
    match ground {
        Some(ground) => DVec3::new(feet.x, ground, feet.z),
        None => feet,
    }
}

/// The nearest wall or piece of furniture a walker standing at `feet` meets moving along `dir`
/// within `max_m`, at any of the body's heights above a step; its normal made horizontal (the
/// walker slides along walls, never up them).
fn body_hit(feet: DVec3, dir: DVec3, max_m: f64, solids: Solids<'_>) -> Option<(f64, DVec3)> {
    BODY_HEIGHTS_M
        .iter()
        .filter_map(|&h| solids.objects.first_hit(feet + DVec3::Y * h, dir, max_m))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(t, n)| (t, DVec3::new(n.x, 0.0, n.z).normalize_or_zero()))
}

/// `from` moved by `wanted`, kept [`BODY_RADIUS_M`] from what `hit` finds (distance and normal
/// along a unit direction, within a distance) and slid along it, three times at most (a corner).
/// Coming in at an angle the stop is measured square to the surface, as far as a ray along the
/// motion can see it (down to [`GRAZING_COSINE`]).
fn slide(
    from: DVec3,
    wanted: DVec3,
    hit: impl Fn(DVec3, DVec3, f64) -> Option<(f64, DVec3)>,
) -> DVec3 {
    let mut at = from;
    let mut rest = wanted;
    for _ in 0..3 {
        let length = rest.length();
        if length < 1e-9 {
            break;
        }
        let dir = rest / length;
        let Some((t, normal)) = hit(at, dir, length + BODY_RADIUS_M / GRAZING_COSINE) else {
            return at + rest;
        };
        let cosine = dir.dot(normal).abs().max(GRAZING_COSINE);
        let allowed = (t - BODY_RADIUS_M / cosine).clamp(0.0, length);
        if t - BODY_RADIUS_M / cosine > length {
            return at + rest; // the surface is farther than the body reaches
        }
        at += dir * allowed;
        let left = rest - dir * allowed;
        rest = left - normal * left.dot(normal);
    }
    at
}

/// Height of `at` above the ground under it (buildings or terrain); `None` off the terrain's data
/// with nothing below.
pub fn height_above_ground_m(at: DVec3, solids: Solids<'_>) -> Option<f64> {
    solids.ground_m(at, 1e5).map(|g| (at.y - g).max(0.0))
}
