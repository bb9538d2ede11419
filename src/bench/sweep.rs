//! `heritage-lod sweep`: what each shortcut costs in image error against what it saves in time.
//! For each scene, its path frames are rendered at full detail with no culling (the reference),
//! then under `lod+occlusion` for each error budget τ and each impostor threshold; every setting
//! reports its frame time, its image error against the reference and the largest screen-space
//! error its selection accepted. Each τ is also rendered under `lod` alone: culling must not change
//! a pixel, and the report says when it does. The reference is also drawn with the camera turned by
//! a fraction of a pixel (the metric's noise floor) and timed again after the settings (speed-ups
//! divide the mean of its two times).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use image::RgbaImage;

use super::image_error::{image_error, pixel_error, psnr_of_mse, ImageError, VISIBLE_STEP};
use super::sweep_report::{mark_pareto, markdown, setting_line, write, SCHEMA};
pub use super::sweep_report::{SettingResult, SweepFile, SweepScene, TurnedReference};
use super::{results, shots, Shot};
use crate::render::gpu::Gpu;
use crate::render::headless::Headless;
use crate::render::RenderOptions;
use crate::scene::model::{ModelRole, DEFAULT_IMPOSTOR_BELOW_PX};
use crate::scene::{bundled_scene_path, load_scene, Scene};
use crate::terrain::select::SelectParams;
use crate::visibility::{Techniques, Visibility};

