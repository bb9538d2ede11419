//! Error of the AO pass against run time: for each quality setting, the AO visibility the GPU shows
//! (the `AO only` debug view) against [`ambient_reference`] at a grid of pixels, and the GPU time of
//! the AO pass and its blur. The reference ray-marches the heightmap and casts rays against the
//! buildings' opaque triangles as drawn ([`MeshOccluders`]); pixels whose rays could meet trees or
//! movers (alpha-tested or moving, which it does not model) are left out and counted.

use anyhow::Result;
use glam::{DVec3, Vec3};
use rayon::prelude::*;

use crate::camera::Camera;
use crate::render::gpu::Gpu;
use crate::render::headless::Headless;
use crate::render::terrain_pass::TerrainDebugView;
use crate::render::timing::Pass;
use crate::render::RenderOptions;
use crate::scene::sky_light_bake::bake;
use crate::scene::{Scene, WorldSource};
use crate::settings::{AoQuality, AoSettings};
use crate::terrain::ambient_reference::{
    ambient_visibility_with, blocked, cast_ray, surface_normal,
};
use crate::terrain::Terrain;
use crate::visibility::{build_scene_draw_list, Techniques};

/// What `ao-error` measures (the command line's arguments, parsed and checked).
#[derive(Clone, Debug)]
pub struct AoErrorConfig {
    pub world: WorldSource,
    pub size: (u32, u32),
    /// AO radius, metres.
    pub radius: f32,
    /// Reference rays per pixel.
    pub rays: u32,
    /// Compare every STRIDE-th pixel in x and y.
    pub stride: u32,
    /// Frames timed per setting.
    pub frames: u32,
    /// Views along the scene's path (evenly spaced, both ends included).
    pub views: u32,
    /// Keep only the views whose eye is inside a building's cell.
    pub inside_only: bool,
}

/// One reference pixel.
#[derive(Clone, Copy, Debug)]
pub struct ReferencePixel {
    pub x: u32,
    pub y: u32,
    pub visibility: f64,
}

/// Error and cost of one setting.
#[derive(Clone, Debug)]
pub struct AoErrorRow {
    pub quality: AoQuality,
    /// Pixels compared (reference and GPU both on a surface).
    pub pixels: usize,
    /// Pixels left out: a tree or mover (not modelled by the reference) near or in front.
    pub left_out: usize,
    /// Mean reference visibility over them (how occluded the views are).
    pub mean_reference: f64,
    pub mean_abs_error: f64,
    pub p95_abs_error: f64,
    /// Mean of GPU − reference: negative means the pass darkens more than the truth.
    pub mean_bias: f64,
    /// Mean GPU time of the AO pass plus its blur, ms (`None` without timestamp queries).
    pub gpu_ms: Option<f64>,
    /// In a scene with indoor sky light: mean abs error and bias of screen-space AO alone (the
    /// fields above include the baked term).
    pub screen_space_only: Option<(f64, f64)>,
}

/// Direction of the ray through the centre of pixel (x, y).
pub fn pixel_ray(camera: &Camera, x: u32, y: u32) -> DVec3 {
    let (w, h) = (camera.viewport_px.0 as f32, camera.viewport_px.1 as f32);
    let p = camera.clip_from_view();
    let ndc_x = (x as f32 + 0.5) / w * 2.0 - 1.0;
    let ndc_y = 1.0 - (y as f32 + 0.5) / h * 2.0;
    let view = Vec3::new(ndc_x / p.x_axis.x, ndc_y / p.y_axis.y, -1.0);
    (camera.orientation() * view).normalize().as_dvec3()
}

/// Opaque building triangles as drawn this frame (camera-relative, in a BVH), and spheres around
/// everything else drawn (trees, movers) that the reference does not model.
pub struct MeshOccluders {
    origin_m: DVec3,
    bvh: crate::mesh::bvh::TriangleBvh,
    unmodelled: Vec<(DVec3, f64)>,
}

