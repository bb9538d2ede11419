//! The command line: `render` writes a PNG, refuses to overwrite, and bad input exits 2 with one clear line.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;

mod common;
mod dem_support;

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

/// CRC-32 (ISO-HDLC, as PNG chunks use), bit by bit.
fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = 0xffff_ffffu32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 == 1 {
                (crc >> 1) ^ 0xedb8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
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
    // A PNG cut in half.
    let good = dir.path().join("good.png");
    image::GrayImage::new(64, 64).save(&good).unwrap();
    let bytes = std::fs::read(&good).unwrap();
    let truncated = dir.path().join("truncated.png");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    // A PNG whose header claims 100,000² samples (its data is a 64² image's): refused from the
    // header, before any allocation.
    let huge = dir.path().join("huge.png");
    let mut header = bytes.clone();
    header[16..20].copy_from_slice(&100_000u32.to_be_bytes());
    header[20..24].copy_from_slice(&100_000u32.to_be_bytes());
    let crc = crc32(&header[12..29]);
    header[29..33].copy_from_slice(&crc.to_be_bytes());
    std::fs::write(&huge, &header).unwrap();
    // A colour TIFF (only grey 8/16/32-bit samples are heights).
    let rgb_tiff = dir.path().join("rgb.tif");
    {
        use tiff::encoder::{colortype, TiffEncoder};
        let mut enc = TiffEncoder::new(std::fs::File::create(&rgb_tiff).unwrap()).unwrap();
        enc.write_image::<colortype::RGB8>(2, 2, &[0; 12]).unwrap();
    }
    // A rotated GeoTIFF and one with a unit no one knows: refused, never guessed.
    let rotated = dir.path().join("rotated.tif");
    let matrix = vec![
        2.0, 0.3, 0.0, 10.0, 0.3, -2.0, 0.0, 20.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0,
    ];
    let keys = dem_support::geokeys(&[
        (dem_support::MODEL_TYPE, 1),
        (dem_support::PROJECTED_CS, 26915),
    ]);
    let layout = dem_support::Layout::default();
    let f32s = dem_support::SampleType::F32;
    dem_support::write(
        &rotated,
        2,
        2,
        &[0.0; 4],
        f32s,
        &layout,
        &[keys.clone(), (34264, dem_support::Value::Doubles(matrix))],
    );
    let feet_unknown = dem_support::geokeys(&[
        (dem_support::MODEL_TYPE, 1),
        (dem_support::PROJECTED_CS, 2227),
    ]);
    let no_unit = dir.path().join("no-unit.tif");
    let georef = [
        feet_unknown,
        dem_support::pixel_scale(10.0, 10.0),
        dem_support::tiepoint(0.0, 0.0),
    ];
    dem_support::write(&no_unit, 2, 2, &[0.0; 4], f32s, &layout, &georef);
    let raw = dir.path().join("heights.raw");
    std::fs::write(&raw, [0u8; 4 * 10]).unwrap();
    let raw_args = |size: &str| -> Vec<std::ffi::OsString> {
        vec![
            "--heightmap".into(),
            raw.clone().into(),
            "--raw-format".into(),
            "f32".into(),
            "--raw-size".into(),
            size.into(),
        ]
    };
    let cases: Vec<(Vec<std::ffi::OsString>, &str)> = vec![
        (
            vec!["--heightmap".into(), truncated.clone().into()],
            "truncated.png",
        ),
        (
            vec!["--heightmap".into(), huge.clone().into()],
            "over the budget",
        ),
        (
            vec!["--heightmap".into(), rgb_tiff.clone().into()],
            "rgb.tif",
        ),
        (
            vec!["--heightmap".into(), rotated.clone().into()],
            "rotated.tif: georeference: the grid is rotated or sheared",
        ),
        (
            vec!["--heightmap".into(), no_unit.clone().into()],
            "EPSG:2227 names no linear unit",
        ),
        (raw_args("4x4"), "heights.raw"),
        (
            raw_args("0x0"),
            "--raw-size <RAW_SIZE>': 0 must be 1 to 1,048,576 samples",
        ),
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
        (vec!["--fade-band".into(), "1.5".into()], "--fade-band 1.5"),
        (
            vec!["--render-scale".into(), "0".into()],
            "--render-scale 0",
        ),
        (
            vec!["--render-scale".into(), "1.5".into()],
            "--render-scale 1.5",
        ),
        (
            vec!["--size".into(), "100000x100000".into()],
            "MiB of render targets and read-back",
        ),
        (
            vec![
                "--heightmap".into(),
                truncated.clone().into(),
                "--vertical-scale".into(),
                "nan".into(),
            ],
            "nan must be above 0",
        ),
        (
            vec!["terrain".into(), "--path-frame".into(), "60".into()],
            "--path-frame 60 must be below --path-frames 60",
        ),
        (
            vec!["--patch-cells".into(), "12".into()],
            "\"12\" is not `auto` or a power of two from 4 to 256",
        ),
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
fn tile_writes_a_set_that_resumes_and_is_not_overwritten_unasked() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("set");
    let dem = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/terrain/jacksboro_fault_dem_403x344.png"
    );
    let run = |extra: &[&str]| {
        heritage_lod()
            .args(["tile", dem, "--upsample", "2049", "--out"])
            .arg(&out)
            .args(extra)
            .output()
            .unwrap()
    };
    // 2049² with 32-cell patches: bands of 256 rows, eight of them.
    let first = run(&["--max-bands", "2"]);
    let stdout = String::from_utf8_lossy(&first.stdout);
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    assert!(
        stdout.contains("2 of 8 bands") && stdout.contains("run the same command again"),
        "{stdout}"
    );
    assert!(!out.join("tileset.json").exists());
    let second = run(&[]);
    let stdout = String::from_utf8_lossy(&second.stdout);
    assert!(
        second.status.success(),
        "{}",
        String::from_utf8_lossy(&second.stderr)
    );
    assert!(stdout.contains("kept from the unfinished run"), "{stdout}");
    assert!(stdout.contains("level 3: stride 1"), "{stdout}");
    assert!(out.join("tileset.json").exists() && out.join("nodes.bin").exists());
    let inspect = heritage_lod().arg("inspect").arg(&out).output().unwrap();
    let report = String::from_utf8_lossy(&inspect.stdout);
    assert!(
        inspect.status.success(),
        "{}",
        String::from_utf8_lossy(&inspect.stderr)
    );
    assert!(
        report.contains("2049² grid") && report.contains("level 3: stride 1"),
        "{report}"
    );
    std::fs::remove_file(out.join("3/0/0.tif")).unwrap();
    let inspect = heritage_lod().arg("inspect").arg(&out).output().unwrap();
    assert_eq!(inspect.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&inspect.stderr);
    assert!(
        stderr.contains("1 tiles holding data have no file"),
        "{stderr}"
    );
    let third = run(&[]);
    assert_eq!(third.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&third.stderr);
    assert!(
        stderr.contains("already holds a finished tile set"),
        "{stderr}"
    );
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
}

