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

/// `opaque`: how a branch tests a uniform alone (lavapipe recompiles shaders whose branches do so
/// directly); prepended to the files that branch on uniform flags.
pub const UNIFORM_BRANCH: ShaderSource = ShaderSource {
    file_name: "uniform_branch.wgsl",
    code: include_str!("../../shaders/uniform_branch.wgsl"),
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
        include_str!("../../shaders/uniform_branch.wgsl"),
        include_str!("../../shaders/sun_shadow.wgsl")
    ),
};

/// The terrain held whole (`terrain_grid.wgsl`: one height and one normal texture).
pub const TERRAIN: ShaderSource = ShaderSource {
    file_name: "terrain.wgsl",
    code: concat!(
        include_str!("../../shaders/sky.wgsl"),
        include_str!("../../shaders/common.wgsl"),
        include_str!("../../shaders/uniform_branch.wgsl"),
        include_str!("../../shaders/sun_shadow.wgsl"),
        include_str!("../../shaders/terrain.wgsl"),
        include_str!("../../shaders/terrain_grid.wgsl")
    ),
};

/// The terrain streamed from a tile atlas.
pub const TERRAIN_TILES: ShaderSource = ShaderSource {
    file_name: "terrain_tiles.wgsl",
    code: concat!(
        include_str!("../../shaders/sky.wgsl"),
        include_str!("../../shaders/common.wgsl"),
        include_str!("../../shaders/uniform_branch.wgsl"),
        include_str!("../../shaders/sun_shadow.wgsl"),
        include_str!("../../shaders/terrain.wgsl"),
        include_str!("../../shaders/terrain_tiles.wgsl")
    ),
};

pub const MESH: ShaderSource = ShaderSource {
    file_name: "mesh.wgsl",
    code: concat!(
        include_str!("../../shaders/sky.wgsl"),
        include_str!("../../shaders/common.wgsl"),
        include_str!("../../shaders/uniform_branch.wgsl"),
        include_str!("../../shaders/sun_shadow.wgsl"),
        include_str!("../../shaders/mesh.wgsl")
    ),
};

/// AO visibility and its blur.
pub const AO: ShaderSource = ShaderSource {
    file_name: "ao.wgsl",
    code: concat!(
        include_str!("../../shaders/uniform_branch.wgsl"),
        include_str!("../../shaders/ao.wgsl")
    ),
};

/// colour + ambient · V, and the sky behind everything, into the final target; needs `sky.wgsl`.
pub const COMPOSITE: ShaderSource = ShaderSource {
    file_name: "composite.wgsl",
    code: concat!(
        include_str!("../../shaders/sky.wgsl"),
        include_str!("../../shaders/uniform_branch.wgsl"),
        include_str!("../../shaders/composite.wgsl")
    ),
};

/// The static layer drawn into the movers' layer; self-contained.
pub const LAYER_COPY: ShaderSource = ShaderSource {
    file_name: "layer_copy.wgsl",
    code: include_str!("../../shaders/layer_copy.wgsl"),
};

/// Trees drawn into the shadow cascades as their stamps; self-contained.
pub const SHADOW_STAMP: ShaderSource = ShaderSource {
    file_name: "shadow_stamp.wgsl",
    code: include_str!("../../shaders/shadow_stamp.wgsl"),
};

/// The static layer's depth reduced by 4 × 4 for the frame-depth test's read-back; self-contained.
pub const DEPTH_REDUCE: ShaderSource = ShaderSource {
    file_name: "depth_reduce.wgsl",
    code: include_str!("../../shaders/depth_reduce.wgsl"),
};

/// The frame drawn at a render scale below 1, upscaled to the target; self-contained.
pub const UPSCALE: ShaderSource = ShaderSource {
    file_name: "upscale.wgsl",
    code: include_str!("../../shaders/upscale.wgsl"),
};

/// The overlay's cached layer blended over the frame; self-contained.
pub const OVERLAY_LAYER: ShaderSource = ShaderSource {
    file_name: "overlay_layer.wgsl",
    code: include_str!("../../shaders/overlay_layer.wgsl"),
};

/// egui's meshes, drawn by the overlay's own painter; self-contained.
pub const EGUI_PAINT: ShaderSource = ShaderSource {
    file_name: "egui_paint.wgsl",
    code: include_str!("../../shaders/egui_paint.wgsl"),
};

