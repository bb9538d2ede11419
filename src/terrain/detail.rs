//! Up-sampling a real DEM onto a finer grid with synthetic detail below its own resolution, as geometry
//! clipmaps do: a smooth (Catmull-Rom bicubic) interpolation of the real samples, plus deterministic
//! fractal gradient noise whose longest wavelength is the source cell size and whose amplitude follows
//! the local relief (flat valleys stay smooth, rough slopes get rougher). The result is labelled
//! "real DEM + synthetic detail" wherever it is shown; the real samples' shape is kept, the noise has
//! zero mean.

use std::path::Path;

use glam::DVec2;
use rayon::prelude::*;

use super::heightmap::{Heightmap, HeightmapError, HeightmapSpec};
use crate::rng::mix64;

/// How to synthesise detail.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DetailParams {
    /// Grid side of the result (2049, 4097, ...).
    pub side: u32,
    pub seed: u64,
    /// Amplitude of the first noise octave as a fraction of the local relief (max − min of the 3×3
    /// source samples around the point). 0 gives a pure bicubic up-sampling.
    pub relief_fraction: f64,
}

impl Default for DetailParams {
    fn default() -> Self {
        Self {
            side: 2049,
            seed: 1,
            relief_fraction: 0.12,
        }
    }
}

/// The up-sampled grid as a function: any sample on demand, so a grid far larger than memory (a
/// 32769² map from a 403×344 DEM) can be produced a band at a time (`terrain::tiles`).
#[derive(Clone, Copy, Debug)]
pub struct DetailSampler<'a> {
    source: &'a Heightmap,
    params: DetailParams,
    /// Source samples per output sample.
    scale: f64,
    octaves: u32,
    cols: u32,
    rows: u32,
}

impl<'a> DetailSampler<'a> {
    pub fn new(source: &'a Heightmap, params: &DetailParams) -> Self {
        let (w, h) = source.data_size();
        let side = params.side.max(2);
        let scale = f64::from(w.max(h).max(2) - 1) / f64::from(side - 1);
        Self {
            source,
            params: *params,
            scale,
            // Octaves from the source cell size down to two output cells.
            octaves: ((1.0 / scale).log2().floor() as u32).max(1),
            cols: ((f64::from(w - 1) / scale).floor() as u32 + 1).min(side),
            rows: ((f64::from(h - 1) / scale).floor() as u32 + 1).min(side),
        }
    }

    /// Columns and rows of real data (the padded grid is `params.side` square).
    pub fn data_size(&self) -> (u32, u32) {
        (self.cols, self.rows)
    }

    pub fn spacing_m(&self) -> DVec2 {
        self.source.spacing_m() * self.scale
    }

    pub fn source(&self) -> &Heightmap {
        self.source
    }

    /// Height of output sample (x, z), NaN where the source has a null.
    pub fn sample(&self, x: u32, z: u32) -> f32 {
        let g = DVec2::new(f64::from(x), f64::from(z)) * self.scale;
        match bicubic(self.source, g) {
            Some((base, relief)) => {
                let amplitude = self.params.relief_fraction * relief;
                (base + amplitude * fbm(g, self.octaves, self.params.seed)) as f32
            }
            None => f32::NAN,
        }
    }

    /// How the grid was made, for the load report.
    pub fn describe(&self) -> String {
        let (w, h) = self.source.data_size();
        format!(
            "up-sampled from {w}×{h} samples at {:.2} × {:.2} m, with synthetic detail ({} octaves, seed {})",
            self.source.spacing_m().x,
            self.source.spacing_m().y,
            self.octaves,
            self.params.seed
        )
    }
}

/// Resamples `source` onto a `side × side` grid over the same ground and adds synthetic detail.
pub fn upsample_with_detail(
    source: &Heightmap,
    params: &DetailParams,
) -> Result<Heightmap, HeightmapError> {
    let sampler = DetailSampler::new(source, params);
    let (cols, rows) = sampler.data_size();
    let progress = if u64::from(rows) * u64::from(cols) >= crate::progress::BAR_FROM_SAMPLES {
        crate::progress::bar(u64::from(rows), "rows")
    } else {
        indicatif::ProgressBar::hidden()
    };
    progress.set_message(format!("up-sampling the terrain to {cols}×{rows}"));
    let samples: Vec<f32> = (0..rows)
        .into_par_iter()
        .flat_map_iter(|z| {
            progress.inc(1);
            (0..cols).map(move |x| sampler.sample(x, z))
        })
        .collect();
    progress.finish_and_clear();
    let spec = HeightmapSpec {
        spacing_m: sampler.spacing_m(),
        origin_m: source.origin_m(),
        ..HeightmapSpec::default()
    };
    let map = Heightmap::from_samples(
        Path::new("upsampled-with-detail"),
        cols,
        rows,
        &samples,
        &spec,
    )?;
    Ok(map.derived_from(source, sampler.describe()))
}