#[test]
fn a_tile_set_renders_the_same_pixels_as_the_dem_it_was_cut_from() {
    let dir = tempfile::tempdir().unwrap();
    let set = dir.path().join("set");
    let dem = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/terrain/jacksboro_fault_dem_403x344.png"
    );
    let tiled = heritage_lod()
        .args(["tile", dem, "--tile-cells", "128", "--out"])
        .arg(&set)
        .output()
        .unwrap();
    assert!(
        tiled.status.success(),
        "{}",
        String::from_utf8_lossy(&tiled.stderr)
    );
    // A set is drawn in the patches it was written with (32 cells by default); the DEM held in
    // memory gets the adapter's (8 on a CPU rasteriser) unless asked for the same.
    let dem = std::ffi::OsStr::new(dem);
    let (from_dem, _) =
        common::render_heightmap_with(dir.path(), dem, "dem.png", &["--patch-cells", "32"]);
    let (from_set, said) = common::render_heightmap(dir.path(), set.as_os_str(), "set.png");
    assert!(
        said.contains("tile set level 2 of 0–2 (stride 1)") && said.contains("streaming: +0.00 px"),
        "{said}"
    );
    assert!(
        said.contains("terrain patches: 32 cells (the tile set's"),
        "{said}"
    );
    assert!(from_dem == from_set, "the same pixels, streamed");
    // Asked for other patches, the set says it keeps its own, and draws the same.
    let (other, said) = common::render_heightmap_with(
        dir.path(),
        set.as_os_str(),
        "set-8.png",
        &["--patch-cells", "8"],
    );
    assert!(
        said.contains("--patch-cells 8 applies to terrains held in memory only"),
        "{said}"
    );
    assert!(other == from_set);
    let (_, said) = common::render_heightmap(dir.path(), dem, "dem-auto.png");
    let auto = ["8 cells (a CPU rasteriser", "32 cells (the adapter's"];
    assert!(auto.iter().any(|a| said.contains(a)), "{said}");

    // The budgets are the user's: the tile atlas line names the slots a 1 MiB GPU budget allows
    // (a 129² slot is 130 KiB: 7), and a zero budget is a clear refusal.
    let budgeted = heritage_lod()
        .args([
            "render",
            "--size",
            "160x90",
            "--gpu-tile-budget-mib",
            "1",
            "--tile-loaders",
            "1",
            "--heightmap",
        ])
        .arg(&set)
        .arg("--out")
        .arg(dir.path().join("budgeted.png"))
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&budgeted.stdout).into_owned()
        + &String::from_utf8_lossy(&budgeted.stderr);
    assert!(budgeted.status.success(), "{said}");
    assert!(said.contains("of 7 slots"), "{said}");
    let refused = heritage_lod()
        .args(["render", "--tile-budget-mib", "0", "--heightmap"])
        .arg(&set)
        .arg("--out")
        .arg(dir.path().join("refused.png"))
        .output()
        .unwrap();
    assert_eq!(refused.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(stderr.contains("--tile-budget-mib"), "{stderr}");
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

/// Runs `view` under Xvfb with `args` and returns its stdout (asserting it exited 0).
fn view_under_xvfb(screen: &str, args: &[&std::ffi::OsStr]) -> String {
    let result = Command::new("xvfb-run")
        .args(["-a", "-s", &format!("-screen 0 {screen}x24")])
        .arg(env!("CARGO_BIN_EXE_heritage-lod"))
        .arg("view")
        .args(args)
        .output()
        .expect("xvfb-run must be installed (apt-get install -y xvfb)");
    let stdout = String::from_utf8_lossy(&result.stdout).into_owned();
    assert!(
        result.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&result.stderr)
    );
    stdout
}

