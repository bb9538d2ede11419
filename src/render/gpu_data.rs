//! Shader-facing structs, each the twin of a WGSL struct: named fields, explicit padding, and a
//! test (`shaders::tests`) that checks every field's name and offset against naga's layout.

use bytemuck::{Pod, Zeroable};

/// Height value that marks a null sample on the GPU (WGSL may assume floats are never NaN).
pub const NULL_HEIGHT_SENTINEL: f32 = -3.0e38;

/// Heights as the terrain shader reads them: null (NaN) as [`NULL_HEIGHT_SENTINEL`].
pub fn gpu_heights(heights_m: &[f32]) -> Vec<f32> {
    heights_m
        .iter()
        .map(|h| {
            if h.is_finite() {
                *h
            } else {
                NULL_HEIGHT_SENTINEL
            }
        })
        .collect()
}

/// A struct's fields by name and byte offset, for the test that checks each struct against its
/// WGSL twin's layout as naga computes it. Fields named `_pad…` are explicit padding with no twin.
pub trait GpuLayout {
    /// The WGSL struct's name.
    const WGSL_NAME: &'static str;
    fn fields() -> Vec<(&'static str, usize)>;
}

macro_rules! gpu_layout {
    ($ty:ident as $wgsl:literal { $($field:ident),* $(,)? }) => {
        impl GpuLayout for $ty {
            const WGSL_NAME: &'static str = $wgsl;
            fn fields() -> Vec<(&'static str, usize)> {
                vec![$((stringify!($field), std::mem::offset_of!($ty, $field))),*]
            }
        }
    };
}

/// `Frame` in every geometry shader, bind group 0.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct FrameUniform {
    pub clip_from_world_rel: [[f32; 4]; 4],
    /// Unit vector towards the sun.
    pub sun_dir: [f32; 3],
    /// Multiplies the final radiance.
    pub exposure: f32,
    /// Sun irradiance on a surface facing it.
    pub sun_irradiance: [f32; 3],
    /// Fog density at height 0, per metre.
    pub fog_density_per_m: f32,
    /// Constant sky radiance `L_i` of the ambient term.
    pub sky_radiance: [f32; 3],
    /// Fog height falloff, per metre.
    pub fog_falloff_per_m: f32,
    /// Camera height above the map's origin, metres (where the fog's density is taken).
    pub camera_height_m: f32,
    pub _pad: [f32; 3],
}
gpu_layout!(FrameUniform as "Frame" {
    clip_from_world_rel, sun_dir, exposure, sun_irradiance, fog_density_per_m, sky_radiance,
    fog_falloff_per_m, camera_height_m, _pad,
});

/// `SunShadow` in `sun_shadow.wgsl`, bind group 2 of the geometry passes.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct SunShadowUniform {
    /// x, z of lit-height texel (0, 0) relative to the camera, metres.
    pub grid_origin_rel_m: [f32; 2],
    /// Lit-height texel size, metres.
    pub grid_texel_m: f32,
    /// 1 when terrain shadows are on.
    pub terrain_shadows: u32,
    /// Lit-height texels per side.
    pub grid_side: f32,
    /// Penumbra half-width, metres.
    pub penumbra_half_width_m: f32,
    pub _pad: [f32; 2],
    /// Object shadow cascades: light clip from camera-relative world, per cascade, with its window
    /// mapped onto −1..1.
    pub cascades: [[[f32; 4]; 4]; crate::visibility::shadow::CASCADES],
    /// Where each window starts in its toroidal map, as a fraction of the map (x, y of cascade 0,
    /// then of cascade 1).
    pub cascade_uv_offset: [f32; 4],
    /// Texel size of each cascade, metres.
    pub cascade_texel_m: [f32; 2],
    /// View distance where the last cascade ends, metres.
    pub cascade_far_m: f32,
    /// 1 when object shadows are on.
    pub object_shadows: u32,
}
gpu_layout!(SunShadowUniform as "SunShadow" {
    grid_origin_rel_m, grid_texel_m, terrain_shadows, grid_side, penumbra_half_width_m, _pad,
    cascades, cascade_uv_offset, cascade_texel_m, cascade_far_m, object_shadows,
});

