//! What `sweep` writes: its results (`sweep.json`, schema [`SCHEMA`]), the Markdown report with its
//! headline (the fastest setting that keeps the picture), the CSV and the Pareto plots.

use std::path::Path;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};

use super::plots::{scatter_chart, ScatterSeries};
use super::results;

pub const SCHEMA: &str = "heritage-lod-sweep/1";

/// One setting's result on one scene (means over its frames).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SettingResult {
    pub tau_px: f32,
    /// Tree impostor threshold, projected pixels (`None`: impostors off).
    pub impostor_below_px: Option<f32>,
    /// CPU visibility plus GPU draw (to idle, no read-back), milliseconds.
    pub frame_ms: f64,
    pub triangles_mean: f64,
    /// From the mean squared error over all frames.
    pub psnr_db: f64,
    pub mean_abs_error: f64,
    pub visible_fraction: f64,
    pub flip_mean: f64,
    /// Largest screen-space error the selection accepted (terrain and mesh levels), pixels.
    pub max_error_px: f32,
    /// Largest depth error of an impostor drawn, pixels.
    pub impostor_max_error_px: f32,
    /// Pixels where `lod+occlusion` differs from `lod` at this τ, over all frames (`None`: not
    /// rendered for this setting).
    pub culling_differing_pixels: Option<u64>,
    /// No other setting of the scene is both faster and lower in FLIP.
    pub pareto: bool,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepScene {
    pub name: String,
    pub label: String,
    pub hash: String,
    pub frames: usize,
    /// The mean of [`SweepScene::reference_times_ms`] where that was measured; every speed-up
    /// divides it.
    pub reference_frame_ms: f64,
    /// The reference's frame time before the settings and after them (empty in files written
    /// before 2026-12-25).
    #[serde(default)]
    pub reference_times_ms: Vec<f64>,
    pub reference_triangles_mean: f64,
    /// The reference against itself turned by a few pixels: the metric's noise floor (absent in
    /// files written before 2026-12-25).
    #[serde(default)]
    pub reference_turned: Vec<TurnedReference>,
    pub settings: Vec<SettingResult>,
}

/// The full-detail reference compared with itself drawn with the camera turned by `turn_px`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TurnedReference {
    pub turn_px: f32,
    pub flip_mean: f64,
    pub psnr_db: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepFile {
    pub schema: String,
    pub git_revision: String,
    pub adapter: String,
    pub machine: results::Machine,
    pub size: [u32; 2],
    pub default_tau_px: f32,
    pub default_impostor_below_px: f32,
    pub visible_step: u8,
    pub flip_pixels_per_degree: f32,
    pub scenes: Vec<SweepScene>,
}

/// Marks the settings no other setting beats in both frame time and FLIP.
pub fn mark_pareto(settings: &mut [SettingResult]) {
    let points: Vec<(f64, f64)> = settings.iter().map(|s| (s.frame_ms, s.flip_mean)).collect();
    for (i, s) in settings.iter_mut().enumerate() {
        let (ms, err) = points[i];
        s.pareto = !points
            .iter()
            .enumerate()
            .any(|(j, &(m, e))| j != i && m <= ms && e <= err && (m < ms || e < err));
    }
}

fn impostor_name(px: Option<f32>) -> String {
    px.map_or("off".into(), |p| format!("{p} px"))
}

pub fn setting_line(s: &SettingResult) -> String {
    format!(
        "τ {} px, impostors {}: {:.1} ms, {:.2} M tris, PSNR {:.2} dB, MAE {:.4}, visible {:.3} %, FLIP {:.4}, max error {:.2} px{}",
        s.tau_px,
        impostor_name(s.impostor_below_px),
        s.frame_ms,
        s.triangles_mean / 1e6,
        s.psnr_db,
        s.mean_abs_error,
        100.0 * s.visible_fraction,
        s.flip_mean,
        s.max_error_px,
        s.culling_differing_pixels
            .map_or(String::new(), |d| format!(", culling changed {d} pixels"))
    )
}