/// Share of the pixels in the overlay's corner that are the panel's dark, neutral grey.
fn panel_share(img: &image::RgbaImage) -> f64 {
    let (mut dark, mut all) = (0u32, 0u32);
    for y in 40..160 {
        for x in 12..300 {
            let [r, g, b, _] = img.get_pixel(x, y).0;
            let grey = r.abs_diff(g) < 6 && g.abs_diff(b) < 6 && r < 50;
            dark += u32::from(grey);
            all += 1;
        }
    }
    f64::from(dark) / f64::from(all)
}

#[test]
fn the_viewer_flies_a_path_and_exits_with_a_screenshot_with_and_without_the_overlay() {
    let dir = tempfile::tempdir().unwrap();
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let scene = root.join("assets/scenes/house.toml");
    let path = root.join("assets/scenes/paths/house.toml");
    let mut shares = Vec::new();
    for (name, overlay) in [("with.png", true), ("without.png", false)] {
        let shot = dir.path().join(name);
        let mut args: Vec<&std::ffi::OsStr> = vec![
            scene.as_os_str(),
            "--path".as_ref(),
            path.as_os_str(),
            "--exit-after".as_ref(),
            // Time for a few frames even on a loaded machine (3 s gave a grey one).
            "6".as_ref(),
            "--screenshot".as_ref(),
            shot.as_os_str(),
        ];
        if !overlay {
            args.push("--no-overlay".as_ref());
        }
        let stdout = view_under_xvfb("640x360", &args);
        assert!(stdout.contains("screenshot: "), "{stdout}");
        assert!(stdout.contains("frame time: mean "), "{stdout}");
        let img = image::open(&shot).unwrap().to_rgba8();
        let distinct: std::collections::HashSet<[u8; 4]> = img.pixels().map(|p| p.0).collect();
        assert!(
            distinct.len() > 100,
            "a flat screenshot: {} colours",
            distinct.len()
        );
        shares.push(panel_share(&img));
    }
    assert!(
        shares[0] > 0.5 && shares[1] < 0.1,
        "panel-grey share of the corner with / without the overlay: {shares:?}"
    );
}

