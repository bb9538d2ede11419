//! Shader-facing structs, each the twin of a WGSL struct (a test checks the sizes against naga).

use bytemuck::{Pod, Zeroable};

/// Height value that marks a null sample on the GPU (WGSL may assume floats are never NaN).
pub const NULL_HEIGHT_SENTINEL: f32 = -3.0e38;

/// `Frame` in every shader, bind group 0.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct FrameUniform {
    pub clip_from_world_rel: [[f32; 4]; 4],
    pub sun_dir: [f32; 4],
    pub sun_irradiance: [f32; 4],
    pub sky_radiance: [f32; 4],
    pub fog_color: [f32; 4],
    pub fog_params: [f32; 4],
    pub viewport: [f32; 4],
    /// Near plane (m), unused ×3.
    pub depth_params: [f32; 4],
}

/// `SunShadow` in `sun_shadow.wgsl`, bind group 2 of the geometry passes.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct SunShadowUniform {
    /// x, z of texel (0, 0) relative to the camera (m), texel size (m), on.
    pub grid: [f32; 4],
    /// Texels per side, penumbra half-width (m), unused ×2.
    pub params: [f32; 4],
    /// Object shadow cascades: light clip from camera-relative world, per cascade.
    pub cascades: [[[f32; 4]; 4]; crate::visibility::shadow::CASCADE_FAR_M.len()],
    /// Texel size (m) of each cascade, far distance (m) of the last, 1 when object shadows are on.
    pub cascade_params: [f32; 4],
}

/// `CompositeUniform` in `composite.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct CompositeUniform {
    /// Camera-relative world from clip space, for the sky's view directions.
    pub world_rel_from_clip: [[f32; 4]; 4],
    /// Towards the sun; w = 1 to draw the sky where nothing was drawn.
    pub sun_dir: [f32; 4],
    /// Near plane (m), pixels per AO texel, AO on, show V alone.
    pub params: [f32; 4],
}

/// `AoUniform` in `ao.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct AoUniform {
    /// P00, P11, near plane (m), radius (m).
    pub projection: [f32; 4],
    /// Full-resolution width, height (px), pixels per AO texel, noise offset.
    pub screen: [f32; 4],
    /// Slices, steps per side, unused, largest radius (px).
    pub params: [u32; 4],
}

/// `TerrainUniform` in `terrain.wgsl`, bind group 1.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct TerrainUniform {
    pub anchor_offset_m: [f32; 4],
    pub anchor_sample: [i32; 4],
    pub spacing_m: [f32; 4],
    pub params: [u32; 4],
    pub height_range_m: [f32; 4],
}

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
    /// Half width, bottom, top (model metres), impostor texture layer.
    pub impostor: [f32; 4],
}

/// Per-instance attributes of the mesh pass (`InstanceIn` in `mesh.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct MeshInstance {
    /// Model origin relative to the camera (metres), scale.
    pub rel_pos_scale: [f32; 4],
    /// cos(yaw), sin(yaw), fade range lo, hi.
    pub rotation_fade: [f32; 4],
}
