//! `heritage-lod bench`: fly a fixed path headless and compare full resolution with LOD in one run.
//! Minimal for now (issue #7 grows it into the paper's comparisons).

use std::time::Instant;

use anyhow::Result;
use clap::Args;
use glam::DVec3;

use crate::camera::Camera;
use crate::cli::{parse_size, WorldArgs};
use crate::render::gpu::Gpu;
use crate::render::headless::Headless;
use crate::render::RenderOptions;
use crate::terrain::resample::bilinear_upsample;
use crate::terrain::Terrain;
use crate::visibility::{build_draw_list, Techniques};

#[derive(Debug, Args)]
pub struct BenchArgs {
    #[command(flatten)]
    pub world: WorldArgs,
    /// Measured frames per configuration.
    #[arg(long, default_value_t = 60)]
    pub frames: u32,
    /// Warm-up frames per configuration (not measured).
    #[arg(long, default_value_t = 3)]
    pub warmup: u32,
    /// Viewport: WIDTHxHEIGHT.
    #[arg(long, default_value = "1280x720")]
    pub size: String,
    /// Error budget of the LOD configuration, pixels.
    #[arg(long, default_value_t = 1.0)]
    pub tau: f32,
    /// Bilinearly up-sample the terrain to SIDE² first (adds no detail; labelled as such).
    #[arg(long)]
    pub upsample: Option<u32>,
}

/// A deterministic low flight across the terrain: from its south-west to its north-east quarter,
/// 150 m above the highest point, looking ahead and 12° down.
pub fn default_flight(terrain: &Terrain, frames: u32, viewport_px: (u32, u32)) -> Vec<Camera> {
    let hm = &terrain.heightmap;
    let extent = hm.data_extent_m();
    let (_, hi) = hm.height_range_m();
    let start = hm.origin_m() + DVec3::new(0.2 * extent.x, f64::from(hi) + 150.0, 0.8 * extent.y);
    let end = hm.origin_m() + DVec3::new(0.8 * extent.x, f64::from(hi) + 150.0, 0.2 * extent.y);
    let yaw = (end.x - start.x).atan2(-(end.z - start.z)).to_degrees() as f32;
    (0..frames.max(1))
        .map(|i| {
            let t = f64::from(i) / f64::from(frames.max(2) - 1);
            Camera::new(start.lerp(end, t), yaw, -12.0, viewport_px)
        })
        .collect()
}

/// One configuration's measurements.
#[derive(Clone, Debug, Default)]
pub struct RunSummary {
    pub name: String,
    pub frame_ms_mean: f64,
    pub frame_ms_p95: f64,
    pub select_ms_mean: f64,
    pub triangles_mean: f64,
    pub max_error_px: f32,
}

/// Flies the path with the given techniques and summarises it.
pub fn measure(
    gpu: &Gpu,
    headless: &mut Headless,
    terrain: &Terrain,
    path: &[Camera],
    techniques: &Techniques,
    warmup: u32,
    name: &str,
) -> Result<RunSummary> {
    let options = RenderOptions::default();
    for camera in path.iter().take(warmup as usize) {
        let list = build_draw_list(terrain, camera, techniques);
        headless.draw(gpu, terrain, camera, &list, &options)?;
    }
    let (mut frame_ms, mut select_ms, mut triangles, mut max_error) = (vec![], 0.0, 0.0, 0.0f32);
    for camera in path {
        let start = Instant::now();
        let list = build_draw_list(terrain, camera, techniques);
        headless.draw(gpu, terrain, camera, &list, &options)?;
        frame_ms.push(start.elapsed().as_secs_f64() * 1e3);
        select_ms += list.stats.terrain_select_ms;
        triangles += list.stats.terrain_triangles as f64;
        max_error = max_error.max(list.stats.max_error_px);
    }
    let n = path.len().max(1) as f64;
    let mut sorted = frame_ms.clone();
    sorted.sort_by(f64::total_cmp);
    let p95 = sorted[((sorted.len() as f64 * 0.95) as usize).min(sorted.len() - 1)];
    Ok(RunSummary {
        name: name.to_string(),
        frame_ms_mean: frame_ms.iter().sum::<f64>() / n,
        frame_ms_p95: p95,
        select_ms_mean: select_ms / n,
        triangles_mean: triangles / n,
        max_error_px: max_error,
    })
}

/// `heritage-lod bench`.
pub fn run_bench(args: &BenchArgs) -> Result<()> {
    let size = parse_size(&args.size)?;
    let mut scene = args.world.load()?;
    if let Some(side) = args.upsample {
        let map = bilinear_upsample(&scene.terrain.heightmap, side)?;
        let label = format!(
            "{} — bilinearly up-sampled to {}², no added detail",
            scene.terrain.label,
            map.side()
        );
        let start = Instant::now();
        scene.terrain = Terrain::new(map, label);
        println!("pyramid build: {:.2} s", start.elapsed().as_secs_f64());
    }
    let gpu = Gpu::headless()?;
    let adapter = gpu.describe();
    println!("adapter: {adapter}");
    println!(
        "terrain: {} ({}x{} padded to {}², {} full-resolution triangles)",
        scene.terrain.label,
        scene.terrain.heightmap.data_size().0,
        scene.terrain.heightmap.data_size().1,
        scene.terrain.heightmap.side(),
        scene.terrain.full_resolution_triangles()
    );
    let path = default_flight(&scene.terrain, args.frames, size);
    let mut headless = Headless::new(&gpu, &scene.terrain)?;
    let full = Techniques {
        lod: false,
        ..Techniques::default()
    };
    let lod = Techniques {
        tau_px: args.tau,
        ..Techniques::default()
    };
    let runs = [
        measure(
            &gpu,
            &mut headless,
            &scene.terrain,
            &path,
            &full,
            args.warmup,
            "full resolution",
        )?,
        measure(
            &gpu,
            &mut headless,
            &scene.terrain,
            &path,
            &lod,
            args.warmup,
            &format!("LOD τ={}", args.tau),
        )?,
    ];
    println!(
        "{:<18} {:>10} {:>10} {:>8} {:>12} {:>12} {:>10}",
        "config", "frame ms", "p95 ms", "fps", "select ms", "triangles", "max err px"
    );
    for r in &runs {
        println!(
            "{:<18} {:>10.2} {:>10.2} {:>8.1} {:>12.4} {:>12.0} {:>10.3}",
            r.name,
            r.frame_ms_mean,
            r.frame_ms_p95,
            1e3 / r.frame_ms_mean,
            r.select_ms_mean,
            r.triangles_mean,
            r.max_error_px
        );
    }
    println!(
        "LOD vs full: {:.2}% of the triangles, {:.2}x the frame rate ({} frames each, {}x{})",
        100.0 * runs[1].triangles_mean / runs[0].triangles_mean.max(1.0),
        runs[0].frame_ms_mean / runs[1].frame_ms_mean,
        path.len(),
        size.0,
        size.1
    );
    Ok(())
}
