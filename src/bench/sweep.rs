//! `heritage-lod sweep`: what each shortcut costs in image error against what it saves in time.
//! For each scene, its path frames are rendered at full detail with no culling (the reference),
//! then under `lod+occlusion` for each error budget τ and each impostor threshold; every setting
//! reports its frame time, its image error against the reference and the largest screen-space
//! error its selection accepted. Each τ is also rendered under `lod` alone: culling must not change
//! a pixel, and the report says when it does.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use image::RgbaImage;
use serde::{Deserialize, Serialize};

use super::image_error::{image_error, pixel_error, psnr_of_mse, VISIBLE_STEP};
use super::plots::{scatter_chart, ScatterSeries};
use super::{results, shots, Shot};
use crate::render::gpu::Gpu;
use crate::render::headless::Headless;
use crate::render::RenderOptions;
use crate::scene::model::{ModelRole, DEFAULT_IMPOSTOR_BELOW_PX};
use crate::scene::{bundled_scene_path, load_scene, Scene};
use crate::terrain::select::SelectParams;
use crate::visibility::{Techniques, Visibility};

pub const SCHEMA: &str = "heritage-lod-sweep/1";

/// What `sweep` measures (the command line's `sweep` arguments, parsed and checked).
#[derive(Clone, Debug)]
pub struct SweepConfig {
    /// Bundled scenes, comma-separated, or `all`.
    pub scenes: String,
    /// Error budgets to sweep, pixels (each > 0).
    pub taus: Vec<f32>,
    /// Tree impostor thresholds to sweep at the default τ, projected pixels (0: no impostors).
    pub impostors: Vec<f32>,
    /// Path frames per scene.
    pub frames: u32,
    pub size: (u32, u32),
    /// The run's folder is made under this one.
    pub out: PathBuf,
}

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
    pub reference_frame_ms: f64,
    pub reference_triangles_mean: f64,
    pub settings: Vec<SettingResult>,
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

/// `heritage-lod sweep`.
pub fn run_sweep(args: &SweepConfig) -> Result<()> {
    let (taus, impostors, size) = (&args.taus, &args.impostors, args.size);
    let names = super::scene_names(&args.scenes)?;
    let gpu = Gpu::headless()?;
    println!("{}", gpu.adapter_lines());
    gpu.check_target_size(size)?;
    let mut scenes = Vec::new();
    for name in &names {
        let mut scene = load_scene(&bundled_scene_path(name))?;
        println!("== {name}: {}", scene.label);
        scenes.push(sweep_scene(
            &gpu,
            name,
            &mut scene,
            size,
            args.frames,
            taus,
            impostors,
        )?);
    }
    let file = SweepFile {
        schema: SCHEMA.into(),
        git_revision: results::git_revision(),
        adapter: gpu.describe(),
        machine: results::machine(),
        size: [size.0, size.1],
        default_tau_px: SelectParams::default().tau_px,
        default_impostor_below_px: DEFAULT_IMPOSTOR_BELOW_PX,
        visible_step: VISIBLE_STEP,
        flip_pixels_per_degree: nv_flip::DEFAULT_PIXELS_PER_DEGREE,
        scenes,
    };
    let dir = results::new_run_dir(&args.out, &crate::output_files::timestamp_stem("sweep"))?;
    write(&dir, &file)?;
    print!("{}", markdown(&file));
    println!("results: {}", dir.display());
    Ok(())
}

/// The tree models that have impostors as loaded (only they have an impostor texture).
fn impostor_models(scene: &Scene) -> Vec<usize> {
    (0..scene.objects.models.len())
        .filter(|&i| {
            let m = &scene.objects.models[i];
            m.role == ModelRole::Tree && m.impostor_below_px.is_some()
        })
        .collect()
}

/// Sets the impostor threshold of `models`.
fn set_impostors(scene: &mut Scene, models: &[usize], below_px: Option<f32>) {
    for &i in models {
        scene.objects.models[i].impostor_below_px = below_px;
    }
}

/// One configuration's renders of a scene's shots.
struct Renders {
    images: Vec<RgbaImage>,
    /// Mean CPU visibility + GPU draw, milliseconds.
    frame_ms: f64,
    triangles_mean: f64,
    max_error_px: f32,
    impostor_max_error_px: f32,
}

