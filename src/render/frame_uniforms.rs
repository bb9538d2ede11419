//! The frame's and the composite's uniforms, from the camera, the lighting and the options.

use glam::Vec3;

use super::exposure_meter;
use super::gpu_data::{CompositeUniform, FrameUniform};
use super::terrain_pass::TerrainDebugView;
use super::RenderOptions;
use crate::camera::Camera;
use crate::settings::Lighting;
use crate::terrain::Terrain;

/// The frame uniform: the camera, and the lighting under the draw list's sun.
pub(super) fn frame_uniform(
    terrain: &Terrain,
    camera: &Camera,
    l: &Lighting,
    sun: Vec3,
) -> FrameUniform {
    FrameUniform {
        clip_from_world_rel: camera.clip_from_world_rel().to_cols_array_2d(),
        sun_dir: sun.to_array(),
        exposure: l.exposure,
        sun_irradiance: l.sun_irradiance.to_array(),
        fog_density_per_m: l.fog_density_per_m,
        sky_radiance: l.sky_radiance.to_array(),
        fog_falloff_per_m: l.fog_falloff_per_m,
        camera_height_m: (camera.position_m.y - terrain.heightmap.origin_m().y) as f32,
        _pad: [0.0; 3],
    }
}

/// The composite's uniform: the camera's inverse for the sky, the sun, AO and the eye.
pub(super) fn composite_uniform(
    camera: &Camera,
    options: &RenderOptions,
    sun: Vec3,
    ao_enabled: bool,
) -> CompositeUniform {
    CompositeUniform {
        world_rel_from_clip: camera.clip_from_world_rel().inverse().to_cols_array_2d(),
        sun_dir: sun.to_array(),
        draw_sky: u32::from(options.clear_color.is_none()),
        near_m: camera.near_m,
        pixels_per_ao_texel: options.ao.quality.params().pixels_per_texel as f32,
        ao_on: u32::from(ao_enabled),
        show_ao_alone: u32::from(options.debug_view == TerrainDebugView::AmbientOcclusion),
        eye_exposure: options.eye_exposure,
        _pad: 0,
        meter_size: [exposure_meter::METER_SIZE.0, exposure_meter::METER_SIZE.1],
    }
}
