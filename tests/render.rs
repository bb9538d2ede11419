//! Headless renders on the real adapter (lavapipe in CI). No adapter is a failure, not a skip.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use glam::DVec3;
use heritage_lod::camera::Camera;
use heritage_lod::render::gpu::Gpu;
use heritage_lod::render::headless::Headless;
use heritage_lod::render::RenderOptions;
use heritage_lod::settings::UpscaleFilter;
use heritage_lod::terrain::Terrain;
use heritage_lod::view_settings::framing_camera;
use heritage_lod::visibility::{build_draw_list, Techniques};

/// A clear colour the terrain shading never produces (pure magenta).
const MAGENTA: [f64; 4] = [1.0, 0.0, 1.0, 1.0];

fn gpu() -> Gpu {
    Gpu::headless().unwrap_or_else(|e| panic!("GPU tests need an adapter: {e}"))
}

fn render(
    gpu: &Gpu,
    terrain: &Terrain,
    camera: &Camera,
    techniques: &Techniques,
    options: &RenderOptions,
) -> image::RgbaImage {
    let mut headless = Headless::new(gpu, terrain).unwrap();
    let list = build_draw_list(terrain, camera, techniques);
    headless
        .render_image(gpu, terrain, camera, &list, options)
        .unwrap()
        .0
}

fn lod(tau_px: f32) -> Techniques {
    Techniques {
        tau_px,
        ..Techniques::default()
    }
}

fn full() -> Techniques {
    Techniques {
        lod: false,
        ..Techniques::default()
    }
}

fn magenta() -> RenderOptions {
    RenderOptions {
        clear_color: Some(MAGENTA),
        ..RenderOptions::default()
    }
}

fn is_clear(p: &image::Rgba<u8>) -> bool {
    p.0 == [255, 0, 255, 255]
}

/// Peak signal-to-noise ratio over RGB, dB.
fn psnr(a: &image::RgbaImage, b: &image::RgbaImage) -> f64 {
    heritage_lod::bench::image_error::pixel_error(a, b)
        .unwrap()
        .psnr_db
}

/// Pixels that are background in `lod` but deep inside terrain in `full`: every full-resolution pixel
/// within `margin` px is terrain, so a silhouette moved by the allowed error cannot explain them.
fn crack_pixels(lod: &image::RgbaImage, full: &image::RgbaImage, margin: i64) -> usize {
    let (w, h) = (i64::from(full.width()), i64::from(full.height()));
    let terrain_in_full = |x: i64, y: i64| {
        x >= 0 && y >= 0 && x < w && y < h && !is_clear(full.get_pixel(x as u32, y as u32))
    };
    let mut cracks = 0;
    for y in 0..h {
        for x in 0..w {
            if !is_clear(lod.get_pixel(x as u32, y as u32)) {
                continue;
            }
            let deep = (-margin..=margin)
                .all(|dy| (-margin..=margin).all(|dx| terrain_in_full(x + dx, y + dy)));
            if deep {
                cracks += 1;
            }
        }
    }
    cracks
}

#[test]
fn the_default_scene_renders_a_varied_image_and_renders_are_repeatable() {
    let gpu = gpu();
    let terrain = common::default_terrain();
    let camera = framing_camera(&terrain, (640, 360));
    let a = render(&gpu, &terrain, &camera, &lod(1.0), &magenta());
    let b = render(&gpu, &terrain, &camera, &lod(1.0), &magenta());
    assert!(
        a.as_raw() == b.as_raw(),
        "two renders of the same camera differ"
    );
    let terrain_pixels = a.pixels().filter(|p| !is_clear(p)).count();
    let fraction = terrain_pixels as f64 / f64::from(640 * 360);
    assert!(
        fraction > 0.2,
        "only {:.1}% of the frame is terrain",
        fraction * 100.0
    );
    let colours: std::collections::HashSet<[u8; 4]> = a.pixels().map(|p| p.0).collect();
    assert!(
        colours.len() > 500,
        "only {} distinct colours: flat shading?",
        colours.len()
    );
}

