//! Image error of a render against a reference of the same view: PSNR, mean absolute error, the
//! share of visibly different pixels, and FLIP (NVIDIA's perceptual difference, through the
//! `nv-flip` crate, which builds the reference C++ implementation).

use anyhow::{bail, Result};
use image::RgbaImage;

/// A pixel differs *visibly* when a colour channel differs by more than this (of 255): about 3 %,
/// the step a viewer notices on smooth mid-tones (sRGB's just-noticeable step is 1–2 %).
pub const VISIBLE_STEP: u8 = 8;

/// The errors of one image against its reference. Colour channels only (alpha is ignored).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ImageError {
    /// Mean squared error over RGB samples (0..255 scale).
    pub mse: f64,
    /// Peak signal-to-noise ratio over RGB, dB (infinite when identical).
    pub psnr_db: f64,
    /// Mean absolute difference per channel, 0..1.
    pub mean_abs_error: f64,
    /// Pixels with a channel off by more than [`VISIBLE_STEP`], as a fraction of all.
    pub visible_fraction: f64,
    /// Pixels with any channel different at all.
    pub differing_pixels: u64,
    /// Mean of the FLIP error map (0 identical .. 1), at [`nv_flip::DEFAULT_PIXELS_PER_DEGREE`]
    /// (a 0.7 m viewing distance from a 24" 4K monitor, FLIP's default).
    pub flip_mean: f64,
}

/// What `compare` compares, and where its error map goes.
pub struct CompareConfig {
    pub reference: std::path::PathBuf,
    pub test: std::path::PathBuf,
    pub diff: Option<std::path::PathBuf>,
    pub overwrite: bool,
}

/// Prints the errors of the PNG `test` against the PNG `reference` (and writes the FLIP map).
pub fn run_compare(config: &CompareConfig) -> Result<()> {
    if let Some(diff) = &config.diff {
        crate::output_files::refuse_existing(diff, config.overwrite)?;
    }
    let load = |path: &std::path::Path| -> Result<RgbaImage> {
        let image = image::open(path)
            .map_err(|e| anyhow::anyhow!("{}: cannot read the image: {e}", path.display()))?;
        Ok(image.to_rgba8())
    };
    let (reference, test) = (load(&config.reference)?, load(&config.test)?);
    let error = image_error(&reference, &test)?;
    if let Some(diff) = &config.diff {
        let map = flip_map(&reference, &test);
        let grey = RgbaImage::from_fn(reference.width(), reference.height(), |x, y| {
            let v = map[(y * reference.width() + x) as usize].clamp(0.0, 1.0);
            let g = (v * 255.0).round() as u8;
            image::Rgba([g, g, g, 255])
        });
        crate::output_files::save_png_atomically(&grey, diff)?;
    }
    println!(
        "FLIP {:.5}, PSNR {:.2} dB, mean absolute error {:.5}, visibly different pixels {:.3} % ({} differ at all)",
        error.flip_mean,
        error.psnr_db,
        error.mean_abs_error,
        100.0 * error.visible_fraction,
        error.differing_pixels
    );
    Ok(())
}

/// The errors of `test` against `reference` (same size).
pub fn image_error(reference: &RgbaImage, test: &RgbaImage) -> Result<ImageError> {
    let mut error = pixel_error(reference, test)?;
    error.flip_mean = flip_mean(reference, test);
    Ok(error)
}

/// PSNR, mean absolute error and differing pixels (everything but FLIP).
pub fn pixel_error(reference: &RgbaImage, test: &RgbaImage) -> Result<ImageError> {
    if reference.dimensions() != test.dimensions() || reference.width() * reference.height() == 0 {
        bail!(
            "cannot compare a {}x{} image with a {}x{} reference",
            test.width(),
            test.height(),
            reference.width(),
            reference.height()
        );
    }
    let (mut squared, mut absolute, mut visible, mut differing) = (0u64, 0u64, 0u64, 0u64);
    for (a, b) in reference.pixels().zip(test.pixels()) {
        let mut largest = 0u8;
        for c in 0..3 {
            let d = a.0[c].abs_diff(b.0[c]);
            squared += u64::from(d) * u64::from(d);
            absolute += u64::from(d);
            largest = largest.max(d);
        }
        differing += u64::from(largest > 0);
        visible += u64::from(largest > VISIBLE_STEP);
    }
    let pixels = u64::from(reference.width()) * u64::from(reference.height());
    let samples = (pixels * 3) as f64;
    let mse = squared as f64 / samples;
    Ok(ImageError {
        mse,
        psnr_db: psnr_of_mse(mse),
        mean_abs_error: absolute as f64 / samples / 255.0,
        visible_fraction: visible as f64 / pixels as f64,
        differing_pixels: differing,
        flip_mean: 0.0,
    })
}

