//! Settings as plain data, at the bottom of the layers: the scene file deserialises them, the
//! command line fills them, and the passes read them. Nothing here knows about wgpu or clap.

use glam::Vec3;

/// Cells per side of the terrain's patches (`--patch-cells`): the adapter's choice, or the user's.
/// A tile set is always drawn with the patches it was written with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum PatchCells {
    /// 8 on a CPU rasteriser, 32 on a GPU (`Gpu::terrain_patch_cells` says why).
    #[default]
    Auto,
    /// A power of two.
    Cells(u32),
}

/// The filter that draws a frame drawn below the window's size onto it (`--upscale`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum UpscaleFilter {
    /// Bilinear on a CPU rasteriser, Catmull-Rom on a GPU (`Gpu::upscale_filter` says why).
    #[default]
    Auto,
    /// One bilinear tap a pixel.
    Bilinear,
    /// Five-tap Catmull-Rom (bicubic): sharper, about twice the cost.
    CatmullRom,
}

impl UpscaleFilter {
    pub const ALL: [UpscaleFilter; 3] = [
        UpscaleFilter::Auto,
        UpscaleFilter::Bilinear,
        UpscaleFilter::CatmullRom,
    ];

    pub fn name(self) -> &'static str {
        match self {
            UpscaleFilter::Auto => "auto",
            UpscaleFilter::Bilinear => "bilinear",
            UpscaleFilter::CatmullRom => "catmull-rom",
        }
    }
}

/// AO off, or a cost/quality preset: resolution, slices and steps per side of a slice. Priced on
/// lavapipe (2 cores) at 1280×720, where the default must cost at most two full-screen passes
/// (≈ 8 ms) with its blur; the README has the measured error and time of each. A scene file says
/// `ao = "off" | "low" | "medium" | "high" | "ultra"`, the command line `--ao` the same.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AoQuality {
    /// No AO pass (V = 1).
    Off,
    /// Quarter resolution, 2 slices × 4 steps.
    Low,
    /// Quarter resolution, 2 slices × 6 steps.
    #[default]
    Medium,
    /// Half resolution, 3 slices × 6 steps.
    High,
    /// Full resolution, 8 slices × 16 steps: close to the estimator's limit, for error tables.
    Ultra,
}

/// What an AO preset samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AoParams {
    /// Full-resolution pixels per AO texel, on each axis.
    pub pixels_per_texel: u32,
    pub slices: u32,
    pub steps_per_side: u32,
}

impl AoQuality {
    /// Every setting, `off` first.
    pub const ALL: [AoQuality; 5] = [
        AoQuality::Off,
        AoQuality::Low,
        AoQuality::Medium,
        AoQuality::High,
        AoQuality::Ultra,
    ];
    /// The presets that draw AO.
    pub const PRESETS: [AoQuality; 4] = [
        AoQuality::Low,
        AoQuality::Medium,
        AoQuality::High,
        AoQuality::Ultra,
    ];

    /// What the preset samples. `off` samples nothing (zero slices) and keeps quarter-resolution
    /// targets, which the composite binds but does not read.
    pub fn params(self) -> AoParams {
        let (pixels_per_texel, slices, steps_per_side) = match self {
            AoQuality::Off => (4, 0, 0),
            AoQuality::Low => (4, 2, 4),
            AoQuality::Medium => (4, 2, 6),
            AoQuality::High => (2, 3, 6),
            AoQuality::Ultra => (1, 8, 16),
        };
        AoParams {
            pixels_per_texel,
            slices,
            steps_per_side,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            AoQuality::Off => "off",
            AoQuality::Low => "low",
            AoQuality::Medium => "medium",
            AoQuality::High => "high",
            AoQuality::Ultra => "ultra",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|q| q.name() == s)
    }
}

/// The AO pass's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AoSettings {
    pub quality: AoQuality,
    /// World-space radius within which occluders count, metres.
    pub radius_m: f32,
    /// Fixed noise (the same image every frame for the same view); off, the noise pattern shifts
    /// every frame.
    pub deterministic: bool,
    /// Inside a building's cells, V is also bounded by the sky light baked through its portals
    /// (`scene::sky_light`).
    pub portal_sky: bool,
}

