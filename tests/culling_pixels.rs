//! Culling never changes a pixel: every bundled scene, rendered from at least 50 poses (along its
//! camera path, flown in order so that the frame-depth test's first pass is the previous frame's
//! trees; random poses around it; and the hard cases — inside the house, at the temple gate, low
//! over a ridge, inside and at the edge of the closed canopy) with portal and occlusion culling
//! (eq. 7 and the frame-depth test) on and off at the same LOD choice, on the real adapter.
//!
//! Tolerance: none. Culling removes only instances and terrain nodes that are hidden; the ones left
//! are drawn with identical data. The frame-depth test draws the trees and terrain nodes it keeps
//! in a second pass (the nodes' pixels shaded by a second, marked run of the terrain's deferred
//! shading). A depth tie between surfaces of the two passes must resolve as in the one-pass
//! render: there the nodes are drawn first and win ties, so the second pass's nodes win them too
//! (`GreaterEqual`). Before that rule, a random pose over Shennongjia once differed by one pixel:
//! the temple's simplified shell, drawn first, kept a pixel it shares exactly with a node in front.
//! Between terrain nodes of the two passes on GL (shaded as drawn) a tie on a shared edge could
//! still resolve the other way; it has not happened here, and the failure would name the pose.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use glam::{DVec2, DVec3};
use heritage_lod::camera::Camera;
use heritage_lod::render::gpu::Gpu;
use heritage_lod::render::headless::Headless;
use heritage_lod::render::RenderOptions;
use heritage_lod::rng::Rng;
use heritage_lod::scene::{bundled_scene_path, load_scene, Scene, BUNDLED_SCENES};
use heritage_lod::visibility::{Techniques, Visibility};

const SIZE: (u32, u32) = (320, 180);

