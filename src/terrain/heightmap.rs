//! Heightmaps: a square (2^n+1)² grid of heights in metres, padded with **null** samples (no height)
//! that draw nothing, built from any file [`super::dem`] reads.
//!
//! Value rule: `height_m = vertical_offset_m + vertical_scale · raw`, where `raw` is the stored integer
//! (0..255 for 8-bit, 0..65535 for 16-bit) or float. Nothing is normalised: the scene, CLI or the
//! file's own georeference says what a raw unit means, so an 8-bit and a 16-bit file of the same raw
//! values give the same heights. Colour PNGs are **rejected**, not converted by luminance, unless an
//! RGB encoding is named. Non-finite samples and a file's declared nodata are null.

use std::path::Path;

use glam::{DVec2, DVec3};

use super::dem::{check_dimensions, georef::Georef, metric, DemInfo};
pub use super::dem::{
    padded_side, HeightSource, HeightmapError, RawFormat, RgbEncoding, DEFAULT_MAX_SAMPLES,
};

/// How raw samples become metres and where the grid sits in the world (every value resolved).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeightmapSpec {
    /// Metres per raw unit.
    pub vertical_scale: f64,
    /// Metres added after scaling.
    pub vertical_offset_m: f64,
    /// Distance between samples along x (east, columns) and z (south, rows), metres.
    pub spacing_m: DVec2,
    /// World position of sample (0, 0) at height 0.
    pub origin_m: DVec3,
    /// Refuse maps whose padded grid would hold more samples than this.
    pub max_samples: u64,
}

impl Default for HeightmapSpec {
    fn default() -> Self {
        Self {
            vertical_scale: 1.0,
            vertical_offset_m: 0.0,
            spacing_m: DVec2::ONE,
            origin_m: DVec3::ZERO,
            max_samples: DEFAULT_MAX_SAMPLES,
        }
    }
}

/// What the user says about a file (sidecar, scene keys, flags); each `None` comes from the file's
/// georeference where it has one, else the default (1 m per unit, 1 m spacing, no offset).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoadOptions {
    pub vertical_scale: Option<f64>,
    pub vertical_offset_m: Option<f64>,
    pub spacing_m: Option<DVec2>,
    /// Who gave `spacing_m` ("sidecar", "--spacing", …), for the load summary.
    pub spacing_given_by: &'static str,
    pub origin_m: DVec3,
    pub max_samples: u64,
}

impl Default for LoadOptions {
    fn default() -> Self {
        Self {
            vertical_scale: None,
            vertical_offset_m: None,
            spacing_m: None,
            spacing_given_by: "given",
            origin_m: DVec3::ZERO,
            max_samples: DEFAULT_MAX_SAMPLES,
        }
    }
}

impl From<HeightmapSpec> for LoadOptions {
    /// Every value given: the file's georeference is not used.
    fn from(spec: HeightmapSpec) -> Self {
        Self {
            vertical_scale: Some(spec.vertical_scale),
            vertical_offset_m: Some(spec.vertical_offset_m),
            spacing_m: Some(spec.spacing_m),
            spacing_given_by: "given",
            origin_m: spec.origin_m,
            max_samples: spec.max_samples,
        }
    }
}

/// What a loaded map came from and how its metres were found (for the load summary and `inspect`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Provenance {
    /// The file read (empty for maps made in memory).
    pub path: std::path::PathBuf,
    pub info: DemInfo,
    /// The file's size in samples, before any reprojection.
    pub file_size: (u32, u32),
    pub georef: Option<Georef>,
    /// "given", "default", or the georeference used.
    pub spacing_from: String,
    /// Assumptions and bounds the user should see.
    pub notes: Vec<String>,
    /// The file's CRS to the map's local metres (before `origin_m`); `None` without a georeference
    /// or when a spacing given for a geographic file leaves the mapping unknown.
    pub frame: Option<metric::LocalFrame>,
}

