//! Imagery draped over the terrain lands where its georeference says: a top-down render of an image
//! whose colours change at known ground coordinates shows the change where the camera projects
//! those coordinates, within one imagery texel; a world file places a PNG the same way; imagery in
//! another CRS is refused naming both.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;
mod dem_support;

use std::path::Path;
use std::process::Command;

use dem_support::{
    geokeys, pixel_scale, tiepoint, write, Layout, SampleType, MODEL_TYPE, PROJECTED_CS,
};

const E0: f64 = 500_000.0;
const N0: f64 = 4_000_000.0;
/// Imagery: 64 × 64 texels of 1 m whose north-west corner lies at local (32, 32) m.
const TEXELS: u32 = 64;
const IMAGE_NW_LOCAL: f64 = 32.0;
/// Local x where red turns on, local z where green turns on.
const RED_EDGE_X: f64 = 64.0;
const GREEN_EDGE_Z: f64 = 48.0;

/// A flat 129² DEM at 100 m, 1 m cells, EPSG:26915, tiepoint (E0, N0) at the corner.
fn flat_dem(dir: &Path) -> std::path::PathBuf {
    let path = dir.join("flat.tif");
    let tags = [
        geokeys(&[(MODEL_TYPE, 1), (PROJECTED_CS, 26915)]),
        pixel_scale(1.0, 1.0),
        tiepoint(E0, N0),
    ];
    write(
        &path,
        129,
        129,
        &[100.0; 129 * 129],
        SampleType::F32,
        &Layout::default(),
        &tags,
    );
    path
}

/// The imagery's texel (i, j): red east of RED_EDGE_X, green south of GREEN_EDGE_Z.
fn texel(i: u32, j: u32) -> [u8; 3] {
    let x = IMAGE_NW_LOCAL + f64::from(i);
    let z = IMAGE_NW_LOCAL + f64::from(j);
    [
        if x >= RED_EDGE_X { 230 } else { 20 },
        if z >= GREEN_EDGE_Z { 230 } else { 20 },
        20,
    ]
}

fn rgb_pixels() -> Vec<u8> {
    (0..TEXELS * TEXELS)
        .flat_map(|k| texel(k % TEXELS, k / TEXELS))
        .collect()
}

/// The imagery as an RGB GeoTIFF in `epsg`.
fn geotiff_imagery(path: &Path, epsg: u16) {
    use tiff::encoder::{colortype, TiffEncoder};
    use tiff::tags::Tag;
    // DEM sample (0, 0)'s centre is (E0 + 0.5, N0 − 0.5): local (x, z) is (E − E0 − 0.5, N0 − 0.5 − N).
    let corner = (E0 + 0.5 + IMAGE_NW_LOCAL, N0 - 0.5 - IMAGE_NW_LOCAL);
    let mut enc = TiffEncoder::new(std::fs::File::create(path).unwrap()).unwrap();
    let mut image = enc.new_image::<colortype::RGB8>(TEXELS, TEXELS).unwrap();
    let dir = image.encoder();
    dir.write_tag(Tag::ModelPixelScaleTag, &[1.0f64, 1.0, 0.0][..])
        .unwrap();
    dir.write_tag(
        Tag::ModelTiepointTag,
        &[0.0f64, 0.0, 0.0, corner.0, corner.1, 0.0][..],
    )
    .unwrap();
    dir.write_tag(
        Tag::GeoKeyDirectoryTag,
        &[1u16, 1, 0, 2, 1024, 0, 1, 1, 3072, 0, 1, epsg][..],
    )
    .unwrap();
    image.write_data(&rgb_pixels()).unwrap();
}

const SIZE: u32 = 256;
const FOV_DEG: f64 = 60.0;
/// The camera: above local (60, 60), 100 m over the ground, looking straight down, north up.
const CAMERA: [f64; 2] = [60.0, 60.0];
const CAMERA_HEIGHT: f64 = 200.0;

fn render_top_down(dir: &Path, name: &str, world: &[&std::ffi::OsStr]) -> image::RgbaImage {
    render_top_down_tiled(dir, name, world, None).0
}

