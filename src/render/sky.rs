//! The sky: Preetham, Shirley & Smits' analytic clear-sky model (1999) — the Perez distribution of
//! luminance and chromaticity, fitted to simulated skies, for a turbidity — tabulated once per sun
//! direction into a small texture. The composite draws it behind everything and the geometry passes
//! fade distant surfaces into it (aerial perspective), each with one filtered lookup, so the model
//! (about a hundred operations with six exponentials) runs 8 k times per sun direction rather than
//! once per fragment of every pass.

use glam::Vec3;

use super::gpu::Gpu;

/// Atmospheric turbidity: 2 is a very clear sky, 3 a clear one, 6 and more hazy.
pub const TURBIDITY: f32 = 2.5;
/// Radiance per kcd/m² of the model's luminance: the zenith of a 35° sun (4.8 kcd/m²) comes out at
/// 0.3, in the linear units of the sun irradiance in [`crate::settings::Lighting`].
pub const RADIANCE_PER_KCD: f32 = 0.0625;
/// Table size: azimuth from the sun's (0..π, the sky is symmetric about it) × elevation (0..π/2,
/// square-root spaced so the horizon, where colour changes fastest, gets most rows). Must match
/// `sky.wgsl`.
pub const LUT_SIZE: (u32, u32) = (128, 64);

/// Perez et al. (1993) relative radiance at zenith angle θ (given as cos θ) and angle γ from the sun.
fn perez(cos_theta: f32, gamma: f32, c: &[f32; 5]) -> f32 {
    (1.0 + c[0] * (c[1] / cos_theta.max(0.01)).exp())
        * (1.0 + c[2] * (c[3] * gamma).exp() + c[4] * gamma.cos().powi(2))
}

/// Linear sRGB from CIE xyY.
fn xyy_to_linear_srgb(x: f32, y: f32, luminance: f32) -> Vec3 {
    let big_x = x / y * luminance;
    let big_z = (1.0 - x - y) / y * luminance;
    Vec3::new(
        3.2406 * big_x - 1.5372 * luminance - 0.4986 * big_z,
        -0.9689 * big_x + 1.8758 * luminance + 0.0415 * big_z,
        0.0557 * big_x - 0.2040 * luminance + 1.0570 * big_z,
    )
}

/// Linear radiance of the clear sky in unit direction `dir` with the sun in unit direction `sun`
/// (y up). Directions below the horizon see the horizon (the ground hides them anyway); a sun below
/// the horizon is treated as just above it (the model has no night).
pub fn sky_radiance(dir: Vec3, sun: Vec3) -> Vec3 {
    let t = TURBIDITY;
    let cos_theta = dir.y.max(0.0);
    let cos_sun = sun.y.clamp(0.02, 1.0);
    let theta_sun = cos_sun.acos();
    let gamma = dir.dot(sun).clamp(-1.0, 1.0).acos();
    // Perez coefficients A..E for luminance Y and chromaticities x, y (Preetham, appendix A.2).
    let coef_y = [
        0.1787 * t - 1.4630,
        -0.3554 * t + 0.4275,
        -0.0227 * t + 5.3251,
        0.1206 * t - 2.5771,
        -0.0670 * t + 0.3703,
    ];
    let coef_x = [
        -0.0193 * t - 0.2592,
        -0.0665 * t + 0.0008,
        -0.0004 * t + 0.2125,
        -0.0641 * t - 0.8989,
        -0.0033 * t + 0.0452,
    ];
    let coef_c = [
        -0.0167 * t - 0.2608,
        -0.0950 * t + 0.0092,
        -0.0079 * t + 0.2102,
        -0.0441 * t - 1.6537,
        -0.0109 * t + 0.0529,
    ];
    // Zenith luminance (kcd/m²) and chromaticity for this sun and turbidity.
    let chi = (4.0 / 9.0 - t / 120.0) * (std::f32::consts::PI - 2.0 * theta_sun);
    let zenith_luminance = (4.0453 * t - 4.9710) * chi.tan() - 0.2155 * t + 2.4192;
    let cubic = |c: [f32; 4]| {
        ((c[0] * theta_sun + c[1]) * theta_sun + c[2]) * theta_sun + c[3] // c0 θ³ + c1 θ² + c2 θ + c3
    };
    let zenith_x = t * t * cubic([0.00166, -0.00375, 0.00209, 0.0])
        + t * cubic([-0.02903, 0.06377, -0.03202, 0.00394])
        + cubic([0.11693, -0.21196, 0.06052, 0.25886]);
    let zenith_c = t * t * cubic([0.00275, -0.00610, 0.00317, 0.0])
        + t * cubic([-0.04214, 0.08970, -0.04153, 0.00516])
        + cubic([0.15346, -0.26756, 0.06670, 0.26688]);
    let relative = |c: &[f32; 5]| perez(cos_theta, gamma, c) / perez(1.0, theta_sun, c);
    let luminance = zenith_luminance * relative(&coef_y);
    let x = zenith_x * relative(&coef_x);
    let y = zenith_c * relative(&coef_c);
    xyy_to_linear_srgb(x, y, luminance * RADIANCE_PER_KCD).max(Vec3::ZERO)
}

