//! A file's grid in metres: north-up, west to east, with one horizontal spacing.
//!
//! Projected grids keep their samples (units converted). Geographic grids are reprojected to local
//! metres about their central meridian: each row lies on its parallel at its true length (WGS84
//! parallel radius), rows are spaced by the meridian arc, and heights are bilinear between the
//! file's samples (a null neighbour makes a null). That is a sinusoidal projection of the grid:
//! distances along rows and along the central meridian are true; elsewhere the meridians lean by
//! `t = Δλ·sin φ`, so a distance is off by at most `(√(t²+4) + t)/2 − 1 ≈ t/2` (stated in the load
//! summary: 0.004 % across a 1 km site at 45°, 0.31 % at the edge of a 1° tile there).

use std::path::Path;

use glam::DVec2;

use super::ellipsoid::{meridian_arc_m, parallel_radius_m};
use super::georef::{Crs, Georef, LinearUnit};
use super::{DemGrid, HeightmapError};

/// A grid ready for the heightmap: samples in the file's height unit, spacing in metres.
#[derive(Clone, Debug)]
pub struct MetricGrid {
    pub width: u32,
    pub height: u32,
    pub samples: Vec<f32>,
    pub spacing_m: DVec2,
    /// The heights' unit if the file states it.
    pub vertical_unit: Option<LinearUnit>,
    /// Where the spacing came from, e.g. "GeoTIFF EPSG:26915 (projected, metre)".
    pub spacing_from: String,
    /// Assumptions and bounds the user should see (printed by `render`/`view`).
    pub notes: Vec<String>,
    /// How the file's coordinates map onto the grid's local metres; `None` without a georeference.
    pub frame: Option<LocalFrame>,
}

/// The map from a file's CRS coordinates to local metres: x east and z south of sample (0, 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LocalFrame {
    /// Projected (or unknown) systems: `x = (E − e0)·k.x`, `z = (n0 − N)·k.y`.
    Planar {
        sample0: DVec2,
        metres_per_unit: DVec2,
    },
    /// Geographic grids, reprojected: rows on the meridian arc from `lat_top`, each row's longitude
    /// along its parallel from `lon_mid`, which lies at `x_mid_m`.
    Sinusoidal {
        lon_mid: f64,
        lat_top: f64,
        x_mid_m: f64,
    },
}

impl LocalFrame {
    /// Local metres of CRS coordinates (easting/northing, or longitude/latitude in degrees).
    pub fn to_local(&self, crs: DVec2) -> DVec2 {
        match *self {
            LocalFrame::Planar {
                sample0,
                metres_per_unit,
            } => DVec2::new(crs.x - sample0.x, sample0.y - crs.y) * metres_per_unit,
            LocalFrame::Sinusoidal {
                lon_mid,
                lat_top,
                x_mid_m,
            } => DVec2::new(
                x_mid_m + (crs.x - lon_mid).to_radians() * parallel_radius_m(crs.y),
                meridian_arc_m(lat_top) - meridian_arc_m(crs.y),
            ),
        }
    }

    /// CRS coordinates of local metres (the inverse of [`Self::to_local`]).
    pub fn to_crs(&self, local: DVec2) -> DVec2 {
        match *self {
            LocalFrame::Planar {
                sample0,
                metres_per_unit,
            } => {
                let d = local / metres_per_unit;
                DVec2::new(sample0.x + d.x, sample0.y - d.y)
            }
            LocalFrame::Sinusoidal {
                lon_mid,
                lat_top,
                x_mid_m,
            } => {
                let lat = latitude_south_of(lat_top, local.y);
                let lon = lon_mid + ((local.x - x_mid_m) / parallel_radius_m(lat)).to_degrees();
                DVec2::new(lon, lat)
            }
        }
    }

    /// Whether the frame is a plain scaling of the CRS (rectangles stay rectangles).
    pub fn is_planar(&self) -> bool {
        matches!(self, LocalFrame::Planar { .. })
    }
}