/// What `sweep` measures (the command line's `sweep` arguments, parsed and checked).
#[derive(Clone, Debug)]
pub struct SweepConfig {
    /// Bundled scenes, comma-separated, or `all`.
    pub scenes: String,
    /// Error budgets to sweep, pixels (each > 0).
    pub taus: Vec<f32>,
    /// Tree impostor thresholds to sweep at the default τ, projected pixels (0: no impostors).
    pub impostors: Vec<f32>,
    /// Turns of the camera, pixels, at which the full-detail reference is compared with itself
    /// (the metric's noise floor; empty: not measured).
    pub reference_turns_px: Vec<f32>,
    /// Path frames per scene.
    pub frames: u32,
    pub size: (u32, u32),
    /// The run's folder is made under this one.
    pub out: PathBuf,
    /// The terrain's patch size (`Auto`: the adapter's).
    pub patch_cells: crate::settings::PatchCells,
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
        let patches = crate::view_settings::fit_terrain_patches(&mut scene, args.patch_cells, &gpu);
        println!("== {name}: {} ({patches})", scene.label);
        scenes.push(sweep_scene(
            &gpu,
            name,
            &mut scene,
            size,
            args.frames,
            (taus, impostors, &args.reference_turns_px),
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
            // The final depth's read-back and seen test run here, after the frame's wait.
            let seen_test = Instant::now();
            let seen = self.headless.renderer.take_seen(self.gpu, &list);
            visibility.remember_seen(seen);
            let seen_test_ms = seen_test.elapsed().as_secs_f64() * 1e3;
            r.frame_ms += visibility_ms + frame.gpu_wait_ms + seen_test_ms;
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
    (taus, impostors, turns_px): (&[f32], &[f32], &[f32]),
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
    let reference_turned = turned_references(&mut renderer, scene, &reference, turns_px)?;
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
        let error = mean_error(&reference.images, images)?;
        // Culling against no culling at the same τ (only once per τ: impostors do not cull).
        let culling_differing_pixels = if impostor == default_impostor {
            let plain = renderer.render_all(scene, "lod", tau)?;
            Some(differing_pixels(&plain.images, images)?)
        } else {
            None
        };
        let result = SettingResult {
            tau_px: tau,
            impostor_below_px: impostor,
            frame_ms: culled.frame_ms,
            triangles_mean: culled.triangles_mean,
            psnr_db: error.psnr_db,
            mean_abs_error: error.mean_abs_error,
            visible_fraction: error.visible_fraction,
            flip_mean: error.flip_mean,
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
    let reference_times_ms = time_reference_again(&mut renderer, scene, &reference)?;
    Ok(SweepScene {
        name: name.to_string(),
        label: scene.label.clone(),
        hash: results::files_hash(&scene.source_files),
        frames: renderer.shots.len(),
        reference_frame_ms: reference_times_ms.iter().sum::<f64>()
            / reference_times_ms.len() as f64,
        reference_times_ms,
        reference_triangles_mean: reference.triangles_mean,
        reference_turned,
        settings,
    })
}

/// The reference's frame time before the settings and again after them: the machine's speed drifts
/// over the minutes between (on a shared 2-core VM by a third), so each speed-up divides their
/// mean. The second run's images are compared with the first's and any difference is said (the
/// shadow cache reached by another flight may round a few texels differently).
fn time_reference_again(
    renderer: &mut ShotRenderer,
    scene: &Scene,
    reference: &Renders,
) -> Result<Vec<f64>> {
    let again = renderer.render_all(scene, "none", SelectParams::default().tau_px)?;
    let differing = differing_pixels(&reference.images, &again.images)?;
    println!(
        "reference (none) timed again after the settings: {:.1} ms (first {:.1} ms); {differing} pixels differ from the first",
        again.frame_ms, reference.frame_ms
    );
    Ok(vec![reference.frame_ms, again.frame_ms])
}

/// The mean of each image error over the frames; PSNR from the mean squared error over all.
fn mean_error(reference: &[RgbaImage], images: &[RgbaImage]) -> Result<ImageError> {
    let mut mean = ImageError::default();
    for (r, image) in reference.iter().zip(images) {
        let e = image_error(r, image)?;
        mean.mse += e.mse;
        mean.mean_abs_error += e.mean_abs_error;
        mean.visible_fraction += e.visible_fraction;
        mean.flip_mean += e.flip_mean;
    }
    let n = images.len().max(1) as f64;
    mean.mse /= n;
    mean.mean_abs_error /= n;
    mean.visible_fraction /= n;
    mean.flip_mean /= n;
    mean.psnr_db = psnr_of_mse(mean.mse);
    Ok(mean)
}

/// Pixels that differ between two renders of the same frames, summed.
fn differing_pixels(a: &[RgbaImage], b: &[RgbaImage]) -> Result<u64> {
    let mut differing = 0;
    for (a, b) in a.iter().zip(b) {
        differing += pixel_error(a, b)?.differing_pixels;
    }
    Ok(differing)
}

/// The camera turned to the right so that the image's centre moves by `px` pixels. Yaw turns about
/// the world's up, which moves the centre by `cos(pitch)` of the angle; away from the centre a
/// turn moves the picture more (about twice at the edges of a 60° × 16:9 view).
fn turned_by_pixels(camera: &crate::camera::Camera, px: f32) -> crate::camera::Camera {
    let mut turned = *camera;
    let cos_pitch = camera.pitch_rad.cos().max(0.05);
    turned.yaw_rad += px / (camera.pixels_per_radian() * cos_pitch);
    turned
}

/// The full-detail reference against itself with each shot's camera turned by each of `turns_px`:
/// what the metric reads for a picture that is right but moved by a fraction of a pixel (on
/// alpha-tested foliage, every leaf's coverage of its pixels changes).
fn turned_references(
    renderer: &mut ShotRenderer,
    scene: &Scene,
    reference: &Renders,
    turns_px: &[f32],
) -> Result<Vec<TurnedReference>> {
    let shots = renderer.shots.clone();
    let mut turned = Vec::new();
    for &turn_px in turns_px {
        renderer.shots = shots
            .iter()
            .map(|(t, camera)| (*t, turned_by_pixels(camera, turn_px)))
            .collect();
        let renders = renderer.render_all(scene, "none", SelectParams::default().tau_px);
        renderer.shots.clone_from(&shots);
        let error = mean_error(&reference.images, &renders?.images)?;
        let result = TurnedReference {
            turn_px,
            flip_mean: error.flip_mean,
            psnr_db: error.psnr_db,
        };
        println!(
            "reference turned by {turn_px} px: FLIP {:.4}, PSNR {:.2} dB",
            result.flip_mean, result.psnr_db
        );
        turned.push(result);
    }
    Ok(turned)
}
