//! heritage-lod: a real-time renderer for large cultural-heritage landscapes.
//!
//! CPU modules (`terrain`, `visibility`, `camera`, `scene`) never touch wgpu; `render` consumes their
//! [`visibility::DrawList`] and draws it. See README.md and ARCHITECTURE.md.

pub mod ao_quality;
pub mod app;
pub mod arg_values;
pub mod bench;
pub mod camera;
pub mod cli;
pub mod frame_budget;
pub mod frustum;
pub mod inspect;
pub mod mesh;
pub mod output_files;
pub mod render;
pub mod render_command;
pub mod rng;
pub mod scene;
pub mod shading_settings;
pub mod terrain;
pub mod visibility;