#[test]
fn lod_at_one_pixel_is_close_to_full_resolution() {
    let gpu = gpu();
    let terrain = common::default_terrain();
    let (lo, hi) = terrain.heightmap.height_range_m();
    let cameras = [
        framing_camera(&terrain, (640, 360)),
        Camera::new(
            DVec3::new(15000.0, f64::from(hi) + 300.0, 30000.0),
            10.0,
            -10.0,
            (640, 360),
        ),
        Camera::new(
            DVec3::new(5000.0, f64::from(lo) + 900.0, 12000.0),
            120.0,
            -6.0,
            (640, 360),
        ),
    ];
    for camera in cameras {
        let a = render(&gpu, &terrain, &camera, &full(), &RenderOptions::default());
        let b = render(
            &gpu,
            &terrain,
            &camera,
            &lod(1.0),
            &RenderOptions::default(),
        );
        let p = psnr(&a, &b);
        println!("PSNR full vs τ=1 at {:?}: {p:.2} dB", camera.position_m);
        // τ = 1 px moves geometry by at most a pixel and the shading uses full-resolution normals,
        // so differences are confined to silhouettes and sub-pixel shifts (measured 48-58 dB on lavapipe).
        // 40 dB (RMS error 1% of full scale) leaves room for drivers; a missing or misplaced node costs far more.
        assert!(p > 40.0, "PSNR {p:.2} dB");
    }
}

#[test]
fn a_frame_drawn_at_half_scale_is_upscaled_to_the_target_closer_than_nearest_neighbour() {
    let gpu = gpu();
    let terrain = common::default_terrain();
    let full_size = (640, 360);
    let camera = framing_camera(&terrain, full_size);
    let full_res = render(
        &gpu,
        &terrain,
        &camera,
        &lod(1.0),
        &RenderOptions::default(),
    );
    let mut half = camera;
    half.viewport_px = (320, 180);
    let small = render(&gpu, &terrain, &half, &lod(0.5), &RenderOptions::default());
    let nearest = image::imageops::resize(
        &small,
        full_size.0,
        full_size.1,
        image::imageops::FilterType::Nearest,
    );
    let p_nearest = psnr(&full_res, &nearest);
    let mut images = Vec::new();
    for filter in [UpscaleFilter::Bilinear, UpscaleFilter::CatmullRom] {
        let options = RenderOptions {
            output_size: Some(full_size),
            upscale: filter,
            ..RenderOptions::default()
        };
        // τ in the half-size image's pixels: the same screen-space error as τ = 1 at full size.
        let upscaled = render(&gpu, &terrain, &half, &lod(0.5), &options);
        assert_eq!(upscaled.dimensions(), full_res.dimensions());
        let p_up = psnr(&full_res, &upscaled);
        println!(
            "PSNR against full resolution: {filter:?} {p_up:.2} dB, nearest {p_nearest:.2} dB"
        );
        assert!(
            p_up > p_nearest,
            "{filter:?}: {p_up:.2} dB against nearest's {p_nearest:.2}"
        );
        assert!(p_up > 30.0, "{filter:?}: {p_up:.2} dB");
        images.push(upscaled);
    }
    assert_ne!(images[0], images[1], "the two filters are two filters");
}

fn crack_views(terrain: &Terrain) -> Vec<Camera> {
    let hm = &terrain.heightmap;
    let ext = hm.data_extent_m();
    let (_, hi) = hm.height_range_m();
    let vp = (640, 360);
    vec![
        // Low over a ridge, grazing.
        Camera::new(
            hm.origin_m() + DVec3::new(0.3 * ext.x, f64::from(hi) + 30.0, 0.7 * ext.y),
            30.0,
            -4.0,
            vp,
        ),
        // Steep look down across many levels.
        Camera::new(
            hm.origin_m() + DVec3::new(0.5 * ext.x, f64::from(hi) + 800.0, 0.9 * ext.y),
            0.0,
            -35.0,
            vp,
        ),
        Camera::new(
            hm.origin_m() + DVec3::new(0.1 * ext.x, f64::from(hi) + 200.0, 0.1 * ext.y),
            135.0,
            -12.0,
            vp,
        ),
    ]
}

