//! Range checks serde runs while it reads a scene file, so a bad value is refused with the file,
//! line and column before any work starts (and the message says what is allowed).

use serde::de::Error;
use serde::{Deserialize, Deserializer};

use crate::terrain::heightmap::{padded_side, DEFAULT_MAX_SAMPLES};

/// A direction `[x, y, z]`: finite and not the zero vector (it is normalised on use).
pub(super) fn direction<'de, D: Deserializer<'de>>(d: D) -> Result<Option<[f32; 3]>, D::Error> {
    let v = <[f32; 3]>::deserialize(d)?;
    let length = v.iter().map(|c| c * c).sum::<f32>().sqrt();
    if v.iter().all(|c| c.is_finite()) && length > 1e-6 {
        Ok(Some(v))
    } else {
        Err(D::Error::custom(format!(
            "must be a finite, non-zero direction [x, y, z] (it is normalised), not {v:?}"
        )))
    }
}

/// Metres above the ground for movers: finite, from −1,000 to 10,000.
pub(super) fn height_above_ground<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    let v = f64::deserialize(d)?;
    if v.is_finite() && (-1000.0..=10_000.0).contains(&v) {
        Ok(v)
    } else {
        Err(D::Error::custom(format!(
            "must be a finite height from -1000 to 10000 metres, not {v}"
        )))
    }
}

/// The fewest and most triangles a procedural tree may be asked for.
pub(super) const TREE_TRIANGLES: (u32, u32) = (100, 5_000_000);

/// A procedural tree's triangle budget, within [`TREE_TRIANGLES`].
pub(super) fn tree_triangles<'de, D: Deserializer<'de>>(d: D) -> Result<Option<u32>, D::Error> {
    let v = u32::deserialize(d)?;
    let (lo, hi) = TREE_TRIANGLES;
    if (lo..=hi).contains(&v) {
        Ok(Some(v))
    } else {
        Err(D::Error::custom(format!(
            "must be from {lo} to {hi} triangles, not {v}"
        )))
    }
}

/// An up-sampled terrain's side: at least 2, and a padded grid within the memory budget.
pub(super) fn upsample_side<'de, D: Deserializer<'de>>(d: D) -> Result<u32, D::Error> {
    let v = u32::deserialize(d)?;
    let padded = padded_side(v, v);
    let samples = padded * padded;
    if v >= 2 && samples <= DEFAULT_MAX_SAMPLES {
        return Ok(v);
    }
    if v < 2 {
        return Err(D::Error::custom(format!(
            "must be at least 2 samples, not {v}"
        )));
    }
    Err(D::Error::custom(format!(
        "{v} pads to a {padded}² grid: {samples} samples, {:.1} GB as f32, over the budget of {DEFAULT_MAX_SAMPLES} samples (8193 is the largest side that fits)",
        samples as f64 * 4.0 / 1e9
    )))
}
