//! `coordinates = "crs"`: a heritage team's survey gives positions in the DEM's own coordinate
//! system (UTM easting/northing, or longitude/latitude). Every horizontal position in the scene file
//! (buildings, forests, movers, the camera, imagery bounds) is turned into world metres through the
//! DEM's georeference before anything is placed; distances (radii, spacing) stay metres. A camera
//! path file says so for itself with the same key.

use std::path::Path;

use glam::{DVec2, DVec3};

use super::file::{CoordinatesName, SceneFile};
use super::SceneError;
use crate::terrain::heightmap::Heightmap;

/// The map from the DEM's CRS coordinates to world metres (x east, z south).
pub(super) fn crs_to_world(heightmap: &Heightmap) -> Result<impl Fn([f64; 2]) -> [f64; 2], String> {
    let Some(frame) = heightmap.provenance().frame else {
        return Err(format!(
            "coordinates = \"crs\" needs a georeferenced DEM, and {} has none",
            heightmap.provenance().path.display()
        ));
    };
    let origin = heightmap.origin_m();
    Ok(move |[e, n]: [f64; 2]| {
        let local = frame.to_local(DVec2::new(e, n));
        [origin.x + local.x, origin.z + local.y]
    })
}

/// Rewrites the file's CRS positions as world metres (x east, z south); local files are untouched.
pub(super) fn resolve(
    file: &mut SceneFile,
    heightmap: &Heightmap,
    path: &Path,
) -> Result<(), SceneError> {
    if file.coordinates != Some(CoordinatesName::Crs) {
        return Ok(());
    }
    let world = crs_to_world(heightmap).map_err(|message| SceneError::Parse {
        path: path.to_path_buf(),
        message,
    })?;
    for b in &mut file.building {
        b.ground_m = world(b.ground_m);
    }
    for f in &mut file.forest {
        f.centre_m = world(f.centre_m);
    }
    for m in &mut file.mover {
        m.centre_m = m.centre_m.map(&world);
        if let Some(points) = &mut m.waypoints {
            for p in points.iter_mut() {
                *p = world(*p);
            }
        }
    }
    if let Some(c) = &mut file.camera {
        c.ground_m = c.ground_m.map(&world);
        c.position_m = c.position_m.map(|[e, h, n]| {
            let [x, z] = world([e, n]);
            DVec3::new(x, h, z).to_array()
        });
    }
    if let Some([w, n, e, s]) = file.terrain.imagery_bounds_m {
        let ([x0, z0], [x1, z1]) = (world([w, n]), world([e, s]));
        file.terrain.imagery_bounds_m = Some([x0.min(x1), z0.min(z1), x0.max(x1), z0.max(z1)]);
    }
    Ok(())
}