/// The render, and what the command printed on stderr; `tile` caps the imagery's tile side.
fn render_top_down_tiled(
    dir: &Path,
    name: &str,
    world: &[&std::ffi::OsStr],
    tile: Option<u32>,
) -> (image::RgbaImage, String) {
    let out = dir.join(name);
    let camera = format!("{},{CAMERA_HEIGHT},{},0,-89.99", CAMERA[0], CAMERA[1]);
    let mut command = Command::new(env!("CARGO_BIN_EXE_heritage-lod"));
    if let Some(t) = tile {
        command.env("HERITAGE_LOD_IMAGERY_TILE", t.to_string());
    }
    let result = command
        .arg("render")
        .args(world)
        .args([
            "--camera",
            &camera,
            "--size",
            &format!("{SIZE}x{SIZE}"),
            "--fov",
            &FOV_DEG.to_string(),
        ])
        .args(["--ao", "off", "--no-shadows", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&result.stderr).into_owned();
    assert!(result.status.success(), "{stderr}");
    // Kept where a failing run can be looked at.
    std::fs::copy(
        &out,
        std::env::temp_dir().join(format!("heritage-lod-imagery-{name}")),
    )
    .unwrap();
    (image::open(&out).unwrap().to_rgba8(), stderr)
}

/// Where a ground point at local (x, z) lands on screen (pixel units, continuous).
fn project(x: f64, z: f64) -> (f64, f64) {
    let f = f64::from(SIZE) / 2.0 / (FOV_DEG.to_radians() / 2.0).tan();
    let depth = CAMERA_HEIGHT - 100.0;
    let half = f64::from(SIZE) / 2.0;
    (
        half + f * (x - CAMERA[0]) / depth,
        half + f * (z - CAMERA[1]) / depth,
    )
}

/// The first index along a line of pixels where `channel` crosses halfway between its ends.
fn crossing(values: &[u8]) -> f64 {
    let (lo, hi) = (f64::from(values[0]), f64::from(*values.last().unwrap()));
    let mid = (lo + hi) / 2.0;
    let i = values.iter().position(|v| f64::from(*v) >= mid).unwrap();
    // Linear interpolation between the pixel centres i − 1 and i.
    let (a, b) = (f64::from(values[i - 1]), f64::from(values[i]));
    (i as f64 - 1.0 + (mid - a) / (b - a)) + 0.5
}

fn assert_edges_where_projected(image: &image::RgbaImage, what: &str) {
    let f_px_per_m =
        f64::from(SIZE) / 2.0 / (FOV_DEG.to_radians() / 2.0).tan() / (CAMERA_HEIGHT - 100.0);
    // Along the row through the camera (z = 60, green on), red switches on at RED_EDGE_X.
    let (_, row) = project(0.0, CAMERA[1]);
    let (u0, _) = project(RED_EDGE_X - 8.0, 0.0);
    let (u1, _) = project(RED_EDGE_X + 8.0, 0.0);
    let reds: Vec<u8> = (u0 as u32..u1 as u32)
        .map(|u| image.get_pixel(u, row as u32).0[0])
        .collect();
    let found_u = u0.floor() + crossing(&reds);
    let (want_u, _) = project(RED_EDGE_X, 0.0);
    assert!(
        (found_u - want_u).abs() <= f_px_per_m,
        "{what}: the red edge is at column {found_u:.2}, the georeference puts it at {want_u:.2} (one texel = {f_px_per_m:.2} px)"
    );
    // Along the column through x = 56 (red off), green switches on at GREEN_EDGE_Z.
    let (col, _) = project(56.0, 0.0);
    let (_, v0) = project(0.0, GREEN_EDGE_Z - 8.0);
    let (_, v1) = project(0.0, GREEN_EDGE_Z + 8.0);
    let greens: Vec<u8> = (v0 as u32..v1 as u32)
        .map(|v| image.get_pixel(col as u32, v).0[1])
        .collect();
    let found_v = v0.floor() + crossing(&greens);
    let (_, want_v) = project(0.0, GREEN_EDGE_Z);
    assert!(
        (found_v - want_v).abs() <= f_px_per_m,
        "{what}: the green edge is at row {found_v:.2}, the georeference puts it at {want_v:.2}"
    );
    // Outside the imagery the procedural ground remains: a muted green, not the imagery's colours.
    let (u, v) = project(10.0, 10.0);
    let p = image.get_pixel(u as u32, v as u32).0;
    assert!(
        p[1] > p[2] && p[0] < 200,
        "{what}: outside the imagery {p:?}"
    );
}

#[test]
fn a_geotiff_and_a_world_file_place_imagery_where_their_coordinates_say() {
    let temp = tempfile::tempdir().unwrap();
    let dir = temp.path();
    let dem = flat_dem(dir);
    let photo = dir.join("photo.tif");
    geotiff_imagery(&photo, 26915);
    let image = render_top_down(
        dir,
        "geotiff.png",
        &[
            "--heightmap".as_ref(),
            dem.as_os_str(),
            "--imagery".as_ref(),
            photo.as_os_str(),
        ],
    );
    assert_edges_where_projected(&image, "GeoTIFF imagery");

    let png = dir.join("photo.png");
    image::RgbImage::from_raw(TEXELS, TEXELS, rgb_pixels())
        .unwrap()
        .save(&png)
        .unwrap();
    // A world file gives the centre of the top-left pixel.
    let centre = (
        E0 + 0.5 + IMAGE_NW_LOCAL + 0.5,
        N0 - 0.5 - IMAGE_NW_LOCAL - 0.5,
    );
    std::fs::write(
        dir.join("photo.pgw"),
        format!("1\n0\n0\n-1\n{}\n{}\n", centre.0, centre.1),
    )
    .unwrap();
    let image = render_top_down(
        dir,
        "worldfile.png",
        &[
            "--heightmap".as_ref(),
            dem.as_os_str(),
            "--imagery".as_ref(),
            png.as_os_str(),
        ],
    );
    assert_edges_where_projected(&image, "PNG + world file");

    // The same as a JPEG with a .jgw (its edges lie on 8×8 block boundaries, so compression keeps
    // them).
    let jpg = dir.join("photo.jpg");
    image::RgbImage::from_raw(TEXELS, TEXELS, rgb_pixels())
        .unwrap()
        .save(&jpg)
        .unwrap();
    std::fs::copy(dir.join("photo.pgw"), dir.join("photo.jgw")).unwrap();
    let image = render_top_down(
        dir,
        "jpeg.png",
        &[
            "--heightmap".as_ref(),
            dem.as_os_str(),
            "--imagery".as_ref(),
            jpg.as_os_str(),
        ],
    );
    assert_edges_where_projected(&image, "JPEG + world file");
}

#[test]
fn imagery_over_the_texture_side_is_tiled_and_draws_the_same_pixels() {
    let temp = tempfile::tempdir().unwrap();
    let dir = temp.path();
    let dem = flat_dem(dir);
    let photo = dir.join("photo.tif");
    geotiff_imagery(&photo, 26915);
    let world = [
        "--heightmap".as_ref(),
        dem.as_os_str(),
        "--imagery".as_ref(),
        photo.as_os_str(),
    ];
    let (whole, _) = render_top_down_tiled(dir, "whole.png", &world, None);
    // 64² texels under a 32-texel side: tiles of 32² with 8-texel borders step 16 texels: 4 × 4.
    let (tiled, stderr) = render_top_down_tiled(dir, "tiled.png", &world, Some(32));
    assert!(
        stderr.contains("16 tiles of 32² with 8-texel borders"),
        "{stderr}"
    );
    let differing = whole
        .pixels()
        .zip(tiled.pixels())
        .filter(|(a, b)| a != b)
        .count();
    assert_eq!(differing, 0, "tile seams changed {differing} pixels");
    assert_edges_where_projected(&tiled, "tiled imagery");
}

#[test]
fn imagery_in_another_crs_is_refused_naming_both() {
    let temp = tempfile::tempdir().unwrap();
    let dir = temp.path();
    let dem = flat_dem(dir);
    let photo = dir.join("wgs84-utm.tif");
    geotiff_imagery(&photo, 32615);
    let out = dir.join("never.png");
    let result = Command::new(env!("CARGO_BIN_EXE_heritage-lod"))
        .args(["render", "--heightmap"])
        .arg(&dem)
        .arg("--imagery")
        .arg(&photo)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("wgs84-utm.tif")
            && stderr.contains("EPSG:32615")
            && stderr.contains("EPSG:26915"),
        "{stderr}"
    );
    assert!(!out.exists());
}
