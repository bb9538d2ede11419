//! GeoTIFF georeferencing: the model tags (pixel scale + tiepoint, or a transformation matrix) and
//! the GeoKey directory (model type, raster type, CRS codes, units) into a [`Georef`].
//!
//! Refused rather than guessed: rotated or sheared transforms, several tiepoints without a scale
//! (ground control points need a warp), geocentric models, user-defined or unknown units.

use glam::DVec2;

use super::georef::{linear_unit_from_epsg, Crs, Georef, LinearUnit, METRE};

/// The GeoTIFF tags of one image, as read from the file.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GeoTags {
    /// ModelPixelScaleTag (33550): ScaleX, ScaleY, ScaleZ.
    pub pixel_scale: Option<Vec<f64>>,
    /// ModelTiepointTag (33922): (I, J, K, X, Y, Z) per tiepoint.
    pub tiepoints: Option<Vec<f64>>,
    /// ModelTransformationTag (34264): a 4×4 row-major matrix.
    pub transformation: Option<Vec<f64>>,
    /// GeoKeyDirectoryTag (34735).
    pub key_directory: Option<Vec<u16>>,
    /// GeoDoubleParamsTag (34736).
    pub double_params: Vec<f64>,
}

const MODEL_TYPE: u16 = 1024;
const RASTER_TYPE: u16 = 1025;
const GEOGRAPHIC_TYPE: u16 = 2048;
const GEOG_ANGULAR_UNITS: u16 = 2054;
const PROJECTED_CS_TYPE: u16 = 3072;
const PROJ_LINEAR_UNITS: u16 = 3076;
const PROJ_LINEAR_UNIT_SIZE: u16 = 3077;
const VERTICAL_UNITS: u16 = 4099;

const USER_DEFINED: u16 = 32767;
const DEGREE: u16 = 9102;
const RADIAN: u16 = 9101;
const ARC_SECOND: u16 = 9104;
const GRAD: u16 = 9105;

/// A key's value: inline (short) or from GeoDoubleParams.
#[derive(Clone, Copy, Debug, PartialEq)]
enum KeyValue {
    Short(u16),
    Double(f64),
    Other,
}

fn keys(tags: &GeoTags) -> Result<Vec<(u16, KeyValue)>, String> {
    let Some(dir) = &tags.key_directory else {
        return Ok(Vec::new());
    };
    if dir.len() < 4 {
        return Err("GeoKeyDirectory is shorter than its header".into());
    }
    let count = usize::from(dir[3]);
    if dir.len() < 4 + 4 * count {
        return Err(format!(
            "GeoKeyDirectory declares {count} keys but holds {}",
            (dir.len() - 4) / 4
        ));
    }
    let mut out = Vec::with_capacity(count);
    for entry in dir[4..4 + 4 * count].chunks_exact(4) {
        let (id, location, value) = (entry[0], entry[1], entry[3]);
        let v = match location {
            0 => KeyValue::Short(value),
            34736 => match tags.double_params.get(usize::from(value)) {
                Some(d) => KeyValue::Double(*d),
                None => return Err(format!("GeoKey {id} points past GeoDoubleParams")),
            },
            _ => KeyValue::Other,
        };
        out.push((id, v));
    }
    Ok(out)
}

fn short(keys: &[(u16, KeyValue)], id: u16) -> Option<u16> {
    keys.iter().find_map(|(k, v)| match v {
        KeyValue::Short(s) if *k == id => Some(*s),
        _ => None,
    })
}

fn double(keys: &[(u16, KeyValue)], id: u16) -> Option<f64> {
    keys.iter().find_map(|(k, v)| match v {
        KeyValue::Double(d) if *k == id => Some(*d),
        _ => None,
    })
}

/// EPSG projected systems known to be in metres (UTM on WGS84, NAD83, ETRS89 and other common
/// datums, Web Mercator), for files that name the system but not its unit.
fn projected_in_metres(epsg: u16) -> bool {
    matches!(epsg, 32601..=32660 | 32701..=32760 | 26901..=26923 | 25828..=25838 | 3857 | 3395 | 2154 | 27700 | 28348..=28358 | 31466..=31469 | 3035)
}

/// A key holding an EPSG code: `None` when absent or user-defined.
fn epsg_code(keys: &[(u16, KeyValue)], id: u16) -> Option<u16> {
    short(keys, id).filter(|c| *c != USER_DEFINED && *c != 0)
}

fn projected_unit(keys: &[(u16, KeyValue)], epsg: Option<u16>) -> Result<LinearUnit, String> {
    match short(keys, PROJ_LINEAR_UNITS) {
        Some(USER_DEFINED) => match double(keys, PROJ_LINEAR_UNIT_SIZE) {
            Some(m) if m.is_finite() && m > 0.0 => Ok(LinearUnit {
                name: "user-defined unit",
                metres: m,
            }),
            _ => Err("ProjLinearUnits is user-defined but ProjLinearUnitSize is missing or not > 0".into()),
        },
        Some(code) => linear_unit_from_epsg(code)
            .ok_or_else(|| format!("unknown linear unit EPSG:{code} (ProjLinearUnitsGeoKey); give --spacing in metres")),
        None => match epsg {
            Some(e) if projected_in_metres(e) => Ok(METRE),
            Some(e) => Err(format!("EPSG:{e} names no linear unit (ProjLinearUnitsGeoKey) and is not one known to be in metres; give --spacing in metres")),
            None => Err("a projected system with neither an EPSG code nor a linear unit; give --spacing in metres".into()),
        },
    }
}

