//! What a legal scene asks for but cannot place as written, said as `warning:` lines (render
//! summary, `inspect`, the viewer's overlay): a group that places nothing, a mover route or a
//! building footprint that leaves the terrain, a camera path that flies off it.

use glam::DVec2;

use super::camera_path::CameraPath;
use super::forest::Footprint;
use super::movers::Route;
use crate::terrain::heightmap::Heightmap;

/// Points sampled along a mover route to find where it leaves the terrain.
const ROUTE_SAMPLES: usize = 256;

/// A mover group's warning, if it places nothing or its route leaves the terrain (movers there
/// stand on height 0).
pub fn mover_group(index: usize, count: u32, route: &Route, terrain: &Heightmap) -> Option<String> {
    let at = format!("[[mover]] {}", index + 1);
    if count == 0 {
        return Some(format!("{at}: count = 0 places no movers"));
    }
    let length = route.length_m();
    let off = (0..ROUTE_SAMPLES)
        .filter(|i| {
            let (p, _) = route.at(length * *i as f64 / ROUTE_SAMPLES as f64);
            terrain.height_at_world(p.x, p.y).is_none()
        })
        .count();
    (off > 0).then(|| {
        format!(
            "{at}: {:.0} % of its route is off the terrain (movers there stand at height 0)",
            100.0 * off as f64 / ROUTE_SAMPLES as f64
        )
    })
}

/// A building's warning if part of its footprint is off the terrain (its centre is on it, or the
/// scene would not have loaded).
pub fn building(name: &str, print: &Footprint, terrain: &Heightmap) -> Option<String> {
    let corners = [
        print.min_m,
        print.max_m,
        DVec2::new(print.min_m.x, print.max_m.y),
        DVec2::new(print.max_m.x, print.min_m.y),
    ];
    let off = corners
        .iter()
        .filter(|c| terrain.height_at_world(c.x, c.y).is_none())
        .count();
    (off > 0).then(|| {
        format!("[[building]] {name}: {off} of its footprint's 4 corners are off the terrain")
    })
}

/// A camera path's warning if it flies outside the terrain, with when it first does.
pub fn camera_path(name: &str, path: &CameraPath) -> Option<String> {
    let (share, first_s) = path.off_terrain()?;
    Some(format!(
        "camera path {name}: {:.0} % of its flight is outside the terrain (first at t = {first_s:.1} s); nothing is drawn below the eye there",
        100.0 * share
    ))
}
