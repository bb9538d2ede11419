//! What the viewer's camera bumps into: every building's triangles as drawn at full detail (walls,
//! glass, furniture, stairs), in one BVH, and every tree's trunk as an upright cylinder (the crown's
//! leaves are let through). The terrain is the caller's. Rays in metres, world space.

use glam::{DVec2, DVec3, Vec3};

use super::model::Model;
use super::Objects;
use crate::mesh::bvh::TriangleBvh;
use crate::mesh::Vertex;

/// The buildings' triangles, relative to `origin_m` (so `f32` keeps millimetres near them), and the
/// trees' trunks.
#[derive(Clone, Debug, Default)]
pub struct Collider {
    origin_m: DVec3,
    bvh: TriangleBvh,
    trunks: Vec<Trunk>,
}

/// A tree's trunk: an upright cylinder from the tree's foot to half its height.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Trunk {
    pub centre_m: DVec2,
    pub radius_m: f64,
    pub bottom_m: f64,
    pub top_m: f64,
}

/// A trunk's radius, model units: the median distance from the model's axis of its vertices between
/// 0.3 and 1.3 m up that lie within 0.6 m of it (the trunk's rings; branches and leaf cards reach
/// farther), at least 0.1. Trunks are not told from leaves by material: a pine's bark is
/// alpha-tested like its needles.
pub fn trunk_radius(model: &Model) -> f64 {
    let Some(level) = model.chain.levels.first() else {
        return 0.1;
    };
    let mut radii: Vec<f32> = level
        .mesh
        .vertices
        .iter()
        .filter(|v| v.position[1] > 0.3 && v.position[1] < 1.3)
        .map(|v| v.position[0].hypot(v.position[2]))
        .filter(|&r| r <= 0.6)
        .collect();
    radii.sort_by(f32::total_cmp);
    radii
        .get(radii.len() / 2)
        .map_or(0.1, |&r| f64::from(r).max(0.1))
}

/// Every building's level-0 triangles that `keep` accepts (given their vertices), placed, relative to
/// `origin_m`.
pub fn building_triangles(
    objects: &Objects,
    origin_m: DVec3,
    keep: impl Fn([&Vertex; 3]) -> bool,
) -> Vec<[Vec3; 3]> {
    let mut triangles = Vec::new();
    for building in &objects.buildings {
        let instance = &building.instance;
        let Some(level) = objects
            .models
            .get(instance.model as usize)
            .and_then(|m| m.chain.levels.first())
        else {
            continue;
        };
        let mesh = &level.mesh;
        let place =
            |v: &Vertex| (instance.to_world(Vec3::from_array(v.position)) - origin_m).as_vec3();
        for t in mesh.indices.chunks_exact(3) {
            let vs = [0, 1, 2].map(|k| &mesh.vertices[t[k] as usize]);
            if keep(vs) {
                triangles.push(vs.map(place));
            }
        }
    }
    triangles
}

impl Collider {
    /// Every building's level 0, placed, and every tree's trunk.
    pub fn for_objects(objects: &Objects) -> Self {
        let origin_m = objects
            .buildings
            .first()
            .map_or(DVec3::ZERO, |b| b.instance.position_m);
        let triangles = building_triangles(objects, origin_m, |_| true);
        let radii: Vec<f64> = objects.models.iter().map(trunk_radius).collect();
        let trunks = objects
            .trees
            .iter()
            .filter_map(|t| {
                let model = objects.models.get(t.model as usize)?;
                let scale = f64::from(t.scale);
                let b = model.chain.bounds;
                Some(Trunk {
                    centre_m: DVec2::new(t.position_m.x, t.position_m.z),
                    radius_m: radii[t.model as usize] * scale,
                    bottom_m: t.position_m.y + f64::from(b.min.y) * scale,
                    top_m: t.position_m.y + 0.5 * f64::from(b.max.y) * scale,
                })
            })
            .collect();
        Self {
            origin_m,
            bvh: TriangleBvh::new(triangles),
            trunks,
        }
    }

