//! The frame-depth test's read-back: the static layer's depth reduced on the GPU to the farthest
//! depth of each 4 × 4 block (`shaders/depth_reduce.wgsl`), then copied to the CPU. A sixteenth of
//! the bytes to copy and two pyramid levels the CPU need not build; and since it is a draw and a
//! colour copy, it works where depth textures cannot be copied (GL).

use super::gpu::{Gpu, WaitError};
use super::grid_runs::{row_runs, run_vertices};
use super::shaders::DEPTH_REDUCE;
use super::target::TextureReadback;
use crate::visibility::frame_depth::{DepthImage, ReducedDepth, IMPRECISE_DEPTH_ERROR};

/// Pyramid levels the GPU reduces (each halves the image per axis): 4 × 4 pixels a texel.
pub const REDUCED_LEVELS: u32 = 2;

/// The depth's bits as integers: R32Float is not renderable on GL.
const REDUCED_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Uint;

/// The reduction's pipeline (made once) and its target for the current layer size.
pub struct DepthReducer {
    /// Pyramid levels reduced: [`REDUCED_LEVELS`], or 0 for a copy.
    levels: u32,
    pipeline: wgpu::RenderPipeline,
    /// Over the cells of [`changed_cells`] only, onto the last reduction (none for a copy).
    update_pipeline: Option<wgpu::RenderPipeline>,
    layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    target: Option<ReducedTarget>,
}

struct ReducedTarget {
    screen: (u32, u32),
    texture: wgpu::Texture,
    view: wgpu::TextureView,
    bind_group: wgpu::BindGroup,
}

impl DepthReducer {
    /// Reduces by 4 × 4 ([`REDUCED_LEVELS`]).
    pub fn new(gpu: &Gpu) -> Self {
        Self::with_levels(gpu, REDUCED_LEVELS)
    }

    /// Copies the depth unchanged (where the device cannot copy a depth texture to a buffer).
    pub fn copier(gpu: &Gpu) -> Self {
        Self::with_levels(gpu, 0)
    }

