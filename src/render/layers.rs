//! The geometry passes' targets. A layer is what a geometry pass writes: colour (the light that needs
//! no AO), ambient (the sky term still to be multiplied by V) and depth. The static layer holds terrain,
//! trees and buildings, with depth `Ds`; it is kept across frames and redrawn only when the camera or the
//! static world changed. Scenes with movers have a second layer: each frame the static layer is copied
//! into it (by texture copies, or on GL by a draw, `layer_copy.wgsl`) and the movers are drawn over
//! it, depth-tested,
//! so its depth is min(Ds, Dd) (the paper's eq. 7) resolved by the depth test, and its colour is the
//! whole scene.

use super::gpu::{Gpu, WaitError};
use super::shaders::LAYER_COPY;
use super::DEPTH_FORMAT;
use crate::visibility::frame_depth::DepthImage;

/// Format of the colour and ambient targets: linear, with headroom above 1 for bright sun.
pub const LAYER_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba16Float;

/// One layer's three targets.
pub struct Layer {
    /// Colour, ambient, depth (the copy's sources and destinations).
    textures: [wgpu::Texture; 3],
    pub color_view: wgpu::TextureView,
    pub ambient_view: wgpu::TextureView,
    pub depth_view: wgpu::TextureView,
}

impl Layer {
    fn new(gpu: &Gpu, size: (u32, u32), name: &str) -> Self {
        let usage = wgpu::TextureUsages::RENDER_ATTACHMENT
            | wgpu::TextureUsages::TEXTURE_BINDING
            | wgpu::TextureUsages::COPY_SRC
            | wgpu::TextureUsages::COPY_DST;
        let texture = |what: &str, format| {
            gpu.device.create_texture(&wgpu::TextureDescriptor {
                label: Some(&format!("{name} {what}")),
                size: extent(size),
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let color = texture("colour", LAYER_FORMAT);
        let ambient = texture("ambient", LAYER_FORMAT);
        let depth = texture("depth", DEPTH_FORMAT);
        Self {
            color_view: color.create_view(&Default::default()),
            ambient_view: ambient.create_view(&Default::default()),
            depth_view: depth.create_view(&Default::default()),
            textures: [color, ambient, depth],
        }
    }

    /// Reads this layer's depth back (waiting for the GPU).
    pub fn read_depth(&self, gpu: &Gpu) -> Result<DepthImage, WaitError> {
        let depth = &self.textures[2];
        let bytes = super::target::read_texture_bytes(gpu, depth, 4)?;
        Ok(DepthImage {
            width: depth.width(),
            height: depth.height(),
            depth: bytes
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect(),
        })
    }

    /// A render pass drawing into this layer's colour and ambient, clearing them (`sky` is the
    /// colour's clear value) or, without `sky`, loading them, with its depth attached read-only
    /// (so it may be read as a texture too): the terrain's deferred shading, after the depth-only
    /// pass that cleared the depth (or, in the second pass, added to it).
    pub fn begin_colour_pass<'e>(
        &self,
        encoder: &'e mut wgpu::CommandEncoder,
        label: &str,
        sky: Option<wgpu::Color>,
    ) -> wgpu::RenderPass<'e> {
        let attachment = |view, colour| {
            Some(wgpu::RenderPassColorAttachment {
                view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: sky.map_or(wgpu::LoadOp::Load, |_| wgpu::LoadOp::Clear(colour)),
                    store: wgpu::StoreOp::Store,
                },
            })
        };
        encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some(label),
            color_attachments: &[
                attachment(&self.color_view, sky.unwrap_or(wgpu::Color::BLACK)),
                attachment(&self.ambient_view, wgpu::Color::TRANSPARENT),
            ],
            // Read-only: the shading's depth test passes terrain pixels only, before the shader.
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &self.depth_view,
                depth_ops: None,
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        })
    }

    /// A render pass adding to this layer's depth, with `mark` (cleared to 0) set where a draw
    /// wins the depth test: the second pass's terrain nodes before their marked shading.
    pub fn begin_marked_depth_pass<'e>(
        &self,
        encoder: &'e mut wgpu::CommandEncoder,
        label: &str,
        mark: &wgpu::TextureView,
        timestamp_writes: Option<wgpu::RenderPassTimestampWrites<'_>>,
    ) -> wgpu::RenderPass<'e> {
        encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some(label),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: mark,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &self.depth_view,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Load,
                    store: wgpu::StoreOp::Store,
                }),
                stencil_ops: None,
            }),
            timestamp_writes,
            occlusion_query_set: None,
            multiview_mask: None,
        })
    }

    /// A render pass drawing into this layer's depth only, cleared: the terrain's patches before
    /// their deferred shading (no colour targets: a CPU rasteriser then writes no colour at all,
    /// though `fs_depth` still runs for its `discard` of null samples).
    pub fn begin_depth_pass<'e>(
        &self,
        encoder: &'e mut wgpu::CommandEncoder,
        label: &str,
        timestamp_writes: Option<wgpu::RenderPassTimestampWrites<'_>>,
    ) -> wgpu::RenderPass<'e> {
        encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some(label),
            color_attachments: &[],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &self.depth_view,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(0.0),
                    store: wgpu::StoreOp::Store,
                }),
                stencil_ops: None,
            }),
            timestamp_writes,
            occlusion_query_set: None,
            multiview_mask: None,
        })
    }

    /// A render pass drawing into this layer, clearing it (`clear` = the sky colour) or loading it.
    pub fn begin_pass<'e>(
        &self,
        encoder: &'e mut wgpu::CommandEncoder,
        label: &str,
        clear: Option<wgpu::Color>,
        timestamp_writes: Option<wgpu::RenderPassTimestampWrites<'_>>,
    ) -> wgpu::RenderPass<'e> {
        let ops = |c: wgpu::Color| wgpu::Operations {
            load: match clear {
                Some(_) => wgpu::LoadOp::Clear(c),
                None => wgpu::LoadOp::Load,
            },
            store: wgpu::StoreOp::Store,
        };
        let sky = clear.unwrap_or(wgpu::Color::BLACK);
        encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some(label),
            color_attachments: &[
                Some(wgpu::RenderPassColorAttachment {
                    view: &self.color_view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: ops(sky),
                }),
                Some(wgpu::RenderPassColorAttachment {
                    view: &self.ambient_view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: ops(wgpu::Color::TRANSPARENT),
                }),
            ],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &self.depth_view,
                depth_ops: Some(wgpu::Operations {
                    load: match clear {
                        Some(_) => wgpu::LoadOp::Clear(0.0),
                        None => wgpu::LoadOp::Load,
                    },
                    store: wgpu::StoreOp::Store,
                }),
                stencil_ops: None,
            }),
            timestamp_writes,
            occlusion_query_set: None,
            multiview_mask: None,
        })
    }
}

