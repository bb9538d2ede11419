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
            box_part(
                &mut mesh,
                Vec3::ZERO,
                Vec3::new(0.12, 0.1, 0.4),
                [40, 40, 40, 255],
            );
            box_part(
                &mut mesh,
                Vec3::new(-0.7, 0.05, 0.0),
                Vec3::new(0.6, 0.02, 0.18),
                [60, 60, 60, 255],
            );
            box_part(
                &mut mesh,
                Vec3::new(0.7, 0.05, 0.0),
                Vec3::new(0.6, 0.02, 0.18),
                [60, 60, 60, 255],
            );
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

/// An axis-aligned box with flat normals.
fn box_part(mesh: &mut Mesh, centre: Vec3, half: Vec3, color: [u8; 4]) {
    let word = material_word(None, AlphaMode::Opaque);
    for axis in 0..3 {
        for sign in [-1.0f32, 1.0] {
            let mut n = Vec3::ZERO;
            n[axis] = sign;
            let (u, v) = (Vec3::new(n.y, n.z, n.x), Vec3::new(n.z, n.x, n.y));
            let base = mesh.vertices.len() as u32;
            for (a, b) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                let p = centre + (n + u * a + v * b) * half;
                mesh.vertices.push(Vertex {
                    position: p.to_array(),
                    normal: n.to_array(),
                    uv: [0.0; 2],
                    color,
                    material: word,
                });
            }
            let quad = if u.cross(v).dot(n) > 0.0 {
                [0, 1, 2, 0, 2, 3]
            } else {
                [0, 2, 1, 0, 3, 2]
            };
            mesh.indices.extend(quad.map(|i| base + i));
        }
    }
}