/// The latitude `s` metres south of `lat_top` along the meridian (Newton on the arc; the arc's
/// slope is within 1 % of 111 km per degree everywhere).
fn latitude_south_of(lat_top: f64, s: f64) -> f64 {
    let target = meridian_arc_m(lat_top) - s;
    let mut lat = lat_top - s / 111_000.0;
    for _ in 0..8 {
        let slope = (meridian_arc_m(lat + 1e-4) - meridian_arc_m(lat - 1e-4)) / 2e-4;
        lat -= (meridian_arc_m(lat) - target) / slope;
    }
    lat
}

/// Degree-like steps with no coordinate system are refused rather than read as metres.
const DEGREE_LIKE_STEP: f64 = 0.01;

/// Converts a grid to metres; a spacing the user gives (with who gave it) wins over the file's
/// georeference.
pub fn to_metric(
    path: &Path,
    grid: DemGrid,
    given: Option<(DVec2, &str)>,
    max_samples: u64,
) -> Result<MetricGrid, HeightmapError> {
    let vertical_unit = grid.georef.and_then(|g| g.vertical_unit);
    let plain = |grid: DemGrid, spacing_m: DVec2, from: String, notes: Vec<String>| {
        // A grid on its CRS's axes maps by scaling; a geographic one given a spacing has no frame.
        let frame = grid
            .georef
            .filter(|g| !matches!(g.crs, Crs::Geographic { .. }))
            .map(|g| LocalFrame::Planar {
                sample0: g.sample0,
                metres_per_unit: spacing_m / g.step.abs(),
            });
        MetricGrid {
            width: grid.width,
            height: grid.height,
            samples: grid.samples,
            spacing_m,
            vertical_unit,
            spacing_from: from,
            notes,
            frame,
        }
    };
    let Some(georef) = grid.georef else {
        if let Some((s, by)) = given {
            return Ok(plain(grid, s, by.into(), Vec::new()));
        }
        let note = format!(
            "{}: no georeference; samples taken 1 m apart (give --spacing, `spacing_m` in the scene, or a sidecar)",
            path.display()
        );
        return Ok(plain(grid, DVec2::ONE, "default".into(), vec![note]));
    };
    let (grid, georef) = north_up(grid, georef);
    if let Some((s, by)) = given {
        return Ok(plain(grid, s, by.into(), Vec::new()));
    }
    let from = format!("{} {}", grid.info.format, georef.crs_summary());
    let mut notes = Vec::new();
    match georef.crs {
        Crs::Geographic { .. } => {
            return reproject_geographic(path, grid, &georef, from, max_samples)
        }
        Crs::Unknown => {
            let s = georef.sample0;
            if georef.step.x.abs().max(georef.step.y.abs()) < DEGREE_LIKE_STEP
                && s.x.abs() <= 180.0
                && s.y.abs() <= 90.0
            {
                return Err(HeightmapError::Georef {
                    path: path.to_path_buf(),
                    detail: format!(
                        "cells of {:.3e} × {:.3e} with no coordinate system look like degrees, not metres; give --spacing in metres or a file with GeoKeys",
                        georef.step.x.abs(),
                        georef.step.y.abs()
                    ),
                });
            }
            notes.push(format!(
                "{}: a grid step but no coordinate system; cells read as metres",
                path.display()
            ));
        }
        Crs::Projected { .. } => {}
    }
    if georef.unit.metres != 1.0 && vertical_unit.is_none() {
        notes.push(format!(
            "{}: cells in {}s, but the file does not state the heights' unit (VerticalUnitsGeoKey); heights read as metres (give --vertical-scale {} if they are {}s)",
            path.display(),
            georef.unit.name,
            georef.unit.metres,
            georef.unit.name
        ));
    }
    let spacing = georef.step.abs() * georef.unit.metres;
    Ok(plain(grid, spacing, from, notes))
}

