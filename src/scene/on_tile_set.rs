//! Objects on a streamed tile set (`[terrain] tiles`): where the set is, and standing what was
//! placed on the level held whole onto the full-resolution surface drawn.

use std::path::Path;

use glam::{DVec2, DVec3};

use super::building;
use super::forest::Footprint;
use super::instance::Instance;
use super::model::Model;
use crate::terrain::tiles::ground::FinestGround;

/// A `[terrain] tiles` value: a URL as it is, a folder relative to the scene file.
pub(super) fn tile_set_location(base: &Path, location: &str) -> String {
    if crate::terrain::tiles::fetch::is_url(location) {
        location.to_string()
    } else {
        base.join(location).to_string_lossy().into_owned()
    }
}

/// Sets every tree on the full-resolution surface at its trunk (they were placed, and their
/// slopes judged, on the coarser level held whole).
pub(super) fn settle_trees(
    trees: &mut [Instance],
    models: &[Model],
    ground: &mut FinestGround,
) -> anyhow::Result<()> {
    for tree in trees.iter_mut() {
        let p = tree.position_m;
        if let Some(h) = ground.height_at(p.x, p.z)? {
            let model = &models[tree.model as usize];
            *tree = Instance::new(
                tree.model,
                model,
                DVec3::new(p.x, h, p.z),
                tree.yaw_rad,
                tree.scale,
            );
        }
    }
    Ok(())
}

/// The drawn surface's mean over a building's footprint, at the held level's `spacing_m`.
pub(super) fn mean_ground(
    spacing_m: DVec2,
    print: &Footprint,
    finest: &mut FinestGround,
) -> anyhow::Result<Option<f64>> {
    let mut failed = None;
    let mean = building::mean_ground_by(spacing_m, print, |x, z| {
        finest.height_at(x, z).unwrap_or_else(|e| {
            failed.get_or_insert(e);
            None
        })
    });
    match failed {
        Some(e) => Err(e),
        None => Ok(mean),
    }
}
