//! SRTM / NASADEM `.hgt` tiles: a square of big-endian int16 heights in metres (1201² at 3″, 3601² at
//! 1″), −32768 for voids, point-registered on whole degrees; the position is in the file name
//! (`N36W085.hgt`: its south-west corner at 36° N, 85° W).

use std::path::Path;

use glam::DVec2;

use super::georef::{Crs, Georef, METRE};
use super::{check_dimensions, count_nulls, io_err, DemGrid, DemInfo, HeightmapError};

const VOID: i16 = -32768;

/// The south-west corner (longitude, latitude) a tile's name gives, e.g. `N36W085` → (−85, 36).
pub fn corner_from_name(name: &str) -> Option<DVec2> {
    let stem: String = name
        .chars()
        .take(7)
        .collect::<String>()
        .to_ascii_uppercase();
    let b = stem.as_bytes();
    if b.len() != 7 {
        return None;
    }
    let lat: f64 = stem.get(1..3)?.parse().ok()?;
    let lon: f64 = stem.get(4..7)?.parse().ok()?;
    let lat = match b[0] {
        b'N' => lat,
        b'S' => -lat,
        _ => return None,
    };
    let lon = match b[3] {
        b'E' => lon,
        b'W' => -lon,
        _ => return None,
    };
    (lat.abs() <= 90.0 && lon.abs() <= 180.0).then_some(DVec2::new(lon, lat))
}

pub(super) fn read(path: &Path, max_samples: u64) -> Result<DemGrid, HeightmapError> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let corner = corner_from_name(&name).ok_or_else(|| HeightmapError::Georef {
        path: path.to_path_buf(),
        detail:
            "an .hgt tile's position comes from its name, which must start like N36W085 or S12E034"
                .into(),
    })?;
    let len = std::fs::metadata(path).map_err(io_err(path))?.len();
    let side: u32 = match len {
        l if l == 1201 * 1201 * 2 => 1201,
        l if l == 3601 * 3601 * 2 => 3601,
        l => {
            return Err(HeightmapError::Decode {
                path: path.to_path_buf(),
                format: "SRTM .hgt",
                detail: format!(
                    "{l} bytes; a 3″ tile has {} and a 1″ tile {}",
                    1201 * 1201 * 2,
                    3601 * 3601 * 2
                ),
            })
        }
    };
    check_dimensions(path, side, side, max_samples)?;
    let bytes = std::fs::read(path).map_err(io_err(path))?;
    let samples: Vec<f32> = bytes
        .chunks_exact(2)
        .map(|c| match i16::from_be_bytes([c[0], c[1]]) {
            VOID => f32::NAN,
            h => f32::from(h),
        })
        .collect();
    let step = 1.0 / f64::from(side - 1);
    let null_samples = count_nulls(&samples);
    Ok(DemGrid {
        width: side,
        height: side,
        samples,
        georef: Some(Georef {
            crs: Crs::Geographic { epsg: Some(4326) },
            unit: METRE,
            vertical_unit: Some(METRE),
            sample0: corner + DVec2::new(0.0, 1.0),
            step: DVec2::new(step, -step),
            pixel_is_point: true,
        }),
        info: DemInfo {
            format: "SRTM .hgt",
            sample_type: format!("int16 big-endian, {}″", if side == 1201 { 3 } else { 1 }),
            layout: String::new(),
            nodata: Some(f64::from(VOID)),
            null_samples,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_give_the_south_west_corner() {
        assert_eq!(
            corner_from_name("N36W085.hgt"),
            Some(DVec2::new(-85.0, 36.0))
        );
        assert_eq!(
            corner_from_name("s12e034.SRTMGL1.hgt"),
            Some(DVec2::new(34.0, -12.0))
        );
        assert_eq!(corner_from_name("tile.hgt"), None);
        assert_eq!(corner_from_name("N95W000.hgt"), None);
    }
}
