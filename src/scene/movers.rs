//! Moving objects: simple built-in meshes (walker, bird, cart) going round routes at a constant speed.
//! Their pose is a pure function of time, so a benchmark replays exactly.

use glam::{DVec2, DVec3, Vec3};

use super::instance::Instance;
use super::model::Model;
use crate::mesh::{material_word, AlphaMode, Mesh, Vertex};
use crate::terrain::heightmap::Heightmap;

/// The built-in mover meshes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MoverKind {
    Walker,
    Bird,
    Cart,
}

/// A closed route in xz.
#[derive(Clone, Debug, PartialEq)]
pub enum Route {
    Circle {
        centre_m: DVec2,
        radius_m: f64,
    },
    /// Waypoints, closed back to the first.
    Loop(Vec<DVec2>),
}

/// One mover.
#[derive(Clone, Debug, PartialEq)]
pub struct Mover {
    pub model: u32,
    pub route: Route,
    pub speed_mps: f64,
    /// Distance along the route at t = 0.
    pub phase_m: f64,
    pub above_ground_m: f64,
    /// Birds bob up and down; walkers and carts follow the ground.
    pub bob_m: f64,
}

impl Route {
    pub fn length_m(&self) -> f64 {
        match self {
            Route::Circle { radius_m, .. } => std::f64::consts::TAU * radius_m.abs(),
            Route::Loop(points) => (0..points.len())
                .map(|i| points[i].distance(points[(i + 1) % points.len()]))
                .sum(),
        }
    }

    /// Point and unit direction at distance `s` along the route.
    pub fn at(&self, s: f64) -> (DVec2, DVec2) {
        match self {
            Route::Circle { centre_m, radius_m } => {
                let a = s / radius_m.abs().max(1e-6);
                let p = *centre_m + DVec2::new(a.cos(), a.sin()) * *radius_m;
                (p, DVec2::new(-a.sin(), a.cos()))
            }
            Route::Loop(points) => {
                let total = self.length_m().max(1e-9);
                let mut s = s.rem_euclid(total);
                for i in 0..points.len() {
                    let (a, b) = (points[i], points[(i + 1) % points.len()]);
                    let len = a.distance(b);
                    if s <= len && len > 0.0 {
                        let d = (b - a) / len;
                        return (a + d * s, d);
                    }
                    s -= len;
                }
                (points[0], DVec2::X)
            }
        }
    }
}

impl Mover {
    /// World pose at time `t_s`: the model origin on the route, facing along it.
    pub fn instance_at(&self, t_s: f64, model: &Model, terrain: &Heightmap) -> Instance {
        let s = self.phase_m + self.speed_mps * t_s;
        let (p, d) = self.route.at(s);
        let ground = terrain.height_at_world(p.x, p.y).unwrap_or(0.0);
        let bob = self.bob_m * (t_s * 1.7 + self.phase_m).sin();
        let yaw = d.x.atan2(-d.y) as f32; // yaw 0 faces −z
        Instance::new(
            self.model,
            model,
            DVec3::new(p.x, ground + self.above_ground_m + bob, p.y),
            -yaw,
            1.0,
        )
    }
}

/// The mesh of a built-in mover (metres, facing −z, standing on y = 0).
pub fn mover_mesh(kind: MoverKind) -> Mesh {
    let mut mesh = Mesh::default();
    match kind {
        MoverKind::Walker => {
            box_part(
                &mut mesh,
                Vec3::new(0.0, 0.45, 0.0),
                Vec3::new(0.16, 0.45, 0.12),
                [60, 60, 90, 255],
            );
            box_part(
                &mut mesh,
                Vec3::new(0.0, 1.2, 0.0),
                Vec3::new(0.24, 0.32, 0.14),
                [170, 40, 30, 255],
            );
            box_part(
                &mut mesh,
                Vec3::new(0.0, 1.65, 0.0),
                Vec3::new(0.11, 0.12, 0.11),
                [220, 180, 150, 255],
            );
        }
        MoverKind::Bird => {
            // A soaring raptor, 1.7 m across: a body, and wings and tail as thin plates
            // (drawn from both sides). The wings are tapered, swept back and raised in a shallow
            // V, so that a bird seen edge-on near the camera reads as a bird, not as the grey
            // slab that box wings made.
            let (body, wing) = ([52, 44, 36, 255], [64, 54, 44, 255]);
            // The body: a spindle from the beak to the tail's root, widest at the shoulders.
            let (beak, rump) = (Vec3::new(0.0, 0.02, -0.5), Vec3::new(0.0, 0.0, 0.32));
            let ring = [(0.1, 0.0), (0.0, 0.09), (-0.1, 0.0), (0.0, -0.08)]
                .map(|(x, y)| Vec3::new(x, y, -0.12));
            let inside = Vec3::new(0.0, 0.0, -0.1);
            for i in 0..ring.len() {
                let (a, b) = (ring[i], ring[(i + 1) % ring.len()]);
                solid_triangle(&mut mesh, [beak, a, b], inside, body);
                solid_triangle(&mut mesh, [rump, a, b], inside, body);
            }
            for side in [-1.0f32, 1.0] {
                // The root inside the body, the tip 0.85 m out.
                let outline = [
                    (0.03, -0.14),
                    (0.5, -0.1),
                    (0.85, 0.05),
                    (0.85, 0.2),
                    (0.5, 0.24),
                    (0.03, 0.16),
                ];
                // Dihedral: the wing rises 0.18 m from root to tip.
                let rise = |x: f32| 0.02 + (x - 0.03) * (0.18 / 0.82);
                let points = outline.map(|(x, z)| Vec3::new(side * x, rise(x), z));
                flat_plate(&mut mesh, &points, wing);
            }
            let tail = [(-0.05, 0.3), (0.05, 0.3), (0.12, 0.52), (-0.12, 0.52)];
            flat_plate(&mut mesh, &tail.map(|(x, z)| Vec3::new(x, 0.0, z)), body);
        }
        MoverKind::Cart => {
            box_part(
                &mut mesh,
                Vec3::new(0.0, 0.9, 0.0),
                Vec3::new(0.8, 0.35, 1.3),
                [120, 80, 40, 255],
            );
            for (x, z) in [(-0.85, -0.8), (0.85, -0.8), (-0.85, 0.8), (0.85, 0.8)] {
                box_part(
                    &mut mesh,
                    Vec3::new(x, 0.4, z),
                    Vec3::new(0.06, 0.4, 0.4),
                    [50, 35, 20, 255],
                );
            }
        }
    }
    mesh
}