impl MeshOccluders {
    pub fn new(scene: &Scene, draw_list: &crate::visibility::DrawList, origin_m: DVec3) -> Self {
        use crate::mesh::{material_word, AlphaMode};
        use crate::scene::model::ModelRole;
        let opaque_mode = material_word(None, AlphaMode::Opaque) >> 16 & 3;
        use crate::visibility::instances::BatchLevel;
        let mut triangles = Vec::new();
        let mut unmodelled = Vec::new();
        for batch in &draw_list.batches {
            let model = &scene.objects.models[batch.model as usize];
            let level = match batch.level {
                BatchLevel::Mesh(l) => l as usize,
                BatchLevel::Impostor => model.chain.levels.len() - 1,
            };
            let mesh = &model.chain.levels[level.min(model.chain.levels.len() - 1)].mesh;
            for i in &batch.instances {
                let (s, c) = i.yaw_rad.sin_cos();
                // Model space to camera-relative world, as the mesh shader's `turn` does.
                let rel = (i.position_m - origin_m).as_vec3();
                let place = |v: [f32; 3]| {
                    let p = Vec3::from_array(v) * i.scale;
                    rel + Vec3::new(c * p.x + s * p.z, p.y, -s * p.x + c * p.z)
                };
                if model.role != ModelRole::Building {
                    let centre = origin_m + place(model.bounds_centre().to_array()).as_dvec3();
                    let radius = f64::from(model.bounding_radius() * i.scale);
                    unmodelled.push((centre, radius));
                    continue;
                }
                for t in mesh.indices.chunks_exact(3) {
                    let vs = [0, 1, 2].map(|k| &mesh.vertices[t[k] as usize]);
                    let opaque = vs.iter().all(|v| v.material >> 16 & 3 == opaque_mode);
                    if opaque {
                        triangles.push(vs.map(|v| place(v.position)));
                    }
                }
            }
        }
        Self {
            origin_m,
            bvh: crate::mesh::bvh::TriangleBvh::new(triangles),
            unmodelled,
        }
    }

    /// Nearest building hit of a ray within `max_m`: distance and normal facing the ray.
    fn first_hit(&self, origin: DVec3, dir: DVec3, max_m: f64) -> Option<(f64, DVec3)> {
        let o = (origin - self.origin_m).as_vec3();
        self.bvh
            .first_hit(o, dir.as_vec3(), max_m as f32)
            .map(|h| (f64::from(h.t), h.normal.as_dvec3()))
    }

    fn any_hit(&self, origin: DVec3, dir: DVec3, max_m: f64) -> bool {
        let o = (origin - self.origin_m).as_vec3();
        self.bvh.any_hit(o, dir.as_vec3(), max_m as f32)
    }

    /// Whether something the reference does not model could change this pixel: a tree or mover near
    /// the point (within the AO radius) or in front of it.
    fn unmodelled_near(&self, eye: DVec3, point: DVec3, radius_m: f64) -> bool {
        let view = point - eye;
        let length = view.length();
        let dir = view / length.max(1e-9);
        self.unmodelled.iter().any(|&(c, r)| {
            if (c - point).length() < r + radius_m {
                return true;
            }
            let along = (c - eye).dot(dir).clamp(0.0, length);
            (eye + dir * along - c).length() < r
        })
    }
}

