//! The terrain's deferred shading: after its patches are drawn depth-only, one full-screen pass
//! (`vs_resolve`, `fs_resolve` in `shaders/terrain.wgsl`) rebuilds each terrain pixel's point from
//! that depth and shades it once, into the layer's colour and ambient; trees and buildings are drawn
//! over it afterwards. With the frame-depth test the second pass's nodes are shaded by a second
//! run (`fs_resolve_marked`) over the pixels they marked, within the grid cells they can cover.
//!
//! Why: lavapipe (and any CPU rasteriser) runs the fragment shader on whole 4×4 blocks of every
//! triangle it touches, and the terrain's triangles are a few pixels each (τ = 1 px), so shading them
//! as drawn ran the shader several times per pixel covered. Measured on the terrain scene at
//! 1280×720 (lavapipe, README): see "The terrain pass" there.

use super::composite_pass::SKY_GRID;
use super::gpu::Gpu;
use super::grid_runs::{row_runs, run_vertices};
use super::layers::Layer;
use super::output::Output;
use super::terrain_program::TerrainProgram;

/// Vertices of the screen grid the resolve draws (`SKY_GRID` in sky.wgsl: 32 × 18 quads).
const GRID_VERTICES: u32 = super::composite_pass::SKY_GRID_VERTICES;

/// Format of the mark the second pass's terrain leaves where it wins the depth test.
pub const MARK_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R8Unorm;

/// Which pixels a run of the shading shades.
pub enum Shading<'c> {
    /// The first pass's: every terrain pixel, the rest of the colour cleared to this (the
    /// terrain's depth pass before it cleared only the depth).
    Every(wgpu::Color),
    /// The second pass's: the pixels its nodes marked, over what is there, within these cells
    /// (vertex ranges of the grid, [`grid_cells`]; none when empty).
    Marked(&'c [std::ops::Range<u32>]),
}

/// Which resolve: with the object-shadow code or not, and reading every terrain pixel or only the
/// marked ones (the second pass's).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
struct Variant {
    object_shadows: bool,
    marked: bool,
}

pub struct TerrainShade {
    /// The terrain program (heights held whole or streamed, imagery or not).
    program: TerrainProgram,
    /// Group 3: the static layer's depth and the mark.
    depth_layout: wgpu::BindGroupLayout,
    pipeline_layout: wgpu::PipelineLayout,
    /// Made as first needed: a CPU rasteriser runs a disabled branch anyway, so shadows off and
    /// the mark are pipelines of their own, not branches.
    pipelines: std::collections::HashMap<Variant, wgpu::RenderPipeline>,
    object_shadows: bool,
    /// This frame draws object shadows.
    shadows: bool,
    /// The depth and mark it reads, bound when the layers are made.
    depth_bind_group: Option<wgpu::BindGroup>,
    /// Where the second pass's terrain won the depth test (`fs_depth_marked`), at the layer's size.
    mark: Option<wgpu::TextureView>,
}

impl TerrainShade {
    pub fn new(
        gpu: &Gpu,
        frame_layout: &wgpu::BindGroupLayout,
        terrain_layout: &wgpu::BindGroupLayout,
        shadow_layout: &wgpu::BindGroupLayout,
        object_shadows: bool,
        program: TerrainProgram,
    ) -> Self {
        let device = &gpu.device;
        let depth_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("TerrainShade::depth_layout"),
            entries: &[0, 1].map(|binding| {
                super::texture_2d_layout_entry(binding, false, wgpu::ShaderStages::FRAGMENT)
            }),
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("TerrainShade::pipeline_layout"),
            bind_group_layouts: &[
                Some(frame_layout),
                Some(terrain_layout),
                Some(shadow_layout),
                Some(&depth_layout),
            ],
            immediate_size: 0,
        });
        let mut shade = Self {
            program,
            depth_layout,
            pipeline_layout,
            pipelines: Default::default(),
            object_shadows,
            shadows: true,
            depth_bind_group: None,
            mark: None,
        };
        shade.ensure(gpu, false);
        shade
    }

    /// Reads `depth` (the static layer's, `size` pixels) from now on, with a mark of that size.
    pub fn bind_depth(&mut self, gpu: &Gpu, depth: &wgpu::TextureView, size: (u32, u32)) {
        let mark = super::target::target_texture(
            gpu,
            "TerrainShade::mark",
            size,
            MARK_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
            &[],
        )
        .create_view(&Default::default());
        self.depth_bind_group = Some(gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("TerrainShade::depth"),
            layout: &self.depth_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::TextureView(depth),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(&mark),
                },
            ],
        }));
        self.mark = Some(mark);
    }

    /// The mark the second pass's terrain depth writes (once the layers are made).
    pub fn mark_view(&self) -> Option<&wgpu::TextureView> {
        self.mark.as_ref()
    }

    /// Whether this frame draws object shadows; makes the pipeline without them if it needs it.
    pub fn prepare(&mut self, gpu: &Gpu, shadows: bool) {
        self.shadows = shadows;
        self.ensure(gpu, false);
    }

    /// Makes the marked resolve of this frame's variant if it is missing.
    pub fn prepare_marked(&mut self, gpu: &Gpu) {
        self.ensure(gpu, true);
    }

    fn variant(&self, marked: bool) -> Variant {
        Variant {
            object_shadows: self.object_shadows && self.shadows,
            marked,
        }
    }

    fn ensure(&mut self, gpu: &Gpu, marked: bool) {
        let variant = self.variant(marked);
        if !self.pipelines.contains_key(&variant) {
            let pipeline = create_pipeline(gpu, &self.pipeline_layout, variant, self.program);
            self.pipelines.insert(variant, pipeline);
        }
    }

    /// Shades the terrain pixels of `layer`'s depth into its colour and ambient targets, those
    /// `shading` says; the marked run with the same code as the first (so the same bits).
    pub fn record(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        layer: &Layer,
        groups: [&wgpu::BindGroup; 3],
        shading: Shading<'_>,
    ) {
        let (clear, cells) = match shading {
            Shading::Every(clear) => (Some(clear), None),
            Shading::Marked(cells) => (None, Some(cells)),
        };
        let mut pass = layer.begin_colour_pass(encoder, "terrain shading", clear);
        let (Some(depth), Some(pipeline)) = (
            &self.depth_bind_group,
            self.pipelines.get(&self.variant(clear.is_none())),
        ) else {
            return;
        };
        pass.set_pipeline(pipeline);
        for (index, group) in groups.into_iter().enumerate() {
            pass.set_bind_group(index as u32, group, &[]);
        }
        pass.set_bind_group(3, depth, &[]);
        // A pixel's interpolated values come from the one grid triangle over it, drawn or not
        // with its neighbours, so drawing some cells shades their pixels as drawing all would.
        match cells {
            None => pass.draw(0..GRID_VERTICES, 0..1),
            Some(cells) => cells
                .iter()
                .for_each(|range| pass.draw(range.clone(), 0..1)),
        }
    }
}