#[test]
fn the_viewer_survives_resizes_to_one_pixel_a_lost_device_and_a_minimise_under_xvfb() {
    let dir = tempfile::tempdir().unwrap();
    let shot = dir.path().join("after-resizes.png");
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let scene = root.join("assets/scenes/house.toml");
    let stdout = view_under_xvfb(
        "1280x720",
        &[
            scene.as_os_str(),
            "--exit-after".as_ref(),
            "6".as_ref(),
            "--exercise-window".as_ref(),
            "--screenshot".as_ref(),
            shot.as_os_str(),
        ],
    );
    // Every scripted size arrived as a resize the viewer handled.
    for size in ["640x360", "333x187", "1x1", "0x0", "800x450"] {
        assert!(
            stdout.contains(&format!("window size: {size} ")),
            "{size}: {stdout}"
        );
    }
    // Frames were drawn again after the restore, at the restored size.
    let restored_after: u64 = stdout
        .lines()
        .find_map(|l| l.strip_prefix("window size: 800x450 (after "))
        .and_then(|rest| rest.split(' ').next())
        .and_then(|n| n.parse().ok())
        .expect("restore line");
    let drawn: u64 = stdout
        .lines()
        .find_map(|l| l.strip_prefix("frames drawn: "))
        .and_then(|n| n.trim().parse().ok())
        .expect("frames line");
    assert!(drawn > restored_after, "{stdout}");
    // The device was destroyed between the 333x187 and 1x1 resizes: the viewer noticed, opened a new
    // one and drew on it (the restore's frames and the screenshot come from the new device).
    let lost = stdout
        .find("the GPU device was lost (Destroyed)")
        .unwrap_or_else(|| panic!("no device loss reported: {stdout}"));
    assert!(
        stdout[..lost].contains("window script: LoseDevice"),
        "{stdout}"
    );
    assert!(stdout.contains("GPU reopened: 1"), "{stdout}");
    let img = image::open(&shot).unwrap().to_rgba8();
    assert_eq!(img.dimensions(), (800, 450));
    // Not a blank image: the house scene has sky, meadow and walls.
    let distinct: std::collections::HashSet<[u8; 4]> = img.pixels().map(|p| p.0).collect();
    assert!(distinct.len() > 100, "{} colours", distinct.len());
}

#[test]
fn render_with_overlay_and_debug_occlusion_shows_the_buffers_in_the_panel() {
    let dir = tempfile::tempdir().unwrap();
    let render = |name: &str, debug: bool| {
        let mut args = vec!["--overlay", "--size", "1280x720"];
        if debug {
            args.push("--debug-occlusion");
        }
        common::render_png(dir.path(), name, &args)
    };
    let plain = render("plain.png", false);
    let debug = render("debug.png", true);
    // The buffers window is anchored top right; the top of the stats panel's text (labels and counts,
    // above the CPU times that vary run to run; below the title bar, which egui shades by focus) is
    // the same in both.
    let region_differs = |x0: u32, x1: u32, y1: u32| {
        (45..y1)
            .flat_map(|y| (x0..x1).map(move |x| (x, y)))
            .filter(|&(x, y)| plain.get_pixel(x, y) != debug.get_pixel(x, y))
            .count()
    };
    assert!(region_differs(900, 1270, 300) > 20_000);
    assert_eq!(region_differs(10, 300, 200), 0);
    assert!(dir.path().join("debug.occlusion-static.png").exists());
}

#[test]
fn bench_flies_a_users_own_path() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("my-flight.toml");
    std::fs::write(
        &path,
        "[[key]]\nt_s = 0.0\nground_m = [9000.0, 24000.0]\nabove_ground_m = 120.0\nyaw_deg = 45.0\npitch_deg = -6.0\n\n\
         [[key]]\nt_s = 4.0\nground_m = [9500.0, 23500.0]\nabove_ground_m = 90.0\nyaw_deg = 50.0\npitch_deg = -8.0\n",
    )
    .unwrap();
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let stdout = common::stdout_of_success(
        heritage_lod()
            .arg("bench")
            .arg(root.join("assets/scenes/terrain.toml"))
            .arg("--path")
            .arg(&path)
            .args(["--frames", "2", "--warmup", "0", "--size", "160x90"])
            .args(["--techniques", "lod", "--out"])
            .arg(dir.path().join("results")),
    );
    assert!(
        stdout.contains("my-flight.toml (2 keys, 4.0 s)"),
        "{stdout}"
    );
}