#[test]
fn lod_seams_leave_no_cracks_and_the_test_sees_cracks_when_stitching_is_off() {
    let gpu = gpu();
    let terrains = [
        common::default_terrain(),
        Terrain::new(
            common::synthetic(513, 513, 30.0, common::rugged),
            "rugged test relief",
        ),
    ];
    let mut unstitched_cracks = 0;
    for terrain in &terrains {
        for camera in crack_views(terrain) {
            let reference = render(&gpu, terrain, &camera, &full(), &magenta());
            for tau in [1.0, 4.0, 16.0] {
                let image = render(&gpu, terrain, &camera, &lod(tau), &magenta());
                let margin = tau as i64 + 2;
                let cracks = crack_pixels(&image, &reference, margin);
                assert_eq!(
                    cracks, 0,
                    "{}: τ {tau}: {cracks} crack pixels at {:?}",
                    terrain.label, camera.position_m
                );
                let open = RenderOptions {
                    stitch_seams: false,
                    ..magenta()
                };
                let image = render(&gpu, terrain, &camera, &lod(tau), &open);
                unstitched_cracks += crack_pixels(&image, &reference, margin);
            }
        }
    }
    println!("crack pixels with stitching off: {unstitched_cracks}");
    assert!(
        unstitched_cracks > 0,
        "the crack detector found nothing even with stitching off"
    );
}

#[test]
fn null_samples_draw_nothing() {
    let gpu = gpu();
    // 100x100 relief with a NaN hole; padded to 129² with null.
    let map = common::synthetic(100, 100, 10.0, |x, z| {
        if (40..60).contains(&x) && (40..60).contains(&z) {
            f32::NAN
        } else {
            50.0 + common::rugged(x, z) * 0.1
        }
    });
    let terrain = Terrain::new(map, "holed");
    // Straight down over the hole's centre, high enough to see the whole map.
    let camera = Camera::new(DVec3::new(500.0, 2000.0, 500.0), 0.0, -90.0, (256, 256));
    let image = render(&gpu, &terrain, &camera, &full(), &magenta());
    let project = |x: f64, z: f64| {
        let c = camera.clip_from_world_rel()
            * (DVec3::new(x, 50.0, z) - camera.position_m)
                .as_vec3()
                .extend(1.0);
        let ndc = c / c.w;
        (
            ((ndc.x + 1.0) * 0.5 * 256.0) as u32,
            ((1.0 - ndc.y) * 0.5 * 256.0) as u32,
        )
    };
    let (hx, hy) = project(500.0, 500.0);
    assert!(
        is_clear(image.get_pixel(hx, hy)),
        "the hole's centre is drawn"
    );
    let (vx, vy) = project(200.0, 200.0);
    assert!(!is_clear(image.get_pixel(vx, vy)), "real data is not drawn");
    // Padding beyond x = 99 (990 m) draws nothing: no walls, no skirts.
    let (px, py) = project(1100.0, 500.0);
    assert!(
        is_clear(image.get_pixel(px, py.min(255))),
        "padding is drawn"
    );
    let hole_side = (project(590.0, 500.0).0 - project(410.0, 500.0).0) as usize;
    let clear_in_row = (0..256)
        .filter(|x| is_clear(image.get_pixel(*x, hy)))
        .count();
    assert!(
        clear_in_row >= hole_side,
        "the hole row shows {clear_in_row} background pixels, hole is {hole_side}"
    );
}

