//! The command line: `render` writes a PNG, refuses to overwrite, and bad input exits 2 with one clear line.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;

fn heritage_lod() -> Command {
    Command::new(env!("CARGO_BIN_EXE_heritage-lod"))
}

#[test]
fn render_writes_a_png_and_never_overwrites_without_being_asked() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("frame.png");
    let run = || {
        heritage_lod()
            .args(["render", "--size", "320x180", "--out"])
            .arg(&out)
            .output()
            .unwrap()
    };
    let first = run();
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    let image = image::open(&out).unwrap().to_rgba8();
    assert_eq!(image.dimensions(), (320, 180));
    let before = std::fs::read(&out).unwrap();
    let second = run();
    assert_eq!(second.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&second.stderr).contains("already exists"));
    assert_eq!(
        std::fs::read(&out).unwrap(),
        before,
        "the existing file was changed"
    );
}

#[test]
fn a_bare_heightmap_with_cli_spacing_renders() {
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("ramp.png");
    let pixels: Vec<u16> = (0..64 * 48)
        .map(|i| {
            let (x, z) = ((i % 64) as f32, (i / 64) as f32);
            (20000.0 + 8000.0 * (x * 0.3).sin() * (z * 0.25).cos()) as u16
        })
        .collect();
    image::ImageBuffer::<image::Luma<u16>, _>::from_raw(64, 48, pixels)
        .unwrap()
        .save(&map)
        .unwrap();
    let out = dir.path().join("ramp-view.png");
    let result = heritage_lod()
        .args([
            "render",
            "--size",
            "200x100",
            "--vertical-scale",
            "0.05",
            "--spacing",
            "10,12",
            "--heightmap",
        ])
        .arg(&map)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    let image = image::open(&out).unwrap().to_rgba8();
    let colours: std::collections::HashSet<[u8; 4]> = image.pixels().map(|p| p.0).collect();
    assert!(colours.len() > 20, "the ramp view is nearly uniform");
}

#[test]
fn bad_inputs_exit_2_with_one_clear_line_and_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let colour = dir.path().join("colour.png");
    image::RgbImage::new(8, 8).save(&colour).unwrap();
    let scene = dir.path().join("broken.toml");
    std::fs::write(
        &scene,
        "[terrain]\nheightmap = \"x.png\"\nspacing_m = [1.0,\n",
    )
    .unwrap();
    let unknown = dir.path().join("unknown.toml");
    std::fs::write(&unknown, "[terrain]\nheightmap = \"x.png\"\nwobble = 3\n").unwrap();
    let out = dir.path().join("never.png");
    let cases: Vec<(Vec<std::ffi::OsString>, &str)> = vec![
        (
            vec!["--heightmap".into(), colour.clone().into()],
            "colour.png",
        ),
        (vec![scene.clone().into()], "line 3"),
        (vec![unknown.clone().into()], "wobble"),
        (
            vec!["--heightmap".into(), dir.path().join("missing.png").into()],
            "missing.png",
        ),
        (vec!["--camera".into(), "1,2,NaN,0,0".into()], "non-finite"),
    ];
    for (args, expected) in cases {
        let result = heritage_lod()
            .arg("render")
            .args(&args)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert_eq!(result.status.code(), Some(2), "{args:?}: {stderr}");
        let error_line = stderr
            .lines()
            .find(|l| l.starts_with("error: "))
            .unwrap_or_default();
        assert!(
            error_line.contains(expected),
            "{args:?}: expected {expected:?} in {stderr:?}"
        );
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert!(!out.exists(), "{args:?} left output behind");
    }
}