/// `sweep.md`: per scene, the settings as a table; and a line per scene on culling's pixels.
pub fn markdown(file: &SweepFile) -> String {
    let mut md = format!(
        "# heritage-lod error against run time\n\nRevision `{}`, adapter {}, {}×{}, default τ = {} px, impostors below {} px by default. Error against a full-detail, no-culling render of the same frames; FLIP by NVIDIA's reference implementation (nv-flip) at {} pixels per degree; *visible* = a channel off by more than {}/255. Frame ms = CPU visibility + GPU draw to idle, no read-back.\n",
        file.git_revision,
        file.adapter,
        file.size[0],
        file.size[1],
        file.default_tau_px,
        file.default_impostor_below_px,
        file.flip_pixels_per_degree,
        file.visible_step,
    );
    md += &headline(file);
    for scene in &file.scenes {
        let scene_impostor = scene.settings.first().and_then(|s| s.impostor_below_px);
        md += &format!(
            "\n## {} — {}\n\n{} frames; reference: {:.1} ms{}, {:.2} M triangles.\n",
            scene.name,
            scene.label,
            scene.frames,
            scene.reference_frame_ms,
            match scene.reference_times_ms[..] {
                [before, after] =>
                    format!(" (the mean of {before:.1} before the settings and {after:.1} after)"),
                _ => String::new(),
            },
            scene.reference_triangles_mean / 1e6
        );
        if !scene.reference_turned.is_empty() {
            md += &format!(
                "\nThe metric's noise floor, full detail against itself with the camera turned: {}. A setting's FLIP near these is the picture moved, not lost.\n",
                turned_phrase(scene, true)
            );
        }
        md += "\n| τ px | impostors | frame ms | speed-up | M triangles | PSNR dB | MAE | visible % | FLIP mean | max error px | impostor error px | culling: differing pixels | Pareto |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
        for s in &scene.settings {
            let default = s.tau_px == file.default_tau_px && s.impostor_below_px == scene_impostor;
            md += &format!(
                "| {}{} | {} | {:.1} | {:.2}× | {:.2} | {:.2} | {:.4} | {:.3} | {:.4} | {:.2} | {:.2} | {} | {} |\n",
                s.tau_px,
                if default { " (default)" } else { "" },
                impostor_name(s.impostor_below_px),
                s.frame_ms,
                scene.reference_frame_ms / s.frame_ms,
                s.triangles_mean / 1e6,
                s.psnr_db,
                s.mean_abs_error,
                100.0 * s.visible_fraction,
                s.flip_mean,
                s.max_error_px,
                s.impostor_max_error_px,
                s.culling_differing_pixels.map_or("–".into(), |d| d.to_string()),
                if s.pareto { "yes" } else { "" },
            );
        }
        let changed: u64 = scene
            .settings
            .iter()
            .filter_map(|s| s.culling_differing_pixels)
            .sum();
        md += &if changed == 0 {
            "\nCulling (lod+occlusion against lod at each τ) changed no pixel.\n".to_string()
        } else {
            format!("\n**Culling changed {changed} pixels** (lod+occlusion against lod, summed over τ and frames): it is expected to change none.\n")
        };
    }
    md
}

/// The largest mean FLIP a setting may have to count as keeping the picture.
pub const HEADLINE_FLIP: f64 = 0.01;

/// The fastest setting of a scene whose mean FLIP against full detail is at most
/// [`HEADLINE_FLIP`].
pub fn fastest_within_flip(scene: &SweepScene) -> Option<&SettingResult> {
    fastest_within(scene, HEADLINE_FLIP)
}

/// The fastest setting of a scene whose mean FLIP is at most `limit`.
fn fastest_within(scene: &SweepScene, limit: f64) -> Option<&SettingResult> {
    scene
        .settings
        .iter()
        .filter(|s| s.flip_mean <= limit)
        .min_by(|a, b| a.frame_ms.total_cmp(&b.frame_ms))
}

/// The fastest setting whose FLIP is within the smallest turn's noise floor: no farther from full
/// detail than full detail is from itself turned by that fraction of a pixel. With the floor.
pub fn fastest_within_floor(scene: &SweepScene) -> Option<(&TurnedReference, &SettingResult)> {
    let floor = noise_floor(scene)?;
    Some((floor, fastest_within(scene, floor.flip_mean)?))
}

