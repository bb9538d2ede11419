//! Parsers and checks of values given as text, and clap's view of the settings enums (implemented
//! here so that the settings stay free of clap).

use anyhow::{bail, Context, Result};
use clap::builder::PossibleValue;
use clap::ValueEnum;
use glam::{DVec2, DVec3};

use crate::mesh::tree_gen::TreeKind;
use crate::settings::{AoQuality, UpscaleFilter};
use crate::terrain::heightmap::{RawFormat, RgbEncoding};
use crate::view_settings::CameraPose;
use crate::visibility::Techniques;

impl ValueEnum for AoQuality {
    fn value_variants<'a>() -> &'a [Self] {
        &AoQuality::ALL
    }
    fn to_possible_value(&self) -> Option<PossibleValue> {
        Some(PossibleValue::new(self.name()))
    }
}

impl ValueEnum for UpscaleFilter {
    fn value_variants<'a>() -> &'a [Self] {
        &UpscaleFilter::ALL
    }
    fn to_possible_value(&self) -> Option<PossibleValue> {
        Some(PossibleValue::new(self.name()))
    }
}

impl ValueEnum for TreeKind {
    fn value_variants<'a>() -> &'a [Self] {
        &[TreeKind::Broadleaf, TreeKind::Conifer]
    }
    fn to_possible_value(&self) -> Option<PossibleValue> {
        Some(PossibleValue::new(match self {
            TreeKind::Broadleaf => "broadleaf",
            TreeKind::Conifer => "conifer",
        }))
    }
}

impl ValueEnum for RawFormat {
    fn value_variants<'a>() -> &'a [Self] {
        &[RawFormat::F32, RawFormat::U16]
    }
    fn to_possible_value(&self) -> Option<PossibleValue> {
        Some(PossibleValue::new(match self {
            RawFormat::F32 => "f32",
            RawFormat::U16 => "u16",
        }))
    }
}

impl ValueEnum for RgbEncoding {
    fn value_variants<'a>() -> &'a [Self] {
        &[RgbEncoding::Terrarium, RgbEncoding::Mapbox]
    }
    fn to_possible_value(&self) -> Option<PossibleValue> {
        Some(PossibleValue::new(match self {
            RgbEncoding::Terrarium => "terrarium",
            RgbEncoding::Mapbox => "mapbox",
        }))
    }
}

/// Parses `WIDTHxHEIGHT`.
pub fn parse_size(text: &str) -> Result<(u32, u32)> {
    let (w, h) = text
        .split_once(['x', 'X'])
        .with_context(|| format!("size {text:?} is not WIDTHxHEIGHT"))?;
    let w: u32 = w
        .trim()
        .parse()
        .with_context(|| format!("width in {text:?}"))?;
    let h: u32 = h
        .trim()
        .parse()
        .with_context(|| format!("height in {text:?}"))?;
    Ok((w, h))
}

/// `WIDTHxHEIGHT`, each at least 1 and within the render-target memory budget (for clap:
/// `value_parser = image_size`). The adapter's own limit is checked once it is open.
pub(super) fn image_size(text: &str) -> Result<(u32, u32), String> {
    let size = parse_size(text).map_err(|e| format!("{e:#}"))?;
    if size.0 == 0 || size.1 == 0 {
        return Err(format!("{text}: width and height must be at least 1"));
    }
    crate::render::gpu::check_target_budget(size)?;
    Ok(size)
}

/// A comma-separated list of sizes.
pub(super) fn image_sizes(flag: &str, text: &str) -> Result<Vec<(u32, u32)>> {
    text.split(',')
        .map(|s| image_size(s.trim()).map_err(|e| anyhow::anyhow!("{flag}: {e}")))
        .collect()
}

pub(super) fn positive_metres(s: &str) -> Result<f32, String> {
    match s.parse::<f32>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("{s:?} is not a positive number of metres")),
    }
}