/// The georeference of the grid flipped north-up and west-first, and which axes flipped.
fn north_up_georef(width: u32, height: u32, mut g: Georef) -> ((bool, bool), Georef) {
    let flip = (g.step.x < 0.0, g.step.y > 0.0);
    if flip.0 {
        g.sample0.x += g.step.x * (f64::from(width) - 1.0);
        g.step.x = -g.step.x;
    }
    if flip.1 {
        g.sample0.y += g.step.y * (f64::from(height) - 1.0);
        g.step.y = -g.step.y;
    }
    (flip, g)
}

/// Flips rows and columns so that row 0 is north and column 0 west.
fn north_up(mut grid: DemGrid, g: Georef) -> (DemGrid, Georef) {
    let w = grid.width as usize;
    let ((flip_x, flip_y), g) = north_up_georef(grid.width, grid.height, g);
    if flip_x {
        for row in grid.samples.chunks_exact_mut(w) {
            row.reverse();
        }
    }
    if flip_y {
        grid.samples = grid
            .samples
            .chunks_exact(w)
            .rev()
            .flatten()
            .copied()
            .collect();
    }
    grid.georef = Some(g);
    (grid, g)
}

/// Bilinear height at fractional sample (u column, v row); null if any weighted neighbour is.
fn bilinear(samples: &[f32], width: usize, height: usize, u: f64, v: f64) -> f32 {
    const EDGE: f64 = 1e-9;
    if !(u >= -EDGE
        && v >= -EDGE
        && u <= (width - 1) as f64 + EDGE
        && v <= (height - 1) as f64 + EDGE)
    {
        return f32::NAN;
    }
    let (u, v) = (
        u.clamp(0.0, (width - 1) as f64),
        v.clamp(0.0, (height - 1) as f64),
    );
    let (x0, y0) = (u.floor() as usize, v.floor() as usize);
    let (fx, fy) = (u - x0 as f64, v - y0 as f64);
    let mut sum = 0.0;
    for (dx, dy, w) in [
        (0, 0, (1.0 - fx) * (1.0 - fy)),
        (1, 0, fx * (1.0 - fy)),
        (0, 1, (1.0 - fx) * fy),
        (1, 1, fx * fy),
    ] {
        if w <= EDGE {
            continue;
        }
        let s = samples[(y0 + dy).min(height - 1) * width + (x0 + dx).min(width - 1)];
        if !s.is_finite() {
            return f32::NAN;
        }
        sum += w * f64::from(s);
    }
    sum as f32
}

/// Largest relative distance error of the sinusoidal grid `half_width_deg` of longitude from its
/// central meridian: the larger singular value of the shear `[[1, −t], [0, 1]]`, `t = Δλ·sin φ`.
pub fn sinusoidal_scale_error(half_width_deg: f64, max_abs_lat_deg: f64) -> f64 {
    let t = half_width_deg.to_radians() * max_abs_lat_deg.to_radians().sin();
    ((t * t + 4.0).sqrt() + t) / 2.0 - 1.0
}

