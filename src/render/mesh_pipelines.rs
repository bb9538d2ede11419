//! The mesh pass's pipelines: for meshes and impostors, the depth pre-pass, the lit fill with and
//! without a pre-pass before it, with and without the object-shadow code, and the wireframe view.
//!
//! **Why a depth pre-pass, and only for some instances.** Leaves are alpha-tested cards. A fragment
//! shader that may `discard` is shaded before its depth test (llvmpipe tests late then, as most GPUs
//! do), so every overlapping card of a crown was lit, shadowed and fogged. A batch that takes the
//! pre-pass is drawn twice: depth only with the cut-outs (`fs_shadow`), then lit with an `Equal` depth
//! test and no `discard` (`fs_main_prepassed`), which is tested before shading, so each of its pixels
//! is lit once; the terrain, drawn between the two, skips the pixels such trees cover. The price is a
//! second run of the vertex stage, which outweighs the saving where a batch has more triangles than
//! pixels (a near tree at full detail), so [`super::mesh_pass`] gives the pre-pass only to instances
//! drawn with leaf cards that have few triangles per covered pixel (each instance on its own, so
//! culling others does not change how an instance is drawn). Either way the image is the same: the pre-pass changes which
//! fragments are shaded, not which one is seen, except at exact depth ties: a fragment the pre-pass
//! cut away that lies at exactly the depth of the one kept (the shared trunk of two cross-fading
//! levels) is lit too, and the later draw's colour wins. Measured: 8 of 921,600 pixels on a
//! Shennongjia frame, none on the temple, house and movers frames.

use super::gpu::Gpu;
use super::mesh_data::vertex_layouts;
use super::output::Output;
use super::shaders;

/// How a mesh pipeline uses the depth buffer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum DepthUse {
    /// Tests, cuts and writes depth in one pass.
    Own,
    /// Depth only, with the cut-outs (`fs_shadow`).
    Prepass,
    /// Lit, drawn where the pre-pass left this very fragment's depth (`fs_main_prepassed`).
    AfterPrepass,
}

/// What a mesh pipeline draws: model levels (with or without the billboard clouds' atlas code,
/// `BILLBOARD_CLOUDS` in mesh.wgsl), or impostor cards (whose views are in the atlas).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Program {
    Mesh { billboard_clouds: bool },
    Impostor,
}

impl Program {
    /// The fragment stage's constants beyond the output's.
    pub(super) fn constants(self) -> [(&'static str, f64); 1] {
        let reads_atlas = match self {
            Program::Mesh { billboard_clouds } => billboard_clouds,
            Program::Impostor => true,
        };
        [("BILLBOARD_CLOUDS", f64::from(u8::from(reads_atlas)))]
    }
}

/// One pipeline for mesh levels, one for the levels that read the billboard clouds' atlas (where
/// the scene has any), and one for impostor cards.
pub(super) struct PipelinePair {
    mesh: wgpu::RenderPipeline,
    cloud: Option<wgpu::RenderPipeline>,
    pub(super) impostor: wgpu::RenderPipeline,
}

impl PipelinePair {
    fn new(
        gpu: &Gpu,
        layout: &wgpu::PipelineLayout,
        depth_format: wgpu::TextureFormat,
        output: Output,
        polygon_mode: wgpu::PolygonMode,
        depth_use: DepthUse,
        billboard_clouds: bool,
    ) -> Self {
        let make = |program| {
            create_pipeline(
                gpu,
                layout,
                depth_format,
                output,
                program,
                polygon_mode,
                depth_use,
            )
        };
        Self {
            mesh: make(Program::Mesh {
                billboard_clouds: false,
            }),
            cloud: billboard_clouds.then(|| {
                make(Program::Mesh {
                    billboard_clouds: true,
                })
            }),
            impostor: make(Program::Impostor),
        }
    }

    /// The pipeline for a mesh level: with the atlas code only where the level reads the atlas, so
    /// a scene's thinned and full levels do not run it under masks on a CPU rasteriser.
    pub(super) fn mesh(&self, reads_atlas: bool) -> &wgpu::RenderPipeline {
        for_level(&self.mesh, self.cloud.as_ref(), reads_atlas)
    }
}

/// `cloud` for a level that reads the atlas where the scene has one, else `plain`.
pub(super) fn for_level<'p>(
    plain: &'p wgpu::RenderPipeline,
    cloud: Option<&'p wgpu::RenderPipeline>,
    reads_atlas: bool,
) -> &'p wgpu::RenderPipeline {
    match cloud {
        Some(cloud) if reads_atlas => cloud,
        _ => plain,
    }
}

/// The lit fills: one-pass, and after a pre-pass.
struct LitPair {
    own: PipelinePair,
    after_prepass: PipelinePair,
}

impl LitPair {
    fn new(
        gpu: &Gpu,
        layout: &wgpu::PipelineLayout,
        depth: wgpu::TextureFormat,
        output: Output,
        billboard_clouds: bool,
    ) -> Self {
        let fill = wgpu::PolygonMode::Fill;
        let pair = |depth_use| {
            PipelinePair::new(
                gpu,
                layout,
                depth,
                output,
                fill,
                depth_use,
                billboard_clouds,
            )
        };
        Self {
            own: pair(DepthUse::Own),
            after_prepass: pair(DepthUse::AfterPrepass),
        }
    }

    fn get(&self, depth_use: DepthUse) -> &PipelinePair {
        match depth_use {
            DepthUse::AfterPrepass => &self.after_prepass,
            DepthUse::Own | DepthUse::Prepass => &self.own,
        }
    }
}

