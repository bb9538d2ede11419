//! What the viewer's camera bumps into: every building's triangles as drawn at full detail (walls,
//! glass, furniture, stairs), in one BVH, plus the terrain surface. Rays in metres, world space.

use glam::{DVec3, Vec3};

use super::Objects;
use crate::mesh::bvh::TriangleBvh;

/// The buildings' triangles, relative to `origin_m` (so `f32` keeps millimetres near them).
#[derive(Clone, Debug, Default)]
pub struct Collider {
    origin_m: DVec3,
    bvh: TriangleBvh,
}

impl Collider {
    /// Every building's level 0, placed.
    pub fn for_buildings(objects: &Objects) -> Self {
        let origin_m = objects
            .buildings
            .first()
            .map_or(DVec3::ZERO, |b| b.instance.position_m);
        let mut triangles = Vec::new();
        for building in &objects.buildings {
            let instance = &building.instance;
            let Some(model) = objects.models.get(instance.model as usize) else {
                continue;
            };
            let Some(level) = model.chain.levels.first() else {
                continue;
            };
            let mesh = &level.mesh;
            let place = |i: u32| {
                let p = Vec3::from_array(mesh.vertices[i as usize].position);
                (instance.to_world(p) - origin_m).as_vec3()
            };
            for t in mesh.indices.chunks_exact(3) {
                triangles.push([place(t[0]), place(t[1]), place(t[2])]);
            }
        }
        Self {
            origin_m,
            bvh: TriangleBvh::new(triangles),
        }
    }

    pub fn triangles(&self) -> usize {
        self.bvh.len()
    }

    /// The nearest building surface on the ray from `from` along unit `dir` within `max_m`: its
    /// distance and unit normal (facing the ray).
    pub fn first_hit(&self, from: DVec3, dir: DVec3, max_m: f64) -> Option<(f64, DVec3)> {
        if self.bvh.is_empty() || max_m <= 0.0 {
            return None;
        }
        let o = (from - self.origin_m).as_vec3();
        self.bvh
            .first_hit(o, dir.as_vec3(), max_m as f32)
            .map(|h| (f64::from(h.t), h.normal.as_dvec3()))
    }

    /// The highest building surface under `from` within `depth_m` below it (a floor, a stair's
    /// tread, a roof), as a height.
    pub fn floor_below(&self, from: DVec3, depth_m: f64) -> Option<f64> {
        self.first_hit(from, DVec3::NEG_Y, depth_m)
            .map(|(t, _)| from.y - t)
    }
}
