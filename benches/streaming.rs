//! Streaming a tile set while flying (issue 26's measurements, CPU half: no drawing yet): time to
//! the first complete frame, tiles loaded per second, the streaming error (px) frame by frame, the
//! selection's cost, and peak RSS against the cache budget.
//!
//! `cargo bench --bench streaming` builds a 4097² set from the bundled DEM in a temporary folder;
//! `HERITAGE_LOD_TILESET=DIR` flies an existing one (`heritage-lod tile … --upsample 32769`),
//! `HERITAGE_LOD_TILE_BUDGET_MIB` sets the budget (default 256), `HERITAGE_LOD_LOADERS` the loader
//! threads (default 2). The flight: 10 s east at 250 m/s, 40 m over the highest ground below, 30
//! frames a second of wall time (each frame selects, then sleeps out its 33 ms).

use std::path::PathBuf;
use std::time::{Duration, Instant};

use glam::DVec3;
use heritage_lod::camera::Camera;
use heritage_lod::terrain::detail::{DetailParams, DetailSampler};
use heritage_lod::terrain::pyramid::NodeId;
use heritage_lod::terrain::select::SelectParams;
use heritage_lod::terrain::tiles::stream::StreamedTerrain;
use heritage_lod::terrain::tiles::write::{write_tileset, TileOptions};

fn env_u64(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// The tile set to fly: the one named, or a 4097² one made now (the folder is kept alive).
fn tile_set() -> (PathBuf, Option<tempfile::TempDir>) {
    if let Ok(dir) = std::env::var("HERITAGE_LOD_TILESET") {
        return (PathBuf::from(dir), None);
    }
    let source = heritage_lod::scene::load_scene(&heritage_lod::scene::real_dem_scene_path())
        .expect("the bundled real DEM")
        .terrain
        .heightmap;
    let params = DetailParams {
        side: 4097,
        seed: 7,
        ..DetailParams::default()
    };
    let dir = tempfile::tempdir().expect("a temporary folder");
    let start = Instant::now();
    write_tileset(
        &DetailSampler::new(&source, &params),
        dir.path(),
        &TileOptions::default(),
    )
    .expect("tiles");
    println!(
        "made a 4097² tile set in {:.1} s",
        start.elapsed().as_secs_f64()
    );
    (dir.path().to_path_buf(), Some(dir))
}

/// The highest ground under a world (x, z), from the leaves' bounds (no samples needed).
fn ground_max_m(terrain: &StreamedTerrain, x_m: f64, z_m: f64) -> f64 {
    let pyramid = &terrain.set.pyramid;
    let depth = pyramid.leaf_depth();
    let size = f64::from(pyramid.node_size(depth));
    let last = (1u32 << depth) - 1;
    let at = |m: f64, spacing: f64| ((m / spacing / size).floor().max(0.0) as u32).min(last);
    let node = NodeId {
        depth,
        x: at(x_m, terrain.frame.spacing_m.x),
        z: at(z_m, terrain.frame.spacing_m.y),
    };
    let b = pyramid.bounds(node);
    if b.is_empty() {
        f64::from(terrain.set.index.height_range_m[1])
    } else {
        f64::from(b.max_m)
    }
}

fn percentile(values: &mut [f64], p: f64) -> f64 {
    values.sort_by(f64::total_cmp);
    values[((values.len() - 1) as f64 * p).round() as usize]
}

fn peak_rss_mib() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

fn main() {
    let (dir, _keep) = tile_set();
    let budget = env_u64("HERITAGE_LOD_TILE_BUDGET_MIB", 256) << 20;
    let loaders = env_u64("HERITAGE_LOD_LOADERS", 2) as usize;
    let open = Instant::now();
    let terrain = StreamedTerrain::open(&dir, budget, loaders).expect("a tile set");
    let p = &terrain.set.index.params;
    println!(
        "{}: {}² grid, {} levels; index opened in {:.2} s",
        dir.display(),
        p.side,
        terrain.set.layout.levels(),
        open.elapsed().as_secs_f64()
    );
    let extent = DVec3::new(
        f64::from(p.data_size[0] - 1) * p.spacing_m[0],
        0.0,
        f64::from(p.data_size[1] - 1) * p.spacing_m[1],
    );
    let params = SelectParams::default();
    let camera_at = |t: f64| {
        let (x, z) = (extent.x * 0.2 + 250.0 * t, extent.z * 0.5);
        let y = ground_max_m(&terrain, x, z) + 40.0;
        Camera::new(DVec3::new(x, y, z), 90.0, -10.0, (1280, 720))
    };
    let start = Instant::now();
    let first = terrain.select_complete(&camera_at(0.0), &params);
    println!(
        "first complete frame: {:.2} s, {} nodes, {} tiles loaded, error {:.2} px",
        start.elapsed().as_secs_f64(),
        first.nodes.len(),
        terrain.cache.stats().loaded,
        first.max_error_px
    );
    let frame = Duration::from_secs_f64(1.0 / 30.0);
    let loaded_before = terrain.cache.stats().loaded;
    let flight = Instant::now();
    let (mut errors, mut select_ms, mut waiting_frames) = (Vec::new(), Vec::new(), 0);
    let mut nodes = Vec::new();
    for i in 0..300 {
        let t0 = Instant::now();
        let s = terrain.select(&camera_at(f64::from(i) / 30.0), &params);
        select_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        errors.push(f64::from(s.streaming_error_px));
        nodes.push(s.nodes.len() as f64);
        waiting_frames += usize::from(!s.waiting.is_empty());
        std::thread::sleep(frame.saturating_sub(t0.elapsed()));
    }
    let seconds = flight.elapsed().as_secs_f64();
    let stats = terrain.cache.stats();
    println!(
        "flight: 300 frames in {seconds:.1} s; {} tiles loaded ({:.0}/s), {} evicted, {} over budget, {} failed",
        stats.loaded - loaded_before,
        (stats.loaded - loaded_before) as f64 / seconds,
        stats.evicted,
        stats.over_budget,
        stats.failed
    );
    println!(
        "streaming error px: p50 {:.2}, p95 {:.2}, max {:.2}; {waiting_frames} of 300 frames waited",
        percentile(&mut errors, 0.5),
        percentile(&mut errors, 0.95),
        percentile(&mut errors, 1.0)
    );
    println!(
        "selection ms: p50 {:.2}, p95 {:.2}; nodes drawn p50 {:.0}, min {:.0}",
        percentile(&mut select_ms, 0.5),
        percentile(&mut select_ms, 0.95),
        percentile(&mut nodes, 0.5),
        percentile(&mut nodes, 0.0)
    );
    println!(
        "memory: cache {:.0} MiB of {:.0} MiB budget, peak RSS {:.0} MiB",
        stats.bytes as f64 / f64::from(1u32 << 20),
        budget as f64 / f64::from(1u32 << 20),
        peak_rss_mib()
    );
}
