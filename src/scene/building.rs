//! Buildings on the terrain: a footprint from the model's box under its transform, and optional site
//! levelling (the ground under the footprint set to one height, blended back to the natural surface
//! over a margin) so a building sits on a terrace instead of floating or sinking; and a building with
//! cells split into models by cell, so portal culling can drop what a cell holds.

use std::collections::{BTreeMap, HashMap};

use glam::{DVec2, DVec3, Quat, Vec3};

use super::cpg::Cpg;
use super::forest::Footprint;
use super::model::{Model, ModelRole};
use crate::mesh::lod::LodChain;
use crate::mesh::Mesh;
use crate::terrain::heightmap::Heightmap;

/// Where a building goes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Placement {
    /// Ground point (x, z) of the model's origin.
    pub ground_m: DVec2,
    /// Height of the model origin; `None`: on the (levelled) ground.
    pub height_m: Option<f64>,
    pub yaw_rad: f32,
    pub scale: f32,
}

/// Footprint (world xz box) of a model placed at `ground_m` with yaw and scale.
pub fn footprint(model: &Model, placement: &Placement) -> Footprint {
    let b = model.chain.bounds;
    let rotation = Quat::from_rotation_y(placement.yaw_rad);
    let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
    for corner in [
        Vec3::new(b.min.x, 0.0, b.min.z),
        Vec3::new(b.max.x, 0.0, b.min.z),
        Vec3::new(b.min.x, 0.0, b.max.z),
        Vec3::new(b.max.x, 0.0, b.max.z),
    ] {
        let p = rotation * (corner * placement.scale);
        let q = placement.ground_m + DVec2::new(f64::from(p.x), f64::from(p.z));
        lo = lo.min(q);
        hi = hi.max(q);
    }
    Footprint {
        min_m: lo,
        max_m: hi,
    }
}

/// Mean natural ground height over a footprint (sampled on the grid); `None` if it is all null.
pub fn mean_ground_m(terrain: &Heightmap, f: &Footprint) -> Option<f64> {
    mean_ground_by(terrain.spacing_m(), f, |x, z| terrain.height_at_world(x, z))
}

/// The mean of `ground` over `f`'s points `s` apart (`None` where it has no ground there).
pub fn mean_ground_by(
    s: DVec2,
    f: &Footprint,
    mut ground: impl FnMut(f64, f64) -> Option<f64>,
) -> Option<f64> {
    let (mut sum, mut n) = (0.0, 0u32);
    let mut z = f.min_m.y;
    while z <= f.max_m.y {
        let mut x = f.min_m.x;
        while x <= f.max_m.x {
            if let Some(h) = ground(x, z) {
                sum += h;
                n += 1;
            }
            x += s.x;
        }
        z += s.y;
    }
    (n > 0).then(|| sum / f64::from(n))
}

/// Sets the ground inside `f` (grown by one sample) to `height_m`, blending to the natural surface
/// with a smoothstep over `margin_m` around it.
pub fn level_site(terrain: &mut Heightmap, f: &Footprint, height_m: f64, margin_m: f64) {
    let origin = terrain.origin_m();
    let s = terrain.spacing_m();
    let grow = s.max_element();
    let margin = margin_m.max(1e-3);
    terrain.edit_heights(|x, z, h| {
        let p = DVec2::new(origin.x + f64::from(x) * s.x, origin.z + f64::from(z) * s.y);
        let outside = (f.min_m - DVec2::splat(grow) - p)
            .max(p - f.max_m - DVec2::splat(grow))
            .max(DVec2::ZERO)
            .length();
        if outside >= margin {
            return;
        }
        let t = outside / margin;
        let w = 1.0 - t * t * (3.0 - 2.0 * t);
        *h = (f64::from(*h) * (1.0 - w) + height_m * w) as f32;
    });
}

/// World position of the model origin: its lowest point on `ground_m`, unless a height is given.
pub fn origin_on_ground(model: &Model, placement: &Placement, ground_m: f64) -> DVec3 {
    let y = placement
        .height_m
        .unwrap_or(ground_m - f64::from(model.chain.bounds.min.y * placement.scale));
    DVec3::new(placement.ground_m.x, y, placement.ground_m.y)
}

/// A building with cells as drawable models: the parts of each cell (one model per cell for IFC rooms,
/// whose furniture is small; one per part with `per_part`, for hand-made cells whose parts are whole
/// halls), and the shell (parts spanning cells, always drawn). `cells_of_full` gives the cell of each
/// part of `full` (the model before hidden parts were removed), matched to `drawn`'s parts by name.
pub fn split_by_cell(
    full: &Mesh,
    drawn: &Mesh,
    cells_of_full: &[Option<usize>],
    per_part: bool,
    graph: &Cpg,
    name: &str,
) -> Vec<(Option<usize>, Model)> {
    let cell_by_name: HashMap<&str, Option<usize>> = full
        .parts
        .iter()
        .zip(cells_of_full)
        .map(|(p, c)| (p.name.as_str(), *c))
        .collect();
    let mut groups: BTreeMap<(Option<usize>, Option<usize>), Vec<usize>> = BTreeMap::new();
    for (i, p) in drawn.parts.iter().enumerate() {
        let cell = cell_by_name.get(p.name.as_str()).copied().flatten();
        let own = (per_part && cell.is_some()).then_some(i);
        groups.entry((cell, own)).or_default().push(i);
    }
    groups
        .into_iter()
        .map(|((cell, own), parts)| {
            let label = match (cell, own) {
                (Some(c), Some(i)) => {
                    format!("{name} / {} / {}", graph.cells[c].name, drawn.parts[i].name)
                }
                (Some(c), None) => format!("{name} / {}", graph.cells[c].name),
                (None, _) => format!("{name} / shell"),
            };
            let chain = LodChain::building(drawn.subset(&parts));
            (cell, Model::new(&label, ModelRole::Building, chain))
        })
        .collect()
}