/// `CompositeUniform` in `composite.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct CompositeUniform {
    /// Camera-relative world from clip space, for the sky's view directions.
    pub world_rel_from_clip: [[f32; 4]; 4],
    /// Unit vector towards the sun.
    pub sun_dir: [f32; 3],
    /// 1: draw the sky where nothing was drawn; 0: keep the clear colour.
    pub draw_sky: u32,
    /// Near plane, metres.
    pub near_m: f32,
    /// Full-resolution pixels per AO texel.
    pub pixels_per_ao_texel: f32,
    /// 1 when AO is on.
    pub ao_on: u32,
    /// 1 to show the AO visibility V alone.
    pub show_ao_alone: u32,
    /// The eye's adaptation: multiplies the final colour (sky included); 1 in `render` and `bench`.
    pub eye_exposure: f32,
    pub _pad: u32,
    /// Size of the exposure meter's target (texels).
    pub meter_size: [u32; 2],
}
gpu_layout!(CompositeUniform as "CompositeUniform" {
    world_rel_from_clip, sun_dir, draw_sky, near_m, pixels_per_ao_texel, ao_on, show_ao_alone,
    eye_exposure, _pad, meter_size,
});

/// `AoUniform` in `ao.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct AoUniform {
    /// P00 = 1/(aspect·tan(fov/2)) and P11 = 1/tan(fov/2) of the projection.
    pub p00: f32,
    pub p11: f32,
    /// Near plane, metres.
    pub near_m: f32,
    /// Occluders within this distance count, metres.
    pub radius_m: f32,
    /// Full-resolution width and height, pixels.
    pub screen_px: [f32; 2],
    /// Full-resolution pixels per AO texel (1, 2 or 4).
    pub pixels_per_texel: f32,
    /// Shifts the noise pattern (frames), 0 for a fixed pattern.
    pub noise_offset: f32,
    pub slices: u32,
    pub steps_per_side: u32,
    /// Largest projected radius, pixels.
    pub max_radius_px: u32,
    /// 1: points in a cell take the baked indoor sky light into account.
    pub sky_light_on: u32,
}
gpu_layout!(AoUniform as "AoUniform" {
    p00, p11, near_m, radius_m, screen_px, pixels_per_texel, noise_offset, slices, steps_per_side,
    max_radius_px, sky_light_on,
});

/// Volumes of indoor sky light the AO pass reads at most (`SKY_VOLUMES` in `ao.wgsl`).
pub const MAX_SKY_VOLUMES: usize = 4;

/// `SkyVolume` in `ao.wgsl`: one probe grid in the atlas.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct SkyVolumeGpu {
    /// Probe-grid coordinates (spacings from probe (0, 0, 0)) from view space (camera looks down −z).
    pub grid_from_view: [[f32; 4]; 4],
    pub dims: [u32; 3],
    /// First z slice of this volume in the atlas texture.
    pub z_offset: u32,
}
gpu_layout!(SkyVolumeGpu as "SkyVolume" { grid_from_view, dims, z_offset });

/// `SkyLightUniform` in `ao.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct SkyLightUniform {
    pub volumes: [SkyVolumeGpu; MAX_SKY_VOLUMES],
    /// Volumes in use (0: the indoor term is off).
    pub count: u32,
    pub _pad: [u32; 3],
}
gpu_layout!(SkyLightUniform as "SkyLightUniform" { volumes, count, _pad });

