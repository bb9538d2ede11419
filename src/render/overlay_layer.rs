//! The overlay drawn once and kept: egui's panel rendered into a transparent texture only when what
//! it shows changes, and that texture blended over each frame inside the panel's rectangle. On a
//! CPU driver egui's own pass (gamma-space blending of every glyph and rounded rectangle, per
//! pixel) cost 17–60 ms a frame (README, "Overlay"); the blend of a kept layer is one texel fetch per
//! pixel of the panel.

use std::hash::{Hash, Hasher};

use super::gpu::Gpu;
use super::shaders::OVERLAY_LAYER;
use super::target::target_texture;

/// A pixel rectangle: x, y, width, height.
pub type PixelRect = (u32, u32, u32, u32);

/// The kept layer and the pass that blends it.
pub struct OverlayLayer {
    format: wgpu::TextureFormat,
    texture: Option<(wgpu::Texture, wgpu::TextureView, wgpu::BindGroup)>,
    size: (u32, u32),
    layout: wgpu::BindGroupLayout,
    pipeline: wgpu::RenderPipeline,
    /// What the layer holds (see [`layer_key`]) and where its pixels are.
    key: Option<u64>,
    rect: Option<PixelRect>,
    /// Frames that reused the layer and that redrew it (for the overlay's own line).
    pub reused: u64,
    pub redrawn: u64,
}

impl OverlayLayer {
    pub fn new(gpu: &Gpu, format: wgpu::TextureFormat) -> Self {
        let device = &gpu.device;
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("OverlayLayer::layout"),
            entries: &[super::texture_2d_layout_entry(
                0,
                false,
                wgpu::ShaderStages::FRAGMENT,
            )],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("OverlayLayer::pipeline_layout"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let module = OVERLAY_LAYER.module(device);
        let premultiplied_over = wgpu::BlendComponent {
            src_factor: wgpu::BlendFactor::One,
            dst_factor: wgpu::BlendFactor::OneMinusSrcAlpha,
            operation: wgpu::BlendOperation::Add,
        };
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("OverlayLayer::pipeline"),
            layout: Some(&pipeline_layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs_fullscreen"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs_layer"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format,
                    blend: Some(wgpu::BlendState {
                        color: premultiplied_over,
                        alpha: premultiplied_over,
                    }),
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            primitive: Default::default(),
            depth_stencil: None,
            multisample: Default::default(),
            multiview_mask: None,
            cache: None,
        });
        Self {
            format,
            texture: None,
            size: (0, 0),
            layout,
            pipeline,
            key: None,
            rect: None,
            reused: 0,
            redrawn: 0,
        }
    }

    /// Whether the layer already holds `key` at `size`.
    pub fn holds(&self, key: u64, size: (u32, u32)) -> bool {
        self.key == Some(key) && self.size == size && self.texture.is_some()
    }

    /// The view egui is to draw into (cleared to transparent by the caller's pass), sized to the
    /// target; the layer then holds `key` within `rect`.
    pub fn redraw_target(
        &mut self,
        gpu: &Gpu,
        size: (u32, u32),
        key: u64,
        rect: Option<PixelRect>,
    ) -> &wgpu::TextureView {
        if self.size != size || self.texture.is_none() {
            let texture = target_texture(
                gpu,
                "OverlayLayer::texture",
                size,
                self.format,
                wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
                &[],
            );
            let view = texture.create_view(&Default::default());
            let bind_group = gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("OverlayLayer::bind_group"),
                layout: &self.layout,
                entries: &[wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::TextureView(&view),
                }],
            });
            self.texture = Some((texture, view, bind_group));
            self.size = size;
        }
        self.key = Some(key);
        self.rect = rect;
        self.redrawn += 1;
        &self.texture.as_ref().expect("made above").1
    }

    /// Records the blend of the kept layer over `target` inside its rectangle (nothing when the
    /// panel draws nothing).
    pub fn blend_onto(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        target: &wgpu::TextureView,
        timestamp_writes: Option<wgpu::RenderPassTimestampWrites<'_>>,
    ) {
        let mut pass = super::pass_over(encoder, "OverlayLayer::blend", target, timestamp_writes);
        let (Some((_, _, bind_group)), Some((x, y, w, h))) = (&self.texture, self.rect) else {
            return;
        };
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, bind_group, &[]);
        pass.set_scissor_rect(x, y, w, h);
        pass.draw(0..3, 0..1);
    }
}