/// Renders a scene's shots headless under any configuration.
struct ShotRenderer<'a> {
    gpu: &'a Gpu,
    headless: Headless,
    options: RenderOptions,
    shots: Vec<Shot>,
}

impl ShotRenderer<'_> {
    /// Renders the first `count` shots under `config` (e.g. "lod+occlusion") at `tau_px`.
    fn render(
        &mut self,
        scene: &Scene,
        config: &str,
        tau_px: f32,
        count: usize,
    ) -> Result<Renders> {
        let techniques = Techniques::parse(config, tau_px).map_err(anyhow::Error::msg)?;
        let shots = &self.shots[..count.min(self.shots.len())];
        let mut visibility = Visibility::default();
        // With one shot, the last call drew this very view: time it afresh, not reused.
        self.headless.renderer.forget_last_frame();
        let mut r = Renders {
            images: Vec::new(),
            frame_ms: 0.0,
            triangles_mean: 0.0,
            max_error_px: 0.0,
            impostor_max_error_px: 0.0,
        };
        for (i, (t, camera)) in shots.iter().enumerate() {
            super::measure::fly_shadows_before(
                self.gpu,
                &mut self.headless,
                &mut visibility,
                scene,
                shots,
                i,
            )?;
            let start = Instant::now();
            let list = visibility.build_for_scene(scene, camera, &techniques, *t);
            let visibility_ms = start.elapsed().as_secs_f64() * 1e3;
            let (image, frame) = self.headless.render_image_with(
                self.gpu,
                &scene.terrain,
                camera,
                &list,
                &self.options,
                &mut |_, _, _| false,
            )?;
            visibility.remember_seen_trees(self.headless.renderer.take_seen_trees());
            r.frame_ms += visibility_ms + frame.gpu_wait_ms;
            r.triangles_mean += frame.stats.triangles as f64;
            r.max_error_px = r.max_error_px.max(list.stats.max_error_px);
            r.impostor_max_error_px = r
                .impostor_max_error_px
                .max(list.stats.instances.impostor_max_error_px);
            r.images.push(image);
        }
        let n = shots.len().max(1) as f64;
        r.frame_ms /= n;
        r.triangles_mean /= n;
        Ok(r)
    }

    /// All shots.
    fn render_all(&mut self, scene: &Scene, config: &str, tau_px: f32) -> Result<Renders> {
        self.render(scene, config, tau_px, self.shots.len())
    }
}