#[test]
fn bench_target_fps_reports_the_tau_and_scale_a_budget_needs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("runs");
    let run = |fps: &str, bounds: &[&str]| {
        let stdout = common::stdout_of_success(
            heritage_lod()
                .args(["bench", "--quick", "--target-fps", fps, "--out"])
                .arg(&out)
                .args(bounds),
        );
        let folder = common::results_folder(&stdout);
        let table = std::fs::read_to_string(folder.join("budget.md")).unwrap();
        assert!(stdout.contains(&table), "{stdout}");
        let row = table
            .lines()
            .find(|l| l.starts_with("| movers | 640x360 |"))
            .unwrap_or_else(|| panic!("no movers row:\n{table}"))
            .to_string();
        row.split('|')
            .map(|c| c.trim().to_string())
            .collect::<Vec<_>>()
    };
    // No adapter draws this scene at 10,000 fps: the budget coarsens to its bounds, says it did
    // not hold, and the error it accepted is over the 1 px it started at.
    let fast = run("10000", &[]);
    assert_eq!(fast[4], "≤ 16, ≥ 0.500", "{fast:?}");
    assert_eq!(fast[6], "no", "{fast:?}");
    assert!(fast[7].starts_with("16 "), "{fast:?}");
    assert!(fast[8].starts_with("0.500 "), "{fast:?}");
    let error: f64 = fast[9].parse().unwrap();
    assert!(error > 1.0, "{fast:?}");
    // The user's bounds are where it stops.
    let bounded = run(
        "10000",
        &["--budget-max-tau", "4", "--budget-min-scale", "0.75"],
    );
    assert_eq!(bounded[4], "≤ 4, ≥ 0.750", "{bounded:?}");
    assert!(
        bounded[7].starts_with("4 ") && bounded[8].starts_with("0.750 "),
        "{bounded:?}"
    );
    // A budget of one frame in 1000 s holds at full detail.
    let slow = run("0.001", &[]);
    assert_eq!(slow[6], "yes", "{slow:?}");
    assert!(
        slow[7].starts_with("1 ") && slow[8].starts_with("1.000 "),
        "{slow:?}"
    );
}

#[test]
fn a_bad_frame_budget_is_refused_before_a_window_opens() {
    for (value, expected) in [("-1", "--target-fps -1"), ("NaN", "--target-fps NaN")] {
        let result = heritage_lod()
            .args(["view", &format!("--target-fps={value}")])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert_eq!(result.status.code(), Some(2), "{value}: {stderr}");
        assert!(stderr.contains(expected), "{value}: {stderr}");
    }
    for (args, expected) in [
        (
            &["bench", "--quick", "--target-fps", "0"][..],
            "--target-fps 0",
        ),
        (
            &[
                "bench",
                "--quick",
                "--target-fps",
                "5",
                "--budget-max-tau",
                "0.5",
            ],
            "--budget-max-tau 0.5 must be",
        ),
        (
            &["view", "--budget-min-scale", "0"],
            "--budget-min-scale 0 must be",
        ),
        (
            &["view", "--budget-min-scale", "-1"],
            "--budget-min-scale -1 must be",
        ),
        (
            &["view", "--budget-min-scale", "1.5"],
            "--budget-min-scale 1.5 must be",
        ),
        (
            &["view", "--target-fps", "0", "--budget-max-tau", "32"],
            "--budget-max-tau bounds a frame budget",
        ),
        (
            &["bench", "--quick", "--budget-min-scale", "0.25"],
            "--budget-min-scale bounds a frame budget",
        ),
    ] {
        let result = heritage_lod().args(args).output().unwrap();
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert_eq!(result.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(expected), "{args:?}: {stderr}");
        // Refused before any scene is loaded (its report goes to stderr, bench's adapter lines
        // to stdout).
        assert!(!stderr.contains("terrain:"), "{args:?}: {stderr}");
        assert!(result.stdout.is_empty(), "{args:?}: {stderr}");
    }
}