    pub fn triangles(&self) -> usize {
        self.bvh.len()
    }

    pub fn trunks(&self) -> &[Trunk] {
        &self.trunks
    }

    /// The nearest building surface on the ray from `from` along unit `dir` within `max_m`: its
    /// distance and unit normal (facing the ray).
    pub fn first_hit(&self, from: DVec3, dir: DVec3, max_m: f64) -> Option<(f64, DVec3)> {
        if max_m <= 0.0 {
            return None;
        }
        let o = (from - self.origin_m).as_vec3();
        let building = (!self.bvh.is_empty())
            .then(|| self.bvh.first_hit(o, dir.as_vec3(), max_m as f32))
            .flatten()
            .map(|h| (f64::from(h.t), h.normal.as_dvec3()));
        let trunk = self
            .trunks
            .iter()
            .filter_map(|t| t.hit(from, dir, max_m))
            .min_by(|a, b| a.0.total_cmp(&b.0));
        match (building, trunk) {
            (Some(b), Some(t)) => Some(if b.0 <= t.0 { b } else { t }),
            (b, t) => b.or(t),
        }
    }

    /// The highest building surface under `from` within `depth_m` below it (a floor, a stair's
    /// tread, a roof), as a height.
    pub fn floor_below(&self, from: DVec3, depth_m: f64) -> Option<f64> {
        self.first_hit(from, DVec3::NEG_Y, depth_m)
            .map(|(t, _)| from.y - t)
    }
}

impl Trunk {
    /// Where the ray from `from` along unit `dir` enters the cylinder within `max_m`, and the
    /// horizontal normal there; nothing from inside it (so a camera that starts in a trunk can
    /// leave).
    pub fn hit(&self, from: DVec3, dir: DVec3, max_m: f64) -> Option<(f64, DVec3)> {
        let o = DVec2::new(from.x, from.z) - self.centre_m;
        if o.length() > self.radius_m + max_m {
            return None;
        }
        let d = DVec2::new(dir.x, dir.z);
        let a = d.length_squared();
        let c = o.length_squared() - self.radius_m * self.radius_m;
        if a < 1e-12 || c <= 0.0 {
            return None;
        }
        let b = o.dot(d);
        let disc = b * b - a * c;
        if b >= 0.0 || disc < 0.0 {
            return None;
        }
        let t = (-b - disc.sqrt()) / a;
        let y = from.y + dir.y * t;
        if t > max_m || y < self.bottom_m || y > self.top_m {
            return None;
        }
        let n = (o + d * t) / self.radius_m;
        Some((t, DVec3::new(n.x, 0.0, n.y)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ray_meets_a_trunk_from_outside_only_and_within_its_height() {
        let trunk = Trunk {
            centre_m: DVec2::new(10.0, 0.0),
            radius_m: 0.5,
            bottom_m: 0.0,
            top_m: 5.0,
        };
        let (t, n) = trunk
            .hit(DVec3::new(0.0, 1.0, 0.0), DVec3::X, 20.0)
            .unwrap();
        assert!((t - 9.5).abs() < 1e-9 && (n - DVec3::NEG_X).length() < 1e-9);
        assert!(
            trunk
                .hit(DVec3::new(0.0, 1.0, 0.0), DVec3::X, 9.0)
                .is_none(),
            "too short"
        );
        assert!(
            trunk
                .hit(DVec3::new(0.0, 6.0, 0.0), DVec3::X, 20.0)
                .is_none(),
            "above the trunk"
        );
        assert!(
            trunk
                .hit(DVec3::new(0.0, 1.0, 0.0), DVec3::NEG_X, 20.0)
                .is_none(),
            "behind"
        );
        assert!(
            trunk
                .hit(DVec3::new(10.0, 1.0, 0.0), DVec3::X, 20.0)
                .is_none(),
            "from inside"
        );
        assert!(
            trunk
                .hit(DVec3::new(10.0, 9.0, 0.0), DVec3::NEG_Y, 20.0)
                .is_none(),
            "straight down"
        );
    }
}