/// `auto` (the adapter's choice) or a power of two from 4 to 256: cells per terrain patch side.
/// From 4, a pyramid's nodes (12 bytes each, about one per 12 samples) stay under a third of the
/// heightmap's memory, which the load budget already bounds.
pub(super) fn patch_cells(s: &str) -> Result<crate::settings::PatchCells, String> {
    use crate::settings::PatchCells;
    if s == "auto" {
        return Ok(PatchCells::Auto);
    }
    match s.parse::<u32>() {
        Ok(n) if (4..=256).contains(&n) && n.is_power_of_two() => Ok(PatchCells::Cells(n)),
        _ => Err(format!(
            "{s:?} is not `auto` or a power of two from 4 to 256 (cells per patch side)"
        )),
    }
}

/// `X` or `X,Z` metres, each positive.
pub(super) fn spacing(text: &str) -> Result<DVec2, String> {
    let error = || format!("{text:?} is not X or X,Z positive metres");
    let parts: Vec<f64> = text
        .split(',')
        .map(|v| v.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| error())?;
    let spacing = match parts[..] {
        [s] => DVec2::splat(s),
        [x, z] => DVec2::new(x, z),
        _ => return Err(error()),
    };
    if !(spacing.is_finite() && spacing.min_element() > 0.0) {
        return Err(error());
    }
    Ok(spacing)
}

/// `WEST_X,NORTH_Z,EAST_X,SOUTH_Z` world metres, finite, west < east and north < south (z is south).
pub(super) fn bounds(text: &str) -> Result<[f64; 4], String> {
    let error = |why: &str| format!("{text:?} is not WEST_X,NORTH_Z,EAST_X,SOUTH_Z metres: {why}");
    let parts: Vec<f64> = text
        .split(',')
        .map(|v| v.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| error("not numbers"))?;
    let [w, n, e, s] = parts[..] else {
        return Err(error("four values are needed"));
    };
    if !parts.iter().all(|v| v.is_finite()) {
        return Err(error("non-finite"));
    }
    if !(w < e && n < s) {
        return Err(error(
            "west must be less than east and north less than south (z grows south)",
        ));
    }
    Ok([w, n, e, s])
}

/// Parses `AZ,EL` (degrees: azimuth clockwise from north, elevation above the horizon, 0–90)
/// into the direction towards the sun.
pub(super) fn sun(text: &str) -> Result<glam::Vec3> {
    let values: Vec<f32> = text
        .split(',')
        .map(|v| v.trim().parse::<f32>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("--sun {text:?} is not AZ,EL numbers (degrees)"))?;
    let [azimuth, elevation] = values[..] else {
        bail!("--sun {text:?} needs 2 values AZ,EL, got {}", values.len());
    };
    if !azimuth.is_finite() || !(0.0..=90.0).contains(&elevation) {
        bail!(
            "--sun {text:?}: the azimuth must be finite and the elevation between 0 and 90 degrees"
        );
    }
    Ok(crate::settings::sun_direction(azimuth, elevation))
}

/// Parses `x,y,z,yaw,pitch`.
pub fn parse_camera_pose(text: &str) -> Result<CameraPose> {
    let values: Vec<f64> = text
        .split(',')
        .map(|v| v.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("camera {text:?} is not x,y,z,yaw,pitch numbers"))?;
    let [x, y, z, yaw, pitch] = values[..] else {
        bail!(
            "camera {text:?} needs 5 values x,y,z,yaw,pitch, got {}",
            values.len()
        );
    };
    if values.iter().any(|v| !v.is_finite()) {
        bail!("camera {text:?} has a non-finite value");
    }
    Ok(CameraPose {
        position_m: DVec3::new(x, y, z),
        yaw_deg: yaw as f32,
        pitch_deg: pitch as f32,
    })
}

/// Comma-separated numbers, each ≥ 0.
pub(super) fn number_list(flag: &str, text: &str) -> Result<Vec<f32>> {
    text.split(',')
        .map(|t| {
            t.trim()
                .parse::<f32>()
                .ok()
                .filter(|v| v.is_finite() && *v >= 0.0)
                .with_context(|| format!("{flag}: {t:?} is not a number ≥ 0"))
        })
        .collect()
}