#[test]
fn bench_quick_writes_a_results_folder_that_round_trips_and_never_overwrites() {
    use heritage_lod::bench::results;
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("runs");
    let run = || {
        common::results_folder(&common::stdout_of_success(
            // No time cap: the frames counted below must not depend on this machine's speed.
            heritage_lod()
                .args(["bench", "--quick", "--max-seconds", "600", "--out"])
                .arg(&out),
        ))
    };
    let first = run();
    let parsed = results::read(&first.join("results.json")).unwrap();
    assert_eq!(parsed.schema, results::SCHEMA);
    assert_eq!(parsed.settings.sizes, [[640, 360]]);
    let scene = &parsed.scenes[0];
    assert_eq!(scene.name, "movers");
    assert_eq!(scene.hash.len(), 16);
    let configs: Vec<&str> = scene.runs.iter().map(|r| r.config.as_str()).collect();
    assert_eq!(configs, ["none", "lod", "occlusion", "lod+occlusion"]);
    for r in &scene.runs {
        assert_eq!(r.frames, 4);
        assert_eq!(r.size, [640, 360]);
        assert!(r.frame_ms.mean > 0.0 && r.frame_ms.p50 <= r.frame_ms.p99);
        assert!(r.pass_ms.contains_key("static"), "{:?}", r.pass_ms);
        assert!(
            r.visibility_ms.contains_key("selection"),
            "{:?}",
            r.visibility_ms
        );
    }
    // The whole pipeline culls: lod+occlusion draws fewer triangles than none, and occlusion
    // culled something on this path.
    assert!(scene.runs[3].triangles_mean < scene.runs[0].triangles_mean);
    assert!(scene.runs[2].culled.occlusion + scene.runs[2].culled.frustum > 0.0);
    if let Some(peak) = scene.peak_memory_mib {
        assert!(peak >= scene.memory_mib.unwrap_or(0.0), "{peak}");
    }
    for plot in [
        "fps-640x360.png",
        "triangles-640x360.png",
        "pass-times-640x360.png",
    ] {
        let image = image::open(first.join(plot)).unwrap_or_else(|e| panic!("{plot}: {e}"));
        assert_eq!((image.width(), image.height()), (1200, 700), "{plot}");
    }
    let report = std::fs::read_to_string(first.join("report.md")).unwrap();
    for c in &configs {
        assert!(
            report.contains(&format!("| {c} |")),
            "{c} missing from report.md"
        );
    }
    let csv = std::fs::read_to_string(first.join("results.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + configs.len());
    let second = run();
    assert_ne!(first, second, "a second run must get its own folder");
    assert!(first.join("results.json").exists());
    // The two runs compared: a ratio per metric for each configuration.
    let compared = heritage_lod()
        .args(["bench", "--compare"])
        .arg(&first)
        .arg(second.join("results.json"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&compared.stdout);
    assert!(compared.status.success(), "{text}");
    for c in &configs {
        assert!(
            text.contains(&format!("movers {c} 640x360: fps ")),
            "{c}: {text}"
        );
    }
}

#[test]
fn sweep_reports_error_against_time_and_that_culling_changes_no_pixel() {
    use heritage_lod::bench::sweep::SweepFile;
    let dir = tempfile::tempdir().unwrap();
    let folder = common::results_folder(&common::stdout_of_success(
        heritage_lod()
            .args(["sweep", "--scenes", "movers", "--frames", "1"])
            .args(["--size", "320x180", "--taus", "1,8", "--out"])
            .arg(dir.path()),
    ));
    let file: SweepFile =
        serde_json::from_str(&std::fs::read_to_string(folder.join("sweep.json")).unwrap()).unwrap();
    let scene = &file.scenes[0];
    let taus: Vec<f32> = scene.settings.iter().map(|s| s.tau_px).collect();
    assert_eq!(
        taus,
        [1.0, 8.0],
        "movers have no trees, so no impostor settings"
    );
    for s in &scene.settings {
        assert_eq!(s.culling_differing_pixels, Some(0), "τ {}", s.tau_px);
        assert!(
            s.max_error_px <= s.tau_px + 1e-4,
            "τ {}: {}",
            s.tau_px,
            s.max_error_px
        );
        assert!(
            s.psnr_db > 20.0 && s.flip_mean >= 0.0 && s.flip_mean < 0.2,
            "{s:?}"
        );
        assert!(s.triangles_mean < scene.reference_triangles_mean);
    }
    // A coarser budget draws fewer triangles and is not more faithful.
    assert!(scene.settings[1].triangles_mean < scene.settings[0].triangles_mean);
    assert!(scene.settings[1].flip_mean >= scene.settings[0].flip_mean);
    // The reference is timed before and after the settings, and the speed-ups divide the mean.
    let [before, after] = scene.reference_times_ms[..] else {
        panic!("{:?}", scene.reference_times_ms)
    };
    assert!(before > 0.0 && after > 0.0);
    assert!((scene.reference_frame_ms - (before + after) / 2.0).abs() < 1e-9);
    // The noise floor: the reference turned by ¼ and 1 px changes the picture, the larger turn more.
    let turns: Vec<f32> = scene.reference_turned.iter().map(|t| t.turn_px).collect();
    assert_eq!(turns, [0.25, 1.0]);
    let floor = &scene.reference_turned;
    assert!(floor[0].flip_mean > 0.0, "{floor:?}");
    assert!(floor[1].flip_mean > floor[0].flip_mean, "{floor:?}");
    let md = std::fs::read_to_string(folder.join("sweep.md")).unwrap();
    assert!(md.contains("changed no pixel"), "{md}");
    assert!(
        md.contains("noise floor, full detail against itself"),
        "{md}"
    );
    assert!(image::open(folder.join("pareto-movers.png")).is_ok());
}

#[test]
fn a_bundled_scene_can_be_named_and_a_missing_one_is_said_once() {
    let named = heritage_lod().args(["inspect", "temple"]).output().unwrap();
    assert!(
        named.status.success(),
        "{}",
        String::from_utf8_lossy(&named.stderr)
    );
    assert!(String::from_utf8_lossy(&named.stdout).contains("temple: monastery"));
    let missing = heritage_lod()
        .args(["inspect", "no_such_scene"])
        .output()
        .unwrap();
    assert_eq!(missing.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&missing.stderr);
    assert_eq!(stderr.matches("os error").count(), 1, "{stderr}");
    assert!(
        stderr.contains("no_such_scene: cannot read") && stderr.contains("temple"),
        "{stderr}"
    );
}

#[test]
fn a_mistyped_command_or_scene_name_is_answered_with_the_nearest_one() {
    let command = heritage_lod().args(["vew", "house"]).output().unwrap();
    assert_eq!(command.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&command.stderr);
    assert!(
        stderr.contains("`vew` is not a command") && stderr.contains("did you mean `view`?"),
        "{stderr}"
    );
    let scene = heritage_lod().args(["inspect", "tempel"]).output().unwrap();
    assert_eq!(scene.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&scene.stderr);
    assert!(stderr.contains("did you mean `temple`?"), "{stderr}");
    let bench = heritage_lod()
        .args(["bench", "--scenes", "foerst"])
        .output()
        .unwrap();
    assert_eq!(bench.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&bench.stderr);
    assert!(stderr.contains("did you mean `forest`?"), "{stderr}");
}

/// The number before `what` in `text` ("4.8 fps" → 4.8).
fn number_before(text: &str, what: &str) -> f64 {
    let end = text
        .find(what)
        .unwrap_or_else(|| panic!("{what:?} not in {text}"));
    let start = text[..end].trim_end().rfind(' ').map_or(0, |i| i + 1);
    text[start..end].trim().parse().unwrap()
}

#[test]
fn the_overlays_frame_rate_is_the_wall_time_between_presented_frames() {
    // Every frame made 400 ms slower on the CPU: the panel must say at most 2.5 fps and a last
    // frame of at least 400 ms, with that time counted as CPU work (not waiting for the GPU).
    let dir = tempfile::tempdir().unwrap();
    let args: Vec<&std::ffi::OsStr> = vec![
        "terrain".as_ref(),
        "--exit-after".as_ref(),
        // Long enough for several 400 ms frames on a loaded machine.
        "8".as_ref(),
        "--frame-delay-ms".as_ref(),
        "400".as_ref(),
        "--target-fps".as_ref(),
        "0".as_ref(),
        "--captures".as_ref(),
        dir.path().as_os_str(),
    ];
    let stdout = view_under_xvfb("640x360", &args);
    let line = stdout
        .lines()
        .find(|l| l.starts_with("frame rate at exit: "))
        .unwrap_or_else(|| panic!("{stdout}"));
    let fps = number_before(line, "fps (");
    let last_ms = number_before(line, "ms: CPU");
    let cpu_ms = number_before(line, "ms, waiting");
    assert!(fps > 0.5 && fps <= 2.5, "{line}");
    assert!(last_ms >= 400.0 && cpu_ms >= 400.0, "{line}");
    let after = &line[line.find("fps (").unwrap() + 5..];
    let frames: f64 = after[..after.find(' ').unwrap()].parse().unwrap();
    assert!(
        (1.0..=3.0).contains(&frames),
        "a 1 s window holds 1–2 such frames: {line}"
    );
    // Nothing was saved, so the captures folder was not even made.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

/// Inside the house the frame is several stops darker than a sunlit slope: the viewer's eye opens
/// adapted to it (the first metered frame is taken at once) and says so at exit; with
/// `--fixed-exposure` it stays at ×1, as `render` draws.
#[test]
fn the_viewers_eye_adapts_to_a_room_and_a_fixed_exposure_stays_at_one() {
    let dir = tempfile::tempdir().unwrap();
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let scene = root.join("assets/scenes/house.toml");
    let path = dir.path().join("inside.toml");
    let key = |t: f64| {
        format!(
            "[[key]]\nt_s = {t}\nground_m = [13304.0, 20296.0]\nabove_ground_m = 1.7\nyaw_deg = 90.0\npitch_deg = 0.0\n"
        )
    };
    std::fs::write(&path, key(0.0) + &key(600.0)).unwrap();
    let exposure_at_exit = |extra: &[&str]| {
        let mut args: Vec<&std::ffi::OsStr> = vec![
            scene.as_os_str(),
            "--path".as_ref(),
            path.as_os_str(),
            "--exit-after".as_ref(),
            "4".as_ref(),
        ];
        args.extend(extra.iter().map(|a| std::ffi::OsStr::new(*a)));
        let stdout = view_under_xvfb("640x360", &args);
        let line = stdout
            .lines()
            .find(|l| l.starts_with("eye at exit: "))
            .unwrap_or_else(|| panic!("no eye line in {stdout}"))
            .to_string();
        line
    };
    let adapted = exposure_at_exit(&[]);
    let factor: f64 = adapted
        .split('×')
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no exposure in {adapted:?}"));
    assert!(factor >= 2.0, "a room lit through its windows: {adapted}");
    let fixed = exposure_at_exit(&["--fixed-exposure"]);
    assert!(fixed.contains("exposure ×1 fixed"), "{fixed}");
}

/// Shader variants the driver's disk cache holds after `bench temple` measures `frames` path frames
/// (each after its untimed lead-in frames) with a cache of its own, and the adapter line.
fn shader_variants_after_flight(frames: &str) -> (usize, String) {
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("shader-cache");
    let stdout = common::stdout_of_success(
        heritage_lod()
            // One file per variant, whatever the machine's Mesa defaults to.
            .env("MESA_SHADER_CACHE_DIR", &cache)
            .env("MESA_SHADER_CACHE_DISABLE", "false")
            .env("MESA_DISK_CACHE_MULTI_FILE", "1")
            .env_remove("MESA_GLSL_CACHE_DISABLE")
            .env_remove("MESA_DISK_CACHE_SINGLE_FILE")
            .env_remove("MESA_DISK_CACHE_DATABASE")
            .args(["bench", "temple", "--sizes", "160x90", "--warmup", "1"])
            .args(["--frames", frames, "--min-frames", frames])
            .args(["--techniques", "lod+occlusion", "--out"])
            .arg(dir.path().join("results")),
    );
    let mut files = 0;
    let mut pending = vec![cache];
    while let Some(d) = pending.pop() {
        for entry in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let path = entry.path();
            if path.is_dir() {
                pending.push(path);
            } else if path.file_name().is_some_and(|n| n != "index") {
                files += 1;
            }
        }
    }
    let adapter = stdout
        .lines()
        .find(|l| l.starts_with("adapter:"))
        .unwrap_or_default()
        .to_string();
    (files, adapter)
}

/// lavapipe (Mesa 22.3) compiles a shader again whenever a branch that tests a uniform alone can be
/// folded to much less code (shaders/uniform_branch.wgsl): the terrain's shading and the trees'
/// fragment shader were compiled anew every frame of a flight (28 → 49 variants between 2 and 6
/// measured frames here, a third of the viewer's CPU time). The 6-frame flight visits 4 poses the
/// 2-frame one does not and may meet a state or level first used there (one variant, measured; the
/// bound allows one more), never one per frame. What it counts is new variants: a recompile whose
/// values repeat would hit the cache and add none (the unit test `no_branch_tests_a_uniform_alone`
/// is the check that does not depend on values).
#[test]
fn a_flight_compiles_no_new_shader_variants_frame_after_frame() {
    let (short, adapter) = shader_variants_after_flight("2");
    let (long, _) = shader_variants_after_flight("6");
    println!("{adapter}: {short} shader variants after 2 frames, {long} after 6");
    if adapter.contains("llvmpipe") {
        assert!(
            short > 0,
            "no shader cache was written on llvmpipe: the test sees nothing"
        );
    }
    assert!(
        long <= short + 2,
        "{adapter}: {short} shader variants after 2 measured frames, {long} after 6: shaders are \
         compiled again frame after frame"
    );
}