/// All shaders; a test checks this matches the files in `shaders/`.
pub const ALL: &[ShaderSource] = &[
    SKY,
    UNIFORM_BRANCH,
    COMMON,
    SUN_SHADOW,
    TERRAIN,
    TERRAIN_TILES,
    MESH,
    AO,
    COMPOSITE,
    LAYER_COPY,
    DEPTH_REDUCE,
    SHADOW_STAMP,
    UPSCALE,
    OVERLAY_LAYER,
    EGUI_PAINT,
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

    /// Files only ever appended to another (named by the source they complete), never a program.
    const PARTS: &[&str] = &["terrain_grid.wgsl"];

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
            .filter(|n| n.ends_with(".wgsl") && !PARTS.contains(&n.as_str()))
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

    /// The members (name, byte offset) and size naga computes for a named struct type.
    fn wgsl_struct_layout(module: &naga::Module, name: &str) -> (Vec<(String, usize)>, usize) {
        let mut layouter = naga::proc::Layouter::default();
        layouter
            .update(module.to_ctx())
            .unwrap_or_else(|e| panic!("layout: {e}"));
        let (handle, ty) = module
            .types
            .iter()
            .find(|(_, t)| t.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("no struct {name}"));
        let naga::TypeInner::Struct { members, .. } = &ty.inner else {
            panic!("{name} is not a struct");
        };
        let fields = members
            .iter()
            .map(|m| (m.name.clone().unwrap_or_default(), m.offset as usize))
            .collect();
        (fields, layouter[handle].size as usize)
    }

    /// Every WGSL member has a Rust field of its name at its offset, every Rust field is a member
    /// or explicit `_pad…` padding, and the sizes agree.
    fn assert_twins<T: crate::render::gpu_data::GpuLayout>(module: &naga::Module) {
        let (wgsl, wgsl_size) = wgsl_struct_layout(module, T::WGSL_NAME);
        let rust: Vec<(String, usize)> = T::fields()
            .into_iter()
            .filter(|(name, _)| !name.starts_with("_pad"))
            .map(|(name, offset)| (name.to_string(), offset))
            .collect();
        assert_eq!(rust, wgsl, "{}: fields (name, offset)", T::WGSL_NAME);
        assert_eq!(
            std::mem::size_of::<T>(),
            wgsl_size,
            "{}: size",
            T::WGSL_NAME
        );
    }

    #[test]
    fn gpu_data_structs_match_their_wgsl_twins_by_name_and_offset() {
        use crate::render::gpu_data::*;
        let parse = |s: &ShaderSource| parse_and_validate(s).unwrap_or_else(|e| panic!("{e}"));
        let terrain = parse(&TERRAIN);
        assert_twins::<FrameUniform>(&terrain);
        assert_twins::<TerrainUniform>(&terrain);
        assert_twins::<TerrainUniform>(&parse(&TERRAIN_TILES));
        assert_twins::<SunShadowUniform>(&terrain);
        let ao = parse(&AO);
        assert_twins::<AoUniform>(&ao);
        assert_twins::<SkyVolumeGpu>(&ao);
        assert_twins::<SkyLightUniform>(&ao);
        assert_twins::<CompositeUniform>(&parse(&COMPOSITE));
        assert_twins::<ModelUniform>(&parse(&MESH));
    }

    #[test]
    fn a_field_out_of_place_is_caught() {
        // The check itself: a twin whose field sits at another offset must fail it.
        #[repr(C)]
        struct Swapped {
            near_m: f32,
            world_rel_from_clip: [[f32; 4]; 4],
        }
        impl crate::render::gpu_data::GpuLayout for Swapped {
            const WGSL_NAME: &'static str = "CompositeUniform";
            fn fields() -> Vec<(&'static str, usize)> {
                vec![
                    ("near_m", std::mem::offset_of!(Swapped, near_m)),
                    (
                        "world_rel_from_clip",
                        std::mem::offset_of!(Swapped, world_rel_from_clip),
                    ),
                ]
            }
        }
        let module = parse_and_validate(&COMPOSITE).unwrap_or_else(|e| panic!("{e}"));
        let caught = std::panic::catch_unwind(|| assert_twins::<Swapped>(&module));
        assert!(caught.is_err());
    }
}