    fn with_levels(gpu: &Gpu, levels: u32) -> Self {
        let device = &gpu.device;
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("depth reduce"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    // The vertex stage of a partial reduction reads its size.
                    visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: false },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::NonFiltering),
                    count: None,
                },
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("depth reduce"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let module = DEPTH_REDUCE.module(device);
        let fragment = if levels == 0 { "fs_copy" } else { "fs_reduce" };
        let pipeline = super::fullscreen_pipeline_in(
            device,
            ("DepthReducer::pipeline", Some(&pipeline_layout)),
            &module,
            ("vs_fullscreen", fragment),
            REDUCED_FORMAT,
        );
        let update_pipeline = (levels > 0).then(|| {
            super::fullscreen_pipeline_in(
                device,
                ("DepthReducer::update_pipeline", Some(&pipeline_layout)),
                &module,
                ("vs_cells", "fs_reduce"),
                REDUCED_FORMAT,
            )
        });
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("depth reduce"),
            ..Default::default()
        });
        Self {
            levels,
            pipeline,
            update_pipeline,
            layout,
            sampler,
            target: None,
        }
    }

    /// Forgets the target (the layers it read were replaced).
    pub fn forget_target(&mut self) {
        self.target = None;
    }

    /// Reduces `depth` (a `screen`-sized depth view) and reads the result back, waiting for the GPU.
    /// The target and its bind group are kept for the next call of the same size: call
    /// [`DepthReducer::forget_target`] when the view is replaced.
    pub fn read(
        &mut self,
        gpu: &Gpu,
        depth: &wgpu::TextureView,
        screen: (u32, u32),
    ) -> Result<ReducedDepth, WaitError> {
        let mut encoder = gpu.device.create_command_encoder(&Default::default());
        let pending = self.record(gpu, &mut encoder, (depth, screen), None, None);
        let submission = gpu.queue.submit([encoder.finish()]);
        pending.map();
        pending.read(gpu, submission)
    }

    /// Records the reduction of `depth` (`screen`-sized) and its copy to the CPU into `encoder`
    /// (behind the passes that draw it); read it with [`PendingReducedDepth::read`] once the
    /// encoder is submitted. With `changed`, the target still holds the last reduction of this
    /// same depth, and only the pixels in those rectangles (`[x0, y0, x1, y1]`, inclusive) were
    /// drawn since: only the cells of the target under them are reduced again (all of it when the
    /// target is new).
    pub fn record(
        &mut self,
        gpu: &Gpu,
        encoder: &mut wgpu::CommandEncoder,
        (depth, screen): (&wgpu::TextureView, (u32, u32)),
        changed: Option<&[[u32; 4]]>,
        timestamps: Option<wgpu::RenderPassTimestampWrites<'_>>,
    ) -> PendingReducedDepth {
        let kept = matches!(&self.target, Some(t) if t.screen == screen);
        let target = match &mut self.target {
            Some(t) if t.screen == screen => t,
            slot => slot.insert(ReducedTarget::new(
                gpu,
                (&self.layout, &self.sampler),
                depth,
                screen,
                self.levels,
            )),
        };
        let size = (target.texture.width(), target.texture.height());
        let update = changed.filter(|_| kept).zip(self.update_pipeline.as_ref());
        let texels_reduced = if let Some((changed, pipeline)) = update {
            let cells = changed_cells(changed, size);
            let mut pass =
                super::pass_over(encoder, "depth reduce, update", &target.view, timestamps);
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, &target.bind_group, &[]);
            for range in &cells.ranges {
                pass.draw(range.clone(), 0..1);
            }
            cells.texels
        } else {
            let mut pass =
                super::fullscreen_pass(encoder, "depth reduce", &target.view, timestamps);
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &target.bind_group, &[]);
            pass.draw(0..3, 0..1);
            u64::from(size.0) * u64::from(size.1)
        };
        PendingReducedDepth {
            copy: TextureReadback::record(gpu, encoder, &target.texture, 4),
            size,
            level: self.levels,
            screen,
            texels_reduced,
            depth_error: if gpu.depth_is_precise() {
                0.0
            } else {
                IMPRECISE_DEPTH_ERROR
            },
        }
    }
}

/// Texels per side of the cells a partial reduction draws (`CELL_TEXELS` in depth_reduce.wgsl):
/// 32 × 32 pixels at 4 × 4 a texel. Smaller cells reduce less around each rectangle but cost a
/// draw a run; the second pass's rectangles are mostly tens to hundreds of pixels wide.
const CELL_TEXELS: u32 = 8;

/// The cells of a partial reduction: vertex ranges (6 a cell, row by row, a run of cells one
/// range) and the texels they hold.
struct Cells {
    ranges: Vec<std::ops::Range<u32>>,
    texels: u64,
}

/// The cells of a `target`-sized reduction (4 × 4 pixels a texel) under any pixel of `pixels`.
fn changed_cells(pixels: &[[u32; 4]], target: (u32, u32)) -> Cells {
    let across = target.0.div_ceil(CELL_TEXELS);
    let down = target.1.div_ceil(CELL_TEXELS);
    let cell = |p: u32, cells: u32| ((p >> REDUCED_LEVELS) / CELL_TEXELS).min(cells - 1);
    let mut on = vec![false; (across * down) as usize];
    for &[x0, y0, x1, y1] in pixels {
        for y in cell(y0, down)..=cell(y1, down) {
            let row = (y * across) as usize;
            on[row + cell(x0, across) as usize..=row + cell(x1, across) as usize].fill(true);
        }
    }
    let mut cells = Cells {
        ranges: Vec::new(),
        texels: 0,
    };
    for (y, columns) in row_runs(&on, across) {
        cells.ranges.push(run_vertices(y, &columns, across));
        // The last row and column of cells reach past the target.
        let width = (columns.end * CELL_TEXELS).min(target.0) - columns.start * CELL_TEXELS;
        let height = ((y + 1) * CELL_TEXELS).min(target.1) - y * CELL_TEXELS;
        cells.texels += u64::from(width) * u64::from(height);
    }
    cells
}

