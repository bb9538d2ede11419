//! The stats overlay: its text is the frame's numbers, and `render --overlay` draws it into the image.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use heritage_lod::camera::Camera;
use heritage_lod::frame_clock::FrameRate;

mod common;
use heritage_lod::render::overlay::{overlay_lines, OverlayInfo};
use heritage_lod::render::timing::{PassTimes, TimingSource};
use heritage_lod::scene::{bundled_scene_path, load_scene};
use heritage_lod::visibility::{Techniques, Visibility};

#[test]
fn the_overlay_text_shows_this_frames_stats() {
    let scene = load_scene(&bundled_scene_path("house")).unwrap();
    let camera: Camera = scene
        .camera_path
        .as_ref()
        .unwrap()
        .camera_at(14.0, (640, 360));
    let techniques = Techniques {
        portal: true,
        occlusion: true,
        frame_depth: true,
        ..Techniques::default()
    };
    let list = Visibility::default().build_for_scene(&scene, &camera, &techniques, 14.0);
    let s = &list.stats;
    let info = OverlayInfo {
        scene_label: scene.label.clone(),
        terrain_label: scene.terrain.label.clone(),
        adapter: "test adapter".into(),
        adapter_lacks: vec!["line polygon mode (no wireframe view)".into()],
        techniques: techniques.name(),
        tau_px: techniques.tau_px,
        frame_rate: Some(FrameRate {
            last_ms: 40.0,
            fps: 25.0,
            frames: 25,
            window_s: 1.0,
            cpu_ms: 6.5,
            wait_ms: 30.0,
        }),
        frame_history_ms: vec![40.0; 3],
        status: vec!["mode: walking".into()],
        draw_calls: 7,
        triangles: list.triangles(),
        full_detail_triangles: scene.full_detail_triangles(),
        visibility: *s,
        pass_ms: PassTimes {
            source: TimingSource::Timestamps,
            frame_wait_ms: None,
            ms: [
                None,
                Some(12.5),
                None,
                None,
                None,
                None,
                Some(3.25),
                Some(1.0),
                Some(4.0),
                None,
                None,
                None,
            ],
        },
        ao: "medium, 8 m radius".into(),
        static_layer_reused: true,
        shadow_cache: Some(heritage_lod::render::object_shadow::ShadowCacheStats {
            full: false,
            texels: 32_600,
            fraction: 0.0155,
            casters: 89,
        }),
        ..OverlayInfo::default()
    };
    let text = overlay_lines(&info).join("\n");
    for needle in [
        "adapter lacks: line polygon mode (no wireframe view)".to_string(),
        "technique: lod+occlusion (τ = 1 px)".to_string(),
        "25.0 fps (25 frames presented in the last 1.00 s; window 1 s), last frame 40.0 ms: CPU 6.5 ms, waiting for the surface 30.0 ms, GPU 20.8 ms".to_string(),
        "mode: walking".to_string(),
        "AO: medium, 8 m radius".to_string(),
        "GPU ms: static 12.50, AO 3.25, AO blur 1.00, composite 4.00 (total 20.75)".to_string(),
        format!(
            "7 draw calls, {} triangles of {} at full detail",
            list.triangles(),
            scene.full_detail_triangles()
        ),
        format!(
            "culled: {} by frustum, {} by portals, {} by occlusion",
            s.terrain_frustum_culled + s.instances.frustum_culled,
            s.portal_terrain_culled + s.instances.portal_culled,
            s.occlusion.terrain_culled + s.occlusion.instances_culled
        ),
        format!("largest screen-space error: {:.3} px", s.max_error_px),
        format!("stages: {}", s.stages.describe()),
        format!(
            "shadow casters: {}, shadow map: 1.6 % redrawn (89 casters); static layer (Ds) kept, AO recomputed",
            s.shadow_casters
        ),
        format!("shadow casters {:.2}", s.shadow_ms),
        "real DEM + synthetic detail".to_string(),
        "adapter: test adapter".to_string(),
    ] {
        assert!(text.contains(&needle), "overlay lacks {needle:?}:\n{text}");
    }
}

#[test]
fn the_overlay_shows_the_frame_budget_and_the_error_in_display_pixels() {
    use heritage_lod::frame_budget::{
        BudgetBounds, BudgetChoice, BudgetFrame, BudgetLimits, FullDetail,
    };
    let mut info = OverlayInfo::default();
    // The selection ran at half scale: 3 px of the small image are 6 display pixels.
    info.visibility.max_error_px = 3.0;
    info.budget = Some(BudgetFrame {
        target_fps: 30.0,
        bounds: BudgetBounds::new(1.0, BudgetLimits::checked(32.0, 0.375).unwrap()),
        choice: BudgetChoice {
            tau_px: 8.0,
            scale: 0.5,
        },
        full_detail: None,
    });
    let text = overlay_lines(&info).join("\n");
    assert!(
        text.contains(
            "frame budget 30 fps (33.3 ms): τ 8 px (≤ 32), render scale 0.500 (≥ 0.375)\n"
        ),
        "{text}"
    );
    assert!(
        text.contains("largest screen-space error: 6.000 px"),
        "{text}"
    );
    info.budget = Some(BudgetFrame {
        choice: BudgetChoice {
            tau_px: 1.0,
            scale: 1.0,
        },
        full_detail: Some(FullDetail::Still),
        ..info.budget.unwrap()
    });
    let text = overlay_lines(&info).join("\n");
    assert!(
        text.contains("render scale 1.000 (≥ 0.375), camera still: full detail"),
        "{text}"
    );
    assert!(
        text.contains("largest screen-space error: 3.000 px"),
        "{text}"
    );
    // Impostors' bound is shown apart (by size it may pass τ), in display pixels too.
    info.visibility.instances.impostors = 3;
    info.visibility.instances.impostor_max_error_px = 1.5;
    info.budget = Some(BudgetFrame {
        choice: BudgetChoice {
            tau_px: 8.0,
            scale: 0.5,
        },
        full_detail: None,
        ..info.budget.unwrap()
    });
    let text = overlay_lines(&info).join("\n");
    assert!(
        text.contains("largest screen-space error: 6.000 px, impostors up to 3.000 px\n"),
        "{text}"
    );
    // Without a budget there is no budget line.
    info.budget = None;
    assert!(!overlay_lines(&info).join("\n").contains("frame budget"));
}

#[test]
fn render_with_overlay_draws_the_panel_into_the_image() {
    let dir = tempfile::tempdir().unwrap();
    let scene = bundled_scene_path("movers");
    let run = |name: &str, overlay: bool| {
        let scene = scene.to_str().unwrap();
        let mut args = vec![scene, "--size", "640x360", "--path-frame", "10"];
        if overlay {
            args.push("--overlay");
        }
        common::render_png(dir.path(), name, &args)
    };
    // (Two overlay renders are not byte-equal: the panel shows this run's CPU stage times.)
    let plain = run("plain.png", false);
    let with = run("overlay.png", true);
    // The panel sits at the top left; the far corner is untouched.
    let changed = |x0: u32, y0: u32, x1: u32, y1: u32| {
        (y0..y1)
            .flat_map(|y| (x0..x1).map(move |x| (x, y)))
            .filter(|&(x, y)| plain.get_pixel(x, y) != with.get_pixel(x, y))
            .count()
    };
    assert!(changed(0, 0, 200, 150) > 10_000, "no panel drawn");
    assert_eq!(
        changed(560, 300, 640, 360),
        0,
        "the overlay changed pixels far from the panel"
    );
}