/// Poses for one scene: 30 along the path, 20 random within 300 m of it, and the named hard cases.
fn poses(name: &str, scene: &Scene) -> Vec<(String, f64, Camera)> {
    let path = scene.camera_path.as_ref().unwrap();
    let hm = &scene.terrain.heightmap;
    let mut out = Vec::new();
    for i in 0..30 {
        let t = path.keys[0].t_s + path.duration_s() * f64::from(i) / 29.0;
        out.push((format!("path t={t:.1}"), t, path.camera_at(t, SIZE)));
    }
    let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
    for k in &path.keys {
        lo = lo.min(DVec2::new(k.position_m.x, k.position_m.z));
        hi = hi.max(DVec2::new(k.position_m.x, k.position_m.z));
    }
    let mut rng = Rng::new(7);
    while out.len() < 50 {
        let x = rng.range_f64(lo.x - 300.0, hi.x + 300.0);
        let z = rng.range_f64(lo.y - 300.0, hi.y + 300.0);
        let Some(ground) = hm.height_at_world(x, z) else {
            continue;
        };
        let above = [2.0, 10.0, 50.0, 200.0][out.len() % 4];
        let pose = Camera::new(
            DVec3::new(x, ground + above, z),
            rng.range(-180.0, 180.0),
            rng.range(-35.0, 10.0),
            SIZE,
        );
        out.push((
            format!("random {}", out.len()),
            f64::from(rng.range(0.0, 30.0)),
            pose,
        ));
    }
    // Low over the highest ridge within 2 km of the path, looking back at the site.
    let centre = (lo + hi) * 0.5;
    let mut best = (f64::NEG_INFINITY, centre);
    for i in 0..400 {
        let a = f64::from(i) * 0.7;
        let p = centre + DVec2::new(a.cos(), a.sin()) * (f64::from(i % 20) + 1.0) * 100.0;
        if let Some(h) = hm.height_at_world(p.x, p.y) {
            if h > best.0 {
                best = (h, p);
            }
        }
    }
    let to_site = centre - best.1;
    let yaw = to_site.x.atan2(-to_site.y).to_degrees() as f32;
    out.push((
        "low over the ridge".into(),
        0.0,
        Camera::new(
            DVec3::new(best.1.x, best.0 + 3.0, best.1.y),
            yaw,
            -5.0,
            SIZE,
        ),
    ));
    if name == "dense-forest" {
        // Inside the closed canopy (its centre), at its edge looking in and along it, and just
        // over the crowns.
        let centre = DVec2::new(12700.0, 20300.0);
        for (label, offset, above, yaw, pitch) in [
            ("in the canopy, looking north", [0.0, 0.0], 1.7, 0.0, 0.0),
            ("in the canopy, looking up", [10.0, -20.0], 1.7, 200.0, 35.0),
            (
                "in the canopy, looking down the slope",
                [-40.0, 30.0],
                3.0,
                120.0,
                -10.0,
            ),
            ("at the south edge, looking in", [0.0, 160.0], 1.7, 0.0, 0.0),
            (
                "at the east edge, looking along it",
                [150.0, 0.0],
                1.7,
                180.0,
                0.0,
            ),
            ("just over the crowns", [20.0, 10.0], 18.0, 300.0, -20.0),
        ] {
            let p = centre + DVec2::from_array(offset);
            let ground = hm.height_at_world(p.x, p.y).unwrap_or(0.0);
            out.push((
                format!("dense-forest: {label}"),
                0.0,
                Camera::new(DVec3::new(p.x, ground + above, p.y), yaw, pitch, SIZE),
            ));
        }
    }
    if name == "house" || name == "shennongjia" {
        // Inside the hall and the living room of the FZK-Haus (its origin is at its ground point).
        let b = &scene.objects.buildings.last().unwrap().instance;
        for (dx, dz, yaw) in [(3.0, -5.0, 90.0), (6.0, -2.5, 180.0), (2.0, -8.0, 0.0)] {
            let eye = b.position_m + DVec3::new(dx, 1.7, dz);
            out.push((
                format!("inside the house {dx},{dz}"),
                0.0,
                Camera::new(eye, yaw, 0.0, SIZE),
            ));
        }
    }
    if name == "temple" || name == "shennongjia" {
        // At the south gate of the temple compound, looking in.
        let b = &scene.objects.buildings[0].instance;
        let model = &scene.objects.models[b.model as usize];
        let south = f64::from(model.chain.bounds.max.z) + 3.0;
        let eye = b.position_m + DVec3::new(0.0, 0.0, south);
        let ground = hm.height_at_world(eye.x, eye.z).unwrap_or(eye.y);
        out.push((
            "temple gate".into(),
            0.0,
            Camera::new(DVec3::new(eye.x, ground + 1.7, eye.z), 0.0, 0.0, SIZE),
        ));
        // Around and inside the walled courtyard (a cell: tests/cells_file.rs), in model space.
        for (label, p, yaw, pitch) in [
            ("at the east gate, looking in", [36.0, 2.5, 0.0], -90.0, 0.0),
            (
                "in the courtyard, looking out",
                [0.0, 3.4, 20.0],
                120.0,
                5.0,
            ),
            (
                "in the courtyard, looking up",
                [-5.0, 2.0, -5.0],
                30.0,
                50.0,
            ),
            ("under the south wall, low", [0.0, 0.6, 42.0], 0.0, 5.0),
            ("over the north wall", [0.0, 15.0, -45.0], 180.0, -30.0),
        ] {
            out.push((
                format!("temple: {label}"),
                0.0,
                Camera::new(b.position_m + DVec3::from_array(p), yaw, pitch, SIZE),
            ));
        }
    }
    out
}