/// The direction the table's texel centre (`u`, `v` in 0..1) stands for, with the sun in the −z…+x
/// plane's azimuth `sun_azimuth` (radians from +x towards +z).
fn lut_direction(u: f32, v: f32, sun_azimuth: f32) -> Vec3 {
    let elevation = v * v * std::f32::consts::FRAC_PI_2;
    let azimuth = sun_azimuth + u * std::f32::consts::PI;
    Vec3::new(
        elevation.cos() * azimuth.cos(),
        elevation.sin(),
        elevation.cos() * azimuth.sin(),
    )
}

/// The table's texels (RGBA, linear, row-major from the horizon up) for the sun in direction `sun`.
pub fn lut_texels(sun: Vec3) -> Vec<[f32; 4]> {
    let sun = sun.normalize_or(Vec3::Y);
    let sun_azimuth = sun.z.atan2(sun.x);
    let (w, h) = LUT_SIZE;
    let mut texels = Vec::with_capacity((w * h) as usize);
    for j in 0..h {
        for i in 0..w {
            let u = i as f32 / (w - 1) as f32;
            let v = j as f32 / (h - 1) as f32;
            let c = sky_radiance(lut_direction(u, v, sun_azimuth), sun);
            texels.push(c.extend(1.0).to_array());
        }
    }
    texels
}

/// The sky table on the GPU (Rgba16Float, filtered), rewritten when the sun moves.
pub struct SkyLut {
    texture: wgpu::Texture,
    pub view: wgpu::TextureView,
    pub sampler: wgpu::Sampler,
    built_for: Option<Vec3>,
}

impl SkyLut {
    pub fn new(gpu: &Gpu) -> Self {
        let texture = gpu.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("SkyLut"),
            size: wgpu::Extent3d {
                width: LUT_SIZE.0,
                height: LUT_SIZE.1,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::Rgba16Float,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        });
        let view = texture.create_view(&Default::default());
        let sampler = gpu.device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("SkyLut::sampler"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        Self {
            texture,
            view,
            sampler,
            built_for: None,
        }
    }

