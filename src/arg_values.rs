//! Values the commands take as text, parsed and checked the same way by the CLI and the benchmark
//! (which sit side by side above the renderer).

use anyhow::{bail, Context, Result};

/// Parses `WIDTHxHEIGHT`.
pub fn parse_size(text: &str) -> Result<(u32, u32)> {
    let (w, h) = text
        .split_once(['x', 'X'])
        .with_context(|| format!("size {text:?} is not WIDTHxHEIGHT"))?;
    let w: u32 = w
        .trim()
        .parse()
        .with_context(|| format!("width in {text:?}"))?;
    let h: u32 = h
        .trim()
        .parse()
        .with_context(|| format!("height in {text:?}"))?;
    Ok((w, h))
}

/// `--fade-band`, refused outside 0..=1.
pub fn checked_fade_band(band: f32) -> Result<f32> {
    if !(0.0..=1.0).contains(&band) {
        bail!("--fade-band {band} must be between 0 and 1 (a fraction of τ)");
    }
    Ok(band)
}