/// `TerrainUniform` in `terrain.wgsl`, bind group 1.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct TerrainUniform {
    /// Camera-relative world position from clip space (the deferred shading pass reconstructs each
    /// pixel's point from its depth).
    pub world_rel_from_clip: [[f32; 4]; 4],
    /// World position of the anchor sample at height 0, minus the camera position, metres.
    pub anchor_offset_m: [f32; 3],
    /// 1 / samples per side (normal texture coordinates from sample coordinates).
    pub inv_side: f32,
    /// Grid coordinates (x, z) of the anchor sample.
    pub anchor_sample: [i32; 2],
    /// x, z sample spacing, metres.
    pub spacing_m: [f32; 2],
    /// Cells per side of the grid patch every node draws.
    pub patch_cells: u32,
    /// 0 shaded, 1 LOD level colours.
    pub debug_view: u32,
    /// Samples per side of the map.
    pub side: u32,
    /// 1 when imagery is draped.
    pub imagery_on: u32,
    /// Lowest and highest height of the map, metres (for elevation tinting).
    pub height_range_m: [f32; 2],
    /// Local metres (from sample (0, 0)) of the imagery's north-west corner, and 1 / its size.
    pub imagery_min_m: [f32; 2],
    pub imagery_inv_size_m: [f32; 2],
    /// The imagery's size in texels, each array layer's, and image texels per tile step.
    pub imagery_texels: [f32; 2],
    pub imagery_tile_texels: [f32; 2],
    pub imagery_content_texels: [f32; 2],
    /// Texels of neighbour border around each tile's content.
    pub imagery_border_texels: f32,
    /// Tiles across (layer = row × across + column).
    pub imagery_tiles_x: u32,
    pub imagery_tiles_y: u32,
    /// Streamed terrain only: log2 of a tile's cells, the finest level, pages per side, log2 of
    /// the stride of the level the CPU holds whole (its normals texture is `inv_side`'s).
    pub tile_cells_log2: u32,
    pub finest_level: u32,
    pub page_side: u32,
    pub proxy_stride_log2: u32,
    pub _pad_end: u32,
}
gpu_layout!(TerrainUniform as "TerrainUniform" {
    world_rel_from_clip, anchor_offset_m, inv_side, anchor_sample, spacing_m, patch_cells, debug_view, side, imagery_on,
    height_range_m, imagery_min_m, imagery_inv_size_m, imagery_texels, imagery_tile_texels,
    imagery_content_texels, imagery_border_texels, imagery_tiles_x, imagery_tiles_y,
    tile_cells_log2, finest_level, page_side, proxy_stride_log2, _pad_end,
});

/// Per-node instance attributes of the terrain patch (`NodeInstance` in `terrain.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct NodeInstance {
    pub origin_sample: [i32; 2],
    pub stride_depth: [u32; 2],
    pub snap: [u32; 4],
    pub fallback_height_m: f32,
    pub _pad: [f32; 3],
}

/// `ModelUniform` in `mesh.wgsl`, bind group 1: one per model.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct ModelUniform {
    /// The impostor cards' centre, model metres, and the views per side of their grid.
    pub impostor_centre: [f32; 3],
    pub impostor_views: u32,
    /// The first atlas layer of the impostor's views, and views per side of a layer.
    pub impostor_layer: u32,
    pub impostor_views_per_layer_side: u32,
    /// The gutter around each view in its slot, as a fraction of the slot's side.
    pub impostor_inset: f32,
    pub _pad: u32,
    /// Per view, its card: `[right lo, right hi, up lo, up hi]` about the centre, model metres
    /// ([`crate::mesh::impostor_views::ImpostorCards::rects`]).
    pub impostor_rects: [[f32; 4]; crate::mesh::impostor_views::VIEW_COUNT as usize],
}
gpu_layout!(ModelUniform as "ModelUniform" {
    impostor_centre, impostor_views, impostor_layer, impostor_views_per_layer_side, impostor_inset, _pad,
    impostor_rects,
});

/// Per-instance attributes of the mesh pass (`InstanceIn` in `mesh.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct MeshInstance {
    /// Model origin relative to the camera (metres), scale.
    pub rel_pos_scale: [f32; 4],
    /// cos(yaw), sin(yaw), fade range lo, hi.
    pub rotation_fade: [f32; 4],
}
