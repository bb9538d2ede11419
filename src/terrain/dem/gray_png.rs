//! 8- and 16-bit grayscale PNG heightmaps (raw integer values; the sidecar or flags give their scale).

use std::path::Path;

use super::{check_dimensions, io_err, DemGrid, HeightmapError};

/// Opens a PNG (or any image the `image` crate recognises by content), header read only.
pub(super) fn open(
    path: &Path,
) -> Result<image::ImageReader<std::io::BufReader<std::fs::File>>, HeightmapError> {
    image::ImageReader::open(path)
        .map_err(io_err(path))?
        .with_guessed_format()
        .map_err(io_err(path))
}

pub(super) fn decode_err(path: &Path, error: impl std::fmt::Display) -> HeightmapError {
    HeightmapError::Decode {
        path: path.to_path_buf(),
        format: "PNG",
        detail: error.to_string(),
    }
}

/// Decodes the image after checking its header's size against the budget.
pub(super) fn decode(path: &Path, max_samples: u64) -> Result<image::DynamicImage, HeightmapError> {
    let (width, height) = open(path)?
        .into_dimensions()
        .map_err(|e| decode_err(path, e))?;
    check_dimensions(path, width, height, max_samples)?;
    let mut reader = open(path)?;
    reader.no_limits();
    reader.decode().map_err(|e| decode_err(path, e))
}

pub(super) fn read(path: &Path, max_samples: u64) -> Result<DemGrid, HeightmapError> {
    let image = decode(path, max_samples)?;
    let (width, height) = (image.width(), image.height());
    let (samples, sample_type): (Vec<f32>, &str) = match image {
        image::DynamicImage::ImageLuma8(img) => {
            (img.into_raw().into_iter().map(f32::from).collect(), "uint8")
        }
        image::DynamicImage::ImageLuma16(img) => (
            img.into_raw().into_iter().map(f32::from).collect(),
            "uint16",
        ),
        other => {
            return Err(HeightmapError::NotGrayscale {
                path: path.to_path_buf(),
                detail: format!("colour type is {:?}", other.color()),
            })
        }
    };
    Ok(DemGrid::plain(width, height, samples, "PNG", sample_type))
}