/// A hash of everything the panel's primitives draw (positions, colours, texture coordinates,
/// clip rectangles, textures) and of the target: equal keys draw equal pixels.
pub fn layer_key(
    jobs: &[egui::ClippedPrimitive],
    size_px: (u32, u32),
    pixels_per_point: f32,
) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    size_px.hash(&mut h);
    pixels_per_point.to_bits().hash(&mut h);
    for job in jobs {
        let r = job.clip_rect;
        [r.min.x, r.min.y, r.max.x, r.max.y]
            .map(f32::to_bits)
            .hash(&mut h);
        match &job.primitive {
            egui::epaint::Primitive::Mesh(mesh) => {
                mesh.texture_id.hash(&mut h);
                mesh.indices.hash(&mut h);
                for v in &mesh.vertices {
                    [v.pos.x, v.pos.y, v.uv.x, v.uv.y]
                        .map(f32::to_bits)
                        .hash(&mut h);
                    v.color.to_array().hash(&mut h);
                }
            }
            // A callback draws what it likes: never the same twice.
            egui::epaint::Primitive::Callback(_) => std::ptr::from_ref(job).hash(&mut h),
        }
    }
    h.finish()
}

/// The pixels the primitives can touch (each mesh's vertices, within its clip rectangle), grown by a
/// pixel for anti-aliased edges and clamped to the target; `None` when they touch none.
pub fn layer_rect(
    jobs: &[egui::ClippedPrimitive],
    size_px: (u32, u32),
    pixels_per_point: f32,
) -> Option<PixelRect> {
    let mut bounds = egui::Rect::NOTHING;
    for job in jobs {
        if let egui::epaint::Primitive::Mesh(mesh) = &job.primitive {
            let mut mesh_bounds = egui::Rect::NOTHING;
            for v in &mesh.vertices {
                mesh_bounds.extend_with(v.pos);
            }
            bounds = bounds.union(mesh_bounds.intersect(job.clip_rect));
        } else {
            bounds = bounds.union(job.clip_rect);
        }
    }
    if !bounds.is_positive() {
        return None;
    }
    let px = |v: f32, limit: u32| ((v * pixels_per_point).max(0.0) as u32).min(limit);
    let (x0, y0) = (
        px(bounds.min.x - 1.0, size_px.0),
        px(bounds.min.y - 1.0, size_px.1),
    );
    let (x1, y1) = (
        px(bounds.max.x + 2.0, size_px.0),
        px(bounds.max.y + 2.0, size_px.1),
    );
    (x1 > x0 && y1 > y0).then_some((x0, y0, x1 - x0, y1 - y0))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quad(min: (f32, f32), max: (f32, f32), colour: egui::Color32) -> egui::ClippedPrimitive {
        let mut mesh = egui::epaint::Mesh::default();
        mesh.add_colored_rect(
            egui::Rect::from_min_max(egui::pos2(min.0, min.1), egui::pos2(max.0, max.1)),
            colour,
        );
        egui::ClippedPrimitive {
            clip_rect: egui::Rect::EVERYTHING,
            primitive: egui::epaint::Primitive::Mesh(mesh),
        }
    }

    #[test]
    fn the_key_changes_with_what_is_drawn_and_the_rect_holds_it() {
        let a = [quad((10.0, 20.0), (110.0, 70.0), egui::Color32::RED)];
        let b = [quad((10.0, 20.0), (110.0, 70.0), egui::Color32::BLUE)];
        assert_eq!(
            layer_key(&a, (640, 360), 1.0),
            layer_key(&a.clone(), (640, 360), 1.0)
        );
        assert_ne!(
            layer_key(&a, (640, 360), 1.0),
            layer_key(&b, (640, 360), 1.0)
        );
        assert_ne!(
            layer_key(&a, (640, 360), 1.0),
            layer_key(&a, (800, 450), 1.0)
        );
        assert_eq!(layer_rect(&a, (640, 360), 1.0), Some((9, 19, 103, 53)));
        assert_eq!(layer_rect(&a, (640, 360), 2.0), Some((18, 38, 206, 106)));
        assert_eq!(
            layer_rect(&a, (50, 30), 1.0),
            Some((9, 19, 41, 11)),
            "clamped"
        );
        assert_eq!(layer_rect(&[], (640, 360), 1.0), None);
    }
}
