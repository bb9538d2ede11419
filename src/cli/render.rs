//! `render` arguments.

use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::Args;

use super::stream::StreamArgs;
use super::values::image_size;
use super::view::ViewOptions;
use super::world::WorldArgs;
use crate::render_command::RenderConfig;

#[derive(Debug, Args)]
pub struct RenderArgs {
    #[command(flatten)]
    pub world: WorldArgs,
    #[command(flatten)]
    pub view: ViewOptions,
    #[command(flatten)]
    pub stream: StreamArgs,
    /// Image size: WIDTHxHEIGHT.
    #[arg(long, default_value = "1280x720", value_parser = image_size)]
    pub size: (u32, u32),
    /// Output PNG.
    #[arg(long, default_value = "frame.png")]
    pub out: PathBuf,
    /// Replace the output file if it exists.
    #[arg(long)]
    pub overwrite: bool,
    /// Scene time, seconds (poses the movers).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub time: f64,
    /// Take the camera from the scene's camera path at this time, seconds (also sets --time).
    #[arg(long, conflicts_with = "camera", allow_hyphen_values = true)]
    pub path_time: Option<f64>,
    /// Take the camera from frame N of the camera path flown in --path-frames even steps, as the
    /// benchmark does (so any configuration can be compared on a benchmark frame).
    #[arg(long, conflicts_with_all = ["camera", "path_time"])]
    pub path_frame: Option<u32>,
    /// Frames the path is divided into for --path-frame (the benchmark's --frames).
    #[arg(long, default_value_t = 60, value_parser = super::values::frame_count)]
    pub path_frames: u32,
    /// Draw the stats overlay into the image, as the viewer shows it.
    #[arg(long)]
    pub overlay: bool,
    /// Also write the occlusion buffers (OUT.occlusion-static/dynamic/horizon/combined.png) and the
    /// portal regions (OUT.portals.png) as images.
    #[arg(long)]
    pub debug_occlusion: bool,
    /// Draw at this fraction of --size on each axis (0.1 to 1) and upscale (see --upscale), with τ
    /// kept in output pixels: what the viewer's frame budget does.
    #[arg(long, default_value_t = 1.0)]
    pub render_scale: f32,
}

impl RenderArgs {
    pub fn config(&self) -> Result<RenderConfig> {
        if !(0.1..=1.0).contains(&self.render_scale) {
            bail!(
                "--render-scale {} must be between 0.1 and 1 (a fraction of --size)",
                self.render_scale
            );
        }
        if !self.time.is_finite() {
            bail!("--time {} must be a finite number of seconds", self.time);
        }
        if let Some(t) = self.path_time.filter(|t| !t.is_finite()) {
            bail!("--path-time {t} must be a finite number of seconds");
        }
        if let Some(n) = self.path_frame.filter(|n| *n >= self.path_frames) {
            bail!(
                "--path-frame {n} must be below --path-frames {} (frames count from 0)",
                self.path_frames
            );
        }
        Ok(RenderConfig {
            world: self.world.source()?,
            stream: self.stream.budget()?,
            view: self.view.settings()?,
            size: self.size,
            out: self.out.clone(),
            overwrite: self.overwrite,
            time: self.time,
            path_time: self.path_time,
            path_frame: self.path_frame,
            path_frames: self.path_frames,
            overlay: self.overlay,
            debug_occlusion: self.debug_occlusion,
            render_scale: self.render_scale,
        })
    }
}
