//! Streaming a tile set while flying and drawing it (issue 26's measurements): time to the first
//! complete frame, tiles loaded per second, frame time and streaming error (px) frame by frame,
//! and peak RSS against the tile budget; on request, the same flight drawn by the in-memory path.
//!
//! `cargo bench --bench streaming` builds a 4097² set from the bundled DEM in a temporary folder
//! and flies it streamed, then in memory. `HERITAGE_LOD_TILESET=DIR` flies an existing set
//! (`heritage-lod tile … --upsample 32769`), `HERITAGE_LOD_IN_MEMORY=1` also flies its finest level
//! held whole (maps that fit), `HERITAGE_LOD_TILE_BUDGET_MIB` sets the RAM budget (default 128; the
//! GPU atlas holds as many tiles), `HERITAGE_LOD_LOADERS` the loader threads (default 4),
//! `HERITAGE_LOD_FRAMES` the frames (default 300: 10 s of flight).
//!
//! The flight: east at 250 m/s, 40 m over the highest ground below, 1280×720, 30 frames to a
//! second of flight whatever the frames cost (so both paths draw the same cameras); the streamed
//! path never waits for tiles, as the window does, and its loaders run while frames are drawn.

use std::path::PathBuf;
use std::time::Instant;

use glam::DVec3;
use heritage_lod::camera::Camera;
use heritage_lod::render::gpu::Gpu;
use heritage_lod::render::headless::Headless;
use heritage_lod::render::RenderOptions;
use heritage_lod::scene::world_source::{streamed_terrain, HeldLevel, STREAM_PROXY_MAX_SAMPLES};
use heritage_lod::terrain::detail::{DetailParams, DetailSampler};
use heritage_lod::terrain::pyramid::NodeId;
use heritage_lod::terrain::tiles::read::TileSet;
use heritage_lod::terrain::tiles::stream::StreamBudget;
use heritage_lod::terrain::tiles::write::{write_tileset, TileOptions};
use heritage_lod::terrain::Terrain;
use heritage_lod::visibility::{Techniques, Visibility};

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
fn ground_max_m(set: &TileSet, x_m: f64, z_m: f64) -> f64 {
    let pyramid = &set.pyramid;
    let depth = pyramid.leaf_depth();
    let size = f64::from(pyramid.node_size(depth));
    let last = (1u32 << depth) - 1;
    let spacing = set.index.params.spacing_m;
    let at = |m: f64, spacing: f64| ((m / spacing / size).floor().max(0.0) as u32).min(last);
    let node = NodeId {
        depth,
        x: at(x_m, spacing[0]),
        z: at(z_m, spacing[1]),
    };
    let b = pyramid.bounds(node);
    if b.is_empty() {
        f64::from(set.index.height_range_m[1])
    } else {
        f64::from(b.max_m)
    }
}

fn percentile(values: &[f64], p: f64) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn peak_rss_mib() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

/// Frame times (visibility + drawing, GPU finished), ms, and the streaming error of each frame.
struct Flight {
    frame_ms: Vec<f64>,
    streaming_px: Vec<f64>,
    seconds: f64,
    /// The GPU tiles after the last frame (streamed terrains).
    atlas: Option<heritage_lod::render::tile_atlas::AtlasStats>,
}

/// Draws `cameras` in order through `visibility`.
fn fly(gpu: &Gpu, terrain: &Terrain, visibility: &mut Visibility, cameras: &[Camera]) -> Flight {
    let mut headless = Headless::new(gpu, terrain).expect("renderer");
    let options = RenderOptions::default();
    let techniques = Techniques::default();
    let start = Instant::now();
    let (mut frame_ms, mut streaming_px, mut atlas) = (Vec::new(), Vec::new(), None);
    for camera in cameras {
        let t0 = Instant::now();
        let list = visibility.build(terrain, &Default::default(), camera, &techniques, 0.0);
        let frame = headless
            .draw(gpu, terrain, camera, &list, &options)
            .expect("frame");
        atlas = frame.stats.tile_atlas;
        frame_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        streaming_px.push(list.stats.streaming.map_or(0.0, |s| f64::from(s.error_px)));
    }
    Flight {
        frame_ms,
        streaming_px,
        seconds: start.elapsed().as_secs_f64(),
        atlas,
    }
}

fn print_frames(label: &str, f: &Flight) {
    println!(
        "{label}: {} frames in {:.1} s; frame ms p50 {:.1}, p95 {:.1}, max {:.1}",
        f.frame_ms.len(),
        f.seconds,
        percentile(&f.frame_ms, 0.5),
        percentile(&f.frame_ms, 0.95),
        percentile(&f.frame_ms, 1.0)
    );
}

