//! The benchmark's output folder, one per run and never overwritten: `results.json`, `results.csv`,
//! `report.md` ([`super::report`]) and PNG plots ([`super::plots`]), which read these types.
//!
//! **`results.json`, schema `heritage-lod-bench/2`**: `schema`; `git_revision` (the commit, `-dirty`
//! with uncommitted changes, or "unknown"); `adapter` (name, backend, driver); `machine` {`cpus`,
//! `os`}; `settings` {`sizes` [[w, h], …], `tau_px`, `fade_band`, `frames`, `warmup`, `max_seconds`, `min_frames`, `ao`,
//! `shadows`}; `scenes` [{`name`, `label`, `hash` (FNV-1a 64 of every file the scene was made from,
//! hex), `full_detail_triangles`, `patch_cells` (the terrain's cells per patch side as drawn; 0 in
//! files written before it was recorded), `load_s` (including a pyramid rebuilt for the adapter's
//! patch size), `memory_mib` (RSS growth while loading, or null),
//! `start_memory_mib` (RSS before loading), `peak_memory_mib` (the process's peak RSS while this
//! scene ran — it includes what earlier scenes left resident — or null), `runs` [{`config`,
//! `size` [w, h], `frames`, `fps_mean`, `frame_ms` {`mean`, `p50`, `p95`, `p99`}, `triangles_mean`,
//! `draw_calls_mean`, `culled` {`frustum`, `portal`, `occlusion`} (means per frame),
//! `visibility_cpu_ms_mean`, `visibility_ms` {stage: mean CPU ms}, `max_error_px`, `pass_ms` {pass
//! name: mean GPU ms}, `frame_wait_ms` (whole frame by CPU submit/wait, without timestamp queries,
//! or null), `timing`, `frame_ms_in_order` and `triangles_in_order` (each measured frame, in the
//! measuring order every configuration shares), `static_layer_reused_frames` (measured frames that
//! kept the last frame's static layer), `terrain_triangles_mean` (of `triangles_mean`, the
//! terrain's); the last four absent in older files}]}]. A reader refuses another `schema`. Version 2 added per-run sizes, scene
//! hashes, peak memory, culled counts and per-stage CPU times (version 1 had one `settings.size`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};

use super::RunSummary;
use crate::render::timing::Pass;

