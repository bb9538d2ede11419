//! Heightmap ingest: PNG, TIFF and raw files become a square (2^n+1)² grid of heights in metres,
//! padded with **null** samples (no height) that draw nothing.
//!
//! Value rule: `height_m = vertical_offset_m + vertical_scale · raw`, where `raw` is the stored integer
//! (0..255 for 8-bit, 0..65535 for 16-bit) or float. Nothing is normalised: the scene or CLI says what a
//! raw unit means, so an 8-bit and a 16-bit file of the same raw values give the same heights.
//! Colour PNGs are **rejected**, not converted by luminance: a colour-coded map read as luminance gives
//! silently wrong heights. Non-finite float samples and a TIFF's declared GDAL nodata value are null.

use std::io::BufReader;
use std::path::{Path, PathBuf};

use glam::{DVec2, DVec3};

/// Default memory budget for the padded height grid: 2^28 samples (1 GiB of `f32`), i.e. 16385² fits.
pub const DEFAULT_MAX_SAMPLES: u64 = 1 << 28;

/// How raw samples become metres and where the grid sits in the world.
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

/// Sample layout of a headerless raw file (little-endian, row-major, row 0 first).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RawFormat {
    F32,
    U16,
}

/// Where heights come from.
#[derive(Clone, Debug, PartialEq)]
pub enum HeightSource {
    /// PNG or TIFF, chosen by extension.
    Image(PathBuf),
    Raw {
        path: PathBuf,
        format: RawFormat,
        width: u32,
        height: u32,
    },
}

/// A heightmap failed to load; every message names the file.
#[derive(Debug, thiserror::Error)]
pub enum HeightmapError {
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: not a valid {format} file: {detail}")]
    Decode {
        path: PathBuf,
        format: &'static str,
        detail: String,
    },
    #[error("{path}: {detail}; heightmaps must be single-channel grayscale (colour is rejected, not converted, so colour-coded maps are never read as wrong heights)")]
    NotGrayscale { path: PathBuf, detail: String },
    #[error("{path}: image is {width}x{height}; a heightmap needs at least one sample")]
    Empty {
        path: PathBuf,
        width: u32,
        height: u32,
    },
    #[error(
        "{path}: raw {format:?} {width}x{height} needs {expected} bytes but the file has {actual}"
    )]
    RawSize {
        path: PathBuf,
        format: RawFormat,
        width: u32,
        height: u32,
        expected: u64,
        actual: u64,
    },
    #[error("{path}: {width}x{height} pads to {side}x{side} = {samples} samples ({bytes} bytes), over the budget of {max_samples} samples")]
    TooLarge {
        path: PathBuf,
        width: u32,
        height: u32,
        side: u64,
        samples: u64,
        bytes: u64,
        max_samples: u64,
    },
    #[error("{path}: unsupported extension (use .png, .tif/.tiff, or raw with an explicit format and size)")]
    UnknownFormat { path: PathBuf },
    #[error("{path}: invalid spec: {detail}")]
    BadSpec { path: PathBuf, detail: String },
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
}

