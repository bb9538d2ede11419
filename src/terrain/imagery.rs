//! Imagery draped over the terrain: an orthophoto (RGB(A) GeoTIFF, or PNG/JPEG with a world file or
//! explicit bounds) aligned to the DEM by georeference and stored as the rectangle of local metres it
//! covers. The renderer samples it by ground position, so it never swims as nodes change level.
//!
//! Refused, never guessed: imagery in another CRS than the DEM (both named), rotated world files,
//! georeferenced imagery over a DEM without a georeference. Imagery over the memory budget
//! (`max_texels`) is halved until it fits, and the load says so; imagery over the adapter's
//! texture limit is split into tiles by the renderer.

use std::path::{Path, PathBuf};

use glam::DVec2;

use super::dem::geokeys::georef;
use super::dem::georef::{Crs, Georef, METRE};
use super::dem::metric::LocalFrame;
use super::dem::tiff_file::{geo_tags, read_image};
use super::dem::{io_err, HeightmapError};
use super::heightmap::Heightmap;

/// Where an image lies when its file does not say (or to override what it says).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ImageryPlacement {
    /// From the GeoTIFF's tags or the world file beside the image.
    FromFile,
    /// The world x/z (metres) of the image's outer north-west and south-east corners.
    WorldBounds {
        north_west_m: DVec2,
        south_east_m: DVec2,
    },
}

/// An image ready for the GPU: sRGB RGBA rows, north first, and the ground it covers.
#[derive(Clone, Debug)]
pub struct Imagery {
    pub width: u32,
    pub height: u32,
    pub rgba: Vec<u8>,
    /// Local metres (x east, z south of the DEM's sample (0, 0)) of the image's outer corners.
    pub min_m: DVec2,
    pub max_m: DVec2,
    pub path: PathBuf,
    /// How it was placed and any resampling, for the load summary.
    pub notes: Vec<String>,
}

fn bad(path: &Path, detail: impl Into<String>) -> HeightmapError {
    HeightmapError::Georef {
        path: path.to_path_buf(),
        detail: detail.into(),
    }
}

fn decode_err(path: &Path, format: &'static str, detail: impl std::fmt::Display) -> HeightmapError {
    HeightmapError::Decode {
        path: path.to_path_buf(),
        format,
        detail: detail.to_string(),
    }
}

/// Pixels of a GeoTIFF orthophoto (8-bit gray, RGB or RGBA) and its georeference.
fn read_tiff(path: &Path) -> Result<(image::RgbaImage, Option<Georef>), HeightmapError> {
    let file = std::fs::File::open(path).map_err(io_err(path))?;
    let mut decoder = tiff::decoder::Decoder::new(std::io::BufReader::new(file))
        .map_err(|e| decode_err(path, "TIFF", e))?
        .with_limits(tiff::decoder::Limits::unlimited());
    let (w, h) = decoder
        .dimensions()
        .map_err(|e| decode_err(path, "TIFF", e))?;
    let colour = decoder
        .colortype()
        .map_err(|e| decode_err(path, "TIFF", e))?;
    let tags = geo_tags(&mut decoder);
    let georef = georef(&tags).map_err(|d| bad(path, d))?;
    let Ok(tiff::decoder::DecodingResult::U8(data)) = read_image(&mut decoder) else {
        return Err(decode_err(
            path,
            "TIFF",
            format!("imagery must be 8-bit gray, RGB or RGBA, not {colour:?}"),
        ));
    };
    let channels = match colour {
        tiff::ColorType::Gray(8) => 1,
        tiff::ColorType::RGB(8) => 3,
        tiff::ColorType::RGBA(8) => 4,
        other => {
            return Err(decode_err(
                path,
                "TIFF",
                format!("imagery must be 8-bit gray, RGB or RGBA, not {other:?}"),
            ))
        }
    };
    let rgba: Vec<u8> = data
        .chunks_exact(channels)
        .flat_map(|p| match p.len() {
            1 => [p[0], p[0], p[0], 255],
            3 => [p[0], p[1], p[2], 255],
            _ => [p[0], p[1], p[2], p[3]],
        })
        .collect();
    let image = image::RgbaImage::from_raw(w, h, rgba)
        .ok_or_else(|| decode_err(path, "TIFF", "short image data"))?;
    Ok((image, georef))
}