/// A square grid of heights in metres; `None` (stored as NaN) is a null sample.
#[derive(Clone, Debug)]
pub struct Heightmap {
    side: u32,
    data_width: u32,
    data_height: u32,
    heights_m: Vec<f32>,
    spacing_m: DVec2,
    origin_m: DVec3,
    min_m: f32,
    max_m: f32,
    null_count: u64,
    provenance: Provenance,
}

impl Heightmap {
    /// Builds a map from `width × height` row-major samples (NaN/±Inf = null), padding with nulls.
    pub fn from_samples(
        path: &Path,
        width: u32,
        height: u32,
        samples: &[f32],
        spec: &HeightmapSpec,
    ) -> Result<Self, HeightmapError> {
        check_dimensions(path, width, height, spec.max_samples)?;
        validate_spec(path, spec)?;
        let side = padded_side(width, height) as u32;
        let mut heights_m = vec![f32::NAN; side as usize * side as usize];
        let (mut min_m, mut max_m, mut null_count) = (f32::INFINITY, f32::NEG_INFINITY, 0u64);
        for z in 0..height as usize {
            for x in 0..width as usize {
                let raw = samples[z * width as usize + x];
                let h = (spec.vertical_offset_m + spec.vertical_scale * f64::from(raw)) as f32;
                if h.is_finite() {
                    heights_m[z * side as usize + x] = h;
                    min_m = min_m.min(h);
                    max_m = max_m.max(h);
                } else {
                    null_count += 1;
                }
            }
        }
        null_count += u64::from(side) * u64::from(side) - u64::from(width) * u64::from(height);
        if min_m > max_m {
            log::warn!(
                "{}: every sample is null; the terrain draws nothing",
                path.display()
            );
            (min_m, max_m) = (0.0, 0.0);
        }
        Ok(Self {
            side,
            data_width: width,
            data_height: height,
            heights_m,
            spacing_m: spec.spacing_m,
            origin_m: spec.origin_m,
            min_m,
            max_m,
            null_count,
            provenance: Provenance {
                file_size: (width, height),
                spacing_from: "given".into(),
                ..Provenance::default()
            },
        })
    }

    /// Loads a heightmap from a file: the user's values where given, else the file's georeference.
    pub fn load(source: &HeightSource, options: &LoadOptions) -> Result<Self, HeightmapError> {
        let path = source.path();
        let grid = super::dem::read(source, options.max_samples)?;
        let (info, file_size, georef) = (grid.info.clone(), (grid.width, grid.height), grid.georef);
        let metric = metric::to_metric(
            path,
            grid,
            options.spacing_m.map(|s| (s, options.spacing_given_by)),
            options.max_samples,
        )?;
        let spec = HeightmapSpec {
            vertical_scale: options
                .vertical_scale
                .unwrap_or(metric.vertical_unit.map_or(1.0, |u| u.metres)),
            vertical_offset_m: options.vertical_offset_m.unwrap_or(0.0),
            spacing_m: metric.spacing_m,
            origin_m: options.origin_m,
            max_samples: options.max_samples,
        };
        let mut map =
            Self::from_samples(path, metric.width, metric.height, &metric.samples, &spec)?;
        map.provenance = Provenance {
            path: path.to_path_buf(),
            info,
            file_size,
            georef,
            spacing_from: metric.spacing_from,
            notes: metric.notes,
            frame: metric.frame,
        };
        Ok(map)
    }

    /// The summary line, then each assumption and bound the load made (printed by `render`/`view`).
    pub fn load_report(&self) -> Vec<String> {
        std::iter::once(self.summary())
            .chain(self.provenance.notes.iter().cloned())
            .collect()
    }

    /// Keeps the provenance of the map this one was resampled from, noting how.
    pub fn derived_from(mut self, source: &Heightmap, how: String) -> Self {
        self.provenance = source.provenance.clone();
        self.provenance.notes.push(how);
        self
    }

    /// Adds an assumption or bound the load report shows.
    pub fn add_note(&mut self, note: String) {
        self.provenance.notes.push(note);
    }

