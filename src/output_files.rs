//! Files a command writes for the user: timestamped names that never replace an existing file, and
//! PNGs written through a temporary file. Below every command (render, bench, sweep, the viewer).

use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use anyhow::{Context, Result};

/// `PREFIX-YYYYMMDD-HHMMSS` for now (UTC).
pub fn timestamp_stem(prefix: &str) -> String {
    let secs = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (y, m, d) = civil_from_days((secs / 86_400) as i64);
    let t = secs % 86_400;
    format!(
        "{prefix}-{y:04}{m:02}{d:02}-{:02}{:02}{:02}",
        t / 3600,
        t / 60 % 60,
        t % 60
    )
}

/// Where the viewer saves screenshots and recorded paths unless told: the user's pictures folder
/// (`~/Pictures/heritage-lod` where the desktop names one), else their data folder
/// (`~/.local/share/heritage-lod/captures`), else `./captures` — never loose files in the current
/// folder, which is often a source tree.
pub fn default_captures_dir() -> PathBuf {
    dirs::picture_dir()
        .map(|d| d.join("heritage-lod"))
        .or_else(|| dirs::data_dir().map(|d| d.join("heritage-lod").join("captures")))
        .unwrap_or_else(|| PathBuf::from("captures"))
}

/// `DIR/PREFIX-YYYYMMDD-HHMMSS.EXT` (UTC), with `-2`, `-3`, … added until the name is free.
pub fn timestamped_path(dir: &Path, prefix: &str, ext: &str) -> PathBuf {
    let stem = timestamp_stem(prefix);
    let mut path = dir.join(format!("{stem}.{ext}"));
    let mut n = 2;
    while path.exists() {
        path = dir.join(format!("{stem}-{n}.{ext}"));
        n += 1;
    }
    path
}

/// Gregorian date of a day count since 1970-01-01 (Howard Hinnant's algorithm).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (yoe + era * 400 + i64::from(m <= 2), m, d)
}

/// Writes a PNG through a temporary file, so a failure leaves no partial output.
pub fn save_png_atomically(image: &image::RgbaImage, out: &Path) -> Result<()> {
    let tmp = out.with_extension("png.partial");
    image
        .save_with_format(&tmp, image::ImageFormat::Png)
        .with_context(|| format!("{}: cannot write PNG", tmp.display()))?;
    std::fs::rename(&tmp, out).with_context(|| format!("{}: cannot write", out.display()))?;
    Ok(())
}

/// Refuses to go on when `path` exists and the user did not ask to replace it.
pub fn refuse_existing(path: &Path, overwrite: bool) -> Result<()> {
    if path.exists() && !overwrite {
        anyhow::bail!(
            "{}: already exists; pass --overwrite to replace it",
            path.display()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::civil_from_days;

    #[test]
    fn day_counts_become_dates() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(20_434), (2025, 12, 12));
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
    }
}