/// Degrees per angular unit of a geographic system.
fn angular_unit_degrees(keys: &[(u16, KeyValue)]) -> Result<f64, String> {
    match short(keys, GEOG_ANGULAR_UNITS) {
        None | Some(DEGREE) => Ok(1.0),
        Some(RADIAN) => Ok(180.0 / std::f64::consts::PI),
        Some(ARC_SECOND) => Ok(1.0 / 3600.0),
        Some(GRAD) => Ok(0.9),
        Some(code) => Err(format!(
            "unknown angular unit EPSG:{code} (GeogAngularUnitsGeoKey)"
        )),
    }
}

/// Raster coordinates (I, J) to model (X, Y): origin and per-pixel step, no rotation.
fn affine(tags: &GeoTags) -> Result<Option<(DVec2, DVec2)>, String> {
    if let Some(m) = &tags.transformation {
        if m.len() != 16 || !m.iter().all(|v| v.is_finite()) {
            return Err("ModelTransformation must be 16 finite numbers".into());
        }
        let (a, b, d, e, f, h) = (m[0], m[1], m[3], m[4], m[5], m[7]);
        let scale = a.abs().max(f.abs());
        if b.abs() > 1e-9 * scale || e.abs() > 1e-9 * scale {
            return Err(format!(
                "the grid is rotated or sheared (ModelTransformation terms {b}, {e}); reproject it north-up first (e.g. gdalwarp)"
            ));
        }
        return Ok(Some((DVec2::new(d, h), DVec2::new(a, f))));
    }
    let (Some(scale), Some(ties)) = (&tags.pixel_scale, &tags.tiepoints) else {
        return match (&tags.pixel_scale, &tags.tiepoints) {
            (None, None) => Ok(None),
            _ => Err("ModelPixelScale and ModelTiepoint must be given together".into()),
        };
    };
    if scale.len() < 2 || ties.len() < 6 {
        return Err("ModelPixelScale needs 3 values and ModelTiepoint 6".into());
    }
    if ties.len() > 6 {
        return Err(format!(
            "{} tiepoints: ground control points need a warp; reproject the file first (e.g. gdalwarp)",
            ties.len() / 6
        ));
    }
    if !scale[..2].iter().chain(ties.iter()).all(|v| v.is_finite())
        || scale[0] == 0.0
        || scale[1] == 0.0
    {
        return Err(format!(
            "ModelPixelScale {:?} must be finite and non-zero",
            &scale[..2]
        ));
    }
    let step = DVec2::new(scale[0], -scale[1]);
    let origin = DVec2::new(ties[3], ties[4]) - DVec2::new(ties[0], ties[1]) * step;
    Ok(Some((origin, step)))
}

/// The georeference the tags describe; `Ok(None)` for a plain TIFF with no model tags.
pub fn georef(tags: &GeoTags) -> Result<Option<Georef>, String> {
    let keys = keys(tags)?;
    let Some((origin, step)) = affine(tags)? else {
        return Ok(None);
    };
    let pixel_is_point = match short(&keys, RASTER_TYPE) {
        None | Some(1) => false,
        Some(2) => true,
        Some(other) => return Err(format!("unknown raster type {other} (GTRasterTypeGeoKey)")),
    };
    let vertical_unit =
        match short(&keys, VERTICAL_UNITS) {
            None | Some(USER_DEFINED) => None,
            Some(code) => Some(linear_unit_from_epsg(code).ok_or_else(|| {
                format!("unknown vertical unit EPSG:{code} (VerticalUnitsGeoKey)")
            })?),
        };
    let (crs, unit, unit_scale) = match short(&keys, MODEL_TYPE) {
        Some(1) => {
            let epsg = epsg_code(&keys, PROJECTED_CS_TYPE);
            (Crs::Projected { epsg }, projected_unit(&keys, epsg)?, 1.0)
        }
        Some(2) => (
            Crs::Geographic {
                epsg: epsg_code(&keys, GEOGRAPHIC_TYPE),
            },
            METRE,
            angular_unit_degrees(&keys)?,
        ),
        Some(3) => {
            return Err(
                "geocentric (ECEF) model space is not a map; reproject the file first".into(),
            )
        }
        Some(other) => return Err(format!("unknown model type {other} (GTModelTypeGeoKey)")),
        None => (Crs::Unknown, METRE, 1.0),
    };
    // PixelIsArea: raster (0, 0) is the corner of pixel (0, 0), whose centre is at (0.5, 0.5).
    let centre = if pixel_is_point { 0.0 } else { 0.5 };
    let sample0 = (origin + step * centre) * unit_scale;
    Ok(Some(Georef {
        crs,
        unit,
        vertical_unit,
        sample0,
        step: step * unit_scale,
        pixel_is_point,
    }))
}