fn reproject_geographic(
    path: &Path,
    grid: DemGrid,
    g: &Georef,
    from: String,
    max_samples: u64,
) -> Result<MetricGrid, HeightmapError> {
    let (w, h) = (grid.width as usize, grid.height as usize);
    let lat = |row: f64| g.sample0.y + row * g.step.y;
    let lon0 = g.sample0.x;
    let lon_mid = lon0 + g.step.x * (w as f64 - 1.0) / 2.0;
    let lat_mid = lat((h as f64 - 1.0) / 2.0);
    // Distance of each file row from row 0 along the meridian.
    let arc0 = meridian_arc_m(lat(0.0));
    let arcs: Vec<f64> = (0..h)
        .map(|i| (arc0 - meridian_arc_m(lat(i as f64))).abs())
        .collect();
    let spacing_z = if h > 1 {
        arcs[h - 1] / (h as f64 - 1.0)
    } else {
        super::ellipsoid::cell_size_m(lat(0.0), g.step.x, g.step.y).1
    };
    let spacing_x = parallel_radius_m(lat_mid) * g.step.x.to_radians();
    // The widest row is the one nearest the equator.
    let (lat_a, lat_b) = (lat(0.0), lat(h as f64 - 1.0));
    let equator_side = if lat_a.signum() != lat_b.signum() {
        0.0
    } else if lat_a.abs() < lat_b.abs() {
        lat_a
    } else {
        lat_b
    };
    let half_width_deg = g.step.x * (w as f64 - 1.0) / 2.0;
    let half_width_m = parallel_radius_m(equator_side) * half_width_deg.to_radians();
    let cols = 2.0 * (half_width_m / spacing_x - 1e-9).ceil().max(0.0) + 1.0;
    // A grid reaching a pole has rows of no width; one near it, a middle row far narrower than its
    // widest: refuse both before allocating.
    if !(lat_a.abs() < 90.0
        && lat_b.abs() < 90.0
        && spacing_x > 0.0
        && cols.is_finite()
        && cols < f64::from(u32::MAX))
    {
        return Err(HeightmapError::Georef {
            path: path.to_path_buf(),
            detail: format!("latitudes {lat_a}..{lat_b} reach a pole; a grid there cannot be drawn in local metres"),
        });
    }
    super::check_dimensions(path, cols as u32, h as u32, max_samples)?;
    let half_cols = (cols as usize - 1) / 2;
    let out_w = 2 * half_cols + 1;
    let mut samples = vec![f32::NAN; out_w * h];
    let mut k = 0usize;
    for r in 0..h {
        let s = r as f64 * spacing_z;
        while k + 2 < h && arcs[k + 1] < s {
            k += 1;
        }
        let v = if h > 1 && arcs[k + 1] > arcs[k] {
            k as f64 + (s - arcs[k]) / (arcs[k + 1] - arcs[k])
        } else {
            k as f64
        };
        let p = parallel_radius_m(lat(v));
        for c in 0..out_w {
            let x = (c as f64 - half_cols as f64) * spacing_x;
            let lon = lon_mid + (x / p).to_degrees();
            let u = (lon - lon0) / g.step.x;
            samples[r * out_w + c] = bilinear(&grid.samples, w, h, u, v);
        }
    }
    let max_lat = lat_a.abs().max(lat_b.abs());
    let note = format!(
        "reprojected from longitude/latitude to local metres about {lon_mid:.5}° (rows on parallels at their WGS84 length, {w}→{out_w} columns); distances off the central meridian within {:.4} %",
        100.0 * sinusoidal_scale_error(half_width_deg, max_lat)
    );
    Ok(MetricGrid {
        width: out_w as u32,
        height: h as u32,
        samples,
        spacing_m: DVec2::new(spacing_x, spacing_z),
        vertical_unit: g.vertical_unit,
        spacing_from: from,
        notes: vec![note],
        frame: Some(LocalFrame::Sinusoidal {
            lon_mid,
            lat_top: lat(0.0),
            x_mid_m: half_cols as f64 * spacing_x,
        }),
    })
}

/// What [`to_metric`] gives for a grid known by its header alone (`grid.samples` empty: the
/// placement, spacing and notes, never the samples), for grids read in windows; `None` for a
/// geographic grid without a given spacing, which is reprojected and so must be held whole.
pub fn header_to_metric(
    path: &Path,
    grid: DemGrid,
    given: Option<(DVec2, &str)>,
) -> Result<Option<MetricGrid>, HeightmapError> {
    let geographic = matches!(grid.georef.map(|g| g.crs), Some(Crs::Geographic { .. }));
    if geographic && given.is_none() {
        return Ok(None);
    }
    to_metric(path, grid, given, u64::MAX).map(Some)
}
