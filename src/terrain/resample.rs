//! Bilinear up-sampling of a heightmap onto a finer grid covering the same ground. It adds no detail:
//! the result is the real data, smoothly interpolated, and is labelled as such wherever it is shown.
//! (Up-sampling with synthetic detail below the data's resolution is `detail.rs`.)

use std::path::Path;

use super::heightmap::{Heightmap, HeightmapError, HeightmapSpec};

/// Resamples the real data of `source` onto a `side × side` grid over the same extent (the longer axis
/// spans the grid; the shorter one is padded with nulls as usual). Samples whose four neighbours are
/// not all non-null become null.
pub fn bilinear_upsample(source: &Heightmap, side: u32) -> Result<Heightmap, HeightmapError> {
    let (w, h) = source.data_size();
    let side = side.max(2);
    let scale = f64::from(w.max(h).max(2) - 1) / f64::from(side - 1);
    let spacing = source.spacing_m() * scale;
    let cols = ((f64::from(w - 1) / scale).floor() as u32 + 1).min(side);
    let rows = ((f64::from(h - 1) / scale).floor() as u32 + 1).min(side);
    let origin = source.origin_m();
    let mut samples = Vec::with_capacity(cols as usize * rows as usize);
    for z in 0..rows {
        for x in 0..cols {
            let wx = origin.x + f64::from(x) * spacing.x;
            let wz = origin.z + f64::from(z) * spacing.y;
            samples.push(
                source
                    .height_at_world(wx, wz)
                    .map_or(f32::NAN, |v| v as f32),
            );
        }
    }
    let spec = HeightmapSpec {
        spacing_m: spacing,
        origin_m: origin,
        ..HeightmapSpec::default()
    };
    Heightmap::from_samples(Path::new("bilinear-upsampled"), cols, rows, &samples, &spec)
}