/// The AO radius when neither the scene nor the command line names one, metres.
pub const DEFAULT_AO_RADIUS_M: f32 = 8.0;

impl Default for AoSettings {
    fn default() -> Self {
        Self {
            quality: AoQuality::default(),
            radius_m: DEFAULT_AO_RADIUS_M,
            deterministic: true,
            portal_sky: true,
        }
    }
}

impl AoSettings {
    pub fn enabled(&self) -> bool {
        self.quality != AoQuality::Off
    }

    /// "medium, 8 m radius" or "off".
    pub fn describe(&self) -> String {
        if self.enabled() {
            format!(
                "{}, {} m radius{}",
                self.quality.name(),
                self.radius_m,
                if self.deterministic {
                    ""
                } else {
                    ", animated noise"
                }
            )
        } else {
            "off".to_string()
        }
    }
}

/// Sky, sun strength and fog. Units: irradiance and radiance in display-relative linear units
/// (1 ≈ white). The sun's direction is the scene's ([`crate::scene::Scene::sun`]): visibility picks
/// the shadow casters for it and the renderer lights with it, from the draw list, so the two can
/// never disagree.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lighting {
    pub sun_irradiance: Vec3,
    /// Constant sky radiance `L_i` of the ambient term.
    pub sky_radiance: Vec3,
    /// Fog and clear colour: the horizon sky.
    pub fog_color: Vec3,
    /// Fog density at height 0, per metre. Default 6e-5: about 45 % extinction at 10 km.
    pub fog_density_per_m: f32,
    /// Fog height falloff, per metre. Default 1/2000: fog thins over a typical relief.
    pub fog_falloff_per_m: f32,
    pub exposure: f32,
}

impl Default for Lighting {
    fn default() -> Self {
        Self {
            sun_irradiance: Vec3::new(3.2, 3.0, 2.7),
            sky_radiance: Vec3::new(0.20, 0.26, 0.36),
            fog_color: Vec3::new(0.62, 0.72, 0.85),
            fog_density_per_m: 6.0e-5,
            fog_falloff_per_m: 1.0 / 2000.0,
            exposure: 1.0,
        }
    }
}

/// The unit vector towards a sun at `azimuth_deg` (clockwise from north, −z; 90 is east, +x) and
/// `elevation_deg` above the horizon.
pub fn sun_direction(azimuth_deg: f32, elevation_deg: f32) -> glam::Vec3 {
    let (az, el) = (azimuth_deg.to_radians(), elevation_deg.to_radians());
    glam::Vec3::new(az.sin() * el.cos(), el.sin(), -az.cos() * el.cos())
}

/// Azimuth and elevation, degrees, of the direction towards the sun `dir` (the inverse of
/// [`sun_direction`]; azimuth in 0..360).
pub fn sun_angles(dir: glam::Vec3) -> (f32, f32) {
    let d = dir.normalize_or(glam::Vec3::Y);
    let azimuth = d.x.atan2(-d.z).to_degrees().rem_euclid(360.0);
    (azimuth, d.y.clamp(-1.0, 1.0).asin().to_degrees())
}

#[cfg(test)]
mod sun_tests {
    use super::*;

    #[test]
    fn sun_angles_and_directions_are_inverse_and_point_where_the_compass_says() {
        assert!(
            (sun_direction(90.0, 0.0) - glam::Vec3::X).length() < 1e-6,
            "east"
        );
        assert!(
            (sun_direction(0.0, 0.0) - glam::Vec3::NEG_Z).length() < 1e-6,
            "north"
        );
        assert!(
            (sun_direction(123.0, 90.0) - glam::Vec3::Y).length() < 1e-6,
            "overhead"
        );
        for (az, el) in [(10.0, 5.0), (200.0, 45.0), (359.0, 80.0)] {
            let (a, e) = sun_angles(sun_direction(az, el));
            assert!(
                (a - az).abs() < 1e-3 && (e - el).abs() < 1e-3,
                "{az},{el} -> {a},{e}"
            );
        }
    }
}
