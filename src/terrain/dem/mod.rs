//! Elevation files into a grid of raw samples and what the file says about where they lie.
//!
//! Every reader returns a [`DemGrid`]: row-major samples (NaN = null: nodata, voids, non-finite), the
//! file's georeference if it has one, and a description for `inspect`. [`metric`] then turns a
//! georeferenced grid into metres (converting units, reprojecting geographic grids); the heightmap
//! applies scale, offset and padding. Readers never guess a unit: what the file does not say is
//! said on stderr as an assumption, or refused.

pub mod ascii_grid;
pub mod ellipsoid;
pub mod encoded_png;
pub mod geokeys;
pub mod georef;
pub mod gray_png;
pub mod hgt;
pub mod metric;
pub mod raw;
pub mod tiff_file;

use std::path::{Path, PathBuf};

use georef::Georef;

/// Default memory budget for the padded height grid: 2^28 samples (1 GiB of `f32`): 8193² fits,
/// 16385² is just over (and over the 16384-texel texture side of most adapters too).
pub const DEFAULT_MAX_SAMPLES: u64 = 1 << 28;

/// Sample layout of a headerless raw file (little-endian, row-major, row 0 first).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RawFormat {
    F32,
    U16,
}

/// How an RGB PNG encodes heights; never guessed, since a wrong guess gives wrong heights silently.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RgbEncoding {
    /// Mapzen/AWS Terrarium: `h = R·256 + G + B/256 − 32768` metres.
    Terrarium,
    /// Mapbox Terrain-RGB: `h = −10000 + (R·65536 + G·256 + B)·0.1` metres.
    Mapbox,
}

/// Where heights come from.
#[derive(Clone, Debug, PartialEq)]
pub enum HeightSource {
    /// A file whose format its extension names: `.png`, `.tif`/`.tiff`, `.hgt`, `.asc`.
    Image(PathBuf),
    /// An RGB PNG whose colours encode heights.
    Encoded {
        path: PathBuf,
        encoding: RgbEncoding,
    },
    Raw {
        path: PathBuf,
        format: RawFormat,
        width: u32,
        height: u32,
    },
}

impl HeightSource {
    pub fn path(&self) -> &Path {
        match self {
            HeightSource::Image(path)
            | HeightSource::Encoded { path, .. }
            | HeightSource::Raw { path, .. } => path,
        }
    }
}

/// What a file held, before units and scale are applied.
#[derive(Clone, Debug)]
pub struct DemGrid {
    pub width: u32,
    pub height: u32,
    /// Row-major, row 0 first as stored; NaN for null.
    pub samples: Vec<f32>,
    pub georef: Option<Georef>,
    pub info: DemInfo,
}

impl DemGrid {
    /// A grid with no georeference and no nodata value (PNGs, raw files); nulls are counted.
    pub(crate) fn plain(
        width: u32,
        height: u32,
        samples: Vec<f32>,
        format: &'static str,
        sample_type: &str,
    ) -> Self {
        let null_samples = count_nulls(&samples);
        Self {
            width,
            height,
            samples,
            georef: None,
            info: DemInfo {
                format,
                sample_type: sample_type.into(),
                null_samples,
                ..DemInfo::default()
            },
        }
    }
}

/// How the file stores its samples (for `inspect` and messages).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DemInfo {
    /// "GeoTIFF", "SRTM .hgt", "Esri ASCII grid", "PNG", "Terrarium PNG", "raw".
    pub format: &'static str,
    /// e.g. "int16", "float32".
    pub sample_type: String,
    /// e.g. "LZW, predictor 2, tiles 256×256, BigTIFF"; empty where it does not apply.
    pub layout: String,
    /// The file's nodata value, if it declares one.
    pub nodata: Option<f64>,
    /// Samples the file marks null (nodata, voids, non-finite).
    pub null_samples: u64,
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
    #[error("{path}:{line}: {detail}")]
    Text {
        path: PathBuf,
        line: usize,
        detail: String,
    },
    #[error("{path}: {detail}; heightmaps must be single-channel grayscale (colour is rejected, not converted, so colour-coded maps are never read as wrong heights; an RGB-encoded DEM needs --encoding terrarium|mapbox)")]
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
    #[error("{path}: unsupported extension (use .png, .tif/.tiff, .hgt, .asc, or raw with an explicit format and size)")]
    UnknownFormat { path: PathBuf },
    #[error("{path}: georeference: {detail}")]
    Georef { path: PathBuf, detail: String },
    #[error("{path}: invalid spec: {detail}")]
    BadSpec { path: PathBuf, detail: String },
}

/// Smallest `2^n + 1 >= max(width, height)`, at least 2.
pub fn padded_side(width: u32, height: u32) -> u64 {
    let need = u64::from(width.max(height)).max(2);
    (need - 1).next_power_of_two() + 1
}

/// Rejects empty maps and maps over the memory budget before anything large is allocated.
pub fn check_dimensions(
    path: &Path,
    width: u32,
    height: u32,
    max_samples: u64,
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
    if samples > max_samples || side > u64::from(u32::MAX) {
        return Err(HeightmapError::TooLarge {
            path: path.to_path_buf(),
            width,
            height,
            side,
            samples,
            bytes: samples * 4,
            max_samples,
        });
    }
    Ok(())
}

/// Reads a file's samples and georeference, refusing sizes over `max_samples` before decoding.
pub fn read(source: &HeightSource, max_samples: u64) -> Result<DemGrid, HeightmapError> {
    match source {
        HeightSource::Image(path) => {
            let ext = path
                .extension()
                .and_then(|e| e.to_str())
                .map(str::to_ascii_lowercase);
            match ext.as_deref() {
                Some("png") => gray_png::read(path, max_samples),
                Some("tif") | Some("tiff") => tiff_file::read(path, max_samples),
                Some("hgt") => hgt::read(path, max_samples),
                Some("asc") => ascii_grid::read(path, max_samples),
                _ => Err(HeightmapError::UnknownFormat { path: path.clone() }),
            }
        }
        HeightSource::Encoded { path, encoding } => encoded_png::read(path, *encoding, max_samples),
        HeightSource::Raw {
            path,
            format,
            width,
            height,
        } => raw::read(path, *format, *width, *height, max_samples),
    }
}

pub(crate) fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> HeightmapError + '_ {
    move |source| HeightmapError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Counts the null (non-finite) samples.
pub(crate) fn count_nulls(samples: &[f32]) -> u64 {
    samples.iter().filter(|s| !s.is_finite()).count() as u64
}
