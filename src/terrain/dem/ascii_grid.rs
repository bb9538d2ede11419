//! Esri ASCII grids (`.asc`): a header (`ncols`, `nrows`, `xllcorner`/`xllcenter`,
//! `yllcorner`/`yllcenter`, `cellsize` or `dx`/`dy`, optional `NODATA_value`), then the rows north
//! first. The coordinate system comes from a `.prj` beside the file (WKT or the old Esri form).

use std::path::Path;

use glam::DVec2;

use super::georef::{Crs, Georef, LinearUnit, FOOT, METRE, US_SURVEY_FOOT};
use super::{check_dimensions, count_nulls, io_err, DemGrid, DemInfo, HeightmapError};

#[derive(Default)]
struct Header {
    ncols: Option<u32>,
    nrows: Option<u32>,
    x: Option<(f64, bool)>,
    y: Option<(f64, bool)>,
    cellsize: Option<f64>,
    dx: Option<f64>,
    dy: Option<f64>,
    nodata: Option<f64>,
}

fn text_err(path: &Path, line: usize, detail: impl Into<String>) -> HeightmapError {
    HeightmapError::Text {
        path: path.to_path_buf(),
        line,
        detail: detail.into(),
    }
}

/// The unit and kind of system a `.prj` names.
fn read_prj(prj: &Path) -> Result<Option<(Crs, LinearUnit)>, HeightmapError> {
    let Ok(text) = std::fs::read_to_string(prj) else {
        return Ok(None);
    };
    let upper = text.to_ascii_uppercase();
    let bad = |detail: String| HeightmapError::Georef {
        path: prj.to_path_buf(),
        detail,
    };
    if upper.contains("PROJCS[") || upper.contains("PROJCRS[") {
        let at = upper
            .rfind("UNIT[")
            .ok_or_else(|| bad("a projected system with no UNIT".into()))?;
        let factor: f64 = upper[at..]
            .split(',')
            .nth(1)
            .map(|s| {
                s.trim_matches(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-' || c == 'E'))
            })
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| bad("cannot read the projected UNIT's size".into()))?;
        let unit = [METRE, FOOT, US_SURVEY_FOOT]
            .into_iter()
            .find(|u| (u.metres - factor).abs() < 1e-9)
            .unwrap_or(LinearUnit {
                name: "unit of the .prj",
                metres: factor,
            });
        return Ok(Some((Crs::Projected { epsg: None }, unit)));
    }
    if upper.contains("GEOGCS[") || upper.contains("GEOGCRS[") {
        return Ok(Some((Crs::Geographic { epsg: None }, METRE)));
    }
    let field = |key: &str| {
        upper
            .lines()
            .find_map(|l| l.trim().strip_prefix(key).map(|v| v.trim().to_string()))
    };
    match (field("PROJECTION"), field("UNITS")) {
        (Some(p), _) if p == "GEOGRAPHIC" => Ok(Some((Crs::Geographic { epsg: None }, METRE))),
        (Some(_), Some(u)) => match u.as_str() {
            "METERS" => Ok(Some((Crs::Projected { epsg: None }, METRE))),
            "FEET" => Ok(Some((Crs::Projected { epsg: None }, FOOT))),
            other => Err(bad(format!("unknown Units {other}"))),
        },
        _ => Err(bad(
            "not a WKT or Esri projection file this reader knows".into()
        )),
    }
}