/// The smallest turn of the reference measured: the noise floor the report reads FLIP against.
fn noise_floor(scene: &SweepScene) -> Option<&TurnedReference> {
    scene
        .reference_turned
        .iter()
        .min_by(|a, b| a.turn_px.total_cmp(&b.turn_px))
}

/// The paper's Fig. 8 question, per scene: how much faster than full detail, and with what share
/// of its triangles, while the image stays within FLIP ≤ 0.01 — beside the paper's forest.
fn headline(file: &SweepFile) -> String {
    let mut md = format!(
        "\n## Headline: the fastest setting within FLIP ≤ {HEADLINE_FLIP}\n\n| scene | τ px | impostors | speed-up over full detail | share of its triangles | FLIP mean | full detail turned: FLIP |\n|---|---|---|---|---|---|---|\n"
    );
    for scene in &file.scenes {
        md += &match fastest_within_flip(scene) {
            Some(s) => format!(
                "| {} | {} | {} | {:.2}× | {:.1} % | {:.4} | {} |\n",
                scene.name,
                s.tau_px,
                impostor_name(s.impostor_below_px),
                scene.reference_frame_ms / s.frame_ms,
                100.0 * s.triangles_mean / scene.reference_triangles_mean.max(1.0),
                s.flip_mean,
                turned_phrase(scene, false)
            ),
            None => format!(
                "| {} | – | – | no setting within FLIP {HEADLINE_FLIP} | – | – | {} |\n",
                scene.name,
                turned_phrase(scene, false)
            ),
        };
    }
    md += &floor_headline(file);
    md += "\nThe paper (Shennongjia forest, its Table 1): LOD + occlusion 24.9× no optimisation with 1.9 % of the triangles; occlusion alone 15.0× with 6.5 %.\n";
    md
}

/// The same question against each scene's noise floor instead of a fixed FLIP.
fn floor_headline(file: &SweepFile) -> String {
    if file.scenes.iter().all(|s| s.reference_turned.is_empty()) {
        return String::new();
    }
    let mut md = "\nAnd the fastest setting no farther from full detail than full detail is from itself turned by a fraction of a pixel (the smallest turn measured):\n\n| scene | turn px | its FLIP | τ px | impostors | speed-up over full detail | share of its triangles | FLIP mean |\n|---|---|---|---|---|---|---|---|\n".to_string();
    for scene in &file.scenes {
        md += &match fastest_within_floor(scene) {
            Some((floor, s)) => format!(
                "| {} | {} | {:.4} | {} | {} | {:.2}× | {:.1} % | {:.4} |\n",
                scene.name,
                floor.turn_px,
                floor.flip_mean,
                s.tau_px,
                impostor_name(s.impostor_below_px),
                scene.reference_frame_ms / s.frame_ms,
                100.0 * s.triangles_mean / scene.reference_triangles_mean.max(1.0),
                s.flip_mean
            ),
            None => format!(
                "| {} | – | – | {} | – | – | – | – |\n",
                scene.name,
                if noise_floor(scene).is_some() {
                    "no setting within it"
                } else {
                    "not measured"
                }
            ),
        };
    }
    md
}

/// e.g. "0.25 px: FLIP 0.0123 (PSNR 35.1 dB), 1 px: …", or "–" when not measured.
fn turned_phrase(scene: &SweepScene, with_psnr: bool) -> String {
    if scene.reference_turned.is_empty() {
        return "–".into();
    }
    scene
        .reference_turned
        .iter()
        .map(|t| {
            let psnr = if with_psnr {
                format!(" (PSNR {:.2} dB)", t.psnr_db)
            } else {
                String::new()
            };
            format!("{} px: {:.4}{psnr}", t.turn_px, t.flip_mean)
        })
        .collect::<Vec<_>>()
        .join(", ")
}