fn main() {
    let (dir, _keep) = tile_set();
    let budget = env_u64("HERITAGE_LOD_TILE_BUDGET_MIB", 128) << 20;
    let loaders = env_u64("HERITAGE_LOD_LOADERS", 4) as usize;
    let frames = env_u64("HERITAGE_LOD_FRAMES", 300) as usize;
    let in_memory = std::env::var("HERITAGE_LOD_IN_MEMORY").is_ok() || _keep.is_some();
    let gpu = Gpu::headless().expect("an adapter");
    println!("adapter: {}", gpu.describe());
    let open = Instant::now();
    let streamed = streamed_terrain(
        &dir.to_string_lossy(),
        HeldLevel::Within(STREAM_PROXY_MAX_SAMPLES),
        &StreamBudget {
            ram_bytes: budget,
            gpu_bytes: budget * 2,
            loaders,
        },
    )
    .expect("a tile set");
    let stream = streamed.stream.clone().expect("streamed");
    let set = stream.set.clone();
    let p = &set.index.params;
    println!(
        "{}: {}² grid, {} levels, the CPU holds {}²; opened in {:.2} s (index and that level)",
        dir.display(),
        p.side,
        set.layout.levels(),
        streamed.heightmap.side(),
        open.elapsed().as_secs_f64()
    );
    let extent = DVec3::new(
        f64::from(p.data_size[0] - 1) * p.spacing_m[0],
        0.0,
        f64::from(p.data_size[1] - 1) * p.spacing_m[1],
    );
    let cameras: Vec<Camera> = (0..=frames)
        .map(|i| {
            let t = i as f64 / 30.0;
            let (x, z) = (extent.x * 0.2 + 250.0 * t, extent.z * 0.5);
            let y = ground_max_m(&set, x, z) + 40.0;
            Camera::new(DVec3::new(x, y, z), 90.0, -10.0, (1280, 720))
        })
        .collect();

    let start = Instant::now();
    let mut waiting = Visibility::default();
    let first = fly(&gpu, &streamed, &mut waiting, &cameras[..1]);
    println!(
        "first complete frame: {:.2} s ({} tiles loaded; drawing {:.0} ms)",
        start.elapsed().as_secs_f64(),
        stream.cache.stats().loaded,
        first.frame_ms[0]
    );
    let loaded_before = stream.cache.stats().loaded;
    let mut window = Visibility::never_waiting_for_tiles();
    let flight = fly(&gpu, &streamed, &mut window, &cameras[1..]);
    let stats = stream.cache.stats();
    print_frames("streamed", &flight);
    let waited = flight.streaming_px.iter().filter(|e| **e > 0.0).count();
    println!(
        "tiles: {} loaded in flight ({:.1}/s), {} evicted, {} over budget, {} failed; streaming error px p50 {:.2}, p95 {:.2}, max {:.2} ({waited} frames drew an ancestor)",
        stats.loaded - loaded_before,
        (stats.loaded - loaded_before) as f64 / flight.seconds,
        stats.evicted,
        stats.over_budget,
        stats.failed,
        percentile(&flight.streaming_px, 0.5),
        percentile(&flight.streaming_px, 0.95),
        percentile(&flight.streaming_px, 1.0)
    );
    let mib = |b: u64| b as f64 / f64::from(1u32 << 20);
    let atlas = flight.atlas.unwrap_or_default();
    let tile_side = u64::from(set.layout.tile_cells + 1);
    println!(
        "memory: tile cache {:.0} MiB of a {:.0} MiB budget; GPU atlas {} tiles in {} slots ({:.0} MiB); peak RSS {:.0} MiB",
        mib(stats.bytes),
        mib(budget),
        atlas.used,
        atlas.slots,
        mib(u64::from(atlas.slots) * tile_side * tile_side * 8),
        peak_rss_mib()
    );
    if in_memory {
        let level = set.layout.levels() - 1;
        let whole = Terrain::new(
            set.assemble_level(level).expect("the finest level"),
            "whole",
        );
        let held = fly(&gpu, &whole, &mut Visibility::default(), &cameras[1..]);
        print_frames("in memory", &held);
        println!(
            "streamed / in memory: frame p50 {:.2}×, p95 {:.2}×",
            percentile(&flight.frame_ms, 0.5) / percentile(&held.frame_ms, 0.5),
            percentile(&flight.frame_ms, 0.95) / percentile(&held.frame_ms, 0.95)
        );
    }
}