/// Reads the header lines into `header`; returns the index of the first data line.
fn read_header(path: &Path, text: &str, header: &mut Header) -> Result<usize, HeightmapError> {
    let mut first_data = text.lines().count();
    for (i, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        let Some(key) = words.next() else {
            continue;
        };
        if !key.starts_with(|c: char| c.is_ascii_alphabetic()) {
            first_data = i;
            break;
        }
        let value = words
            .next()
            .ok_or_else(|| text_err(path, i + 1, format!("`{key}` has no value")))?;
        let number: f64 = value
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite())
            .ok_or_else(|| {
                text_err(
                    path,
                    i + 1,
                    format!("`{key}` = `{value}` is not a finite number"),
                )
            })?;
        let count = || {
            (number >= 1.0 && number.fract() == 0.0 && number <= f64::from(u32::MAX))
                .then_some(number as u32)
                .ok_or_else(|| {
                    text_err(
                        path,
                        i + 1,
                        format!("`{key}` = {value} must be a whole number ≥ 1"),
                    )
                })
        };
        match key.to_ascii_lowercase().as_str() {
            "ncols" => header.ncols = Some(count()?),
            "nrows" => header.nrows = Some(count()?),
            "xllcorner" => header.x = Some((number, false)),
            "xllcenter" => header.x = Some((number, true)),
            "yllcorner" => header.y = Some((number, false)),
            "yllcenter" => header.y = Some((number, true)),
            "cellsize" => header.cellsize = Some(number),
            "dx" => header.dx = Some(number),
            "dy" => header.dy = Some(number),
            "nodata_value" => header.nodata = Some(number),
            other => {
                return Err(text_err(
                    path,
                    i + 1,
                    format!("unknown header key `{other}`"),
                ))
            }
        }
    }
    Ok(first_data)
}

pub(super) fn read(path: &Path, max_samples: u64) -> Result<DemGrid, HeightmapError> {
    let text = std::fs::read_to_string(path).map_err(io_err(path))?;
    let mut header = Header::default();
    let first_data = read_header(path, &text, &mut header)?;
    let lines = text.lines().enumerate().skip(first_data);
    let header_line = first_data + 1;
    let missing = |what: &str| text_err(path, header_line, format!("the header has no `{what}`"));
    let ncols = header.ncols.ok_or_else(|| missing("ncols"))?;
    let nrows = header.nrows.ok_or_else(|| missing("nrows"))?;
    let (x, x_centre) = header.x.ok_or_else(|| missing("xllcorner or xllcenter"))?;
    let (y, y_centre) = header.y.ok_or_else(|| missing("yllcorner or yllcenter"))?;
    let (dx, dy) = match (header.cellsize, header.dx, header.dy) {
        (Some(c), _, _) => (c, c),
        (None, Some(dx), Some(dy)) => (dx, dy),
        _ => return Err(missing("cellsize (or dx and dy)")),
    };
    if !(dx > 0.0 && dy > 0.0) {
        return Err(text_err(
            path,
            header_line,
            format!("cell size {dx} × {dy} must be > 0"),
        ));
    }
    check_dimensions(path, ncols, nrows, max_samples)?;
    let expected = ncols as usize * nrows as usize;
    let mut samples = Vec::with_capacity(expected);
    for (i, line) in lines {
        for word in line.split_whitespace() {
            let v: f64 = word
                .parse()
                .map_err(|_| text_err(path, i + 1, format!("`{word}` is not a number")))?;
            if samples.len() == expected {
                return Err(text_err(
                    path,
                    i + 1,
                    format!("more than ncols × nrows = {expected} values"),
                ));
            }
            samples.push(if Some(v) == header.nodata {
                f32::NAN
            } else {
                v as f32
            });
        }
    }
    if samples.len() != expected {
        return Err(text_err(
            path,
            text.lines().count(),
            format!("{} values, but ncols × nrows = {expected}", samples.len()),
        ));
    }
    let (crs, unit) = read_prj(&path.with_extension("prj"))?.unwrap_or((Crs::Unknown, METRE));
    // Lower-left corner or centre to the centre of the top-left sample.
    let left = if x_centre { x } else { x + dx / 2.0 };
    let bottom = if y_centre { y } else { y + dy / 2.0 };
    let null_samples = count_nulls(&samples);
    Ok(DemGrid {
        width: ncols,
        height: nrows,
        samples,
        georef: Some(Georef {
            crs,
            unit,
            vertical_unit: None,
            sample0: DVec2::new(left, bottom + dy * (f64::from(nrows) - 1.0)),
            step: DVec2::new(dx, -dy),
            pixel_is_point: x_centre,
        }),
        info: DemInfo {
            format: "Esri ASCII grid",
            sample_type: "text".into(),
            layout: String::new(),
            nodata: header.nodata,
            null_samples,
        },
    })
}
