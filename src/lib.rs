//! heritage-lod: a real-time renderer for large cultural-heritage landscapes.
//!
//! CPU modules (`terrain`, `visibility`, `camera`, `scene`) never touch wgpu; `render` consumes their
//! [`visibility::DrawList`] and draws it. See README.md and ARCHITECTURE.md.
//!
//! # Layers
//!
//! Every `crate::…` path points up this list: a module may name the modules above it, never one
//! below it, and clap is named only in `cli` (and `main.rs`). `tests/layers.rs` reads this list and
//! fails on a path that points down it, on a module missing from it, and on files of one folder
//! that name each other in a cycle.
//!
//! <!-- layers -->
//! 1. `rng`, `srgb`, `camera`, `frustum`, `settings`, `frame_budget`, `frame_clock`, `output_files`,
//!    `cache_files`, `progress`, `suggest`: core types, the sRGB curve, plain settings, the frame-budget
//!    controller, the true frame rate, atomic file writes, bounded cache folders, progress bars, the
//!    nearest valid name for a mistyped one
//! 2. `mesh`: meshes, glTF, tree growth, LOD chains
//! 3. `terrain`: heightmaps, the pyramid, selection
//! 4. `scene`: the scene file, placement, cells and portals, movers, which world to load
//! 5. `visibility`: frustum, portal and occlusion culling into a draw list (CPU only)
//! 6. `render`: wgpu passes that draw a draw list
//! 7. `view_settings`, `render_command`: what a view shows; one frame to a PNG
//! 8. `inspect`, `bench`, `app`: reports, benchmarks, the window
//! 9. `cli`: arguments into the config structs the layers above take
//! <!-- /layers -->
//!
//! Within a line, too, a module names only those before it.

pub mod app;
pub mod bench;
pub mod cache_files;
pub mod camera;
pub mod cli;
pub mod frame_budget;
pub mod frame_clock;
pub mod frustum;
pub mod inspect;
pub mod mesh;
pub mod output_files;
pub mod progress;
pub mod render;
pub mod render_command;
pub mod rng;
pub mod scene;
pub mod settings;
pub mod srgb;
pub mod suggest;
pub mod terrain;
pub mod view_settings;
pub mod visibility;