/// Catmull-Rom interpolation at source grid coordinate `g`, and the local relief. Falls back to the
/// nearest non-null sample's neighbourhood rules: `None` if the 2×2 cell around `g` has a null.
fn bicubic(source: &Heightmap, g: DVec2) -> Option<(f64, f64)> {
    let (w, h) = source.data_size();
    let (x0, z0) = (g.x.floor() as i64, g.y.floor() as i64);
    let (fx, fz) = (g.x - x0 as f64, g.y - z0 as f64);
    let at = |x: i64, z: i64| -> Option<f64> {
        let x = x.clamp(0, i64::from(w) - 1) as u32;
        let z = z.clamp(0, i64::from(h) - 1) as u32;
        source.get(x, z).map(f64::from)
    };
    let mut cell = [0.0; 4];
    for (i, (dx, dz)) in [(0, 0), (1, 0), (0, 1), (1, 1)].into_iter().enumerate() {
        cell[i] = at(x0 + dx, z0 + dz)?;
    }
    let mut rows = [0.0; 4];
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (j, row) in rows.iter_mut().enumerate() {
        let mut p = [0.0; 4];
        for (i, v) in p.iter_mut().enumerate() {
            let (x, z) = (x0 - 1 + i as i64, z0 - 1 + j as i64);
            // A null neighbour outside the central cell is replaced by the nearest cell corner.
            let corner = cell[usize::from(x > x0) + 2 * usize::from(z > z0)];
            *v = at(x, z).unwrap_or(corner);
            if (1..=2).contains(&i) || (1..=2).contains(&j) {
                lo = lo.min(*v);
                hi = hi.max(*v);
            }
        }
        *row = catmull_rom(p, fx);
    }
    Some((catmull_rom(rows, fz), hi - lo))
}

fn catmull_rom(p: [f64; 4], t: f64) -> f64 {
    let [a, b, c, d] = p;
    b + 0.5 * t * (c - a + t * (2.0 * a - 5.0 * b + 4.0 * c - d + t * (3.0 * (b - c) + d - a)))
}

/// Fractal sum of gradient noise, wavelength 1 source cell for the first octave, halving after;
/// amplitude halves per octave. Range about ±1.
fn fbm(g: DVec2, octaves: u32, seed: u64) -> f64 {
    let (mut sum, mut amplitude, mut frequency) = (0.0, 1.0, 1.0);
    for octave in 0..octaves {
        sum += amplitude * gradient_noise(g * frequency, seed.wrapping_add(u64::from(octave)));
        amplitude *= 0.5;
        frequency *= 2.0;
    }
    sum
}

/// Perlin-style gradient noise on the unit lattice, zero at lattice points, about ±1.
fn gradient_noise(p: DVec2, seed: u64) -> f64 {
    let (ix, iz) = (p.x.floor(), p.y.floor());
    let f = p - DVec2::new(ix, iz);
    let fade = |t: f64| t * t * t * (t * (t * 6.0 - 15.0) + 10.0);
    let corner = |dx: f64, dz: f64| {
        let hash = mix64(
            seed ^ ((ix + dx) as i64 as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15)
                ^ ((iz + dz) as i64 as u64).wrapping_mul(0xc2b2_ae3d_27d4_eb4f),
        );
        let angle = (hash >> 11) as f64 / (1u64 << 53) as f64 * std::f64::consts::TAU;
        DVec2::new(angle.cos(), angle.sin()).dot(f - DVec2::new(dx, dz))
    };
    let (u, v) = (fade(f.x), fade(f.y));
    let top = corner(0.0, 0.0) + u * (corner(1.0, 0.0) - corner(0.0, 0.0));
    let bottom = corner(0.0, 1.0) + u * (corner(1.0, 1.0) - corner(0.0, 1.0));
    (top + v * (bottom - top)) * std::f64::consts::SQRT_2
}