/// A comma-separated list of numbers each above 0 (`what`: what one is, for the error).
pub(super) fn positive_list(flag: &str, text: &str, what: &str) -> Result<Vec<f32>> {
    let values = number_list(flag, text)?;
    if values.iter().any(|v| *v <= 0.0) {
        bail!("{flag}: {what} must be above 0 px");
    }
    Ok(values)
}

/// `--tau`, refused when negative or not a number.
pub(super) fn checked_tau(tau: f32) -> Result<f32> {
    if tau.is_nan() || tau < 0.0 {
        bail!("--tau {tau} must be a number ≥ 0");
    }
    Ok(tau)
}

/// `--fade-band`, refused outside 0..=1.
pub(super) fn checked_fade_band(band: f32) -> Result<f32> {
    if !(0.0..=1.0).contains(&band) {
        bail!("--fade-band {band} must be between 0 and 1 (a fraction of τ)");
    }
    Ok(band)
}

/// One `--techniques` configuration (`none`, or techniques joined by `+`) at `tau` and `fade_band`.
pub(super) fn techniques(text: &str, tau: f32, fade_band: f32) -> Result<Techniques> {
    let t = Techniques::parse(text, checked_tau(tau)?)
        .map_err(|e| anyhow::anyhow!("--techniques {text:?}: {e}"))?;
    Ok(Techniques {
        fade_band: checked_fade_band(fade_band)?,
        ..t
    })
}

/// A finite number of seconds ≥ 0.
pub(super) fn checked_seconds(flag: &str, seconds: f64) -> Result<f64> {
    if !(seconds.is_finite() && seconds >= 0.0) {
        bail!("{flag} {seconds} must be a number of seconds ≥ 0");
    }
    Ok(seconds)
}

/// A number for a flag that mirrors a scene key, in the range the key table gives that key (one
/// table for both, so a flag and its key cannot disagree).
fn number_as_key(text: &str, key: &str) -> Result<f64, String> {
    let v: f64 = text
        .trim()
        .parse()
        .map_err(|_| format!("{text:?} is not a number"))?;
    crate::scene::keys::scene_key(key)
        .check_number(v)
        .map_err(|why| format!("{text} {why} (as `{key}` in a scene file)"))?;
    Ok(v)
}

/// `--vertical-scale`: as `terrain.vertical_scale`.
pub(super) fn vertical_scale(text: &str) -> Result<f64, String> {
    number_as_key(text, "terrain.vertical_scale")
}

/// `--vertical-offset`: as `terrain.vertical_offset_m`.
pub(super) fn vertical_offset(text: &str) -> Result<f64, String> {
    number_as_key(text, "terrain.vertical_offset_m")
}

/// `--raw-size WxH`: each side as in `terrain.raw_size`.
pub(super) fn raw_size(text: &str) -> Result<(u32, u32), String> {
    let (w, h) = parse_size(text).map_err(|e| format!("{e:#}"))?;
    for side in [w, h] {
        number_as_key(&side.to_string(), "terrain.raw_size")?;
    }
    Ok((w, h))
}

/// `--upsample SIDE`: as `terrain.upsample.side` (its padded grid within the sample budget).
pub(super) fn upsample_side(text: &str) -> Result<u32, String> {
    Ok(number_as_key(text, "terrain.upsample.side")? as u32)
}

/// `tree --triangles`: as a procedural forest's `triangles`.
pub(super) fn tree_triangles(text: &str) -> Result<u32, String> {
    Ok(number_as_key(text, "forest.procedural.triangles")? as u32)
}

/// `tree --height`: as a procedural forest's `height_m`.
pub(super) fn tree_height(text: &str) -> Result<f32, String> {
    Ok(number_as_key(text, "forest.procedural.height_m")? as f32)
}

/// A count of frames: at least 1.
pub(super) fn frame_count(text: &str) -> Result<u32, String> {
    match text.trim().parse::<u32>() {
        Ok(n) if n >= 1 => Ok(n),
        _ => Err(format!("{text:?} is not a whole number of frames ≥ 1")),
    }
}
