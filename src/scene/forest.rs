//! Forest placement: trees dropped on the terrain surface by height sampling inside a disc, kept off
//! steep slopes, out of an elevation band's outside and out of building footprints, with a minimum
//! spacing between trunks. Deterministic for a seed.

use std::collections::HashMap;

use glam::{DVec2, DVec3};

use super::instance::Instance;
use super::model::Model;
use crate::rng::Rng;
use crate::terrain::heightmap::Heightmap;

/// Where and how many.
#[derive(Clone, Debug, PartialEq)]
pub struct ForestParams {
    pub count: u32,
    pub seed: u64,
    pub centre_m: DVec2,
    pub radius_m: f64,
    pub max_slope_deg: f64,
    pub elevation_m: (f64, f64),
    pub scale: (f32, f32),
    /// Trunks closer than this are rejected (metres, before scale).
    pub min_spacing_m: f64,
}

/// A building's ground footprint: a box in xz (world metres), no trees inside.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Footprint {
    pub min_m: DVec2,
    pub max_m: DVec2,
}

impl Footprint {
    pub fn contains(&self, p: DVec2, margin_m: f64) -> bool {
        p.x >= self.min_m.x - margin_m
            && p.x <= self.max_m.x + margin_m
            && p.y >= self.min_m.y - margin_m
            && p.y <= self.max_m.y + margin_m
    }
}

/// Slope in degrees at a world point, from central differences one sample apart; `None` near nulls.
pub fn slope_deg_at(terrain: &Heightmap, x: f64, z: f64) -> Option<f64> {
    let s = terrain.spacing_m();
    let dx = terrain.height_at_world(x + s.x, z)? - terrain.height_at_world(x - s.x, z)?;
    let dz = terrain.height_at_world(x, z + s.y)? - terrain.height_at_world(x, z - s.y)?;
    let gradient = DVec2::new(dx / (2.0 * s.x), dz / (2.0 * s.y)).length();
    Some(gradient.atan().to_degrees())
}

/// Places up to `params.count` trees; returns fewer (and logs a warning) when the area cannot hold
/// them after 50 tries per tree.
pub fn place_forest(
    terrain: &Heightmap,
    params: &ForestParams,
    model_index: u32,
    model: &Model,
    footprints: &[Footprint],
) -> Vec<Instance> {
    let mut rng = Rng::new(params.seed);
    let mut placed = Vec::with_capacity(params.count as usize);
    let spacing = params.min_spacing_m.max(0.0);
    let cell = spacing.max(1.0);
    let mut buckets: HashMap<(i64, i64), Vec<DVec2>> = HashMap::new();
    let crown = f64::from(model.chain.bounds.size().x.max(model.chain.bounds.size().z)) * 0.5;
    let tries = u64::from(params.count) * 50;
    for _ in 0..tries {
        if placed.len() as u32 >= params.count {
            break;
        }
        // Uniform in the disc.
        let r = params.radius_m * rng.range_f64(0.0, 1.0).sqrt();
        let a = rng.range_f64(0.0, std::f64::consts::TAU);
        let p = params.centre_m + DVec2::new(a.cos(), a.sin()) * r;
        let yaw = rng.range(0.0, std::f32::consts::TAU);
        let scale = rng.range(params.scale.0, params.scale.1.max(params.scale.0));
        let Some(h) = terrain.height_at_world(p.x, p.y) else {
            continue;
        };
        if h < params.elevation_m.0 || h > params.elevation_m.1 {
            continue;
        }
        if slope_deg_at(terrain, p.x, p.y).is_none_or(|s| s > params.max_slope_deg) {
            continue;
        }
        if footprints
            .iter()
            .any(|f| f.contains(p, crown * f64::from(scale)))
        {
            continue;
        }
        let key = |q: DVec2| ((q.x / cell).floor() as i64, (q.y / cell).floor() as i64);
        let (kx, kz) = key(p);
        let crowded = (-1..=1).any(|dz| {
            (-1..=1).any(|dx| {
                buckets
                    .get(&(kx + dx, kz + dz))
                    .is_some_and(|v| v.iter().any(|q| q.distance(p) < spacing))
            })
        });
        if crowded {
            continue;
        }
        buckets.entry((kx, kz)).or_default().push(p);
        placed.push(Instance::new(
            model_index,
            model,
            DVec3::new(p.x, h, p.y),
            yaw,
            scale,
        ));
    }
    placed
}