#[cfg(test)]
mod tests {
    use super::super::georef::US_SURVEY_FOOT;
    use super::*;

    fn dir(entries: &[[u16; 4]]) -> Vec<u16> {
        let mut v = vec![1, 1, 0, entries.len() as u16];
        for e in entries {
            v.extend_from_slice(e);
        }
        v
    }

    fn utm(extra: &[[u16; 4]]) -> GeoTags {
        let mut entries = vec![[MODEL_TYPE, 0, 1, 1], [PROJECTED_CS_TYPE, 0, 1, 26915]];
        entries.extend_from_slice(extra);
        GeoTags {
            pixel_scale: Some(vec![2.0, 3.0, 0.0]),
            tiepoints: Some(vec![0.0, 0.0, 0.0, 500_000.0, 4_000_000.0, 0.0]),
            key_directory: Some(dir(&entries)),
            ..GeoTags::default()
        }
    }

    #[test]
    fn pixel_is_area_puts_the_first_sample_half_a_cell_in() {
        let g = georef(&utm(&[])).unwrap().unwrap();
        assert_eq!(g.sample0, DVec2::new(500_001.0, 3_999_998.5));
        assert_eq!(g.step, DVec2::new(2.0, -3.0));
        assert_eq!(g.unit, METRE);
        let p = georef(&utm(&[[RASTER_TYPE, 0, 1, 2]])).unwrap().unwrap();
        assert_eq!(p.sample0, DVec2::new(500_000.0, 4_000_000.0));
        assert!(p.pixel_is_point);
    }

    #[test]
    fn feet_and_unknown_units() {
        let g = georef(&utm(&[[PROJ_LINEAR_UNITS, 0, 1, 9003]]))
            .unwrap()
            .unwrap();
        assert_eq!(g.unit, US_SURVEY_FOOT);
        let err = georef(&utm(&[[PROJ_LINEAR_UNITS, 0, 1, 9999]])).unwrap_err();
        assert!(err.contains("unknown linear unit EPSG:9999"), "{err}");
    }

    #[test]
    fn a_system_with_no_unit_is_metres_only_when_known_to_be() {
        let mut tags = utm(&[]);
        tags.key_directory = Some(dir(&[
            [MODEL_TYPE, 0, 1, 1],
            [PROJECTED_CS_TYPE, 0, 1, 2227],
        ]));
        let err = georef(&tags).unwrap_err();
        assert!(err.contains("EPSG:2227"), "{err}");
    }

    #[test]
    fn rotation_and_gcps_are_refused() {
        let mut tags = utm(&[]);
        tags.transformation = Some(vec![
            2.0, 0.5, 0.0, 10.0, 0.5, -2.0, 0.0, 20.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0,
        ]);
        assert!(georef(&tags).unwrap_err().contains("rotated"));
        let mut gcps = utm(&[]);
        gcps.tiepoints = Some(vec![0.0; 12]);
        assert!(georef(&gcps).unwrap_err().contains("2 tiepoints"));
    }

    #[test]
    fn transformation_matrix_without_rotation() {
        let mut tags = utm(&[]);
        tags.pixel_scale = None;
        tags.tiepoints = None;
        tags.transformation = Some(vec![
            2.0, 0.0, 0.0, 10.0, 0.0, -2.0, 0.0, 20.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0,
        ]);
        let g = georef(&tags).unwrap().unwrap();
        assert_eq!(g.sample0, DVec2::new(11.0, 19.0));
    }

    #[test]
    fn geographic_in_degrees_and_arc_seconds() {
        let tags = GeoTags {
            pixel_scale: Some(vec![1.0 / 1200.0, 1.0 / 1200.0, 0.0]),
            tiepoints: Some(vec![0.0, 0.0, 0.0, -85.0, 37.0, 0.0]),
            key_directory: Some(dir(&[
                [MODEL_TYPE, 0, 1, 2],
                [GEOGRAPHIC_TYPE, 0, 1, 4326],
                [RASTER_TYPE, 0, 1, 2],
            ])),
            ..GeoTags::default()
        };
        let g = georef(&tags).unwrap().unwrap();
        assert_eq!(g.crs, Crs::Geographic { epsg: Some(4326) });
        assert_eq!(g.sample0, DVec2::new(-85.0, 37.0));
        let mut secs = tags.clone();
        secs.pixel_scale = Some(vec![3.0, 3.0, 0.0]);
        secs.tiepoints = Some(vec![0.0, 0.0, 0.0, -306_000.0, 133_200.0, 0.0]);
        secs.key_directory = Some(dir(&[
            [MODEL_TYPE, 0, 1, 2],
            [GEOG_ANGULAR_UNITS, 0, 1, ARC_SECOND],
            [RASTER_TYPE, 0, 1, 2],
        ]));
        let s = georef(&secs).unwrap().unwrap();
        assert!((s.sample0 - DVec2::new(-85.0, 37.0)).length() < 1e-9);
        assert!((s.step.x - 1.0 / 1200.0).abs() < 1e-12);
    }
}