/// The world file beside an image (`.pgw`, `.jgw`, `.tfw`, their `…w` forms, or `.wld`).
fn world_file(path: &Path) -> Option<PathBuf> {
    let ext = path.extension()?.to_str()?.to_ascii_lowercase();
    let short = match ext.as_str() {
        "png" => "pgw",
        "jpg" | "jpeg" => "jgw",
        "tif" | "tiff" => "tfw",
        _ => "wld",
    };
    [short.to_string(), format!("{ext}w"), "wld".into()]
        .into_iter()
        .map(|e| path.with_extension(e))
        .find(|p| p.exists())
}

/// A world file's six lines: pixel size x, rotation, rotation, pixel size y, and the centre of the
/// top-left pixel.
fn read_world_file(path: &Path) -> Result<Georef, HeightmapError> {
    let text = std::fs::read_to_string(path).map_err(io_err(path))?;
    let mut values = Vec::new();
    for (i, line) in text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
    {
        let v: f64 = line
            .trim()
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite())
            .ok_or_else(|| HeightmapError::Text {
                path: path.to_path_buf(),
                line: i + 1,
                detail: format!("`{}` is not a finite number", line.trim()),
            })?;
        values.push(v);
    }
    let [a, d, b, e, c, f] = values[..] else {
        return Err(bad(
            path,
            format!("a world file has 6 numbers, this one {}", values.len()),
        ));
    };
    if d != 0.0 || b != 0.0 {
        return Err(bad(
            path,
            format!("the image is rotated (terms {d}, {b}); reproject it north-up first"),
        ));
    }
    if a == 0.0 || e == 0.0 {
        return Err(bad(path, "a pixel size is 0"));
    }
    Ok(Georef {
        crs: Crs::Unknown,
        unit: METRE,
        vertical_unit: None,
        sample0: DVec2::new(c, f),
        step: DVec2::new(a, e),
        pixel_is_point: false,
    })
}

fn crs_name(crs: Crs) -> String {
    match crs {
        Crs::Projected { epsg: Some(e) } | Crs::Geographic { epsg: Some(e) } => format!("EPSG:{e}"),
        Crs::Projected { epsg: None } => "a projected system with no EPSG code".into(),
        Crs::Geographic { epsg: None } => "geographic coordinates with no EPSG code".into(),
        Crs::Unknown => "no coordinate system".into(),
    }
}

/// Refuses imagery whose coordinate system is not the DEM's.
fn check_same_crs(path: &Path, image: Crs, dem: Crs, dem_path: &str) -> Result<(), HeightmapError> {
    let same = match (image, dem) {
        (Crs::Unknown, _) | (_, Crs::Unknown) => true,
        (Crs::Projected { epsg: a }, Crs::Projected { epsg: b })
        | (Crs::Geographic { epsg: a }, Crs::Geographic { epsg: b }) => {
            a.is_none() || b.is_none() || a == b
        }
        _ => false,
    };
    if same {
        return Ok(());
    }
    Err(bad(
        path,
        format!(
            "imagery is in {} but the DEM {dem_path} is in {}; reproject one to the other (e.g. gdalwarp -t_srs)",
            crs_name(image),
            crs_name(dem)
        ),
    ))
}

/// Halves an image (2×2 box) until it holds at most `max_texels`.
fn fit(image: image::RgbaImage, max_texels: u64, notes: &mut Vec<String>) -> image::RgbaImage {
    let (w0, h0) = image.dimensions();
    let mut image = image;
    while u64::from(image.width()) * u64::from(image.height()) > max_texels.max(1) {
        let (w, h) = (image.width().div_ceil(2), image.height().div_ceil(2));
        image = image::imageops::resize(&image, w, h, image::imageops::FilterType::Triangle);
    }
    if image.width() != w0 {
        notes.push(format!(
            "imagery {w0}×{h0} is over the budget of {max_texels} texels ({} MiB); drawn at {}×{}",
            (max_texels * 4) >> 20,
            image.width(),
            image.height()
        ));
    }
    image
}