fn csv(file: &SweepFile) -> String {
    let mut csv = String::from("scene,tau_px,impostor_below_px,frame_ms,triangles_mean,psnr_db,mean_abs_error,visible_fraction,flip_mean,max_error_px,impostor_max_error_px,culling_differing_pixels,pareto\n");
    for scene in &file.scenes {
        for s in &scene.settings {
            csv += &format!(
                "{},{},{},{:.4},{:.1},{:.4},{:.6},{:.6},{:.6},{:.4},{:.4},{},{}\n",
                scene.name,
                s.tau_px,
                s.impostor_below_px.map_or(String::new(), |p| p.to_string()),
                s.frame_ms,
                s.triangles_mean,
                s.psnr_db,
                s.mean_abs_error,
                s.visible_fraction,
                s.flip_mean,
                s.max_error_px,
                s.impostor_max_error_px,
                s.culling_differing_pixels
                    .map_or(String::new(), |d| d.to_string()),
                s.pareto
            );
        }
    }
    csv
}

/// Writes sweep.json, sweep.csv, sweep.md and one Pareto plot per scene into `dir`.
pub fn write(dir: &Path, file: &SweepFile) -> Result<()> {
    for (name, text) in [
        ("sweep.json", serde_json::to_string_pretty(file)?),
        ("sweep.csv", csv(file)),
        ("sweep.md", markdown(file)),
    ] {
        let path = dir.join(name);
        std::fs::write(&path, text).with_context(|| format!("{}: cannot write", path.display()))?;
    }
    for scene in &file.scenes {
        // The τ sweep ran first, at the scene's default impostor setting.
        let scene_impostor = scene.settings.first().and_then(|s| s.impostor_below_px);
        let tau_sweep: Vec<&SettingResult> = scene
            .settings
            .iter()
            .filter(|s| s.impostor_below_px == scene_impostor)
            .collect();
        let impostor_sweep: Vec<&SettingResult> = scene
            .settings
            .iter()
            .filter(|s| s.tau_px == file.default_tau_px)
            .collect();
        let (mut tau_sweep, mut impostor_sweep) = (tau_sweep, impostor_sweep);
        tau_sweep.sort_by(|a, b| a.frame_ms.total_cmp(&b.frame_ms));
        impostor_sweep.sort_by(|a, b| a.frame_ms.total_cmp(&b.frame_ms));
        let mut all = vec![ScatterSeries {
            name: "τ (px), default impostors".into(),
            points: tau_sweep
                .iter()
                .map(|s| (s.frame_ms, s.flip_mean, format!("τ {}", s.tau_px)))
                .collect(),
            marked: tau_sweep
                .iter()
                .position(|s| s.tau_px == file.default_tau_px)
                .into_iter()
                .collect(),
        }];
        if impostor_sweep.len() > 1 {
            all.push(ScatterSeries {
                name: format!("impostor threshold at τ = {} px", file.default_tau_px),
                points: impostor_sweep
                    .iter()
                    .map(|s| (s.frame_ms, s.flip_mean, impostor_name(s.impostor_below_px)))
                    .collect(),
                marked: Vec::new(),
            });
        }
        // The noise floor as a level line across the settings' times.
        if let Some(floor) = noise_floor(scene) {
            let slowest = scene
                .settings
                .iter()
                .map(|s| s.frame_ms)
                .fold(0.0, f64::max);
            all.push(ScatterSeries {
                name: format!("full detail turned {} px (noise floor)", floor.turn_px),
                points: vec![
                    (0.0, floor.flip_mean, String::new()),
                    (slowest, floor.flip_mean, String::new()),
                ],
                marked: Vec::new(),
            });
        }
        scatter_chart(
            &dir.join(format!("pareto-{}.png", scene.name)),
            &format!(
                "{}: FLIP error against frame time (ringed: default τ)",
                scene.name
            ),
            "frame ms (CPU visibility + GPU)",
            "FLIP mean against full detail",
            &all,
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::image_error::VISIBLE_STEP;

    fn setting(tau_px: f32, frame_ms: f64, flip_mean: f64, culled: Option<u64>) -> SettingResult {
        SettingResult {
            tau_px,
            impostor_below_px: Some(24.0),
            frame_ms,
            triangles_mean: 1e6,
            psnr_db: 40.0,
            mean_abs_error: 0.01,
            visible_fraction: 0.01,
            flip_mean,
            max_error_px: tau_px,
            impostor_max_error_px: 0.0,
            culling_differing_pixels: culled,
            pareto: false,
        }
    }

    #[test]
    fn the_headline_is_the_fastest_setting_that_keeps_the_picture() {
        let scene = SweepScene {
            name: "forest".into(),
            label: String::new(),
            hash: String::new(),
            frames: 2,
            reference_frame_ms: 100.0,
            reference_times_ms: Vec::new(),
            reference_triangles_mean: 1000.0,
            reference_turned: Vec::new(),
            settings: vec![
                setting(1.0, 40.0, 0.005, None),
                setting(4.0, 20.0, 0.009, None),
                setting(16.0, 10.0, 0.05, None),
            ],
        };
        let best = fastest_within_flip(&scene).unwrap();
        assert_eq!(best.tau_px, 4.0, "τ = 16 is faster but loses the picture");
        assert!(fastest_within_floor(&scene).is_none(), "no floor measured");
        // Against a floor of 0.02 (the reference turned by ¼ px), τ = 4 is the fastest; the
        // smallest turn is the floor.
        let floored = SweepScene {
            reference_turned: [(1.0, 0.06), (0.25, 0.02)]
                .map(|(turn_px, flip_mean)| TurnedReference {
                    turn_px,
                    flip_mean,
                    psnr_db: 30.0,
                })
                .to_vec(),
            settings: vec![
                setting(1.0, 40.0, 0.005, None),
                setting(4.0, 20.0, 0.019, None),
                setting(16.0, 10.0, 0.05, None),
            ],
            ..scene.clone()
        };
        let (floor, best) = fastest_within_floor(&floored).unwrap();
        assert_eq!((floor.turn_px, best.tau_px), (0.25, 4.0));
        let none = SweepScene {
            settings: vec![setting(16.0, 10.0, 0.05, None)],
            ..scene
        };
        assert!(fastest_within_flip(&none).is_none());
    }

    #[test]
    fn the_pareto_front_keeps_what_nothing_beats_in_time_and_error() {
        let mut s = vec![
            setting(0.5, 30.0, 0.002, Some(0)),
            setting(1.0, 20.0, 0.005, Some(0)),
            setting(2.0, 25.0, 0.008, Some(0)), // slower and worse than τ = 1
            setting(4.0, 10.0, 0.020, Some(0)),
        ];
        mark_pareto(&mut s);
        let front: Vec<bool> = s.iter().map(|x| x.pareto).collect();
        assert_eq!(front, [true, true, false, true]);
    }

    #[test]
    fn the_report_says_when_culling_changed_pixels() {
        let scene = |culled| SweepScene {
            name: "forest".into(),
            label: "a forest".into(),
            hash: "0".into(),
            frames: 2,
            reference_frame_ms: 100.0,
            reference_times_ms: Vec::new(),
            reference_triangles_mean: 5e7,
            reference_turned: vec![TurnedReference {
                turn_px: 0.25,
                flip_mean: 0.0123,
                psnr_db: 35.0,
            }],
            settings: vec![
                setting(1.0, 20.0, 0.005, Some(culled)),
                setting(4.0, 10.0, 0.02, None),
            ],
        };
        let mut file = SweepFile {
            schema: SCHEMA.into(),
            git_revision: "abc".into(),
            adapter: "test".into(),
            machine: results::machine(),
            size: [320, 180],
            default_tau_px: 1.0,
            default_impostor_below_px: 24.0,
            visible_step: VISIBLE_STEP,
            flip_pixels_per_degree: 67.0,
            scenes: vec![scene(0)],
        };
        let md = markdown(&file);
        assert!(md.contains("changed no pixel"), "{md}");
        assert!(
            md.contains("with the camera turned: 0.25 px: 0.0123 (PSNR 35.00 dB)"),
            "{md}"
        );
        assert!(
            md.contains("| forest | 0.25 | 0.0123 | 1 | 24 px |"),
            "{md}"
        );
        assert!(
            md.contains("| 1 (default) | 24 px | 20.0 | 5.00× |"),
            "{md}"
        );
        file.scenes = vec![scene(12)];
        assert!(markdown(&file).contains("**Culling changed 12 pixels**"));
        let dir = tempfile::tempdir().unwrap();
        write(dir.path(), &file).unwrap();
        let back: SweepFile =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join("sweep.json")).unwrap())
                .unwrap();
        assert_eq!(back, file);
        assert!(image::open(dir.path().join("pareto-forest.png")).is_ok());
    }
}