/// Reference visibility at every `stride`-th pixel whose ray meets the terrain or a building within
/// 50 km, with the buildings of `occluders` (if any) blocking rays too; and how many such pixels were
/// left out because a tree or mover is near or in front.
pub fn reference_pixels(
    terrain: &Terrain,
    camera: &Camera,
    radius_m: f64,
    rays: u32,
    stride: u32,
    occluders: Option<&MeshOccluders>,
) -> (Vec<ReferencePixel>, usize) {
    let hm = &terrain.heightmap;
    let (w, h) = camera.viewport_px;
    let stride = stride.max(1);
    let coords: Vec<(u32, u32)> = (stride / 2..h)
        .step_by(stride as usize)
        .flat_map(|y| {
            (stride / 2..w)
                .step_by(stride as usize)
                .map(move |x| (x, y))
        })
        .collect();
    let eye = camera.position_m;
    let results: Vec<Option<ReferencePixel>> = coords
        .par_iter()
        .filter_map(|&(x, y)| {
            let dir = pixel_ray(camera, x, y);
            let terrain_hit = cast_ray(hm, eye, dir, 50_000.0)
                .and_then(|p| surface_normal(hm, p.x, p.z).map(|n| ((p - eye).length(), p, n)));
            let mesh_hit = occluders
                .and_then(|o| o.first_hit(eye, dir, 50_000.0))
                .map(|(t, n)| (t, eye + dir * t, n));
            let (_, point, normal) = match (terrain_hit, mesh_hit) {
                (Some(a), Some(b)) => {
                    if b.0 < a.0 {
                        b
                    } else {
                        a
                    }
                }
                (a, b) => a.or(b)?,
            };
            if occluders.is_some_and(|o| o.unmodelled_near(eye, point, radius_m)) {
                return Some(None);
            }
            let visibility = ambient_visibility_with(point, normal, radius_m, rays, |o, d, max| {
                blocked(hm, o, d, max) || occluders.is_some_and(|m| m.any_hit(o, d, max))
            });
            Some(Some(ReferencePixel { x, y, visibility }))
        })
        .collect();
    let left_out = results.iter().filter(|r| r.is_none()).count();
    (results.into_iter().flatten().collect(), left_out)
}

