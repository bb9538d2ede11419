//! The shader registry: every `shaders/*.wgsl` file, embedded with `include_str!`.

/// One WGSL source file.
#[derive(Clone, Copy, Debug)]
pub struct ShaderSource {
    pub file_name: &'static str,
    pub code: &'static str,
}

/// Where the sky table holds a direction; prepended to the passes that read the sky.
pub const SKY: ShaderSource = ShaderSource {
    file_name: "sky.wgsl",
    code: include_str!("../../shaders/sky.wgsl"),
};

/// Declarations every geometry pass shares (frame uniform, fog, dither); prepended to them.
pub const COMMON: ShaderSource = ShaderSource {
    file_name: "common.wgsl",
    code: include_str!("../../shaders/common.wgsl"),
};

/// Sun and sky of the geometry passes (lit-height shadows, sky table, fog); needs `sky.wgsl` and
/// `common.wgsl`.
pub const SUN_SHADOW: ShaderSource = ShaderSource {
    file_name: "sun_shadow.wgsl",
    code: concat!(
        include_str!("../../shaders/sky.wgsl"),
        include_str!("../../shaders/common.wgsl"),
        include_str!("../../shaders/sun_shadow.wgsl")
    ),
};

pub const TERRAIN: ShaderSource = ShaderSource {
    file_name: "terrain.wgsl",
    code: concat!(
        include_str!("../../shaders/sky.wgsl"),
        include_str!("../../shaders/common.wgsl"),
        include_str!("../../shaders/sun_shadow.wgsl"),
        include_str!("../../shaders/terrain.wgsl")
    ),
};

pub const MESH: ShaderSource = ShaderSource {
    file_name: "mesh.wgsl",
    code: concat!(
        include_str!("../../shaders/sky.wgsl"),
        include_str!("../../shaders/common.wgsl"),
        include_str!("../../shaders/sun_shadow.wgsl"),
        include_str!("../../shaders/mesh.wgsl")
    ),
};

/// AO visibility and its blur; self-contained.
pub const AO: ShaderSource = ShaderSource {
    file_name: "ao.wgsl",
    code: include_str!("../../shaders/ao.wgsl"),
};

/// colour + ambient · V, and the sky behind everything, into the final target; needs `sky.wgsl`.
pub const COMPOSITE: ShaderSource = ShaderSource {
    file_name: "composite.wgsl",
    code: concat!(
        include_str!("../../shaders/sky.wgsl"),
        include_str!("../../shaders/composite.wgsl")
    ),
};

/// The static layer drawn into the movers' layer; self-contained.
pub const LAYER_COPY: ShaderSource = ShaderSource {
    file_name: "layer_copy.wgsl",
    code: include_str!("../../shaders/layer_copy.wgsl"),
};

/// The frame drawn at a render scale below 1, upscaled to the target; self-contained.
pub const UPSCALE: ShaderSource = ShaderSource {
    file_name: "upscale.wgsl",
    code: include_str!("../../shaders/upscale.wgsl"),
};

/// All shaders; a test checks this matches the files in `shaders/`.
pub const ALL: &[ShaderSource] = &[
    SKY, COMMON, SUN_SHADOW, TERRAIN, MESH, AO, COMPOSITE, LAYER_COPY, UPSCALE,
];

impl ShaderSource {
    pub fn module(&self, device: &wgpu::Device) -> wgpu::ShaderModule {
        device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(self.file_name),
            source: wgpu::ShaderSource::Wgsl(self.code.into()),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse_and_validate(source: &ShaderSource) -> Result<naga::Module, String> {
        let module = naga::front::wgsl::parse_str(source.code)
            .map_err(|e| format!("{}: {}", source.file_name, e.emit_to_string(source.code)))?;
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::all(),
        )
        .validate(&module)
        .map_err(|e| format!("{}: {}", source.file_name, e.emit_to_string(source.code)))?;
        Ok(module)
    }

    #[test]
    fn every_shader_file_is_registered_parses_and_validates() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
        let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".wgsl"))
            .collect();
        on_disk.sort();
        let mut registered: Vec<String> = ALL.iter().map(|s| s.file_name.to_string()).collect();
        registered.sort();
        assert_eq!(on_disk, registered, "shaders/ and shaders::ALL differ");
        let failures: Vec<String> = ALL
            .iter()
            .filter_map(|s| parse_and_validate(s).err())
            .collect();
        assert!(failures.is_empty(), "{}", failures.join("\n\n"));
    }

    /// Size naga computes for a named struct type.
    fn wgsl_struct_size(module: &naga::Module, name: &str) -> u32 {
        let mut layouter = naga::proc::Layouter::default();
        layouter
            .update(module.to_ctx())
            .unwrap_or_else(|e| panic!("layout: {e}"));
        let (handle, _) = module
            .types
            .iter()
            .find(|(_, t)| t.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("no struct {name}"));
        layouter[handle].size
    }

    #[test]
    fn gpu_data_structs_match_their_wgsl_twins() {
        use crate::render::gpu_data::*;
        let module = parse_and_validate(&TERRAIN).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            wgsl_struct_size(&module, "Frame") as usize,
            std::mem::size_of::<FrameUniform>()
        );
        assert_eq!(
            wgsl_struct_size(&module, "TerrainUniform") as usize,
            std::mem::size_of::<TerrainUniform>()
        );
        let ao = parse_and_validate(&AO).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            wgsl_struct_size(&ao, "AoUniform") as usize,
            std::mem::size_of::<AoUniform>()
        );
        assert_eq!(
            wgsl_struct_size(&module, "SunShadow") as usize,
            std::mem::size_of::<SunShadowUniform>()
        );
        let composite = parse_and_validate(&COMPOSITE).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            wgsl_struct_size(&composite, "CompositeUniform") as usize,
            std::mem::size_of::<CompositeUniform>()
        );
        let mesh = parse_and_validate(&MESH).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            wgsl_struct_size(&mesh, "ModelUniform") as usize,
            std::mem::size_of::<ModelUniform>()
        );
    }
}