#[test]
fn portal_and_occlusion_culling_never_change_a_pixel() {
    let gpu = Gpu::headless().unwrap_or_else(|e| panic!("GPU tests need an adapter: {e}"));
    let without = Techniques::default(); // LOD + frustum
    let with = Techniques {
        occlusion: true,
        frame_depth: true,
        ..without
    };
    let mut failures = Vec::new();
    let mut culled_total = 0u64;
    let mut frame_depth_culled = 0u64;
    let mut frame_depth_clusters = 0u64;
    let mut frame_depth_nodes = 0u64;
    let mut frustum_clusters = 0u64;
    for name in BUNDLED_SCENES {
        let mut scene = load_scene(&bundled_scene_path(name)).unwrap();
        // The patches this adapter draws in the commands (8 cells on a CPU rasteriser).
        scene.terrain.use_patch_cells(gpu.terrain_patch_cells());
        let options = RenderOptions::default();
        // One renderer each: neither may keep a static layer the other drew (the culled frame's
        // would then not be drawn at all).
        let mut plain_renderer = Headless::for_scene(&gpu, &scene).unwrap();
        let mut headless = Headless::for_scene(&gpu, &scene).unwrap();
        // Both keep the previous pose's camera (the terrain's hysteresis), so they choose the same
        // levels.
        let mut occluding = Visibility::default();
        let mut plain_visibility = Visibility::default();
        let poses = poses(name, &scene);
        assert!(poses.len() >= 50);
        let mut scene_culled = 0u64;
        for (label, t, camera) in &poses {
            let plain = plain_visibility.build_for_scene(&scene, camera, &without, *t);
            let culled = occluding.build_for_scene(&scene, camera, &with, *t);
            frustum_clusters += u64::from(culled.stats.instances.frustum_culled_clusters);
            let removed = culled.stats.occlusion.terrain_culled
                + culled.stats.occlusion.instances_culled
                + culled.stats.portal_terrain_culled
                + culled.stats.instances.portal_culled;
            culled_total += u64::from(removed);
            scene_culled += u64::from(removed);
            let (a, _) = plain_renderer
                .render_image(&gpu, &scene.terrain, camera, &plain, &options)
                .unwrap();
            let (b, stats) = headless
                .render_image(&gpu, &scene.terrain, camera, &culled, &options)
                .unwrap();
            // The next pose's first pass: what this one saw (the first 30 poses are a flight).
            occluding.remember_seen(headless.renderer.take_seen(&gpu, &culled));
            let hidden_by_frame_depth = stats.frame_depth.map_or(0, |f| f.culled);
            frame_depth_clusters += u64::from(stats.frame_depth.map_or(0, |f| f.culled_clusters));
            frame_depth_nodes += u64::from(stats.frame_depth.map_or(0, |f| f.nodes_culled));
            culled_total += u64::from(hidden_by_frame_depth);
            scene_culled += u64::from(hidden_by_frame_depth);
            frame_depth_culled += u64::from(hidden_by_frame_depth);
            let differing = a.pixels().zip(b.pixels()).filter(|(p, q)| p != q).count();
            if differing > 0 {
                let out = std::env::temp_dir().join(format!(
                    "heritage-lod-culling-{name}-{}.png",
                    failures.len()
                ));
                b.save(&out).unwrap();
                failures.push(format!(
                    "{name} / {label} at {:?} yaw {:.0} pitch {:.0}: {differing} pixels differ (culled render: {})",
                    camera.position_m,
                    camera.yaw_rad.to_degrees(),
                    camera.pitch_rad.to_degrees(),
                    out.display()
                ));
            }
        }
        eprintln!(
            "{name}: {} poses, {scene_culled} candidates culled, no pixel changed",
            poses.len()
        );
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert!(
        culled_total > 1000,
        "occlusion culled almost nothing ({culled_total}) — is it on?"
    );
    // GL too: the depth is reduced by a draw and read back as colour.
    assert!(
        frame_depth_culled > 1000,
        "the frame-depth test hid almost no tree ({frame_depth_culled}) — is it on?"
    );
    // And parts of trees it could not hide whole (their clusters: 9,117 on Vulkan when 64 a tree
    // came in, 1,100 with 8).
    assert!(
        frame_depth_clusters > 3000,
        "the frame-depth test hid almost no cluster ({frame_depth_clusters})"
    );
    // Clusters of trees across the frustum's edge were left out too (they must change no pixel).
    assert!(
        frustum_clusters > 1000,
        "almost no cluster outside the frustum was left out ({frustum_clusters})"
    );
    // And terrain nodes waiting for it (behind the trees of a flight through the stand).
    assert!(
        frame_depth_nodes > 1000,
        "the frame-depth test hid almost no terrain node ({frame_depth_nodes})"
    );
    eprintln!(
        "frame-depth test: {frame_depth_culled} trees, {frame_depth_clusters} clusters and {frame_depth_nodes} terrain nodes hidden; {frustum_clusters} clusters outside the frustum"
    );
}