    /// What the map was read from and how its metres were found.
    pub fn provenance(&self) -> &Provenance {
        &self.provenance
    }

    /// One line for the load summary: size, spacing (and where it came from), extent and heights.
    pub fn summary(&self) -> String {
        let (w, h) = self.data_size();
        let e = self.data_extent_m();
        let (lo, hi) = self.height_range_m();
        format!(
            "terrain: {w}×{h} samples, spacing {:.3} × {:.3} m ({}), extent {:.2} × {:.2} km, heights {lo:.1}–{hi:.1} m",
            self.spacing_m.x,
            self.spacing_m.y,
            self.provenance.spacing_from,
            e.x / 1000.0,
            e.y / 1000.0
        )
    }

    /// Refuses heights and extents no real terrain has, saying what the scale and spacing made of
    /// the file (the decoders take any values; this is for a map about to be drawn).
    pub fn check_drawable(&self) -> Result<(), HeightmapError> {
        let bad = |detail: String| HeightmapError::BadSpec {
            path: self.provenance.path.clone(),
            detail,
        };
        let (lo, hi) = (self.min_m, self.max_m);
        if lo < -MAX_ABS_HEIGHT_M || hi > MAX_ABS_HEIGHT_M {
            return Err(bad(format!(
                "heights come to {lo} to {hi} m, beyond ±{MAX_ABS_HEIGHT_M} m: the vertical scale or offset is wrong for this file"
            )));
        }
        let extent = self.data_extent_m();
        if extent.max_element() > MAX_EXTENT_M {
            return Err(bad(format!(
                "spacing {} × {} m makes it {:.0} × {:.0} km, wider than {:.0} km (the Earth's circumference is 40,075 km)",
                self.spacing_m.x,
                self.spacing_m.y,
                extent.x / 1000.0,
                extent.y / 1000.0,
                MAX_EXTENT_M / 1000.0
            )));
        }
        Ok(())
    }

