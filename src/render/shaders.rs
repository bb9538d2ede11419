//! The shader registry: every `shaders/*.wgsl` file, embedded with `include_str!`.

/// One WGSL source file.
#[derive(Clone, Copy, Debug)]
pub struct ShaderSource {
    pub file_name: &'static str,
    pub code: &'static str,
}

pub const TERRAIN: ShaderSource = ShaderSource {
    file_name: "terrain.wgsl",
    code: include_str!("../../shaders/terrain.wgsl"),
};

/// All shaders; a test checks this matches the files in `shaders/`.
pub const ALL: &[ShaderSource] = &[TERRAIN];

impl ShaderSource {
    pub fn module(&self, device: &wgpu::Device) -> wgpu::ShaderModule {
        device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(self.file_name),
            source: wgpu::ShaderSource::Wgsl(self.code.into()),
        })
    }
}