#[test]
fn a_terrain_a_million_metres_from_the_origin_renders_like_one_at_the_origin() {
    let gpu = gpu();
    let mut terrain = common::default_terrain();
    let camera = framing_camera(&terrain, (640, 360));
    let near = render(
        &gpu,
        &terrain,
        &camera,
        &lod(1.0),
        &RenderOptions::default(),
    );
    for offset in [1.0e6, 1.0e7] {
        let shift = DVec3::new(offset, 0.0, offset);
        terrain.heightmap.set_origin_m(shift);
        let mut moved_camera = camera;
        moved_camera.position_m += shift;
        let far = render(
            &gpu,
            &terrain,
            &moved_camera,
            &lod(1.0),
            &RenderOptions::default(),
        );
        let p = psnr(&near, &far);
        println!("PSNR origin vs {offset} m: {p:.2} dB");
        // Camera-relative positions keep vertices within f32 rounding of their untranslated values.
        assert!(p > 40.0, "translated by {offset} m: PSNR {p:.2} dB");
    }
}

#[test]
fn the_wireframe_view_draws_edges_only_or_is_refused() {
    let gpu = gpu();
    let terrain = common::default_terrain();
    let camera = framing_camera(&terrain, (640, 360));
    let wire = RenderOptions {
        wireframe: true,
        ..magenta()
    };
    if !gpu.supports_wireframe() {
        // No silently filled "wireframe": the option is refused, naming the adapter.
        let err = wire.check(&gpu).unwrap_err().to_string();
        assert!(err.contains(&gpu.describe()), "{err}");
        return;
    }
    wire.check(&gpu).unwrap();
    // A coarse τ, so that triangles span several pixels and edges leave gaps between them.
    let filled = render(&gpu, &terrain, &camera, &lod(16.0), &magenta());
    let lines = render(&gpu, &terrain, &camera, &lod(16.0), &wire);
    // Among the pixels the filled terrain covers, the wireframe leaves many showing the clear colour
    // (the gaps between edges) and draws terrain colours on others (the edges).
    let covered: Vec<(&image::Rgba<u8>, &image::Rgba<u8>)> = filled
        .pixels()
        .zip(lines.pixels())
        .filter(|(f, _)| !is_clear(f))
        .collect();
    assert!(covered.len() > 10_000, "the view must see terrain");
    let gaps = covered.iter().filter(|(_, l)| is_clear(l)).count();
    let edges = covered.len() - gaps;
    let gap_share = gaps as f64 / covered.len() as f64;
    assert!(
        gap_share > 0.2 && edges > 1000,
        "gaps {gaps}, edges {edges} of {} terrain pixels",
        covered.len()
    );
}

#[test]
fn without_timestamp_queries_the_timer_falls_back_to_cpu_submit_wait_timing() {
    use heritage_lod::render::overlay::pass_times_line;
    use heritage_lod::render::target::OffscreenTarget;
    use heritage_lod::render::timing::{GpuTimer, Pass, TimingSource};
    let gpu = gpu();
    let mut timer = GpuTimer::with_timestamps(&gpu, false);
    assert_eq!(timer.source(), TimingSource::CpuSubmitWait);
    timer.begin_frame();
    assert!(timer.writes(Pass::Static).is_none(), "no per-pass writes");
    let target = OffscreenTarget::new(&gpu, (512, 512));
    timed_clear_frame(&gpu, &mut timer, &target);
    let times = timer.read(&gpu).unwrap();
    assert!(times.ms.iter().all(Option::is_none));
    let ms = times.frame_wait_ms.expect("the whole frame is timed");
    assert!(ms.is_finite() && ms >= 0.0, "{ms}");
    let line = pass_times_line(&times);
    assert!(line.contains("CPU submit/wait"), "{line}");
    // The next read has no frame to time.
    assert_eq!(timer.read(&gpu).unwrap().frame_wait_ms, None);
}

/// One timed clear of `target` as a frame: begin, a timed pass, resolve, submit.
fn timed_clear_frame(
    gpu: &Gpu,
    timer: &mut heritage_lod::render::timing::GpuTimer,
    target: &heritage_lod::render::target::OffscreenTarget,
) {
    use heritage_lod::render::timing::Pass;
    timer.begin_frame();
    let mut encoder = gpu.device.create_command_encoder(&Default::default());
    encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
        label: Some("clear"),
        color_attachments: &[Some(wgpu::RenderPassColorAttachment {
            view: &target.view,
            depth_slice: None,
            resolve_target: None,
            ops: wgpu::Operations {
                load: wgpu::LoadOp::Clear(wgpu::Color::RED),
                store: wgpu::StoreOp::Store,
            },
        })],
        depth_stencil_attachment: None,
        timestamp_writes: timer.writes(Pass::Static),
        occlusion_query_set: None,
        multiview_mask: None,
    });
    timer.resolve(&mut encoder);
    gpu.queue.submit([encoder.finish()]);
}

