//! Terrarium and Terrain-RGB PNG tiles: 8-bit RGB(A) whose colours encode metres. The encoding is
//! always given by the user; a transparent pixel (alpha 0) is null.

use std::path::Path;

use super::gray_png::{decode, decode_err};
use super::{DemGrid, HeightmapError, RgbEncoding};

/// Metres a colour encodes.
pub fn decode_height(encoding: RgbEncoding, [r, g, b]: [u8; 3]) -> f64 {
    let (r, g, b) = (f64::from(r), f64::from(g), f64::from(b));
    match encoding {
        RgbEncoding::Terrarium => r * 256.0 + g + b / 256.0 - 32768.0,
        RgbEncoding::Mapbox => -10000.0 + (r * 65536.0 + g * 256.0 + b) * 0.1,
    }
}

pub(super) fn read(
    path: &Path,
    encoding: RgbEncoding,
    max_samples: u64,
) -> Result<DemGrid, HeightmapError> {
    let image = decode(path, max_samples)?;
    let (width, height) = (image.width(), image.height());
    let rgba = match image {
        image::DynamicImage::ImageRgb8(_) | image::DynamicImage::ImageRgba8(_) => {
            image.into_rgba8()
        }
        other => {
            return Err(decode_err(
                path,
                format!(
                    "colour type {:?}; an encoded DEM is 8-bit RGB or RGBA",
                    other.color()
                ),
            ))
        }
    };
    let samples: Vec<f32> = rgba
        .pixels()
        .map(|p| {
            if p.0[3] == 0 {
                f32::NAN
            } else {
                decode_height(encoding, [p.0[0], p.0[1], p.0[2]]) as f32
            }
        })
        .collect();
    let format = match encoding {
        RgbEncoding::Terrarium => "Terrarium PNG",
        RgbEncoding::Mapbox => "Terrain-RGB PNG",
    };
    Ok(DemGrid::plain(width, height, samples, format, "RGB 8-bit"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_colours() {
        // Terrarium: sea level is (128, 0, 0); Mapbox: 0 m is 100000 decimetres = (1, 134, 160).
        assert_eq!(decode_height(RgbEncoding::Terrarium, [128, 0, 0]), 0.0);
        assert_eq!(
            decode_height(RgbEncoding::Terrarium, [131, 232, 128]),
            1000.5
        );
        assert!((decode_height(RgbEncoding::Mapbox, [1, 134, 160]) - 0.0).abs() < 1e-9);
        assert!((decode_height(RgbEncoding::Mapbox, [1, 173, 176]) - 1000.0).abs() < 1e-9);
    }
}