    /// Tabulates the sky for `sun` unless it already holds it.
    pub fn prepare(&mut self, gpu: &Gpu, sun: Vec3) {
        if self.built_for == Some(sun) {
            return;
        }
        let halves: Vec<half::f16> = lut_texels(sun)
            .iter()
            .flatten()
            .map(|&c| half::f16::from_f32(c))
            .collect();
        gpu.queue.write_texture(
            self.texture.as_image_copy(),
            bytemuck::cast_slice(&halves),
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(LUT_SIZE.0 * 8),
                rows_per_image: None,
            },
            wgpu::Extent3d {
                width: LUT_SIZE.0,
                height: LUT_SIZE.1,
                depth_or_array_layers: 1,
            },
        );
        self.built_for = Some(sun);
    }

    /// Bind group layout entries for the table and its sampler at `binding`, `binding + 1`.
    pub fn layout_entries(binding: u32) -> [wgpu::BindGroupLayoutEntry; 2] {
        [
            wgpu::BindGroupLayoutEntry {
                binding,
                // The vertex stage too: the terrain's deferred pass reads the sky per vertex.
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Texture {
                    sample_type: wgpu::TextureSampleType::Float { filterable: true },
                    view_dimension: wgpu::TextureViewDimension::D2,
                    multisampled: false,
                },
                count: None,
            },
            wgpu::BindGroupLayoutEntry {
                binding: binding + 1,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                count: None,
            },
        ]
    }

    /// Bind group entries matching [`SkyLut::layout_entries`].
    pub fn entries(&self, binding: u32) -> [wgpu::BindGroupEntry<'_>; 2] {
        [
            wgpu::BindGroupEntry {
                binding,
                resource: wgpu::BindingResource::TextureView(&self.view),
            },
            wgpu::BindGroupEntry {
                binding: binding + 1,
                resource: wgpu::BindingResource::Sampler(&self.sampler),
            },
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sun_at(elevation_deg: f32) -> Vec3 {
        let e = elevation_deg.to_radians();
        Vec3::new(e.cos(), e.sin(), 0.0)
    }

    #[test]
    fn the_zenith_is_blue_and_darker_than_the_horizon() {
        let sun = sun_at(35.0);
        let zenith = sky_radiance(Vec3::Y, sun);
        let horizon = sky_radiance(Vec3::new(-1.0, 0.0, 0.0), sun);
        assert!(zenith.z > 1.5 * zenith.x, "zenith {zenith} should be blue");
        assert!(
            horizon.length() > 1.2 * zenith.length(),
            "{horizon} vs {zenith}"
        );
        // The horizon is paler (closer to grey) than the zenith.
        let saturation = |c: Vec3| (c.max_element() - c.min_element()) / c.max_element();
        assert!(saturation(horizon) < saturation(zenith));
        assert!(
            (zenith.y - 0.3).abs() < 0.1,
            "zenith green {zenith}: RADIANCE_PER_KCD scale"
        );
    }

    #[test]
    fn the_sky_brightens_towards_the_sun_and_reddens_as_it_sets() {
        let sun = sun_at(20.0);
        let towards = sky_radiance(sun_at(5.0), sun);
        let away = sky_radiance(Vec3::new(-sun_at(5.0).x, sun_at(5.0).y, 0.0), sun);
        assert!(towards.length() > away.length());
        let low = sky_radiance(sun_at(2.0), sun_at(4.0));
        let high = sky_radiance(sun_at(2.0), sun_at(60.0));
        assert!(
            low.x / low.z > high.x / high.z,
            "low sun {low}, high sun {high}"
        );
    }

    #[test]
    fn every_direction_and_sun_gives_finite_non_negative_radiance() {
        let dirs = [
            Vec3::Y,
            -Vec3::Y,
            Vec3::X,
            Vec3::new(0.3, -0.9, 0.1).normalize(),
        ];
        let suns = [
            Vec3::Y,
            Vec3::X,
            -Vec3::Y,
            Vec3::new(0.0, 0.02, 1.0).normalize(),
        ];
        for d in dirs {
            for s in suns {
                let c = sky_radiance(d, s);
                assert!(c.is_finite() && c.min_element() >= 0.0, "{d} {s}: {c}");
            }
        }
        assert!(lut_texels(Vec3::new(-0.55, 0.57, 0.6))
            .iter()
            .flatten()
            .all(|c| c.is_finite()));
    }

    #[test]
    fn table_directions_cover_the_upper_hemisphere_from_the_suns_azimuth() {
        let a = 0.7f32;
        let towards = lut_direction(0.0, 0.0, a);
        assert!((towards - Vec3::new(a.cos(), 0.0, a.sin())).length() < 1e-5);
        let away = lut_direction(1.0, 0.0, a);
        assert!((away + towards).length() < 1e-5);
        assert!((lut_direction(0.3, 1.0, a) - Vec3::Y).length() < 1e-5);
    }
}