#[test]
fn the_viewers_timer_reads_timestamps_frames_later_without_waiting() {
    use heritage_lod::render::target::OffscreenTarget;
    use heritage_lod::render::timing::{GpuTimer, Pass, TimingSource, READBACK_SLOTS};
    let gpu = gpu();
    let target = OffscreenTarget::new(&gpu, (256, 256));
    let mut timer = GpuTimer::new(&gpu);
    if timer.source() != TimingSource::Timestamps {
        // Without timestamp queries the viewer times nothing, and says so (it would have to wait).
        timed_clear_frame(&gpu, &mut timer, &target);
        assert_eq!(timer.poll(&gpu).unwrap().source, TimingSource::NotTimed);
        return;
    }
    // More frames than readback buffers, never polled in between: the frames that find every
    // buffer busy go untimed, nothing panics or blocks.
    for _ in 0..READBACK_SLOTS + 3 {
        timed_clear_frame(&gpu, &mut timer, &target);
    }
    gpu.wait().unwrap();
    // The first poll after the GPU finished maps the buffers; a later one reads them. Until then a
    // poll returns nothing rather than waiting.
    let mut got = None;
    for _ in 0..100 {
        if let Some(times) = timer.poll(&gpu) {
            got = Some(times);
            break;
        }
        gpu.wait().unwrap();
    }
    let times = got.expect("timestamps arrive once the GPU is idle");
    assert_eq!(times.source, TimingSource::Timestamps);
    let ms = times.get(Pass::Static).expect("the timed pass");
    assert!(ms.is_finite() && ms >= 0.0, "{ms}");
    assert_eq!(times.get(Pass::Composite), None, "a pass that did not run");
    // Everything in flight was read at once: nothing more arrives until another frame is drawn.
    assert!(timer.poll(&gpu).is_none());
    // The buffers are free again: a new frame is timed.
    timed_clear_frame(&gpu, &mut timer, &target);
    let read = timer.read(&gpu).unwrap();
    assert!(read.get(Pass::Static).is_some(), "{read:?}");
}

#[test]
fn a_heightmap_over_the_adapters_texture_limit_is_refused_naming_the_limit() {
    // The real adapter with its 2D texture limit narrowed to 1024 (wgpu enforces it): a 1100² map
    // pads to 2049², which the terrain pass must refuse rather than split silently or crash.
    let gpu = Gpu::headless_with_limits(|l| l.max_texture_dimension_2d = 1024)
        .unwrap_or_else(|e| panic!("GPU tests need an adapter: {e}"));
    assert_eq!(gpu.device.limits().max_texture_dimension_2d, 1024);
    let big = Terrain::new(common::synthetic(1100, 1100, 10.0, common::rugged), "big");
    let err = Headless::new(&gpu, &big)
        .err()
        .expect("refused")
        .to_string();
    assert!(
        err.contains("2049x2049") && err.contains("max_texture_dimension_2d = 1024"),
        "{err}"
    );
    // A map that fits the same device renders.
    let small = Terrain::new(common::synthetic(500, 500, 10.0, common::rugged), "small");
    let mut headless = Headless::new(&gpu, &small).unwrap();
    let camera = framing_camera(&small, (160, 90));
    let list = build_draw_list(&small, &camera, &Techniques::default());
    headless
        .render_image(&gpu, &small, &camera, &list, &RenderOptions::default())
        .unwrap();
}

