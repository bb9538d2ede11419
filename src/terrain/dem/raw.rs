//! Headerless raw files: little-endian f32 or u16, row-major, with the size given by the user.

use std::path::Path;

use super::{check_dimensions, io_err, DemGrid, HeightmapError, RawFormat};

pub(super) fn read(
    path: &Path,
    format: RawFormat,
    width: u32,
    height: u32,
    max_samples: u64,
) -> Result<DemGrid, HeightmapError> {
    check_dimensions(path, width, height, max_samples)?;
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
    let (samples, sample_type): (Vec<f32>, &str) = match format {
        RawFormat::F32 => (
            bytes
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect(),
            "float32 little-endian",
        ),
        RawFormat::U16 => (
            bytes
                .chunks_exact(2)
                .map(|c| f32::from(u16::from_le_bytes([c[0], c[1]])))
                .collect(),
            "uint16 little-endian",
        ),
    };
    Ok(DemGrid::plain(width, height, samples, "raw", sample_type))
}
