//! Which terrain shader a terrain's pipelines are built from, and the constants that strip from it
//! what the terrain does not use.

use super::output::Output;
use super::shaders::ShaderSource;

/// The terrain program: heights held whole or streamed, with or without draped imagery.
#[derive(Clone, Copy, Debug)]
pub struct TerrainProgram {
    pub source: ShaderSource,
    /// The terrain has imagery: `IMAGERY` in terrain.wgsl. Without it the pipelines carry none of
    /// the imagery code, which a CPU rasteriser would otherwise run under masks on every pixel.
    pub imagery: bool,
}

impl TerrainProgram {
    pub fn new(source: ShaderSource, imagery: bool) -> Self {
        Self { source, imagery }
    }

    pub fn module(self, device: &wgpu::Device) -> wgpu::ShaderModule {
        self.source.module(device)
    }

    /// The fragment stage's pipeline-overridable constants for a pipeline writing `output`.
    pub fn constants(self, output: Output) -> Vec<(&'static str, f64)> {
        let mut constants = output.constants();
        constants.push(("IMAGERY", f64::from(u8::from(self.imagery))));
        constants
    }
}
