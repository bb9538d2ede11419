//! Render scale: when the target is larger than the frame's viewport (the viewer's frame budget drew
//! it smaller), the composite goes into an intermediate texture of the viewport's size, and this
//! pass draws it onto the target, bilinear or with a five-tap Catmull-Rom filter
//! (`shaders/upscale.wgsl`; [`super::gpu::Gpu::upscale_filter`] chooses for `auto`).

use super::gpu::Gpu;
use super::{shaders, RenderOptions};
use crate::camera::Camera;
use crate::frame_budget::BudgetChoice;
use crate::settings::UpscaleFilter;
use crate::visibility::Techniques;

/// The camera, techniques and options that draw a frame for a target of `camera`'s viewport at
/// `choice`'s render scale and τ: the viewport scaled, τ in the scaled image's pixels (the same
/// error on screen), and the output at the original size (the renderer upscales).
pub fn at_render_scale(
    camera: &Camera,
    techniques: &Techniques,
    options: &RenderOptions,
    choice: BudgetChoice,
) -> (Camera, Techniques, RenderOptions) {
    let (mut camera, mut techniques, mut options) = (*camera, *techniques, *options);
    let target = camera.viewport_px;
    camera.viewport_px = choice.viewport(target);
    techniques.tau_px = choice.render_tau_px();
    options.output_size = Some(target);
    (camera, techniques, options)
}

pub struct UpscalePass {
    catmull_rom: wgpu::RenderPipeline,
    bilinear: wgpu::RenderPipeline,
    sampler: wgpu::Sampler,
    format: wgpu::TextureFormat,
    /// The intermediate at the size it was made for, and its bind group.
    source: Option<Source>,
}

struct Source {
    size: (u32, u32),
    view: wgpu::TextureView,
    /// For the bilinear and the Catmull-Rom pipeline.
    bilinear: wgpu::BindGroup,
    catmull_rom: wgpu::BindGroup,
}

impl UpscalePass {
    /// An upscale into targets of `format` (the composite's, so the intermediate shares it).
    pub fn new(gpu: &Gpu, format: wgpu::TextureFormat) -> Self {
        let module = shaders::UPSCALE.module(&gpu.device);
        Self {
            catmull_rom: super::fullscreen_pipeline(&gpu.device, &module, "fs_upscale", format),
            bilinear: super::fullscreen_pipeline(
                &gpu.device,
                &module,
                "fs_upscale_bilinear",
                format,
            ),
            sampler: gpu.device.create_sampler(&wgpu::SamplerDescriptor {
                label: Some("UpscalePass::sampler"),
                mag_filter: wgpu::FilterMode::Linear,
                min_filter: wgpu::FilterMode::Linear,
                ..Default::default()
            }),
            format,
            source: None,
        }
    }

    /// The intermediate the composite draws into for a frame of `size`, made on first use and
    /// when the size changes.
    pub fn ensure_source(&mut self, gpu: &Gpu, size: (u32, u32)) {
        if self.source.as_ref().is_some_and(|s| s.size == size) {
            return;
        }
        let texture = super::target::target_texture(
            gpu,
            "UpscalePass::source",
            size,
            self.format,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
            &[],
        );
        let view = texture.create_view(&Default::default());
        // Each pipeline's layout is its own (derived from its entry point): a bind group each.
        let bind_group = |pipeline: &wgpu::RenderPipeline| {
            gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("UpscalePass::bind_group"),
                layout: &pipeline.get_bind_group_layout(0),
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: wgpu::BindingResource::TextureView(&view),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: wgpu::BindingResource::Sampler(&self.sampler),
                    },
                ],
            })
        };
        let (bilinear, catmull_rom) = (bind_group(&self.bilinear), bind_group(&self.catmull_rom));
        self.source = Some(Source {
            size,
            view,
            bilinear,
            catmull_rom,
        });
    }

    /// The intermediate's view, once [`UpscalePass::ensure_source`] made one.
    pub fn source_view(&self) -> Option<&wgpu::TextureView> {
        self.source.as_ref().map(|s| &s.view)
    }

    /// Forgets the intermediate (a frame at full scale needs none).
    pub fn release(&mut self) {
        self.source = None;
    }

    /// Records the upscale of the intermediate onto `target` with `filter` (not `Auto`: the
    /// adapter's choice is made by the caller).
    pub fn record(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        target: &wgpu::TextureView,
        filter: UpscaleFilter,
        timestamp_writes: Option<wgpu::RenderPassTimestampWrites<'_>>,
    ) {
        let Some(source) = &self.source else {
            return;
        };
        let mut pass = super::fullscreen_pass(encoder, "upscale", target, timestamp_writes);
        let (pipeline, bind_group) = match filter {
            UpscaleFilter::Bilinear => (&self.bilinear, &source.bilinear),
            UpscaleFilter::CatmullRom | UpscaleFilter::Auto => {
                (&self.catmull_rom, &source.catmull_rom)
            }
        };
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, bind_group, &[]);
        pass.draw(0..3, 0..1);
    }
}