#[test]
fn a_render_on_a_lost_device_is_an_error_not_an_image() {
    let gpu = gpu();
    let terrain = common::default_terrain();
    let camera = framing_camera(&terrain, (160, 90));
    let mut headless = Headless::new(&gpu, &terrain).unwrap();
    let list = build_draw_list(&terrain, &camera, &lod(1.0));
    assert!(headless
        .render_image(&gpu, &terrain, &camera, &list, &magenta())
        .is_ok());
    // What a driver reset does to a device, as far as the program can tell.
    gpu.device.destroy();
    let err = headless
        .render_image(&gpu, &terrain, &camera, &list, &magenta())
        .expect_err("an image read from a lost device");
    assert!(err.to_string().contains("the GPU device was lost"), "{err}");
}

/// The house scene, cheap to draw, with a renderer, for benchmark runs of `shot_count` shots at
/// 160×90 under lod+occlusion.
struct HouseBench {
    scene: heritage_lod::scene::Scene,
    gpu: Gpu,
    headless: Headless,
    shots: Vec<heritage_lod::bench::Shot>,
    techniques: Techniques,
}

impl HouseBench {
    fn new(shot_count: u32) -> Self {
        let scene =
            heritage_lod::scene::load_scene(&heritage_lod::scene::bundled_scene_path("house"))
                .expect("bundled scene");
        let gpu = gpu();
        let headless = Headless::for_scene(&gpu, &scene).unwrap();
        let shots = heritage_lod::bench::shots(&scene, shot_count, (160, 90));
        Self {
            scene,
            gpu,
            headless,
            shots,
            techniques: Techniques::parse("lod+occlusion", 1.0).unwrap(),
        }
    }

    fn measure(
        &mut self,
        budget: heritage_lod::bench::FrameBudget,
    ) -> heritage_lod::bench::RunSummary {
        heritage_lod::bench::measure(
            &self.gpu,
            &mut self.headless,
            &self.scene,
            &self.shots,
            &self.techniques,
            &budget,
            "lod+occlusion",
            &RenderOptions::default(),
        )
        .unwrap()
    }
}

#[test]
fn a_benchmark_never_measures_a_frame_that_reused_its_warm_up() {
    // One shot: the warm-up draws the very view measured next.
    let mut bench = HouseBench::new(1);
    let run = bench.measure(heritage_lod::bench::FrameBudget {
        warmup: 1,
        max_seconds: 10.0,
        min_frames: 1,
    });
    assert_eq!(run.frames, 1);
    assert_eq!(
        run.static_layer_reused_frames, 0,
        "the measured frame kept the warm-up's"
    );
    // And the renderer does reuse an unchanged view when not told to forget it: the count can fail.
    let (t, camera) = bench.shots[0];
    let list = heritage_lod::visibility::build_scene_draw_list(
        &bench.scene,
        &camera,
        &bench.techniques,
        t,
    );
    let again = bench
        .headless
        .draw(
            &bench.gpu,
            &bench.scene.terrain,
            &camera,
            &list,
            &RenderOptions::default(),
        )
        .unwrap();
    assert!(again.stats.static_layer_reused);
}

#[test]
fn a_benchmark_run_measures_its_minimum_frames_past_the_time_cap_and_no_more() {
    let mut bench = HouseBench::new(5);
    let mut frames = |min_frames: u32| {
        let run = bench.measure(heritage_lod::bench::FrameBudget {
            warmup: 0,
            max_seconds: 0.0,
            min_frames,
        });
        assert_eq!(run.frame_ms_in_order.len(), run.frames);
        run.frames
    };
    // The cap has passed before the first frame: each run stops as soon as it has its minimum.
    assert_eq!(frames(0), 1, "at least one frame");
    assert_eq!(frames(3), 3);
    assert_eq!(frames(9), 5, "no more frames than the path has");
}

/// Texels whose bits differ between two reduced depths of one size.
fn differing_texels(
    a: &heritage_lod::visibility::frame_depth::ReducedDepth,
    b: &heritage_lod::visibility::frame_depth::ReducedDepth,
) -> usize {
    let (a, b) = (&a.image.depth, &b.image.depth);
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .filter(|(x, y)| x.to_bits() != y.to_bits())
        .count()
}