/// sRGB-encoded byte to linear.
fn srgb_to_linear(c: u8) -> f64 {
    let c = f64::from(c) / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// The AO visibility the GPU shows at a pixel of an `AO only` image; `None` where it is not grey
/// (sky).
pub fn gpu_visibility(image: &image::RgbaImage, x: u32, y: u32) -> Option<f64> {
    let p = image.get_pixel(x, y).0;
    let grey = p[0].abs_diff(p[1]) <= 1 && p[1].abs_diff(p[2]) <= 1;
    grey.then(|| srgb_to_linear(p[1]))
}

/// Renders the `AO only` view of `camera` with `ao`.
pub fn render_ao_view(
    gpu: &Gpu,
    headless: &mut Headless,
    scene: &Scene,
    camera: &Camera,
    ao: AoSettings,
) -> Result<image::RgbaImage> {
    let terrain = &scene.terrain;
    let list = build_scene_draw_list(scene, camera, &Techniques::default(), 0.0);
    let options = RenderOptions {
        debug_view: TerrainDebugView::AmbientOcclusion,
        ao,
        ..RenderOptions::default()
    };
    let (image, _) = headless.render_image(gpu, terrain, camera, &list, &options)?;
    Ok(image)
}

/// Absolute errors of the GPU against the reference, and their signed mean.
pub fn compare(image: &image::RgbaImage, reference: &[ReferencePixel]) -> (Vec<f64>, f64) {
    let diffs: Vec<f64> = reference
        .iter()
        .filter_map(|r| gpu_visibility(image, r.x, r.y).map(|g| g - r.visibility))
        .collect();
    let bias = diffs.iter().sum::<f64>() / diffs.len().max(1) as f64;
    (diffs.iter().map(|d| d.abs()).collect(), bias)
}

/// Mean GPU time of the AO pass plus blur over `frames` shaded frames (animated noise, so every frame
/// recomputes the AO even though the camera is still).
fn time_ao(
    gpu: &Gpu,
    headless: &mut Headless,
    scene: &Scene,
    camera: &Camera,
    ao: AoSettings,
    frames: u32,
) -> Result<Option<f64>> {
    let terrain = &scene.terrain;
    let list = build_scene_draw_list(scene, camera, &Techniques::default(), 0.0);
    let options = RenderOptions {
        ao: AoSettings {
            deterministic: false,
            ..ao
        },
        ..RenderOptions::default()
    };
    let mut sum = 0.0;
    let mut timed = 0u32;
    for i in 0..frames + 1 {
        let frame = headless.draw(gpu, terrain, camera, &list, &options)?;
        let ms = frame
            .pass_ms
            .get(Pass::Ao)
            .zip(frame.pass_ms.get(Pass::AoBlur));
        if let (Some((a, b)), true) = (ms, i > 0) {
            sum += a + b;
            timed += 1;
        }
    }
    Ok((timed > 0).then(|| sum / f64::from(timed)))
}

/// The error-against-time table over the given cameras, one row per quality.
pub fn ao_error_table(
    gpu: &Gpu,
    scene: &Scene,
    cameras: &[Camera],
    radius_m: f32,
    rays: u32,
    stride: u32,
    frames: u32,
) -> Result<Vec<AoErrorRow>> {
    let mut left_out = 0;
    let references: Vec<Vec<ReferencePixel>> = cameras
        .iter()
        .map(|c| {
            let list = build_scene_draw_list(scene, c, &Techniques::default(), 0.0);
            let meshes = MeshOccluders::new(scene, &list, c.position_m);
            let (pixels, skipped) = reference_pixels(
                &scene.terrain,
                c,
                f64::from(radius_m),
                rays,
                stride,
                Some(&meshes),
            );
            left_out += skipped;
            pixels
        })
        .collect();
    let mut headless = Headless::for_scene(gpu, scene)?;
    let reference_values: Vec<f64> = references.iter().flatten().map(|r| r.visibility).collect();
    let mean_reference =
        reference_values.iter().sum::<f64>() / reference_values.len().max(1) as f64;
    let has_sky_light = !scene.objects.sky_light.volumes.is_empty();
    let mut rows = Vec::new();
    for quality in AoQuality::PRESETS {
        let ao = AoSettings {
            quality,
            radius_m,
            ..AoSettings::default()
        };
        let mut measure = |ao: AoSettings, timed: bool| -> Result<(Vec<f64>, f64, Vec<f64>)> {
            let (mut errors, mut bias_sum, mut gpu_ms) = (Vec::new(), 0.0, Vec::new());
            for (camera, reference) in cameras.iter().zip(&references) {
                let image = render_ao_view(gpu, &mut headless, scene, camera, ao)?;
                let (e, bias) = compare(&image, reference);
                bias_sum += bias * e.len() as f64;
                errors.extend(e);
                if timed {
                    gpu_ms.extend(time_ao(gpu, &mut headless, scene, camera, ao, frames)?);
                }
            }
            errors.sort_by(f64::total_cmp);
            let bias = bias_sum / errors.len().max(1) as f64;
            Ok((errors, bias, gpu_ms))
        };
        let (errors, mean_bias, gpu_ms) = measure(ao, true)?;
        let screen_space_only = if has_sky_light {
            let (e, bias, _) = measure(
                AoSettings {
                    portal_sky: false,
                    ..ao
                },
                false,
            )?;
            Some((mean(&e), bias))
        } else {
            None
        };
        let n = errors.len();
        rows.push(AoErrorRow {
            quality,
            pixels: n,
            left_out,
            mean_reference,
            mean_abs_error: mean(&errors),
            p95_abs_error: errors
                .get(((n as f64 * 0.95) as usize).min(n.saturating_sub(1)))
                .copied()
                .unwrap_or(0.0),
            mean_bias,
            gpu_ms: (!gpu_ms.is_empty()).then(|| mean(&gpu_ms)),
            screen_space_only,
        });
    }
    Ok(rows)
}

/// Whether the camera's eye is inside one of the scene's cells (a room, a courtyard).
pub fn eye_in_a_cell(scene: &Scene, camera: &Camera) -> bool {
    use crate::scene::cpg::{Location, OUTDOORS};
    scene
        .objects
        .cpg
        .as_ref()
        .is_some_and(|g| matches!(g.locate(camera.position_m), Location::Cell(c) if c != OUTDOORS))
}

fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len().max(1) as f64
}