    /// Side of the padded square grid, `2^n + 1`.
    pub fn side(&self) -> u32 {
        self.side
    }
    /// Size of the real data inside the padded grid (columns, rows).
    pub fn data_size(&self) -> (u32, u32) {
        (self.data_width, self.data_height)
    }
    pub fn spacing_m(&self) -> DVec2 {
        self.spacing_m
    }
    pub fn origin_m(&self) -> DVec3 {
        self.origin_m
    }
    /// Moves the whole terrain (used to test large world coordinates).
    pub fn set_origin_m(&mut self, origin_m: DVec3) {
        self.origin_m = origin_m;
    }
    /// Lowest and highest non-null height, metres (0, 0 when all null).
    pub fn height_range_m(&self) -> (f32, f32) {
        (self.min_m, self.max_m)
    }
    /// Null samples in the padded grid (padding plus non-finite data).
    pub fn null_count(&self) -> u64 {
        self.null_count
    }
    /// Horizontal extent of the real data, metres (x, z).
    pub fn data_extent_m(&self) -> DVec2 {
        DVec2::new(
            f64::from(self.data_width.saturating_sub(1)),
            f64::from(self.data_height.saturating_sub(1)),
        ) * self.spacing_m
    }
    /// Height at grid sample (x, z), `None` for null or outside the grid.
    pub fn get(&self, x: u32, z: u32) -> Option<f32> {
        if x >= self.side || z >= self.side {
            return None;
        }
        let h = self.heights_m[z as usize * self.side as usize + x as usize];
        h.is_finite().then_some(h)
    }
    /// All samples row-major, NaN for null.
    pub fn raw_heights(&self) -> &[f32] {
        &self.heights_m
    }
    /// Changes non-null samples in place (site levelling), then refreshes the height range. `edit` gets
    /// the sample's grid (x, z) and its height; null samples are never passed and stay null.
    pub fn edit_heights(&mut self, mut edit: impl FnMut(u32, u32, &mut f32)) {
        let side = self.side as usize;
        let (mut min_m, mut max_m) = (f32::INFINITY, f32::NEG_INFINITY);
        for (i, h) in self.heights_m.iter_mut().enumerate() {
            if h.is_finite() {
                edit((i % side) as u32, (i / side) as u32, h);
                if !h.is_finite() {
                    *h = f32::NAN;
                    self.null_count += 1;
                    continue;
                }
                min_m = min_m.min(*h);
                max_m = max_m.max(*h);
            }
        }
        if min_m <= max_m {
            (self.min_m, self.max_m) = (min_m, max_m);
        }
    }
    /// World position of grid sample (x, z) at height `h`.
    pub fn world_position(&self, x: f64, z: f64, h: f64) -> DVec3 {
        self.origin_m + DVec3::new(x * self.spacing_m.x, h, z * self.spacing_m.y)
    }
    /// Bilinear height at a world (x, z); `None` where any of the four samples is null or outside.
    pub fn height_at_world(&self, x_m: f64, z_m: f64) -> Option<f64> {
        let gx = (x_m - self.origin_m.x) / self.spacing_m.x;
        let gz = (z_m - self.origin_m.z) / self.spacing_m.y;
        if !(gx >= 0.0 && gz >= 0.0) {
            return None;
        }
        let (x0, z0) = (gx.floor() as u32, gz.floor() as u32);
        let (fx, fz) = (gx - f64::from(x0), gz - f64::from(z0));
        let x1 = if fx > 0.0 { x0 + 1 } else { x0 };
        let z1 = if fz > 0.0 { z0 + 1 } else { z0 };
        let h = |x, z| self.get(x, z).map(f64::from);
        let (a, b, c, d) = (h(x0, z0)?, h(x1, z0)?, h(x0, z1)?, h(x1, z1)?);
        Some((a * (1.0 - fx) + b * fx) * (1.0 - fz) + (c * (1.0 - fx) + d * fx) * fz)
    }
}

/// A `side`² map with 1 m spacing at the origin, heights from `height(x, z)` (unit tests).
#[cfg(test)]
pub fn test_map(side: u32, height: impl Fn(u32, u32) -> f32) -> Heightmap {
    let samples: Vec<f32> = (0..side * side)
        .map(|i| height(i % side, i / side))
        .collect();
    let spec = HeightmapSpec {
        spacing_m: DVec2::splat(1.0),
        origin_m: DVec3::ZERO,
        ..Default::default()
    };
    Heightmap::from_samples(Path::new("test"), side, side, &samples, &spec)
        .unwrap_or_else(|e| panic!("{e}"))
}

/// The highest and lowest a terrain may reach, metres: Everest ten times exaggerated is 88 km, so a
/// height past this is a vertical scale or offset wrong for the file (drawn, it is all fog).
pub const MAX_ABS_HEIGHT_M: f32 = 100_000.0;

/// The widest a terrain may be, metres: more than the Earth's circumference (a world DEM fits).
pub const MAX_EXTENT_M: f64 = 5e7;

/// Refuses a spacing, scale, offset or origin that is not finite (or a spacing not above 0).
pub(crate) fn validate_spec(path: &Path, spec: &HeightmapSpec) -> Result<(), HeightmapError> {
    let bad = |detail: String| HeightmapError::BadSpec {
        path: path.to_path_buf(),
        detail,
    };
    if !(spec.spacing_m.x > 0.0 && spec.spacing_m.y > 0.0 && spec.spacing_m.is_finite()) {
        return Err(bad(format!(
            "horizontal spacing must be finite and > 0 m, got {:?}",
            spec.spacing_m
        )));
    }
    if !spec.vertical_scale.is_finite() || !spec.vertical_offset_m.is_finite() {
        return Err(bad("vertical scale and offset must be finite".into()));
    }
    if !spec.origin_m.is_finite() {
        return Err(bad("origin must be finite".into()));
    }
    Ok(())
}
