//! The geometry passes' targets. A layer is what a geometry pass writes: colour (the light that needs
//! no AO), ambient (the sky term still to be multiplied by V) and depth. The static layer holds terrain,
//! trees and buildings, with depth `Ds`; it is kept across frames and redrawn only when the camera or the
//! static world changed. Scenes with movers have a second layer: each frame the static layer is copied
//! into it and the movers are drawn over it, depth-tested, so its depth is min(Ds, Dd) (the paper's
//! eq. 7) resolved by the depth test, and its colour is the whole scene.

use super::gpu::Gpu;
use super::DEPTH_FORMAT;

/// Format of the colour and ambient targets: linear, with headroom above 1 for bright sun.
pub const LAYER_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba16Float;

/// One layer's three targets.
pub struct Layer {
    color: wgpu::Texture,
    ambient: wgpu::Texture,
    depth: wgpu::Texture,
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
            color,
            ambient,
            depth,
        }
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
}

impl FrameLayers {
    pub fn new(gpu: &Gpu, size: (u32, u32), movers: bool) -> Self {
        Self {
            size,
            static_layer: Layer::new(gpu, size, "static layer (Ds)"),
            mover_layer: movers.then(|| Layer::new(gpu, size, "mover layer (min(Ds, Dd))")),
        }
    }

    /// Records the copy of the static layer into the movers' layer (when there is one).
    pub fn copy_static_to_movers(&self, encoder: &mut wgpu::CommandEncoder) {
        let Some(m) = &self.mover_layer else {
            return;
        };
        let s = &self.static_layer;
        for (from, to) in [
            (&s.color, &m.color),
            (&s.ambient, &m.ambient),
            (&s.depth, &m.depth),
        ] {
            encoder.copy_texture_to_texture(
                from.as_image_copy(),
                to.as_image_copy(),
                extent(self.size),
            );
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
