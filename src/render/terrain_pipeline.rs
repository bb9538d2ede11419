//! The terrain patches' pipelines and index list: one vertex stage (`vs_main`, stitching and null
//! samples) with the fragment stage each use needs.

use super::gpu::Gpu;
use super::gpu_data::NodeInstance;
use super::terrain_program::TerrainProgram;

/// What a patch pipeline's fragment stage does.
#[derive(Clone, Copy, Debug)]
pub(super) enum Fragment {
    /// Nothing but the null discard (`fs_depth`): the deferred shading follows.
    DepthOnly,
    /// The same, and a mark where it wins the depth test (`fs_depth_marked`): the second pass's
    /// nodes, whose deferred shading then shades only the marked pixels.
    DepthMarked,
    /// Shaded as drawn (`fs_main`), with or without the object-shadow code.
    Shaded { object_shadows: bool },
}

/// Which pass of the frame-depth test a pipeline draws nodes in, for its depth test.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum NodePass {
    /// Nearer wins; a tie keeps what was drawn first.
    First,
    /// The second pass's nodes win ties too (`GreaterEqual`). Without the frame-depth test every
    /// node is drawn before anything else, so a surface at exactly a node's depth (a building's
    /// floor on its levelled site) loses to it; drawn after the first pass, the node must still
    /// win, or culling would change that pixel (it did: one pixel of the temple's simplified
    /// shell over a node in front of it, in `tests/culling_pixels.rs`).
    Second,
}

pub(super) fn create_pipeline(
    gpu: &Gpu,
    layout: &wgpu::PipelineLayout,
    depth_format: wgpu::TextureFormat,
    pass: NodePass,
    polygon_mode: wgpu::PolygonMode,
    fragment: Fragment,
    program: TerrainProgram,
) -> wgpu::RenderPipeline {
    let (output, entry) = match fragment {
        Fragment::DepthOnly => (
            super::Output::Layer {
                object_shadows: false,
            },
            "fs_depth",
        ),
        Fragment::DepthMarked => (
            super::Output::Layer {
                object_shadows: false,
            },
            "fs_depth_marked",
        ),
        Fragment::Shaded { object_shadows } => (super::Output::Layer { object_shadows }, "fs_main"),
    };
    let constants = program.constants(output);
    // Depth only: drawn in a pass of its own with no colour targets (or the mark alone).
    let targets = match fragment {
        Fragment::DepthOnly => Vec::new(),
        Fragment::DepthMarked => vec![Some(wgpu::ColorTargetState::from(
            super::terrain_shade::MARK_FORMAT,
        ))],
        Fragment::Shaded { .. } => output.targets(),
    };
    let device = &gpu.device;
    let module = program.module(device);
    let attributes = wgpu::vertex_attr_array![
        0 => Sint32x2,
        1 => Uint32x2,
        2 => Uint32x4,
        3 => Float32,
    ];
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(&format!(
            "TerrainPass::pipeline_{polygon_mode:?}_{fragment:?}"
        )),
        layout: Some(layout),
        vertex: wgpu::VertexState {
            module: &module,
            entry_point: Some("vs_main"),
            compilation_options: Default::default(),
            buffers: &[Some(wgpu::VertexBufferLayout {
                array_stride: std::mem::size_of::<NodeInstance>() as u64,
                step_mode: wgpu::VertexStepMode::Instance,
                attributes: &attributes,
            })],
        },
        primitive: wgpu::PrimitiveState {
            topology: wgpu::PrimitiveTopology::TriangleList,
            front_face: wgpu::FrontFace::Ccw,
            cull_mode: Some(wgpu::Face::Back),
            polygon_mode,
            ..Default::default()
        },
        depth_stencil: Some(wgpu::DepthStencilState {
            depth_compare: Some(match pass {
                NodePass::First => wgpu::CompareFunction::Greater,
                NodePass::Second => wgpu::CompareFunction::GreaterEqual,
            }),
            ..super::reversed_z_depth(depth_format)
        }),
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module: &module,
            entry_point: Some(entry),
            compilation_options: wgpu::PipelineCompilationOptions {
                constants: &constants,
                ..Default::default()
            },
            targets: &targets,
        }),
        multiview_mask: None,
        cache: None,
    })
}

/// Index list of a `cells × cells` patch; each quad split along its (0,0)–(1,1) diagonal, counter-clockwise
/// seen from above (+y), matching `pyramid::quad_surface_height`.
pub fn patch_indices(cells: u32) -> Vec<u32> {
    let row = cells + 1;
    let mut indices = Vec::with_capacity((cells * cells * 6) as usize);
    for j in 0..cells {
        for i in 0..cells {
            let v00 = j * row + i;
            let (v10, v01, v11) = (v00 + 1, v00 + row, v00 + row + 1);
            indices.extend_from_slice(&[v00, v11, v10, v00, v01, v11]);
        }
    }
    indices
}