/// The cameras of the table: `views` evenly spaced along the scene's path, both ends included (3:
/// start, middle, end), else its start camera.
pub fn table_cameras(scene: &Scene, size: (u32, u32), views: u32) -> Vec<Camera> {
    match &scene.camera_path {
        Some(path) => {
            let t0 = path.keys[0].t_s;
            let last = views.max(2) - 1;
            (0..=last)
                .map(|i| {
                    let f = f64::from(i) / f64::from(last);
                    path.camera_at(t0 + f * path.duration_s(), size)
                })
                .collect()
        }
        None => vec![crate::bench::default_flight(&scene.terrain, 1, size)[0]],
    }
}

/// `heritage-lod ao-error`: prints the table.
pub fn run_ao_error(args: &AoErrorConfig) -> Result<()> {
    let size = args.size;
    let gpu = Gpu::headless()?;
    gpu.check_target_size(size)?;
    let mut scene = args.world.load()?;
    // The terrain as `render` draws it on this adapter.
    let patches = crate::view_settings::fit_terrain_patches(
        &mut scene,
        crate::settings::PatchCells::Auto,
        &gpu,
    );
    println!("{patches}");
    if f64::from(args.radius) != scene.objects.sky_light.radius_m && scene.objects.cpg.is_some() {
        // The indoor term is baked for the scene's AO radius; measure it at the one asked for.
        let light = bake(
            &scene.objects,
            &scene.terrain.heightmap,
            f64::from(args.radius),
        );
        scene.objects.sky_light = light;
    }
    let mut cameras = table_cameras(&scene, size, args.views);
    if args.inside_only {
        cameras.retain(|c| eye_in_a_cell(&scene, c));
        if cameras.is_empty() {
            anyhow::bail!(
                "--inside: none of the {} views along {}'s path has its eye inside a cell",
                args.views,
                scene.label
            );
        }
    }
    let rows = ao_error_table(
        &gpu,
        &scene,
        &cameras,
        args.radius,
        args.rays,
        args.stride,
        args.frames,
    )?;
    println!(
        "AO error against a ray-marched reference (terrain and buildings; {} rays/pixel, radius {} m), {} views{} of {} at {}x{}, adapter {}",
        args.rays,
        args.radius,
        cameras.len(),
        if args.inside_only { " from inside a cell" } else { "" },
        scene.label,
        size.0,
        size.1,
        gpu.describe()
    );
    let light = &scene.objects.sky_light;
    if !light.volumes.is_empty() {
        let source = match &light.cached {
            Some(path) => format!("read from {}", path.display()),
            None => format!("baked in {:.0} ms", light.bake_ms),
        };
        println!(
            "indoor sky light: {} volumes, {} usable probes {source} ({} rays each, radius {} m); \
             the last column is screen-space AO without it",
            light.volumes.len(),
            light.baked_probes,
            crate::scene::sky_light_bake::RAYS_PER_PROBE,
            light.radius_m
        );
    }
    println!("| setting | res | slices × steps | pixels (left out) | mean reference V | mean abs error | p95 abs error | mean bias | AO + blur GPU ms | screen-space only: abs error, bias |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for r in rows {
        let p = r.quality.params();
        let (scale, slices, steps) = (p.pixels_per_texel, p.slices, p.steps_per_side);
        println!(
            "| {} | 1/{scale} | {slices} × {steps} | {} ({}) | {:.3} | {:.4} | {:.4} | {:+.4} | {} | {} |",
            r.quality.name(),
            r.pixels,
            r.left_out,
            r.mean_reference,
            r.mean_abs_error,
            r.p95_abs_error,
            r.mean_bias,
            r.gpu_ms.map_or("n/a".to_string(), |ms| format!("{ms:.2}")),
            r.screen_space_only
                .map_or("n/a".to_string(), |(e, b)| format!("{e:.4}, {b:+.4}"))
        );
    }
    Ok(())
}
