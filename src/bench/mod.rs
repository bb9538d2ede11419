//! `heritage-lod bench`: fly each scene's camera path headless under each technique configuration
//! and size, and write the run's folder (results, report beside the paper's tables, plots).

pub mod ao_error;
pub mod hold_budget;
pub mod image_error;
mod measure;
pub mod plots;
mod print;
pub mod report;
pub mod results;
mod shot_order;
pub mod sweep;
pub mod sweep_report;

pub use measure::{measure, FrameBudget};

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use glam::DVec3;

use crate::camera::Camera;
use crate::render::gpu::Gpu;
use crate::render::headless::Headless;
use crate::render::timing::{Pass, TimingSource};
use crate::render::{LeftOut, RenderOptions};
use crate::scene::{bundled_scene_path, load_scene, Scene, WorldSource, BUNDLED_SCENES};
use crate::settings::AoQuality;
use crate::terrain::resample::bilinear_upsample;
use crate::terrain::Terrain;
use crate::visibility::Techniques;

/// What `bench` runs (the command line's `bench` arguments, parsed and checked).
#[derive(Clone, Debug)]
pub struct BenchConfig {
    /// One world to bench instead of the bundled scenes (the default: the bundled scenes).
    pub world: WorldSource,
    /// Bundled scene names, comma-separated, or `all`; `None`: all of them, unless `world` or `path`
    /// names one.
    pub scenes: Option<String>,
    /// Measured frames per configuration.
    pub frames: u32,
    /// Warm-up frames per configuration.
    pub warmup: u32,
    /// Stop measuring a configuration after this many seconds, once it has `min_frames`.
    pub max_seconds: f64,
    pub min_frames: u32,
    /// Each scene and configuration runs at each of these viewports.
    pub sizes: Vec<(u32, u32)>,
    /// Error budget of the LOD configurations, pixels.
    pub tau: f32,
    pub fade_band: f32,
    /// The configurations compared, each with `tau` and `fade_band`.
    pub techniques: Vec<Techniques>,
    /// Bilinearly up-sample the terrain to SIDE² first.
    pub upsample: Option<u32>,
    /// `None`: as each scene sets.
    pub ao: Option<AoQuality>,
    pub no_shadows: bool,
    pub no_depth_prepass: bool,
    /// Draws left out of every frame, to price them.
    pub left_out: LeftOut,
    /// The run's folder is made under this one.
    pub out: PathBuf,
    /// The smoke test: movers, 640x360, 4 frames after 1 warm-up.
    pub quick: bool,
    /// Compare two earlier runs instead of running.
    pub compare: Option<[PathBuf; 2]>,
    /// Fly this camera path instead of the scene's own.
    pub path: Option<PathBuf>,
    /// Fly each scene under a frame budget of this many frames per second instead.
    pub target_fps: Option<f64>,
    /// The bounds the budget moves in (`--budget-max-tau`, `--budget-min-scale`).
    pub budget_limits: crate::frame_budget::BudgetLimits,
    /// The terrain's patch size (`Auto`: the adapter's).
    pub patch_cells: crate::settings::PatchCells,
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
    pub size: (u32, u32),
    pub frames: usize,
    pub frame_ms: results::FrameStats,
    /// Each measured frame's time and triangles, in measuring order: every configuration measures
    /// the same shots in the same order, so two runs' first `n` frames are the same views.
    pub frame_ms_in_order: Vec<f64>,
    pub triangles_in_order: Vec<u64>,
    /// Measured frames that kept the previous frame's static layer (the camera did not move).
    pub static_layer_reused_frames: usize,
    pub select_ms_mean: f64,
    pub triangles_mean: f64,
    /// Of them, the terrain's (the draw list's nodes: the frame-depth test defers no terrain).
    pub terrain_triangles_mean: f64,
    pub draw_calls_mean: f64,
    pub culled: results::Culled,
    /// Mean CPU ms of each visibility stage ([`crate::visibility::VisibilityStats::stage_ms`]).
    pub stage_ms_mean: Vec<(&'static str, f64)>,
    pub max_error_px: f32,
    /// Mean GPU time per pass over the frames it ran in (`None`: never ran or not timed).
    pub pass_ms_mean: [Option<f64>; Pass::ALL.len()],
    /// Without timestamp queries: mean whole-frame submit-to-idle time, milliseconds.
    pub frame_wait_ms_mean: Option<f64>,
    pub timing: TimingSource,
}

/// A timed camera: scene time (poses movers) and pose.
pub type Shot = (f64, Camera);

/// The frames to fly: the scene's camera path sampled evenly, else [`default_flight`].
pub fn shots(scene: &Scene, frames: u32, viewport_px: (u32, u32)) -> Vec<Shot> {
    match &scene.camera_path {
        Some(path) => (0..frames.max(1))
            .map(|i| {
                let t = path.keys[0].t_s
                    + path.duration_s() * f64::from(i) / f64::from(frames.max(2) - 1);
                (t, path.camera_at(t, viewport_px))
            })
            .collect(),
        None => default_flight(&scene.terrain, frames, viewport_px)
            .into_iter()
            .map(|c| (0.0, c))
            .collect(),
    }
}

/// Resident memory of this process, MiB (Linux `/proc/self/status`; `None` elsewhere).
pub fn resident_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

/// The process's peak resident memory since the last [`reset_peak_memory`], MiB (Linux `VmHWM`).
pub fn peak_resident_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

/// Restarts the peak-memory count at the current RSS (Linux ≥ 4.0: `clear_refs` value 5); false
/// where that is not possible, and the peak then covers the process so far.
pub fn reset_peak_memory() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// `heritage-lod bench`.
pub fn run_bench(args: &BenchConfig) -> Result<()> {
    if let Some([a, b]) = &args.compare {
        let (a, b) = (results::read_run(a)?, results::read_run(b)?);
        print!("{}", results::compare(&a, &b));
        return Ok(());
    }
    let plan = Plan::of(args)?;
    if !args.left_out.is_empty() {
        eprintln!(
            "warning: --leave-out {}: those draws are left out of every frame to price them; the \
             images are incomplete",
            args.left_out.describe()
        );
    }
    let one_scene = args.world.is_named() || args.path.is_some();
    let jobs: Vec<SceneJob> = if args.quick {
        vec![SceneJob::Bundled("movers".into())]
    } else if let Some(list) = args.scenes.as_deref().filter(|_| !one_scene) {
        scene_list(list)?
    } else if one_scene {
        vec![SceneJob::World]
    } else {
        scene_list("all")?
    };
    let gpu = Gpu::headless()?;
    println!("{}", gpu.adapter_lines());
    for &size in &plan.sizes {
        gpu.check_target_size(size)?;
    }
    if let Some(fps) = args.target_fps {
        return run_budget_bench(args, &plan, &jobs, &gpu, fps);
    }
    let configs = &args.techniques;
    let progress = progress_bar((jobs.len() * plan.sizes.len() * configs.len()) as u64);
    let mut scenes = Vec::new();
    for job in &jobs {
        let reset = reset_peak_memory();
        let rss_before = resident_mib();
        let start = Instant::now();
        let (name, scene) = job.load(args, &gpu)?;
        let mut headless = Headless::for_scene(&gpu, &scene)?;
        let load_s = start.elapsed().as_secs_f64();
        let memory = resident_mib().zip(rss_before).map(|(a, b)| a - b);
        // (`ProgressBar::println` prints nothing when the bar is hidden, e.g. into a pipe.)
        let patches = scene.terrain.drawn_pyramid().patch_cells();
        progress.suspend(|| {
            println!(
                "== {name}: {} (load {load_s:.2} s, terrain patches of {patches} cells)",
                scene.label
            )
        });
        let mut runs = Vec::new();
        for &size in &plan.sizes {
            let shots = shots(&scene, plan.frames, size);
            let these = configurations(
                args,
                &plan,
                configs,
                &gpu,
                &mut headless,
                &scene,
                &shots,
                &progress,
                &name,
            )?;
            progress.suspend(|| {
                print::print_runs(&these);
                print::print_ratios(&these, size);
            });
            runs.extend(these);
        }
        let memory = SceneMemory {
            load_mib: memory,
            start_mib: rss_before,
            peak_mib: peak_resident_mib().filter(|_| reset),
        };
        scenes.push(scene_result(&name, &scene, load_s, &memory, &runs));
    }
    progress.finish_and_clear();
    print::print_summary(&plan, args.tau, &gpu, &scenes);
    write_results(args, &plan, &gpu, scenes)
}

/// `bench --target-fps`: every scene and size flown under the budget, as a table in
/// `DIR/budget-<time>/budget.md`.
fn run_budget_bench(
    args: &BenchConfig,
    plan: &Plan,
    jobs: &[SceneJob],
    gpu: &Gpu,
    target_fps: f64,
) -> Result<()> {
    if !(target_fps.is_finite() && target_fps > 0.0) {
        bail!("--target-fps {target_fps} must be a positive number of frames per second");
    }
    let techniques = Techniques::parse("lod+occlusion", args.tau)
        .map_err(|e| anyhow::anyhow!("--tau {}: {e}", args.tau))?;
    let mut runs = Vec::new();
    for job in jobs {
        let (name, scene) = job.load(args, gpu)?;
        let mut headless = Headless::for_scene(gpu, &scene)?;
        let options = bench_render_options(args, &scene);
        for &size in &plan.sizes {
            let shots = shots(&scene, plan.frames, size);
            let run = hold_budget::hold_budget(
                gpu,
                &mut headless,
                &name,
                &scene,
                &shots,
                &techniques,
                &options,
                target_fps,
                args.budget_limits,
                2 * shots.len(),
            )?;
            println!(
                "{name} {}x{}: {:.1} ms a settled frame, τ {} px, scale {:.3}, max error {:.2} px",
                size.0,
                size.1,
                run.settled_ms_mean,
                run.final_choice.tau_px,
                run.final_choice.scale,
                run.max_error_display_px
            );
            runs.push(run);
        }
    }
    let table = hold_budget::table(&runs, &gpu.describe());
    print!("{table}");
    let dir = results::new_run_dir(&args.out, &crate::output_files::timestamp_stem("budget"))?;
    std::fs::write(dir.join("budget.md"), &table)
        .with_context(|| format!("{}: cannot write budget.md", dir.display()))?;
    println!("results: {}", dir.display());
    Ok(())
}

/// A progress bar on standard error with what runs and the time left (hidden when it is not a
/// terminal).
fn progress_bar(total: u64) -> indicatif::ProgressBar {
    crate::progress::bar(total, "runs")
}

/// What a benchmark loads: a bundled scene by name, or the scene the world arguments name.
enum SceneJob {
    Bundled(String),
    World,
}

impl SceneJob {
    /// The scene, its terrain in the patches `--patch-cells` (or the adapter) asks for.
    fn load(&self, args: &BenchConfig, gpu: &Gpu) -> Result<(String, Scene)> {
        let (name, mut scene) = match self {
            SceneJob::Bundled(name) => (name.clone(), load_scene(&bundled_scene_path(name))?),
            SceneJob::World => {
                let name = args
                    .world
                    .file_stem()
                    .unwrap_or_else(|| "scene".to_string());
                (name, world_scene(args)?)
            }
        };
        crate::view_settings::fit_terrain_patches(&mut scene, args.patch_cells, gpu);
        Ok((name, scene))
    }
}

/// `--scenes`: `all`, or bundled names.
fn scene_list(list: &str) -> Result<Vec<SceneJob>> {
    Ok(scene_names(list)?
        .into_iter()
        .map(SceneJob::Bundled)
        .collect())
}

/// The bundled scenes `list` names (`all`: every one), refusing unknown names.
pub fn scene_names(list: &str) -> Result<Vec<String>> {
    let names: Vec<String> = if list == "all" {
        BUNDLED_SCENES.iter().map(|s| s.to_string()).collect()
    } else {
        list.split(',').map(|s| s.trim().to_string()).collect()
    };
    for name in &names {
        if !bundled_scene_path(name).exists() {
            bail!(
                "--scenes: no bundled scene {name:?} (have {}){}",
                BUNDLED_SCENES.join(", "),
                crate::suggest::did_you_mean(name, &BUNDLED_SCENES)
            );
        }
    }
    Ok(names)
}

/// The world arguments' scene, up-sampled and given `--path` as asked.
fn world_scene(args: &BenchConfig) -> Result<Scene> {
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
    if let Some(file) = &args.path {
        let path = crate::scene::camera_path::CameraPath::load(file, &scene.terrain.heightmap)?;
        println!(
            "camera path: {} ({} keys, {:.1} s)",
            file.display(),
            path.keys.len(),
            path.duration_s()
        );
        scene.camera_path = Some(path);
    }
    println!(
        "terrain: {} ({}x{} padded to {}², {} full-resolution triangles)",
        scene.terrain.label,
        scene.terrain.heightmap.data_size().0,
        scene.terrain.heightmap.data_size().1,
        scene.terrain.heightmap.side(),
        scene.terrain.full_resolution_triangles()
    );
    Ok(scene)
}

/// Sizes and frame counts of a run (`--quick` replaces the given ones).
pub(super) struct Plan {
    pub(super) sizes: Vec<(u32, u32)>,
    frames: u32,
    warmup: u32,
}

impl Plan {
    fn of(args: &BenchConfig) -> Result<Self> {
        Ok(if args.quick {
            Self {
                sizes: vec![(640, 360)],
                frames: 4,
                warmup: 1,
            }
        } else {
            Self {
                sizes: args.sizes.clone(),
                frames: args.frames,
                warmup: args.warmup,
            }
        })
    }
}

/// Resident memory around one scene, MiB.
struct SceneMemory {
    /// Growth while loading the scene and building its renderer.
    load_mib: Option<f64>,
    start_mib: Option<f64>,
    peak_mib: Option<f64>,
}

fn scene_result(
    name: &str,
    scene: &Scene,
    load_s: f64,
    memory: &SceneMemory,
    runs: &[RunSummary],
) -> results::SceneResult {
    results::SceneResult {
        name: name.to_string(),
        label: scene.label.clone(),
        hash: results::files_hash(&scene.source_files),
        full_detail_triangles: scene.full_detail_triangles(),
        patch_cells: scene.terrain.drawn_pyramid().patch_cells(),
        load_s,
        memory_mib: memory.load_mib,
        start_memory_mib: memory.start_mib,
        peak_memory_mib: memory.peak_mib,
        runs: runs.iter().map(results::RunResult::from_summary).collect(),
    }
}

/// Writes the run's folder under `--out` and says where.
fn write_results(
    args: &BenchConfig,
    plan: &Plan,
    gpu: &Gpu,
    scenes: Vec<results::SceneResult>,
) -> Result<()> {
    let file = results::ResultsFile {
        schema: results::SCHEMA.to_string(),
        git_revision: results::git_revision(),
        adapter: gpu.describe(),
        machine: results::machine(),
        settings: results::Settings {
            sizes: plan.sizes.iter().map(|s| [s.0, s.1]).collect(),
            tau_px: args.tau,
            fade_band: args.fade_band,
            frames: plan.frames,
            warmup: plan.warmup,
            max_seconds: args.max_seconds,
            min_frames: args.min_frames,
            ao: args.ao.map_or("as each scene sets".to_string(), |quality| {
                crate::settings::AoSettings {
                    quality,
                    ..Default::default()
                }
                .describe()
            }),
            shadows: !args.no_shadows,
            depth_prepass: !args.no_depth_prepass,
            left_out: args.left_out.describe(),
        },
        scenes,
    };
    let dir = results::new_run_dir(&args.out, &crate::output_files::timestamp_stem("bench"))?;
    write_run_files(&dir, &file)?;
    println!("results: {}", dir.display());
    Ok(())
}

/// The scene's shading as `--ao`, `--no-shadows` and `--no-depth-prepass` adjust it.
fn bench_render_options(args: &BenchConfig, scene: &Scene) -> RenderOptions {
    let options = crate::view_settings::scene_render_options(scene, args.ao, None);
    RenderOptions {
        shadows: !args.no_shadows && options.shadows,
        depth_prepass: !args.no_depth_prepass,
        left_out: args.left_out,
        ..options
    }
}

/// Every configuration, same shots, in order.
#[allow(clippy::too_many_arguments)]
fn configurations(
    args: &BenchConfig,
    plan: &Plan,
    configs: &[Techniques],
    gpu: &Gpu,
    headless: &mut Headless,
    scene: &Scene,
    shots: &[Shot],
    progress: &indicatif::ProgressBar,
    scene_name: &str,
) -> Result<Vec<RunSummary>> {
    let mut runs = Vec::new();
    let options = bench_render_options(args, scene);
    let size = shots.first().map_or((0, 0), |(_, c)| c.viewport_px);
    for techniques in configs {
        progress.set_message(format!(
            "{scene_name} {}x{} {}",
            size.0,
            size.1,
            techniques.name()
        ));
        runs.push(measure(
            gpu,
            headless,
            scene,
            shots,
            techniques,
            &FrameBudget {
                warmup: plan.warmup,
                max_seconds: args.max_seconds,
                min_frames: args.min_frames,
            },
            &techniques.name(),
            &options,
        )?);
        progress.inc(1);
    }
    Ok(runs)
}

/// Writes `results.json`, `results.csv`, `report.md` and the plots into `dir` (a folder made by
/// [`results::new_run_dir`]).
pub fn write_run_files(dir: &Path, results: &results::ResultsFile) -> Result<()> {
    let json = serde_json::to_string_pretty(results)?;
    for (name, text) in [
        ("results.json", json),
        ("results.csv", report::results_csv(results)),
        ("report.md", report::report_markdown(results)),
    ] {
        let path = dir.join(name);
        std::fs::write(&path, text).with_context(|| format!("{}: cannot write", path.display()))?;
    }
    plots::write_bench_plots(dir, results)
}