#[test]
fn the_viewer_opens_a_window_under_xvfb_and_draws_frames() {
    // CI installs xvfb; a machine without it fails here rather than skipping.
    let result = Command::new("xvfb-run")
        .args(["-a", "-s", "-screen 0 800x600x24"])
        .arg(env!("CARGO_BIN_EXE_heritage-lod"))
        .args(["view", "--exit-after", "3"])
        .arg(heritage_lod::scene::real_dem_scene_path())
        .output()
        .expect("xvfb-run must be installed (apt-get install -y xvfb)");
    let stdout = String::from_utf8_lossy(&result.stdout);
    assert!(
        result.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&result.stderr)
    );
    assert!(stdout.contains("adapter: "), "{stdout}");
    let frames: u64 = stdout
        .lines()
        .find_map(|l| l.strip_prefix("frames drawn: "))
        .and_then(|n| n.trim().parse().ok())
        .unwrap_or(0);
    assert!(frames >= 2, "only {frames} frames drawn in 3 s: {stdout}");
}

#[test]
fn tree_writes_a_glb_that_loads_and_is_not_overwritten_unasked() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("conifer.glb");
    let run = || {
        heritage_lod()
            .args([
                "tree",
                "--kind",
                "conifer",
                "--seed",
                "4",
                "--triangles",
                "5000",
                "--out",
            ])
            .arg(&out)
            .output()
            .unwrap()
    };
    let first = run();
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    let mesh = heritage_lod::mesh::gltf_load::load_gltf(&out).unwrap();
    assert!(
        mesh.triangle_count().abs_diff(5000) <= 2,
        "{}",
        mesh.triangle_count()
    );
    let second = run();
    assert_eq!(second.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&second.stderr).contains("already exists"));
}

#[test]
fn inspect_reports_a_scene_and_a_model() {
    let scene = heritage_lod::scene::bundled_scene_path("temple");
    let out = heritage_lod().arg("inspect").arg(&scene).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains("triangles at full detail") && text.contains("Authored"),
        "{text}"
    );
    let model = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/models/FZK-Haus.glb");
    let out = heritage_lod()
        .arg("inspect")
        .arg(&model)
        .arg("--parts")
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("36406 triangles") && text.contains("IfcDoor#6834"),
        "{text}"
    );
}

#[test]
fn render_writes_a_path_frame_with_its_occlusion_buffers_and_portal_regions() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("hall.png");
    let scene = heritage_lod::scene::bundled_scene_path("house");
    let result = heritage_lod()
        .arg("render")
        .arg(&scene)
        .args([
            "--size",
            "320x180",
            "--path-frame",
            "25",
            "--path-frames",
            "60",
            "--debug-occlusion",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    for name in [
        "occlusion-static",
        "occlusion-horizon",
        "occlusion-combined",
        "portals",
    ] {
        let path = dir.path().join(format!("hall.{name}.png"));
        let img = image::open(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(img.width() > 0);
    }
    let bad = heritage_lod()
        .arg("render")
        .arg(&scene)
        .args(["--path-frame", "60", "--out"])
        .arg(dir.path().join("x.png"))
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--path-frame 60"));
}

#[test]
fn the_viewer_flies_a_path_and_exits_with_a_screenshot_under_xvfb() {
    let dir = tempfile::tempdir().unwrap();
    let shot = dir.path().join("shot.png");
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let result = Command::new("xvfb-run")
        .args(["-a", "-s", "-screen 0 640x360x24"])
        .arg(env!("CARGO_BIN_EXE_heritage-lod"))
        .arg("view")
        .arg(root.join("assets/scenes/house.toml"))
        .arg("--path")
        .arg(root.join("assets/scenes/paths/house.toml"))
        .args(["--exit-after", "4", "--screenshot"])
        .arg(&shot)
        .output()
        .expect("xvfb-run must be installed (apt-get install -y xvfb)");
    let stdout = String::from_utf8_lossy(&result.stdout);
    assert!(
        result.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&result.stderr)
    );
    assert!(stdout.contains("screenshot: "), "{stdout}");
    let img = image::open(&shot).unwrap().to_rgba8();
    let distinct: std::collections::HashSet<[u8; 4]> = img.pixels().map(|p| p.0).collect();
    assert!(
        distinct.len() > 100,
        "a flat screenshot: {} colours",
        distinct.len()
    );
}
