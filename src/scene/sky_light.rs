//! Sky light indoors: a grid of probes over each building's cells, each holding the cosine-weighted
//! sky visibility `(1/π) ∫Ω+ V cosθ dω` of the six hemispheres around ±x, ±y, ±z (an "ambient
//! cube"), where a direction is blocked when its ray meets a building's opaque triangle or the
//! terrain within the AO radius — the AO reference's definition, so what comes in through a door or
//! window counts and a ceiling does not. Screen-space AO cannot see a room's walls and ceiling off
//! screen; the AO pass takes the smaller of its own V and this one for points in a cell. Baked by
//! `sky_light_bake`, stored by `sky_light_cache`; here the probes and their lookup (the CPU twin of
//! the shader's).

use glam::DVec3;

/// One probe: the six hemispheres' visibility (+x, −x, +y, −y, +z, −z) in 0–255, and whether the
/// probe may be used (in a cell, not inside a solid).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Probe {
    pub faces: [u8; 6],
    pub usable: bool,
}

impl Probe {
    /// Visibility for unit normal `n`: the ambient cube's faces weighted by n's squared components
    /// (exact for axis-aligned normals).
    pub fn visibility(&self, n: DVec3) -> f64 {
        let face = |i: usize| f64::from(self.faces[i]) / 255.0;
        let pick = |c: f64, pos: usize| if c >= 0.0 { face(pos) } else { face(pos + 1) };
        n.x * n.x * pick(n.x, 0) + n.y * n.y * pick(n.y, 2) + n.z * n.z * pick(n.z, 4)
    }
}

/// Probes on a world-axis grid: probe (i, j, k) sits at `origin_m + spacing_m · (i, j, k)`.
#[derive(Clone, Debug, PartialEq)]
pub struct SkyVolume {
    pub origin_m: DVec3,
    pub spacing_m: f64,
    pub dims: [u32; 3],
    /// x fastest, then y, then z.
    pub probes: Vec<Probe>,
}

impl SkyVolume {
    pub fn probe(&self, i: u32, j: u32, k: u32) -> &Probe {
        let [nx, ny, _] = self.dims;
        &self.probes[(i + nx * (j + ny * k)) as usize]
    }

    /// Visibility at world point `p` with unit normal `n`, as the AO shader computes it: trilinear
    /// over the usable probes around `p` pushed 0.6 spacings along `n` (into the room), `None` when
    /// none is usable.
    pub fn visibility_at(&self, p: DVec3, n: DVec3) -> Option<f64> {
        let g = (p - self.origin_m) / self.spacing_m + n * 0.6;
        let max = DVec3::new(
            f64::from(self.dims[0] - 1),
            f64::from(self.dims[1] - 1),
            f64::from(self.dims[2] - 1),
        );
        if g.cmplt(DVec3::ZERO).any() || g.cmpgt(max).any() {
            return None;
        }
        let base = g.floor().min(max - 1.0).max(DVec3::ZERO);
        let f = g - base;
        let (mut sum, mut total) = (0.0, 0.0);
        for corner in 0..8u32 {
            let o = [corner & 1, corner >> 1 & 1, corner >> 2 & 1];
            let probe = self.probe(
                base.x as u32 + o[0],
                base.y as u32 + o[1],
                base.z as u32 + o[2],
            );
            let w = (0..3)
                .map(|a| if o[a] == 1 { f[a] } else { 1.0 - f[a] })
                .product::<f64>();
            if probe.usable && w > 0.0 {
                sum += w * probe.visibility(n);
                total += w;
            }
        }
        (total > 1e-6).then(|| sum / total)
    }
}

/// The scene's indoor sky light: one volume per building with cells.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SkyLight {
    pub volumes: Vec<SkyVolume>,
    /// The radius it was baked for (the AO radius at load).
    pub radius_m: f64,
    pub bake_ms: f64,
    /// Usable probes (in a cell, near a surface, not inside a solid), over all volumes.
    pub baked_probes: usize,
    /// The cache file it was read from (`None`: baked by this run).
    pub cached: Option<std::path::PathBuf>,
}