#[test]
fn the_gpus_depth_reduction_is_the_cpus_exactly_at_odd_sizes() {
    use heritage_lod::scene::{bundled_scene_path, load_scene};
    use heritage_lod::visibility::frame_depth::reduce;
    use heritage_lod::visibility::Visibility;
    let gpu = gpu();
    // Inside a closed canopy: leaves, trunks and sky in every block, so a block's farthest pixel
    // may be anywhere in it.
    let scene = load_scene(&bundled_scene_path("dense-forest")).unwrap();
    let path = scene.camera_path.as_ref().unwrap();
    let t = path.keys[0].t_s + path.duration_s() * 0.3;
    // 203 × 117: neither divisible by 4, so the last blocks reach past the image.
    for size in [(203, 117), (64, 36)] {
        let camera = path.camera_at(t, size);
        let mut headless = Headless::for_scene(&gpu, &scene).unwrap();
        let list =
            Visibility::default().build_for_scene(&scene, &camera, &Techniques::default(), t);
        headless
            .render_image(
                &gpu,
                &scene.terrain,
                &camera,
                &list,
                &RenderOptions::default(),
            )
            .unwrap();
        let full = headless.renderer.read_static_depth(&gpu).unwrap().unwrap();
        let sky = full.depth.iter().filter(|d| **d <= 0.0).count();
        assert!(
            sky > 0 && sky < full.depth.len(),
            "something and sky both in view"
        );
        let on_cpu = reduce(full, 2);
        let on_gpu = headless
            .renderer
            .read_static_depth_reduced(&gpu)
            .unwrap()
            .unwrap();
        assert_eq!(on_gpu.level, 2);
        assert_eq!(on_gpu.screen, size);
        assert_eq!(
            (on_gpu.image.width, on_gpu.image.height),
            (size.0.div_ceil(4), size.1.div_ceil(4))
        );
        let differing = differing_texels(&on_cpu, &on_gpu);
        assert_eq!(differing, 0, "{size:?}: texels the GPU reduced otherwise");
    }
}

#[test]
fn the_final_depth_reduced_only_where_the_second_pass_drew_is_the_whole_reduction() {
    use heritage_lod::scene::{bundled_scene_path, load_scene};
    use heritage_lod::visibility::frame_depth::reduce;
    use heritage_lod::visibility::Visibility;
    let gpu = gpu();
    let scene = load_scene(&bundled_scene_path("dense-forest")).unwrap();
    let path = scene.camera_path.as_ref().unwrap();
    let techniques = Techniques::parse("lod+occlusion", 1.0).unwrap();
    let mut headless = Headless::for_scene(&gpu, &scene).unwrap();
    let mut visibility = Visibility::default();
    // A flight at 30 fps through the stand, at a size not divisible by the 32-pixel cells.
    let size = (300, 170);
    let start = path.keys[0].t_s + path.duration_s() * 0.3;
    let (mut partial, mut shares) = (0, Vec::new());
    for step in 0..8 {
        let t = start + f64::from(step) / 30.0;
        let camera = path.camera_at(t, size);
        let list = visibility.build_for_scene(&scene, &camera, &techniques, t);
        let (_, stats) = headless
            .render_image(
                &gpu,
                &scene.terrain,
                &camera,
                &list,
                &RenderOptions::default(),
            )
            .unwrap();
        let full = headless.renderer.read_static_depth(&gpu).unwrap().unwrap();
        let (seen, on_gpu) = headless
            .renderer
            .take_seen_and_final_depth(&gpu, &list)
            .unwrap();
        visibility.remember_seen(Some(seen));
        let share = stats.frame_depth.unwrap().final_reduced_share;
        shares.push(share);
        let on_cpu = reduce(full, 2);
        let differing = differing_texels(&on_cpu, &on_gpu);
        assert_eq!(
            differing, 0,
            "step {step} (share reduced {share}): stale texels"
        );
        partial += usize::from(share > 0.0 && share < 1.0);
    }
    // The first frame has no seen set: every tree waits, so its cells cover most of the target.
    assert!(partial >= 4, "frames reduced in part: {shares:?}");
}