/// Smallest `2^n + 1 >= max(width, height)`, at least 2.
pub fn padded_side(width: u32, height: u32) -> u64 {
    let need = u64::from(width.max(height)).max(2);
    (need - 1).next_power_of_two() + 1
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
        check_dimensions(path, width, height, spec)?;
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
        })
    }

    /// Loads a heightmap from a file.
    pub fn load(source: &HeightSource, spec: &HeightmapSpec) -> Result<Self, HeightmapError> {
        match source {
            HeightSource::Image(path) => {
                let ext = path
                    .extension()
                    .and_then(|e| e.to_str())
                    .map(str::to_ascii_lowercase);
                match ext.as_deref() {
                    Some("png") => load_png(path, spec),
                    Some("tif") | Some("tiff") => load_tiff(path, spec),
                    _ => Err(HeightmapError::UnknownFormat { path: path.clone() }),
                }
            }
            HeightSource::Raw {
                path,
                format,
                width,
                height,
            } => load_raw(path, *format, *width, *height, spec),
        }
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

fn validate_spec(path: &Path, spec: &HeightmapSpec) -> Result<(), HeightmapError> {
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

/// Rejects empty maps and maps over the memory budget before anything large is allocated.
fn check_dimensions(
    path: &Path,
    width: u32,
    height: u32,
    spec: &HeightmapSpec,
) -> Result<(), HeightmapError> {
    if width == 0 || height == 0 {
        return Err(HeightmapError::Empty {
            path: path.to_path_buf(),
            width,
            height,
        });
    }
    let side = padded_side(width, height);
    let samples = side * side;
    if samples > spec.max_samples || side > u64::from(u32::MAX) {
        return Err(HeightmapError::TooLarge {
            path: path.to_path_buf(),
            width,
            height,
            side,
            samples,
            bytes: samples * 4,
            max_samples: spec.max_samples,
        });
    }
    Ok(())
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> HeightmapError + '_ {
    move |source| HeightmapError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn load_png(path: &Path, spec: &HeightmapSpec) -> Result<Heightmap, HeightmapError> {
    let decode_err = |detail: String| HeightmapError::Decode {
        path: path.to_path_buf(),
        format: "PNG",
        detail,
    };
    let open = || {
        image::ImageReader::open(path)
            .map_err(io_err(path))
            .map(|r| r.with_guessed_format())?
            .map_err(io_err(path))
    };
    let (width, height) = open()?
        .into_dimensions()
        .map_err(|e| decode_err(e.to_string()))?;
    check_dimensions(path, width, height, spec)?;
    let mut reader = open()?;
    reader.no_limits();
    let image = reader.decode().map_err(|e| decode_err(e.to_string()))?;
    let samples: Vec<f32> = match image {
        image::DynamicImage::ImageLuma8(img) => img.into_raw().into_iter().map(f32::from).collect(),
        image::DynamicImage::ImageLuma16(img) => {
            img.into_raw().into_iter().map(f32::from).collect()
        }
        other => {
            return Err(HeightmapError::NotGrayscale {
                path: path.to_path_buf(),
                detail: format!("colour type is {:?}", other.color()),
            })
        }
    };
    Heightmap::from_samples(path, width, height, &samples, spec)
}

fn load_tiff(path: &Path, spec: &HeightmapSpec) -> Result<Heightmap, HeightmapError> {
    let decode_err = |detail: String| HeightmapError::Decode {
        path: path.to_path_buf(),
        format: "TIFF",
        detail,
    };
    let file = std::fs::File::open(path).map_err(io_err(path))?;
    let mut decoder =
        tiff::decoder::Decoder::new(BufReader::new(file)).map_err(|e| decode_err(e.to_string()))?;
    let (width, height) = decoder
        .dimensions()
        .map_err(|e| decode_err(e.to_string()))?;
    check_dimensions(path, width, height, spec)?;
    let colortype = decoder.colortype().map_err(|e| decode_err(e.to_string()))?;
    let unsupported = |what: String| HeightmapError::NotGrayscale {
        path: path.to_path_buf(),
        detail: what,
    };
    match colortype {
        tiff::ColorType::Gray(16) | tiff::ColorType::Gray(32) | tiff::ColorType::Gray(8) => {}
        other => {
            return Err(unsupported(format!(
                "TIFF colour type {other:?} is not supported"
            )))
        }
    }
    let nodata = decoder
        .find_tag(tiff::tags::Tag::GdalNodata)
        .ok()
        .flatten()
        .and_then(|v| v.into_string().ok())
        .and_then(|s| s.trim_matches(char::from(0)).trim().parse::<f64>().ok());
    let result = decoder
        .read_image()
        .map_err(|e| decode_err(e.to_string()))?;
    let mut samples: Vec<f32> = match result {
        tiff::decoder::DecodingResult::U8(v) => v.into_iter().map(f32::from).collect(),
        tiff::decoder::DecodingResult::U16(v) => v.into_iter().map(f32::from).collect(),
        tiff::decoder::DecodingResult::F32(v) => v,
        _ => {
            return Err(unsupported(
                "TIFF sample format is not 8/16-bit unsigned or 32-bit float".into(),
            ))
        }
    };
    if let Some(nodata) = nodata {
        let nodata = nodata as f32;
        for s in &mut samples {
            if *s == nodata {
                *s = f32::NAN;
            }
        }
    }
    if samples.len() != width as usize * height as usize {
        return Err(decode_err(format!(
            "decoded {} samples, expected {}x{}",
            samples.len(),
            width,
            height
        )));
    }
    Heightmap::from_samples(path, width, height, &samples, spec)
}

fn load_raw(
    path: &Path,
    format: RawFormat,
    width: u32,
    height: u32,
    spec: &HeightmapSpec,
) -> Result<Heightmap, HeightmapError> {
    check_dimensions(path, width, height, spec)?;
    let bytes_per_sample = match format {
        RawFormat::F32 => 4,
        RawFormat::U16 => 2,
    };
    let expected = u64::from(width) * u64::from(height) * bytes_per_sample;
    let actual = std::fs::metadata(path).map_err(io_err(path))?.len();
    if actual != expected {
        return Err(HeightmapError::RawSize {
            path: path.to_path_buf(),
            format,
            width,
            height,
            expected,
            actual,
        });
    }
    let bytes = std::fs::read(path).map_err(io_err(path))?;
    let samples: Vec<f32> = match format {
        RawFormat::F32 => bytes
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect(),
        RawFormat::U16 => bytes
            .chunks_exact(2)
            .map(|c| f32::from(u16::from_le_bytes([c[0], c[1]])))
            .collect(),
    };
    Heightmap::from_samples(path, width, height, &samples, spec)
}
