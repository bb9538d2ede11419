//! Shared helpers for the integration tests.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;

use glam::DVec2;
use heritage_lod::terrain::heightmap::{Heightmap, HeightmapSpec};
use heritage_lod::terrain::Terrain;

/// A heightmap from a closure over (x, z), with the given spacing.
pub fn synthetic(
    width: u32,
    height: u32,
    spacing_m: f64,
    f: impl Fn(u32, u32) -> f32,
) -> Heightmap {
    let samples: Vec<f32> = (0..height)
        .flat_map(|z| (0..width).map(move |x| (x, z)))
        .map(|(x, z)| f(x, z))
        .collect();
    let spec = HeightmapSpec {
        spacing_m: DVec2::splat(spacing_m),
        ..HeightmapSpec::default()
    };
    Heightmap::from_samples(Path::new("synthetic"), width, height, &samples, &spec).unwrap()
}

/// Rugged deterministic test relief (sums of sines): not real data, only for tests.
pub fn rugged(x: u32, z: u32) -> f32 {
    let (x, z) = (x as f32, z as f32);
    200.0 * (x * 0.031).sin() * (z * 0.027).cos()
        + 60.0 * (x * 0.13 + z * 0.07).sin()
        + 15.0 * (x * 0.61).sin() * (z * 0.53).sin()
}

/// The bundled real-DEM scene's terrain (unmodified data).
pub fn default_terrain() -> Terrain {
    heritage_lod::scene::load_scene(&heritage_lod::scene::real_dem_scene_path())
        .expect("the bundled default scene loads")
        .terrain
}
