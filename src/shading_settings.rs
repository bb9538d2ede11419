//! Shading settings from a scene's `[shading]` section and the command line: the `--ao` and
//! `--ao-radius` values, and how they combine (the command line wins over the scene, the scene over
//! the defaults).

use crate::render::ao_pass::{AoQuality, AoSettings};
use crate::render::RenderOptions;
use crate::scene::Scene;

/// `--ao`: off, or a quality.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AoChoice(pub Option<AoQuality>);

impl AoChoice {
    /// The default settings with this choice.
    pub fn settings(self) -> AoSettings {
        AoSettings {
            enabled: self.0.is_some(),
            quality: self.0.unwrap_or_default(),
            ..AoSettings::default()
        }
    }
}

pub(crate) fn parse_positive_metres(s: &str) -> std::result::Result<f32, String> {
    match s.parse::<f32>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("{s:?} is not a positive number of metres")),
    }
}

pub fn parse_ao_quality(s: &str) -> std::result::Result<AoChoice, String> {
    if s == "off" {
        return Ok(AoChoice(None));
    }
    AoQuality::parse(s)
        .map(|q| AoChoice(Some(q)))
        .ok_or_else(|| format!("unknown AO setting {s:?}: use off, low, medium, high or ultra"))
}

/// The scene's sun and `[shading]` (AO, its radius, shadows), with `ao` and `ao_radius`, where given,
/// in place of the scene's.
pub fn scene_render_options(
    scene: &Scene,
    ao: Option<AoChoice>,
    ao_radius_m: Option<f32>,
) -> RenderOptions {
    let mut options = RenderOptions::default();
    if let Some(sun) = scene.sun_direction {
        options.lighting.sun_dir = sun;
    }
    let shading = &scene.shading;
    let ao = ao
        .or(shading.ao.map(AoChoice))
        .unwrap_or(AoChoice(Some(AoQuality::default())));
    options.ao = AoSettings {
        radius_m: ao_radius_m
            .or(shading.ao_radius_m)
            .unwrap_or(options.ao.radius_m),
        ..ao.settings()
    };
    options.shadows = shading.shadows.unwrap_or(options.shadows);
    options
}