/// The static layer, and the movers' layer in scenes that have movers.
pub struct FrameLayers {
    pub size: (u32, u32),
    pub static_layer: Layer,
    pub mover_layer: Option<Layer>,
    /// Where the device cannot copy a depth texture (GL): the draw that copies the static layer
    /// into the movers' layer instead.
    copy_by_draw: Option<LayerCopy>,
}

impl FrameLayers {
    pub fn new(gpu: &Gpu, size: (u32, u32), movers: bool) -> Self {
        let static_layer = Layer::new(gpu, size, "static layer (Ds)");
        let copy_by_draw =
            (movers && !gpu.copies_depth_textures()).then(|| LayerCopy::new(gpu, &static_layer));
        Self {
            size,
            mover_layer: movers.then(|| Layer::new(gpu, size, "mover layer (min(Ds, Dd))")),
            static_layer,
            copy_by_draw,
        }
    }

    /// Records the texture copies of the static layer into the movers' layer, before the movers'
    /// pass (nothing where the copy is a draw: [`FrameLayers::record_static_copy`]). A copy is
    /// cheaper than the draw on lavapipe (about 4 against 14 ms at 1280×720).
    pub fn copy_static_to_movers(&self, encoder: &mut wgpu::CommandEncoder) {
        let Some(m) = self
            .mover_layer
            .as_ref()
            .filter(|_| self.copy_by_draw.is_none())
        else {
            return;
        };
        for (from, to) in self.static_layer.textures.iter().zip(&m.textures) {
            encoder.copy_texture_to_texture(
                from.as_image_copy(),
                to.as_image_copy(),
                extent(self.size),
            );
        }
    }

    /// Records, as the first draw of the movers' pass, the static layer's colour, ambient and
    /// depth where the device copies by draw (every pixel replaced: no blending, depth test off).
    pub fn record_static_copy(&self, pass: &mut wgpu::RenderPass<'_>) {
        if let Some(copy) = &self.copy_by_draw {
            pass.set_pipeline(&copy.pipeline);
            pass.set_bind_group(0, &copy.bind_group, &[]);
            pass.draw(0..3, 0..1);
        }
    }
}

/// A full-screen draw of the static layer's three targets into another layer's.
struct LayerCopy {
    pipeline: wgpu::RenderPipeline,
    bind_group: wgpu::BindGroup,
}

impl LayerCopy {
    fn new(gpu: &Gpu, from: &Layer) -> Self {
        let module = LAYER_COPY.module(&gpu.device);
        let target = Some(wgpu::ColorTargetState::from(LAYER_FORMAT));
        let pipeline = gpu
            .device
            .create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some("layer copy"),
                layout: None,
                vertex: wgpu::VertexState {
                    module: &module,
                    entry_point: Some("vs_fullscreen"),
                    compilation_options: Default::default(),
                    buffers: &[],
                },
                primitive: Default::default(),
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(true),
                    depth_compare: Some(wgpu::CompareFunction::Always),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: Default::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &module,
                    entry_point: Some("fs_copy"),
                    compilation_options: Default::default(),
                    targets: &[target.clone(), target],
                }),
                multiview_mask: None,
                cache: None,
            });
        let views = [&from.color_view, &from.ambient_view, &from.depth_view];
        let entries: Vec<wgpu::BindGroupEntry<'_>> = views
            .iter()
            .enumerate()
            .map(|(binding, view)| wgpu::BindGroupEntry {
                binding: binding as u32,
                resource: wgpu::BindingResource::TextureView(view),
            })
            .collect();
        let bind_group = gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("layer copy"),
            layout: &pipeline.get_bind_group_layout(0),
            entries: &entries,
        });
        Self {
            pipeline,
            bind_group,
        }
    }
}

fn extent(size: (u32, u32)) -> wgpu::Extent3d {
    wgpu::Extent3d {
        width: size.0,
        height: size.1,
        depth_or_array_layers: 1,
    }
}