/// Resamples an image georeferenced in a non-planar frame (geographic over a reprojected DEM)
/// onto the local-metre rectangle its corners span, at its own resolution.
fn resample_to_local(
    image: &image::RgbaImage,
    g: &Georef,
    frame: &LocalFrame,
) -> (image::RgbaImage, DVec2, DVec2) {
    let (w, h) = image.dimensions();
    let corners = [
        (0.0, 0.0),
        (f64::from(w), 0.0),
        (0.0, f64::from(h)),
        (f64::from(w), f64::from(h)),
    ]
    .map(|(c, r)| frame.to_local(g.sample0 - g.step * 0.5 + DVec2::new(c, r) * g.step));
    let min = corners
        .iter()
        .fold(DVec2::splat(f64::INFINITY), |a, c| a.min(*c));
    let max = corners
        .iter()
        .fold(DVec2::splat(f64::NEG_INFINITY), |a, c| a.max(*c));
    let (out_w, out_h) = (w.max(1), h.max(1));
    let texel = (max - min) / DVec2::new(f64::from(out_w), f64::from(out_h));
    let out = image::RgbaImage::from_fn(out_w, out_h, |x, y| {
        let local = min + (DVec2::new(f64::from(x), f64::from(y)) + 0.5) * texel;
        let px = (frame.to_crs(local) - (g.sample0 - g.step * 0.5)) / g.step;
        if px.x < 0.0 || px.y < 0.0 || px.x >= f64::from(w) || px.y >= f64::from(h) {
            image::Rgba([0, 0, 0, 0])
        } else {
            *image.get_pixel(px.x as u32, px.y as u32)
        }
    });
    (out, min, max)
}

/// Loads imagery and places it over `dem`; images over `max_texels` are halved to fit.
pub fn load(
    path: &Path,
    placement: ImageryPlacement,
    dem: &Heightmap,
    max_texels: u64,
) -> Result<Imagery, HeightmapError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let (image, file_georef) = match ext.as_deref() {
        Some("tif") | Some("tiff") => read_tiff(path)?,
        Some("png") | Some("jpg") | Some("jpeg") => {
            let mut reader = image::ImageReader::open(path)
                .map_err(io_err(path))?
                .with_guessed_format()
                .map_err(io_err(path))?;
            reader.no_limits();
            let image = reader
                .decode()
                .map_err(|e| decode_err(path, "image", e))?
                .into_rgba8();
            (image, None)
        }
        _ => {
            return Err(bad(path, "imagery must be a GeoTIFF, PNG or JPEG"));
        }
    };
    if image.width() == 0 || image.height() == 0 {
        return Err(decode_err(path, "image", "the image is empty"));
    }
    let mut notes = Vec::new();
    let origin = DVec2::new(dem.origin_m().x, dem.origin_m().z);
    let dem_path = dem.provenance().path.display().to_string();
    let (image, min_m, max_m) = match placement {
        ImageryPlacement::WorldBounds {
            north_west_m,
            south_east_m,
        } => {
            let (min, max) = (north_west_m - origin, south_east_m - origin);
            if !(max.x > min.x && max.y > min.y) {
                return Err(bad(path, format!("bounds {north_west_m} .. {south_east_m}: the north-west corner must be west and north of the south-east one")));
            }
            notes.push(format!(
                "imagery {}: placed by the bounds given",
                path.display()
            ));
            (image, min, max)
        }
        ImageryPlacement::FromFile => {
            let world = world_file(path);
            let g = match (file_georef, &world) {
                (Some(g), _) => g,
                (None, Some(w)) => read_world_file(w)?,
                (None, None) => {
                    return Err(bad(path, "no georeference: give a GeoTIFF, a world file (.pgw/.jgw/.tfw/.wld) beside it, or explicit bounds"));
                }
            };
            let Some(frame) = dem.provenance().frame else {
                return Err(bad(path, "the DEM has no georeference to align imagery to; give the imagery's bounds in metres instead"));
            };
            let dem_crs = dem.provenance().georef.map_or(Crs::Unknown, |d| d.crs);
            check_same_crs(path, g.crs, dem_crs, &dem_path)?;
            if g.step.x < 0.0 || g.step.y > 0.0 {
                return Err(bad(path, "the image is not north-up (its rows or columns run backwards); reproject it first"));
            }
            if g.crs == Crs::Unknown {
                notes.push(format!(
                    "imagery {}: no coordinate system of its own; read in the DEM's",
                    path.display()
                ));
            }
            if frame.is_planar() {
                let nw = frame.to_local(g.sample0 - g.step * 0.5);
                let se = frame.to_local(
                    g.sample0
                        + (DVec2::new(f64::from(image.width()), f64::from(image.height())) - 0.5)
                            * g.step,
                );
                (image, nw.min(se), nw.max(se))
            } else {
                notes.push(format!(
                    "imagery {}: resampled from longitude/latitude to the DEM's local metres",
                    path.display()
                ));
                resample_to_local(&image, &g, &frame)
            }
        }
    };
    let image = fit(image, max_texels, &mut notes);
    Ok(Imagery {
        width: image.width(),
        height: image.height(),
        rgba: image.into_raw(),
        min_m,
        max_m,
        path: path.to_path_buf(),
        notes,
    })
}
