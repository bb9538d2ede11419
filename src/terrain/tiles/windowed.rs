//! A TIFF DEM as rows for `tile`, read one chunk row at a time: a survey larger than memory (a 1 m
//! lidar grid of 20,000² samples is 1.6 GB as f32) is tiled in the memory of one strip or row of
//! tiles, placed and scaled exactly as [`Heightmap::load`](crate::terrain::heightmap::Heightmap::load)
//! would place and scale it.

use std::path::Path;
use std::sync::Mutex;

use glam::{DVec2, DVec3};

use super::source::HeightRows;
use crate::terrain::dem::check_dimensions;
use crate::terrain::dem::metric::header_to_metric;
use crate::terrain::dem::tiff_file::TiffWindow;
use crate::terrain::heightmap::{
    validate_spec, HeightmapError, HeightmapSpec, LoadOptions, MAX_ABS_HEIGHT_M, MAX_EXTENT_M,
};

/// The largest grid `tile` cuts (the 1,048,577² `--upsample` allows): its node bounds are held
/// while tiling.
const MAX_TILED_SAMPLES: u64 = 1_048_577 * 1_048_577;

/// A TIFF DEM read in windows.
pub struct WindowedDem {
    state: Mutex<WindowState>,
    size: (u32, u32),
    /// Whether the file's columns run east to west and its rows south to north (it is read
    /// north-up, west first, as the in-memory path flips it).
    flip: (bool, bool),
    spacing_m: DVec2,
    origin_m: DVec3,
    vertical_scale: f64,
    vertical_offset_m: f64,
    summary: String,
    path: std::path::PathBuf,
    pub notes: Vec<String>,
}

struct WindowState {
    window: TiffWindow,
    /// The chunk row last read and its samples.
    cached: Option<(u32, Vec<f32>)>,
    /// The first read that failed (its rows were left null; the run stops at that band).
    error: Option<String>,
}

impl WindowedDem {
    /// Opens a TIFF for windowed reading; `None` where it must be held whole (a geographic grid,
    /// which is reprojected).
    pub fn open(path: &Path, options: &LoadOptions) -> Result<Option<Self>, HeightmapError> {
        let window = TiffWindow::open(path)?;
        let header = window.header.clone();
        let (width, height) = (header.width, header.height);
        check_dimensions(path, width, height, MAX_TILED_SAMPLES)?;
        let georef = header.georef;
        let (format, layout) = (header.info.format, header.info.layout.clone());
        let given = options.spacing_m.map(|s| (s, options.spacing_given_by));
        let Some(metric) = header_to_metric(path, header, given)? else {
            return Ok(None);
        };
        let flip = georef.map_or((false, false), |g| (g.step.x < 0.0, g.step.y > 0.0));
        let vertical_scale = options
            .vertical_scale
            .unwrap_or(metric.vertical_unit.map_or(1.0, |u| u.metres));
        let spec = HeightmapSpec {
            vertical_scale,
            vertical_offset_m: options.vertical_offset_m.unwrap_or(0.0),
            spacing_m: metric.spacing_m,
            origin_m: options.origin_m,
            max_samples: MAX_TILED_SAMPLES,
        };
        validate_spec(path, &spec)?;
        let extent = metric.spacing_m * DVec2::new(f64::from(width - 1), f64::from(height - 1));
        if extent.max_element() > MAX_EXTENT_M {
            return Err(HeightmapError::BadSpec {
                path: path.to_path_buf(),
                detail: format!(
                    "spacing {} × {} m makes it {:.0} × {:.0} km, wider than {:.0} km",
                    spec.spacing_m.x,
                    spec.spacing_m.y,
                    extent.x / 1000.0,
                    extent.y / 1000.0,
                    MAX_EXTENT_M / 1000.0
                ),
            });
        }
        let summary = format!(
            "{}: {width}×{height} samples ({format}, {layout}), spacing {:.3} × {:.3} m ({}), read a chunk row at a time",
            path.display(),
            metric.spacing_m.x,
            metric.spacing_m.y,
            metric.spacing_from
        );
        Ok(Some(Self {
            state: Mutex::new(WindowState {
                window,
                cached: None,
                error: None,
            }),
            size: (width, height),
            flip,
            spacing_m: metric.spacing_m,
            origin_m: spec.origin_m,
            vertical_scale,
            vertical_offset_m: spec.vertical_offset_m,
            summary,
            path: path.to_path_buf(),
            notes: metric.notes,
        }))
    }
}

impl HeightRows for WindowedDem {
    fn data_size(&self) -> (u32, u32) {
        self.size
    }
    fn spacing_m(&self) -> DVec2 {
        self.spacing_m
    }
    fn origin_m(&self) -> DVec3 {
        self.origin_m
    }
    fn describe(&self) -> String {
        self.summary.clone()
    }
    fn read_row(&self, z: u32, out: &mut [f32]) {
        let file_row = if self.flip.1 { self.size.1 - 1 - z } else { z };
        let mut state = self.state.lock().unwrap_or_else(|e| e.into_inner());
        let per_chunk = state.window.rows_per_chunk();
        let r = file_row / per_chunk;
        if state.cached.as_ref().is_none_or(|(cached, _)| *cached != r) {
            match state.window.read_chunk_row(r) {
                Ok(samples) => state.cached = Some((r, samples)),
                Err(e) => {
                    state.error.get_or_insert(e.to_string());
                    out.fill(f32::NAN);
                    return;
                }
            }
        }
        let Some((_, samples)) = &state.cached else {
            return;
        };
        let width = self.size.0 as usize;
        let start = (file_row - r * per_chunk) as usize * width;
        let row = &samples[start..start + width];
        for (x, h) in out.iter_mut().enumerate() {
            let raw = if self.flip.0 {
                row[width - 1 - x]
            } else {
                row[x]
            };
            // As the in-memory loader stores them: what is not finite is null.
            let m = (self.vertical_offset_m + self.vertical_scale * f64::from(raw)) as f32;
            *h = if m.is_finite() { m } else { f32::NAN };
        }
        if let Some(h) = out.iter().find(|h| h.abs() > MAX_ABS_HEIGHT_M) {
            state.error.get_or_insert(format!(
                "{}: row {z} has a height of {h} m, beyond ±{MAX_ABS_HEIGHT_M} m: the vertical scale or offset is wrong for this file (or it has an undeclared nodata value)",
                self.path.display()
            ));
        }
    }

    fn parallel_rows(&self) -> bool {
        false
    }
    fn check(&self) -> anyhow::Result<()> {
        let state = self.state.lock().unwrap_or_else(|e| e.into_inner());
        match &state.error {
            Some(e) => anyhow::bail!("{e}"),
            None => Ok(()),
        }
    }
}
