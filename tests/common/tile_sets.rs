//! A small real tile set (the bundled DEM up-sampled to 1025², 64-cell tiles) and a camera low
//! over it, for the streaming tests.

use std::path::Path;

use glam::DVec3;
use heritage_lod::camera::Camera;
use heritage_lod::terrain::detail::{upsample_with_detail, DetailParams};
use heritage_lod::terrain::heightmap::Heightmap;
use heritage_lod::terrain::tiles::write::{write_tileset, TileOptions};

pub const PATCH: u32 = 16;
/// RAM a loaded tile holds: its 65² samples and the apron around them.
pub const TILE_BYTES: u64 = 67 * 67 * 4;

/// The Jacksboro DEM up-sampled to 1025², cut into 64-cell tiles (five levels).
pub fn jacksboro_set(dir: &Path) -> Heightmap {
    let source = heritage_lod::scene::load_scene(&heritage_lod::scene::real_dem_scene_path())
        .expect("the bundled real DEM")
        .terrain
        .heightmap;
    let params = DetailParams {
        side: 1025,
        seed: 7,
        ..DetailParams::default()
    };
    let map = upsample_with_detail(&source, &params).expect("up-samples");
    let options = TileOptions {
        tile_cells: 64,
        patch_cells: PATCH,
        ..TileOptions::default()
    };
    write_tileset(&map, dir, &options).expect("tiles");
    map
}

/// Low over the map, looking along it: every level is drawn somewhere.
pub fn low_camera(map: &Heightmap) -> Camera {
    let extent = map.data_extent_m();
    let ground = map
        .height_at_world(extent.x * 0.3, extent.y * 0.6)
        .expect("on the map");
    Camera::new(
        DVec3::new(extent.x * 0.3, ground + 60.0, extent.y * 0.6),
        45.0,
        -8.0,
        (640, 360),
    )
}