/// The grid's cells over the pixel rectangles `rects` (`[x0, y0, x1, y1]` inclusive, of a
/// `size` screen), as vertex ranges, one per run of cells in a row: where the second pass's nodes
/// can be, so the marked shading runs only there.
pub fn grid_cells(rects: &[[u32; 4]], size: (u32, u32)) -> Vec<std::ops::Range<u32>> {
    let (across, down) = SKY_GRID;
    let mut on = vec![false; (across * down) as usize];
    // A pixel's centre (x + 0.5) lies in cell ⌊(x + 0.5) · across / width⌋: bounded by the
    // cells of x and of x + 1.
    let cell = |p: u32, cells: u32, side: u32| {
        (u64::from(p) * u64::from(cells) / u64::from(side.max(1))).min(u64::from(cells - 1)) as u32
    };
    for &[x0, y0, x1, y1] in rects {
        for y in cell(y0, down, size.1)..=cell(y1 + 1, down, size.1) {
            for x in cell(x0, across, size.0)..=cell(x1 + 1, across, size.0) {
                on[(y * across + x) as usize] = true;
            }
        }
    }
    row_runs(&on, across)
        .iter()
        .map(|(y, columns)| run_vertices(*y, columns, across))
        .collect()
}

fn create_pipeline(
    gpu: &Gpu,
    layout: &wgpu::PipelineLayout,
    variant: Variant,
    program: TerrainProgram,
) -> wgpu::RenderPipeline {
    let output = Output::Layer {
        object_shadows: variant.object_shadows,
    };
    let constants = program.constants(output);
    let module = program.module(&gpu.device);
    gpu.device
        .create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some(&format!("TerrainShade::pipeline_{variant:?}")),
            layout: Some(layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs_resolve"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: Default::default(),
            // The grid lies at depth 0 (the sky's): `Less` passes exactly where the terrain was
            // drawn, and with no depth written the test is early even with the marked run's
            // `discard`: the sky's pixels are never shaded. (Vulkan
            // only: GL lacks `READ_ONLY_DEPTH_STENCIL`, where wgpu counts a read-only attachment
            // sampled in its own pass as a conflict, and GL shades the terrain forward anyway.)
            depth_stencil: Some(wgpu::DepthStencilState {
                format: super::DEPTH_FORMAT,
                depth_write_enabled: Some(false),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some(if variant.marked {
                    "fs_resolve_marked"
                } else {
                    "fs_resolve"
                }),
                compilation_options: wgpu::PipelineCompilationOptions {
                    constants: &constants,
                    ..Default::default()
                },
                targets: &output.targets(),
            }),
            multiview_mask: None,
            cache: None,
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cells_over_a_rectangle_are_its_rows_runs() {
        // 320 × 180: cells of 10 × 10 pixels. Pixels 15..=24 across, 5..=5 down: cells 1..=2
        // (and 2 for the pixel past the edge), rows 0..=0 (and the row of pixel 6).
        let ranges = grid_cells(&[[15, 5, 24, 5]], (320, 180));
        assert_eq!(ranges, vec![6..18]);
        // Two rectangles in one row merge into one run where they touch, two where they do not.
        let ranges = grid_cells(&[[0, 0, 9, 0], [40, 0, 49, 0]], (320, 180));
        assert_eq!(ranges, vec![0..12, 24..36]);
        // The whole screen is every vertex, row by row.
        let ranges = grid_cells(&[[0, 0, 319, 179]], (320, 180));
        assert_eq!(ranges.len(), 18);
        assert_eq!(
            ranges.iter().map(|r| r.len() as u32).sum::<u32>(),
            GRID_VERTICES
        );
    }
}