fn sweep_scene(
    gpu: &Gpu,
    name: &str,
    scene: &mut Scene,
    size: (u32, u32),
    frames: u32,
    taus: &[f32],
    impostors: &[f32],
) -> Result<SweepScene> {
    let mut renderer = ShotRenderer {
        gpu,
        headless: Headless::for_scene(gpu, scene)?,
        options: crate::view_settings::scene_render_options(scene, None, None),
        shots: shots(scene, frames, size),
    };
    let default_tau = SelectParams::default().tau_px;
    // Each pipeline compiles on first use (lavapipe JITs shaders): one throw-away frame first.
    renderer.render(scene, "lod+occlusion", default_tau, 1)?;
    let reference = renderer.render_all(scene, "none", default_tau)?;
    println!(
        "reference (none): {:.1} ms, {:.2} M triangles",
        reference.frame_ms,
        reference.triangles_mean / 1e6
    );
    let with_impostors = impostor_models(scene);
    let default_impostor = (!with_impostors.is_empty()).then_some(DEFAULT_IMPOSTOR_BELOW_PX);
    let mut settings_to_run: Vec<(f32, Option<f32>)> =
        taus.iter().map(|&t| (t, default_impostor)).collect();
    if default_impostor.is_some() {
        for &px in impostors {
            let setting = (default_tau, (px > 0.0).then_some(px));
            if !settings_to_run.contains(&setting) {
                settings_to_run.push(setting);
            }
        }
    }
    let mut settings = Vec::new();
    for (tau, impostor) in settings_to_run {
        set_impostors(scene, &with_impostors, impostor);
        let culled = renderer.render_all(scene, "lod+occlusion", tau)?;
        let images = &culled.images;
        let (mut squared, mut abs, mut visible, mut flip) = (0.0, 0.0, 0.0, 0.0);
        for (r, image) in reference.images.iter().zip(images) {
            let e = image_error(r, image)?;
            squared += e.mse;
            abs += e.mean_abs_error;
            visible += e.visible_fraction;
            flip += e.flip_mean;
        }
        // Culling against no culling at the same τ (only once per τ: impostors do not cull).
        let culling_differing_pixels = if impostor == default_impostor {
            let plain = renderer.render_all(scene, "lod", tau)?;
            let mut differing = 0;
            for (a, b) in plain.images.iter().zip(images) {
                differing += pixel_error(a, b)?.differing_pixels;
            }
            Some(differing)
        } else {
            None
        };
        let n = images.len().max(1) as f64;
        let result = SettingResult {
            tau_px: tau,
            impostor_below_px: impostor,
            frame_ms: culled.frame_ms,
            triangles_mean: culled.triangles_mean,
            psnr_db: psnr_of_mse(squared / n),
            mean_abs_error: abs / n,
            visible_fraction: visible / n,
            flip_mean: flip / n,
            max_error_px: culled.max_error_px,
            impostor_max_error_px: culled.impostor_max_error_px,
            culling_differing_pixels,
            pareto: false,
        };
        println!("{}", setting_line(&result));
        settings.push(result);
    }
    set_impostors(scene, &with_impostors, default_impostor);
    mark_pareto(&mut settings);
    Ok(SweepScene {
        name: name.to_string(),
        label: scene.label.clone(),
        hash: results::files_hash(&scene.source_files),
        frames: renderer.shots.len(),
        reference_frame_ms: reference.frame_ms,
        reference_triangles_mean: reference.triangles_mean,
        settings,
    })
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

fn setting_line(s: &SettingResult) -> String {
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
            "\n## {} — {}\n\n{} frames; reference: {:.1} ms, {:.2} M triangles.\n\n| τ px | impostors | frame ms | speed-up | M triangles | PSNR dB | MAE | visible % | FLIP mean | max error px | impostor error px | culling: differing pixels | Pareto |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
            scene.name, scene.label, scene.frames, scene.reference_frame_ms, scene.reference_triangles_mean / 1e6
        );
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
    scene
        .settings
        .iter()
        .filter(|s| s.flip_mean <= HEADLINE_FLIP)
        .min_by(|a, b| a.frame_ms.total_cmp(&b.frame_ms))
}

/// The paper's Fig. 8 question, per scene: how much faster than full detail, and with what share
/// of its triangles, while the image stays within FLIP ≤ 0.01 — beside the paper's forest.
fn headline(file: &SweepFile) -> String {
    let mut md = format!(
        "\n## Headline: the fastest setting within FLIP ≤ {HEADLINE_FLIP}\n\n| scene | τ px | impostors | speed-up over full detail | share of its triangles | FLIP mean |\n|---|---|---|---|---|---|\n"
    );
    for scene in &file.scenes {
        md += &match fastest_within_flip(scene) {
            Some(s) => format!(
                "| {} | {} | {} | {:.2}× | {:.1} % | {:.4} |\n",
                scene.name,
                s.tau_px,
                impostor_name(s.impostor_below_px),
                scene.reference_frame_ms / s.frame_ms,
                100.0 * s.triangles_mean / scene.reference_triangles_mean.max(1.0),
                s.flip_mean
            ),
            None => format!(
                "| {} | – | – | no setting within FLIP {HEADLINE_FLIP} | – | – |\n",
                scene.name
            ),
        };
    }
    md += "\nThe paper (Shennongjia forest, its Table 1): LOD + occlusion 24.9× no optimisation with 1.9 % of the triangles; occlusion alone 15.0× with 6.5 %.\n";
    md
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
            reference_triangles_mean: 1000.0,
            settings: vec![
                setting(1.0, 40.0, 0.005, None),
                setting(4.0, 20.0, 0.009, None),
                setting(16.0, 10.0, 0.05, None),
            ],
        };
        let best = fastest_within_flip(&scene).unwrap();
        assert_eq!(best.tau_px, 4.0, "τ = 16 is faster but loses the picture");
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
            reference_triangles_mean: 5e7,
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