pub const SCHEMA: &str = "heritage-lod-bench/2";

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ResultsFile {
    pub schema: String,
    pub git_revision: String,
    pub adapter: String,
    pub machine: Machine,
    pub settings: Settings,
    pub scenes: Vec<SceneResult>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Machine {
    pub cpus: usize,
    pub os: String,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Settings {
    pub sizes: Vec<[u32; 2]>,
    pub tau_px: f32,
    /// Fraction of τ over which tree levels cross-fade (files from before it was recorded: 0.3).
    #[serde(default = "fade_band_before_it_was_recorded")]
    pub fade_band: f32,
    pub frames: u32,
    pub warmup: u32,
    pub max_seconds: f64,
    /// Frames measured however long they take (files from before it existed: 1).
    #[serde(default = "one_frame_before_it_was_recorded")]
    pub min_frames: u32,
    pub ao: String,
    pub shadows: bool,
    /// Leaf cards drawn with the depth pre-pass (absent in results written before it existed).
    #[serde(default = "written_before_the_pre_pass")]
    pub depth_prepass: bool,
    /// Draws left out of every frame to price them (`--leave-out`; empty: none).
    #[serde(default)]
    pub left_out: String,
}

fn one_frame_before_it_was_recorded() -> u32 {
    1
}

fn written_before_the_pre_pass() -> bool {
    false
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SceneResult {
    pub name: String,
    pub label: String,
    pub hash: String,
    pub full_detail_triangles: u64,
    /// Cells per side of the terrain's patches as drawn (0 in runs written before it was recorded).
    #[serde(default)]
    pub patch_cells: u32,
    pub load_s: f64,
    pub memory_mib: Option<f64>,
    pub start_memory_mib: Option<f64>,
    pub peak_memory_mib: Option<f64>,
    pub runs: Vec<RunResult>,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FrameStats {
    pub mean: f64,
    pub p50: f64,
    pub p95: f64,
    pub p99: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunResult {
    pub config: String,
    pub size: [u32; 2],
    pub frames: usize,
    pub fps_mean: f64,
    pub frame_ms: FrameStats,
    pub triangles_mean: f64,
    pub draw_calls_mean: f64,
    pub culled: Culled,
    pub visibility_cpu_ms_mean: f64,
    pub visibility_ms: BTreeMap<String, f64>,
    pub max_error_px: f32,
    pub pass_ms: BTreeMap<String, f64>,
    pub frame_wait_ms: Option<f64>,
    pub timing: String,
    /// Each measured frame's time and triangles, in measuring order (empty in files written
    /// before they were recorded).
    #[serde(default)]
    pub frame_ms_in_order: Vec<f64>,
    #[serde(default)]
    pub triangles_in_order: Vec<u64>,
    /// Measured frames that kept the previous frame's static layer (a still camera).
    #[serde(default)]
    pub static_layer_reused_frames: usize,
    /// Of `triangles_mean`, the terrain's (0 in files written before it was recorded).
    #[serde(default)]
    pub terrain_triangles_mean: f64,
}

/// One configuration against another: how much faster, and what share of the triangles.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Against {
    /// Base frame time over this run's frame time.
    pub speed_up: f64,
    /// This run's triangles over the base's.
    pub triangle_share: f64,
    /// The frames both runs measured, compared frame for frame; `None` when the per-frame record is
    /// missing (older files) and whole-run means were compared.
    pub shared_frames: Option<usize>,
}

impl RunResult {
    /// This run against `base` over the frames both measured. A run that `--max-seconds` cut short
    /// measured a prefix of the shared measuring order, so comparing whole-run means would set, say,
    /// `none`'s 3 views against `lod+occlusion`'s 5; over the shared prefix both saw the same views.
    pub fn against(&self, base: &RunResult) -> Against {
        let n = self
            .frame_ms_in_order
            .len()
            .min(base.frame_ms_in_order.len());
        let recorded = |r: &RunResult| r.triangles_in_order.len() == r.frame_ms_in_order.len();
        if n == 0 || !recorded(self) || !recorded(base) {
            return Against {
                speed_up: base.frame_ms.mean / self.frame_ms.mean,
                triangle_share: self.triangles_mean / base.triangles_mean.max(1.0),
                shared_frames: None,
            };
        }
        let ms = |r: &RunResult| r.frame_ms_in_order[..n].iter().sum::<f64>();
        let tris = |r: &RunResult| r.triangles_in_order[..n].iter().sum::<u64>() as f64;
        Against {
            speed_up: ms(base) / ms(self),
            triangle_share: tris(self) / tris(base).max(1.0),
            shared_frames: Some(n),
        }
    }
}

/// Candidates culled per frame (means), by the stage that culled them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Culled {
    pub frustum: f64,
    pub portal: f64,
    /// By eq. 7 (`min(D_static, D_dynamic)`).
    pub occlusion: f64,
    /// Trees hidden by the frame's own depth (the two-pass test); 0 in files from before it.
    #[serde(default)]
    pub frame_depth: f64,
    /// Clusters of trees not hidden whole that the frame's depth hid; 0 in files from before it.
    #[serde(default)]
    pub frame_depth_clusters: f64,
    /// Terrain nodes the frame's depth hid; 0 in files from before it.
    #[serde(default)]
    pub frame_depth_nodes: f64,
    /// Clusters outside the frustum of trees across its edge (not drawn); 0 in files from before
    /// trees were cut so.
    #[serde(default)]
    pub frustum_clusters: f64,
}

/// Nearest-rank percentile `p` (0..=1) of `sorted` (ascending); NaN when empty.
pub fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = (p.clamp(0.0, 1.0) * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

impl FrameStats {
    pub fn of(samples: &[f64]) -> Self {
        let mut sorted = samples.to_vec();
        sorted.sort_by(f64::total_cmp);
        Self {
            mean: samples.iter().sum::<f64>() / samples.len().max(1) as f64,
            p50: percentile(&sorted, 0.5),
            p95: percentile(&sorted, 0.95),
            p99: percentile(&sorted, 0.99),
        }
    }
}

impl RunResult {
    pub fn from_summary(r: &RunSummary) -> Self {
        let pass_ms = Pass::ALL
            .iter()
            .zip(r.pass_ms_mean)
            .filter_map(|(p, ms)| ms.map(|ms| (p.name().to_string(), ms)))
            .collect();
        Self {
            config: r.name.clone(),
            size: [r.size.0, r.size.1],
            frames: r.frames,
            fps_mean: 1e3 / r.frame_ms.mean,
            frame_ms: r.frame_ms.clone(),
            triangles_mean: r.triangles_mean,
            draw_calls_mean: r.draw_calls_mean,
            culled: r.culled,
            visibility_cpu_ms_mean: r.select_ms_mean,
            visibility_ms: r
                .stage_ms_mean
                .iter()
                .map(|(name, ms)| (name.to_string(), *ms))
                .collect(),
            max_error_px: r.max_error_px,
            pass_ms,
            frame_wait_ms: r.frame_wait_ms_mean,
            timing: r.timing.describe().to_string(),
            frame_ms_in_order: r.frame_ms_in_order.clone(),
            triangles_in_order: r.triangles_in_order.clone(),
            static_layer_reused_frames: r.static_layer_reused_frames,
            terrain_triangles_mean: r.terrain_triangles_mean,
        }
    }
}

/// The git revision of the checkout this binary was built from (run from anywhere), with `-dirty`
/// when it has uncommitted changes, or "unknown".
pub fn git_revision() -> String {
    std::process::Command::new("git")
        .arg("-C")
        .arg(env!("CARGO_MANIFEST_DIR"))
        .args(["describe", "--always", "--dirty", "--abbrev=40"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|| "unknown".into())
}

pub fn machine() -> Machine {
    Machine {
        cpus: std::thread::available_parallelism().map_or(1, usize::from),
        os: std::env::consts::OS.to_string(),
    }
}

/// A new folder under `base` named `stem`, `stem-2`, … — never one that exists.
pub fn new_run_dir(base: &Path, stem: &str) -> Result<PathBuf> {
    std::fs::create_dir_all(base).with_context(|| format!("{}: cannot create", base.display()))?;
    for n in 1.. {
        let name = if n == 1 {
            stem.to_string()
        } else {
            format!("{stem}-{n}")
        };
        let dir = base.join(name);
        match std::fs::create_dir(&dir) {
            Ok(()) => return Ok(dir),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e).with_context(|| format!("{}: cannot create", dir.display())),
        }
    }
    unreachable!("an unbounded range ends only by returning")
}

/// `config` at `size` in `scene`.
pub fn run_of<'a>(scene: &'a SceneResult, config: &str, size: [u32; 2]) -> Option<&'a RunResult> {
    scene
        .runs
        .iter()
        .find(|r| r.config == config && r.size == size)
}

/// FNV-1a 64 over the bytes of each file in order (and its name, so that a renamed file changes
/// it), as 16 hex digits; files that cannot be read count as their name only.
pub fn files_hash(files: &[PathBuf]) -> String {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |bytes: &[u8]| {
        for b in bytes {
            hash = (hash ^ u64::from(*b)).wrapping_mul(0x0100_0000_01b3);
        }
    };
    for file in files {
        eat(file.file_name().map_or(&[][..], |n| n.as_encoded_bytes()));
        if let Ok(bytes) = std::fs::read(file) {
            eat(&bytes);
        }
    }
    format!("{hash:016x}")
}

/// Every run before `settings.fade_band` existed cross-faded over 0.3 of τ.
fn fade_band_before_it_was_recorded() -> f32 {
    0.3
}

/// Reads a `results.json`, refusing other schemas.
pub fn read(path: &Path) -> Result<ResultsFile> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    let results: ResultsFile = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a benchmark results file", path.display()))?;
    if results.schema != SCHEMA {
        anyhow::bail!(
            "{}: schema {:?}, this build reads {SCHEMA:?}",
            path.display(),
            results.schema
        );
    }
    Ok(results)
}

/// A run's results from its folder or its `results.json`.
pub fn read_run(path: &Path) -> Result<ResultsFile> {
    if path.is_dir() {
        read(&path.join("results.json"))
    } else {
        read(path)
    }
}

/// The ratio B / A of each metric for every (scene, configuration) in both runs, as text.
pub fn compare(a: &ResultsFile, b: &ResultsFile) -> String {
    let mut out = format!(
        "A: {} on {}\nB: {} on {}\nratios B / A (fps above 1 and times below 1 mean B is faster):\n",
        a.git_revision, a.adapter, b.git_revision, b.adapter
    );
    let mut matched = 0;
    for sa in &a.scenes {
        let Some(sb) = b.scenes.iter().find(|s| s.name == sa.name) else {
            continue;
        };
        for ra in &sa.runs {
            let Some(rb) = sb
                .runs
                .iter()
                .find(|r| r.config == ra.config && r.size == ra.size)
            else {
                continue;
            };
            matched += 1;
            let ratio = |x: f64, y: f64| if x > 0.0 { y / x } else { f64::NAN };
            out += &format!(
                "{} {} {}x{}: fps {:.3}, frame ms mean {:.3}, p95 {:.3}, triangles {:.3}, draw calls {:.3}, visibility CPU {:.3}",
                sa.name,
                ra.config,
                ra.size[0],
                ra.size[1],
                ratio(ra.fps_mean, rb.fps_mean),
                ratio(ra.frame_ms.mean, rb.frame_ms.mean),
                ratio(ra.frame_ms.p95, rb.frame_ms.p95),
                ratio(ra.triangles_mean, rb.triangles_mean),
                ratio(ra.draw_calls_mean, rb.draw_calls_mean),
                ratio(ra.visibility_cpu_ms_mean, rb.visibility_cpu_ms_mean),
            );
            for (pass, ms) in &ra.pass_ms {
                if let Some(other) = rb.pass_ms.get(pass) {
                    out += &format!(", {pass} {:.3}", ratio(*ms, *other));
                }
            }
            out += "\n";
        }
    }
    if matched == 0 {
        out += "no scene, configuration and size in common\n";
    }
    out
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    #[test]
    fn percentiles_and_means_match_hand_computed_values() {
        let samples = [4.0, 1.0, 3.0, 2.0, 10.0, 6.0, 5.0, 8.0, 7.0, 9.0];
        let s = FrameStats::of(&samples);
        assert_eq!(s.mean, 5.5);
        // Nearest rank: p50 of 10 samples is the 5th smallest, p95 and p99 the 10th.
        assert_eq!(s.p50, 5.0);
        assert_eq!(s.p95, 10.0);
        assert_eq!(s.p99, 10.0);
        assert_eq!(percentile(&[1.0, 2.0, 3.0, 4.0], 0.25), 1.0);
        assert_eq!(percentile(&[1.0, 2.0, 3.0, 4.0], 0.75), 3.0);
        assert_eq!(percentile(&[7.0], 0.99), 7.0);
        assert!(percentile(&[], 0.5).is_nan());
    }

    #[test]
    fn a_run_cut_short_is_compared_over_the_frames_both_measured() {
        let file = sample();
        let mut none = file.scenes[0].runs[0].clone();
        let mut fast = none.clone();
        // `none` measured 3 views; the faster run the same 3, then 2 cheap ones its longer budget
        // reached. Its whole-run mean (43 ms) would flatter it against none's 200 ms.
        none.frame_ms_in_order = vec![100.0, 200.0, 300.0];
        none.triangles_in_order = vec![1000, 2000, 3000];
        none.frame_ms.mean = 200.0;
        fast.frame_ms_in_order = vec![50.0, 100.0, 50.0, 10.0, 5.0];
        fast.triangles_in_order = vec![10, 20, 30, 1, 1];
        fast.frame_ms.mean = 43.0;
        let a = fast.against(&none);
        assert_eq!(a.shared_frames, Some(3));
        assert!((a.speed_up - 600.0 / 200.0).abs() < 1e-12, "{a:?}");
        assert!((a.triangle_share - 60.0 / 6000.0).abs() < 1e-12, "{a:?}");
        // A file from before the per-frame record compares whole-run means.
        fast.frame_ms_in_order.clear();
        fast.triangles_in_order.clear();
        let old = fast.against(&none);
        assert_eq!(old.shared_frames, None);
        assert!((old.speed_up - 200.0 / 43.0).abs() < 1e-12, "{old:?}");
    }

    pub(crate) fn sample() -> ResultsFile {
        let run = |config: &str, ms: f64, tris: f64| RunResult {
            config: config.into(),
            size: [640, 360],
            frames: 3,
            fps_mean: 1e3 / ms,
            frame_ms: FrameStats {
                mean: ms,
                p50: ms,
                p95: ms * 1.5,
                p99: ms * 2.0,
            },
            triangles_mean: tris,
            draw_calls_mean: 4.0,
            culled: Culled {
                frustum: 10.0,
                portal: 0.0,
                occlusion: 5.0,
                frame_depth: 2.0,
                frame_depth_clusters: 3.0,
                frustum_clusters: 2.0,
                frame_depth_nodes: 4.0,
            },
            visibility_cpu_ms_mean: 1.5,
            visibility_ms: [("selection".to_string(), 0.5)].into_iter().collect(),
            max_error_px: 0.9,
            pass_ms: [("static".to_string(), ms * 0.8)].into_iter().collect(),
            frame_wait_ms: None,
            timing: "GPU timestamp queries".into(),
            frame_ms_in_order: vec![ms; 3],
            triangles_in_order: vec![tris as u64; 3],
            static_layer_reused_frames: 0,
            terrain_triangles_mean: tris / 10.0,
        };
        ResultsFile {
            schema: SCHEMA.into(),
            git_revision: "abc".into(),
            adapter: "test adapter".into(),
            machine: machine(),
            settings: Settings {
                sizes: vec![[640, 360]],
                tau_px: 1.0,
                fade_band: 0.1,
                frames: 3,
                warmup: 1,
                max_seconds: 10.0,
                min_frames: 3,
                ao: "medium".into(),
                shadows: true,
                depth_prepass: true,
                left_out: String::new(),
            },
            scenes: vec![SceneResult {
                name: "forest".into(),
                label: "a forest".into(),
                hash: "0123456789abcdef".into(),
                full_detail_triangles: 57_600_000,
                patch_cells: 32,
                load_s: 1.2,
                memory_mib: Some(100.0),
                start_memory_mib: Some(50.0),
                peak_memory_mib: Some(400.0),
                runs: vec![run("none", 400.0, 5e7), run("lod+occlusion", 100.0, 1e6)],
            }],
        }
    }

    #[test]
    fn results_round_trip_and_the_report_has_every_configuration() {
        let dir = tempfile::tempdir().unwrap();
        let results = sample();
        let run_dir = new_run_dir(dir.path(), "run").unwrap();
        crate::bench::write_run_files(&run_dir, &results).unwrap();
        assert_eq!(read(&run_dir.join("results.json")).unwrap(), results);
        let report = std::fs::read_to_string(run_dir.join("report.md")).unwrap();
        for config in [
            "| none |",
            "| lod+occlusion |",
            "4.00×",
            "| lod | 18.02 | 16.78 |",
        ] {
            assert!(report.contains(config), "{config} not in report:\n{report}");
        }
        let csv = std::fs::read_to_string(run_dir.join("results.csv")).unwrap();
        assert_eq!(csv.lines().count(), 3);
        for plot in [
            "fps-640x360.png",
            "triangles-640x360.png",
            "pass-times-640x360.png",
        ] {
            let image = image::open(run_dir.join(plot)).unwrap();
            assert!(image.width() > 100 && image.height() > 100, "{plot}");
        }
        // A second run never lands in the first's folder.
        let again = new_run_dir(dir.path(), "run").unwrap();
        assert_ne!(again, run_dir);
        assert!(again.ends_with("run-2"));
    }

    #[test]
    fn compare_gives_the_ratio_of_each_metric_for_what_both_runs_have() {
        let a = sample();
        let mut b = sample();
        for r in &mut b.scenes[0].runs {
            r.fps_mean *= 2.0;
            r.frame_ms.mean *= 0.5;
        }
        b.scenes[0].runs.pop(); // B lacks lod+occlusion
        let text = compare(&a, &b);
        assert!(
            text.contains("forest none 640x360: fps 2.000, frame ms mean 0.500"),
            "{text}"
        );
        assert!(text.contains("static 1.000"), "{text}");
        assert!(!text.contains("forest lod+occlusion"), "{text}");
        // Runs at another size are not compared.
        let mut c = sample();
        for r in &mut c.scenes[0].runs {
            r.size = [1280, 720];
        }
        assert!(compare(&a, &c).contains("in common"));
        b.scenes.clear();
        assert!(compare(&a, &b).contains("no scene, configuration and size in common"));
    }

    #[test]
    fn another_schema_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let mut results = sample();
        results.schema = "heritage-lod-bench/0".into();
        crate::bench::write_run_files(dir.path(), &results).unwrap();
        let err = read(&dir.path().join("results.json"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("schema"), "{err}");
    }
}

#[cfg(test)]
mod hash_tests {
    use super::files_hash;

    #[test]
    fn the_files_hash_changes_with_content_and_name() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a.toml");
        std::fs::write(&a, "x = 1").unwrap();
        let first = files_hash(std::slice::from_ref(&a));
        assert_eq!(first.len(), 16);
        assert_eq!(first, files_hash(std::slice::from_ref(&a)));
        std::fs::write(&a, "x = 2").unwrap();
        assert_ne!(first, files_hash(std::slice::from_ref(&a)));
        let b = dir.path().join("b.toml");
        std::fs::write(&b, "x = 2").unwrap();
        assert_ne!(files_hash(&[a]), files_hash(&[b]));
    }
}