/// PSNR of a mean squared error on 0..255 samples, dB.
pub fn psnr_of_mse(mse: f64) -> f64 {
    if mse == 0.0 {
        f64::INFINITY
    } else {
        10.0 * (255.0f64 * 255.0 / mse).log10()
    }
}

/// Mean FLIP error of `test` against `reference` (both sRGB, same size).
pub fn flip_mean(reference: &RgbaImage, test: &RgbaImage) -> f64 {
    let values = flip_map(reference, test);
    values.iter().map(|&v| f64::from(v)).sum::<f64>() / values.len().max(1) as f64
}

/// The FLIP error per pixel (row-major) of `test` against `reference`.
fn flip_map(reference: &RgbaImage, test: &RgbaImage) -> Vec<f32> {
    let rgb = |image: &RgbaImage| {
        let data = image::DynamicImage::ImageRgba8(image.clone()).into_rgb8();
        nv_flip::FlipImageRgb8::with_data(image.width(), image.height(), &data)
    };
    let map = nv_flip::flip(
        rgb(reference),
        rgb(test),
        nv_flip::DEFAULT_PIXELS_PER_DEGREE,
    );
    map.to_vec()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gradient(w: u32, h: u32) -> RgbaImage {
        RgbaImage::from_fn(w, h, |x, y| {
            image::Rgba([(x * 255 / w) as u8, (y * 255 / h) as u8, 128, 255])
        })
    }

    #[test]
    fn identical_images_have_infinite_psnr_and_no_error() {
        let a = gradient(64, 48);
        let e = image_error(&a, &a).unwrap();
        assert!(e.psnr_db.is_infinite() && e.psnr_db > 0.0);
        assert_eq!(e.mean_abs_error, 0.0);
        assert_eq!(e.visible_fraction, 0.0);
        assert_eq!(e.differing_pixels, 0);
        assert_eq!(e.flip_mean, 0.0);
    }

    #[test]
    fn a_known_perturbation_gives_the_expected_psnr() {
        // Every red sample +10 (none saturates): MSE = 100 / 3 over RGB.
        let a = RgbaImage::from_pixel(32, 32, image::Rgba([100, 150, 200, 255]));
        let mut b = a.clone();
        for p in b.pixels_mut() {
            p.0[0] += 10;
        }
        let e = image_error(&a, &b).unwrap();
        let expected = 10.0 * (255.0f64.powi(2) / (100.0 / 3.0)).log10();
        assert!(
            (e.psnr_db - expected).abs() < 1e-9,
            "{} vs {expected}",
            e.psnr_db
        );
        assert!((e.mean_abs_error - 10.0 / 3.0 / 255.0).abs() < 1e-12);
        assert_eq!(
            e.visible_fraction, 1.0,
            "a step of 10 is over the visible step"
        );
        assert_eq!(e.differing_pixels, 32 * 32);
        assert!(e.flip_mean > 0.0 && e.flip_mean < 0.2, "{}", e.flip_mean);
        // Alpha is not colour.
        let mut c = a.clone();
        c.get_pixel_mut(3, 3).0[3] = 0;
        assert_eq!(image_error(&a, &c).unwrap().differing_pixels, 0);
    }

    #[test]
    fn flip_grows_with_the_difference_and_sizes_must_match() {
        let a = gradient(64, 64);
        let mut small = a.clone();
        let mut large = a.clone();
        for (x, y, p) in small.enumerate_pixels_mut() {
            if (x + y) % 7 == 0 {
                p.0[1] = p.0[1].saturating_add(12);
            }
        }
        for (x, y, p) in large.enumerate_pixels_mut() {
            if (x + y) % 7 == 0 {
                p.0[1] = p.0[1].saturating_add(120);
            }
        }
        let (s, l) = (flip_mean(&a, &small), flip_mean(&a, &large));
        assert!(0.0 < s && s < l, "{s} {l}");
        assert!(image_error(&a, &gradient(32, 64)).is_err());
    }
}