/// Every pipeline the mesh pass draws layers with; the rarely used ones are made on first use.
pub(super) struct MeshPipelines {
    layout: wgpu::PipelineLayout,
    depth_format: wgpu::TextureFormat,
    /// The lit output (with or without the object-shadow code) of the colour pipelines.
    lit_output: Output,
    prepass: PipelinePair,
    lit: LitPair,
    /// Without the object-shadow code, made the first time shadows are switched off in a scene that
    /// has casters.
    unshadowed: Option<LitPair>,
    /// Lines, made the first time the wireframe view is asked for.
    wireframe: Option<PipelinePair>,
    /// Some model has billboard clouds: each pair also has a mesh pipeline with the atlas code,
    /// for the levels that read it.
    billboard_clouds: bool,
}

impl MeshPipelines {
    pub(super) fn new(
        gpu: &Gpu,
        layout: wgpu::PipelineLayout,
        depth_format: wgpu::TextureFormat,
        lit_output: Output,
        billboard_clouds: bool,
    ) -> Self {
        let fill = wgpu::PolygonMode::Fill;
        Self {
            prepass: PipelinePair::new(
                gpu,
                &layout,
                depth_format,
                lit_output,
                fill,
                DepthUse::Prepass,
                billboard_clouds,
            ),
            lit: LitPair::new(gpu, &layout, depth_format, lit_output, billboard_clouds),
            unshadowed: None,
            wireframe: None,
            layout,
            depth_format,
            lit_output,
            billboard_clouds,
        }
    }

    /// Whether the lit pipelines compile the object-shadow code in.
    pub(super) fn shadows_compiled_in(&self) -> bool {
        self.lit_output
            == Output::Layer {
                object_shadows: true,
            }
    }

    /// Makes the pipelines `unshadowed` and `wireframe` need, if not made yet.
    pub(super) fn ensure(&mut self, gpu: &Gpu, unshadowed: bool, wireframe: bool) {
        let (layout, depth) = (&self.layout, self.depth_format);
        if unshadowed && self.unshadowed.is_none() {
            let plain = Output::Layer {
                object_shadows: false,
            };
            self.unshadowed = Some(LitPair::new(
                gpu,
                layout,
                depth,
                plain,
                self.billboard_clouds,
            ));
        }
        if wireframe && self.wireframe.is_none() {
            let line = wgpu::PolygonMode::Line;
            let output = self.lit_output;
            self.wireframe = Some(PipelinePair::new(
                gpu,
                layout,
                depth,
                output,
                line,
                DepthUse::Own,
                self.billboard_clouds,
            ));
        }
    }

    /// Whether some model has billboard clouds (their levels get pipelines with the atlas code).
    pub(super) fn has_billboard_clouds(&self) -> bool {
        self.billboard_clouds
    }

    /// The depth pre-pass.
    pub(super) fn prepass(&self) -> &PipelinePair {
        &self.prepass
    }

    /// The lit fill for a batch drawn with `depth_use` (the one-pass pipelines for `Own`); the
    /// wireframe view's lines when `wireframe`, else without shadows when `unshadowed` (falling back
    /// to what exists if [`MeshPipelines::ensure`] was not called).
    pub(super) fn lit(
        &self,
        depth_use: DepthUse,
        unshadowed: bool,
        wireframe: bool,
    ) -> &PipelinePair {
        match (&self.wireframe, &self.unshadowed) {
            (Some(lines), _) if wireframe => lines,
            (_, Some(plain)) if unshadowed => plain.get(depth_use),
            _ => self.lit.get(depth_use),
        }
    }
}

pub(super) fn create_pipeline(
    gpu: &Gpu,
    layout: &wgpu::PipelineLayout,
    depth_format: wgpu::TextureFormat,
    output: Output,
    program: Program,
    polygon_mode: wgpu::PolygonMode,
    depth_use: DepthUse,
) -> wgpu::RenderPipeline {
    let module = shaders::MESH.module(&gpu.device);
    let [vertex_layout, instance_layout] = vertex_layouts();
    let mut constants = output.constants();
    constants.extend(program.constants());
    let impostor = program == Program::Impostor;
    let mesh_buffers = [Some(vertex_layout), Some(instance_layout.clone())];
    let impostor_buffers = [Some(instance_layout)];
    let mut depth_stencil = super::reversed_z_depth(depth_format);
    let mut targets = output.targets();
    let mut entry_point = output.fragment_entry();
    match depth_use {
        DepthUse::Own => {}
        DepthUse::Prepass => {
            entry_point = "fs_shadow";
            for target in targets.iter_mut().flatten() {
                target.write_mask = wgpu::ColorWrites::empty();
            }
        }
        DepthUse::AfterPrepass => {
            entry_point = "fs_main_prepassed";
            depth_stencil.depth_write_enabled = Some(false);
            depth_stencil.depth_compare = Some(wgpu::CompareFunction::Equal);
        }
    }
    gpu.device
        .create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some(&format!(
                "MeshPass::{}{output:?}_{polygon_mode:?}_{depth_use:?}",
                match program {
                    Program::Impostor => "impostor_",
                    Program::Mesh {
                        billboard_clouds: true,
                    } => "clouds_",
                    Program::Mesh { .. } => "",
                }
            )),
            layout: Some(layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some(if impostor { "vs_impostor" } else { "vs_main" }),
                compilation_options: Default::default(),
                buffers: if impostor {
                    &impostor_buffers
                } else {
                    &mesh_buffers
                },
            },
            // No back-face culling: glTF double-sided materials and leaf cards need both faces;
            // the fragment shader flips normals on back faces.
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::TriangleList,
                cull_mode: None,
                polygon_mode,
                ..Default::default()
            },
            depth_stencil: Some(depth_stencil),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some(entry_point),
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