/// A reduced depth recorded into an encoder, on its way to the CPU.
pub struct PendingReducedDepth {
    copy: TextureReadback,
    size: (u32, u32),
    level: u32,
    screen: (u32, u32),
    /// Texels the GPU reduced (all of them unless it updated only changed cells).
    texels_reduced: u64,
    depth_error: f32,
}

impl PendingReducedDepth {
    /// The share of the target the GPU reduced (1 for a whole reduction).
    pub fn share_reduced(&self) -> f32 {
        (self.texels_reduced as f64 / (f64::from(self.size.0) * f64::from(self.size.1))) as f32
    }

    /// Asks for the copy to be mapped; call once after the encoder holding it is submitted.
    pub fn map(&self) {
        self.copy.map();
    }

    /// The reduced depth, once the GPU has run `submission` (the submit that held it).
    pub fn read(
        self,
        gpu: &Gpu,
        submission: wgpu::SubmissionIndex,
    ) -> Result<ReducedDepth, WaitError> {
        let bytes = self.copy.read(gpu, submission)?;
        Ok(ReducedDepth {
            image: DepthImage {
                width: self.size.0,
                height: self.size.1,
                depth: bytes
                    .chunks_exact(4)
                    .map(|b| f32::from_bits(u32::from_le_bytes([b[0], b[1], b[2], b[3]])))
                    .collect(),
            },
            level: self.level,
            screen: self.screen,
            depth_error: self.depth_error,
        })
    }
}

impl ReducedTarget {
    fn new(
        gpu: &Gpu,
        (layout, sampler): (&wgpu::BindGroupLayout, &wgpu::Sampler),
        depth: &wgpu::TextureView,
        screen: (u32, u32),
        levels: u32,
    ) -> Self {
        let block = 1 << levels;
        let texture = gpu.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("depth reduce"),
            size: wgpu::Extent3d {
                width: screen.0.div_ceil(block).max(1),
                height: screen.1.div_ceil(block).max(1),
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: REDUCED_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        });
        let view = texture.create_view(&Default::default());
        let bind_group = gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("depth reduce"),
            layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::TextureView(depth),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::Sampler(sampler),
                },
            ],
        });
        Self {
            screen,
            texture,
            view,
            bind_group,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cells_under_a_rectangle_hold_its_texels_and_count_them() {
        // 1280 × 720: a 320 × 180 target, 40 × 23 cells of 8 × 8 texels (the last row 4 high).
        let target = (320, 180);
        // Pixels 40..=70 across (texels 10..=17: cells 1..=2), 0..=0 down (cell 0).
        let cells = changed_cells(&[[40, 0, 70, 0]], target);
        assert_eq!(cells.ranges, vec![6..18]);
        assert_eq!(cells.texels, 2 * 64);
        // The bottom row's cells are 4 texels high; the whole screen is every texel once.
        let cells = changed_cells(&[[0, 716, 31, 719]], target);
        assert_eq!((cells.ranges.len(), cells.texels), (1, 8 * 4));
        let all = changed_cells(&[[0, 0, 1279, 719], [5, 5, 9, 9]], target);
        assert_eq!(all.texels, 320 * 180);
        assert_eq!(all.ranges.len(), 23, "one run a row");
        assert!(changed_cells(&[], target).ranges.is_empty());
    }

    #[test]
    fn the_shader_reduces_the_blocks_and_cells_the_cpu_counts() {
        let code = crate::render::shaders::DEPTH_REDUCE.code;
        assert!(code.contains(&format!("const CELL_TEXELS: u32 = {CELL_TEXELS}u;")));
        let block = 1 << REDUCED_LEVELS;
        assert!(code.contains(&format!("floor(frag.xy) * {block}.0")));
        assert!(code.contains(&format!("+ vec2<u32>({}u)) / {block}u", block - 1)));
    }
}
