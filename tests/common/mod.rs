//! Shared helpers for the integration tests.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

pub mod tile_sets;

use std::path::Path;

use glam::DVec2;
use heritage_lod::terrain::heightmap::{Heightmap, HeightmapSpec};
use heritage_lod::terrain::pyramid::{NodeId, Pyramid};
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

/// Runs `command`, asserting it exits 0 (showing both streams when not); returns its stdout.
pub fn stdout_of_success(command: &mut std::process::Command) -> String {
    let result = command.output().unwrap();
    let stdout = String::from_utf8_lossy(&result.stdout).into_owned();
    assert!(
        result.status.success(),
        "{command:?}\n{stdout}\n{}",
        String::from_utf8_lossy(&result.stderr)
    );
    stdout
}

/// The folder a `bench` or `sweep` run names on its `results: DIR` line.
pub fn results_folder(stdout: &str) -> std::path::PathBuf {
    stdout
        .lines()
        .find_map(|l| l.strip_prefix("results: "))
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| panic!("the run names no results folder:\n{stdout}"))
}

/// Runs `heritage-lod render ARGS --out DIR/NAME` (asserting it exits 0) and returns the image.
pub fn render_png(dir: &Path, name: &str, args: &[&str]) -> image::RgbaImage {
    let out = dir.join(name);
    stdout_of_success(
        std::process::Command::new(env!("CARGO_BIN_EXE_heritage-lod"))
            .arg("render")
            .args(args)
            .arg("--out")
            .arg(&out),
    );
    image::open(&out).unwrap().to_rgba8()
}

/// Runs `heritage-lod render --size 160x90 --heightmap HEIGHTMAP --out DIR/NAME` (asserting it
/// exits 0); returns the PNG's bytes and everything it printed.
pub fn render_heightmap(dir: &Path, heightmap: &std::ffi::OsStr, name: &str) -> (Vec<u8>, String) {
    render_heightmap_with(dir, heightmap, name, &[])
}

/// As [`render_heightmap`], with more arguments for `render`.
pub fn render_heightmap_with(
    dir: &Path,
    heightmap: &std::ffi::OsStr,
    name: &str,
    args: &[&str],
) -> (Vec<u8>, String) {
    let out = dir.join(name);
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_heritage-lod"))
        .args(["render", "--size", "160x90"])
        .args(args)
        .arg("--heightmap")
        .arg(heightmap)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("runs");
    let said =
        String::from_utf8_lossy(&run.stdout).into_owned() + &String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{said}");
    (std::fs::read(out).expect("the PNG"), said)
}

/// Every node of the pyramid, coarse to fine.
pub fn all_nodes(p: &Pyramid) -> Vec<NodeId> {
    (0..=p.leaf_depth())
        .flat_map(|depth| {
            let n = 1u32 << depth;
            (0..n * n).map(move |i| NodeId {
                depth,
                x: i % n,
                z: i / n,
            })
        })
        .collect()
}

/// Bounds contain every sample of their node, errors are finite, zero at leaves and never above the
/// parent's.
pub fn check_invariants(map: &Heightmap, p: &Pyramid) {
    for id in all_nodes(p) {
        let b = p.bounds(id);
        let (x0, z0) = p.origin_sample(id);
        let size = p.node_size(id.depth);
        for z in z0..=z0 + size {
            for x in x0..=x0 + size {
                if let Some(h) = map.get(x, z) {
                    assert!(
                        b.min_m <= h && h <= b.max_m,
                        "{id:?} misses sample ({x},{z})={h}"
                    );
                }
            }
        }
        assert!(b.error_m.is_finite() && b.error_m >= 0.0, "{id:?}: {b:?}");
        if id.depth == p.leaf_depth() {
            assert_eq!(b.error_m, 0.0, "leaf {id:?}");
        } else {
            for c in p.children(id) {
                assert!(
                    p.bounds(c).error_m <= b.error_m,
                    "{c:?} exceeds its parent {id:?}"
                );
            }
        }
    }
}