/// A flat convex polygon (corners in order) with its normal facing up; the mesh pass draws it from
/// both sides, turning the normal towards the viewer.
fn flat_plate(mesh: &mut Mesh, corners: &[Vec3], color: [u8; 4]) {
    face(mesh, corners, Vec3::Y, color);
}

/// A face of a closed solid, wound and lit facing away from a point `inside` it.
fn solid_triangle(mesh: &mut Mesh, corners: [Vec3; 3], inside: Vec3, color: [u8; 4]) {
    face(mesh, &corners, corners[0] - inside, color);
}

/// An axis-aligned box with flat normals.
fn box_part(mesh: &mut Mesh, centre: Vec3, half: Vec3, color: [u8; 4]) {
    for axis in 0..3 {
        for sign in [-1.0f32, 1.0] {
            let mut n = Vec3::ZERO;
            n[axis] = sign;
            let (u, v) = (Vec3::new(n.y, n.z, n.x), Vec3::new(n.z, n.x, n.y));
            let corners = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
                .map(|(a, b)| centre + (n + u * a + v * b) * half);
            face(mesh, &corners, n, color);
        }
    }
}

/// A flat convex polygon with flat normals, fanned from its first corner and wound so that its
/// normal points to the side of `facing` (the lighting flips a back face's normal by its winding).
fn face(mesh: &mut Mesh, corners: &[Vec3], facing: Vec3, color: [u8; 4]) {
    let geometric = (corners[1] - corners[0])
        .cross(corners[2] - corners[0])
        .normalize_or_zero();
    let reversed = geometric.dot(facing) < 0.0;
    let n = if reversed { -geometric } else { geometric };
    let word = material_word(None, AlphaMode::Opaque);
    let base = mesh.vertices.len() as u32;
    for p in corners {
        mesh.vertices.push(Vertex {
            position: p.to_array(),
            normal: n.to_array(),
            uv: [0.0; 2],
            color,
            material: word,
        });
    }
    for i in 1..corners.len() as u32 - 1 {
        let tri = if reversed {
            [0, i + 1, i]
        } else {
            [0, i, i + 1]
        };
        mesh.indices.extend(tri.map(|k| base + k));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_mover_triangle_winds_the_way_its_normal_faces() {
        for kind in [MoverKind::Walker, MoverKind::Bird, MoverKind::Cart] {
            let mesh = mover_mesh(kind);
            assert!(!mesh.indices.is_empty(), "{kind:?}");
            for tri in mesh.indices.chunks(3) {
                let [a, b, c] = [0, 1, 2].map(|k| mesh.vertices[tri[k] as usize]);
                let (pa, pb, pc) = (
                    Vec3::from(a.position),
                    Vec3::from(b.position),
                    Vec3::from(c.position),
                );
                let winding = (pb - pa).cross(pc - pa);
                assert!(winding.length() > 1e-6, "{kind:?}: a degenerate triangle");
                assert!(winding.dot(Vec3::from(a.normal)) > 0.0, "{kind:?}: {tri:?}");
            }
        }
    }

    #[test]
    fn a_bird_is_a_bird_sized_v() {
        let mesh = mover_mesh(MoverKind::Bird);
        let xs = mesh.vertices.iter().map(|v| v.position[0]);
        let span = xs.clone().fold(f32::MIN, f32::max) - xs.fold(f32::MAX, f32::min);
        assert!((span - 1.7).abs() < 0.01, "wingspan {span}");
        // The wing tips sit higher than the roots: a shallow V, not a flat slab.
        let tip = mesh.vertices.iter().find(|v| v.position[0] > 0.84).unwrap();
        assert!(tip.position[1] > 0.15, "{:?}", tip.position);
    }
}
