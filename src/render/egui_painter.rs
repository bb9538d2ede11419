//! egui's tessellated meshes drawn by a pipeline of our own (`shaders/egui_paint.wgsl`), in place of
//! egui-wgpu's renderer: same vertex format, texture handling, scissors and premultiplied blend,
//! but a fragment shader without branches or dithering. egui-wgpu's shader branches on uniforms
//! (dithering, a manual bilinear filter with integer wrap arithmetic), and on lavapipe they cost
//! about what running them would: the panel's pass took 19–22 ms, 8–9 ms with this one (README,
//! "Overlay"). The picture differs only by egui's dither, at most one level of eight bits.

use std::collections::HashMap;

use super::gpu::Gpu;
use super::pipeline_parts::{texture_2d_layout_entry, uniform_layout_entry};
use super::shaders::EGUI_PAINT;

/// Bytes of one `egui::epaint::Vertex`: position and uv in points, colour as four bytes.
const VERTEX_BYTES: u64 = 5 * 4;

/// One egui texture and the bind group that samples it as its options ask.
struct PaintTexture {
    texture: wgpu::Texture,
    options: egui::TextureOptions,
    bind_group: wgpu::BindGroup,
}

/// One mesh of a frame's paint jobs: where its indices and vertices start in the frame's buffers.
struct MeshDraw {
    scissor: (u32, u32, u32, u32),
    texture: egui::TextureId,
    indices: std::ops::Range<u32>,
    base_vertex: i32,
}

pub struct EguiPainter {
    pipeline: wgpu::RenderPipeline,
    screen: wgpu::Buffer,
    screen_bind_group: wgpu::BindGroup,
    texture_layout: wgpu::BindGroupLayout,
    textures: HashMap<egui::TextureId, PaintTexture>,
    samplers: HashMap<egui::TextureOptions, wgpu::Sampler>,
    /// The frame's vertices and indices, grown as needed.
    vertices: Option<wgpu::Buffer>,
    indices: Option<wgpu::Buffer>,
    draws: Vec<MeshDraw>,
    size_px: (u32, u32),
}

impl EguiPainter {
    /// A painter for targets of `format` (an sRGB format gets its colours decoded first).
    pub fn new(gpu: &Gpu, format: wgpu::TextureFormat) -> Self {
        let device = &gpu.device;
        let screen_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("EguiPainter::screen_layout"),
            entries: &[uniform_layout_entry(0)],
        });
        let texture_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("EguiPainter::texture_layout"),
            entries: &[
                texture_2d_layout_entry(0, true, wgpu::ShaderStages::FRAGMENT),
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });
        let screen = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("EguiPainter::screen"),
            size: 16,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let screen_bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("EguiPainter::screen_bind_group"),
            layout: &screen_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: screen.as_entire_binding(),
            }],
        });
        let pipeline = paint_pipeline(gpu, format, &[&screen_layout, &texture_layout]);
        Self {
            pipeline,
            screen,
            screen_bind_group,
            texture_layout,
            textures: HashMap::new(),
            samplers: HashMap::new(),
            vertices: None,
            indices: None,
            draws: Vec::new(),
            size_px: (1, 1),
        }
    }

    /// Applies one of egui's texture changes: a whole new image, or a patch of one already set.
    /// A patch for a texture never set or beyond its edge, or an image whose pixels do not fill
    /// it, is refused with a warning (egui sends none of these; egui-wgpu would panic).
    pub fn update_texture(
        &mut self,
        gpu: &Gpu,
        id: egui::TextureId,
        delta: &egui::epaint::ImageDelta,
    ) {
        let egui::ImageData::Color(image) = &delta.image;
        let (width, height) = (image.width() as u32, image.height() as u32);
        if image.pixels.len() != image.width() * image.height() || width == 0 || height == 0 {
            log::warn!(
                "egui sent a {width}×{height} image with {} pixels",
                image.pixels.len()
            );
            return;
        }
        let (texture, origin, kept_bind_group) = match delta.pos {
            Some([x, y]) => {
                let origin = wgpu::Origin3d {
                    x: x as u32,
                    y: y as u32,
                    z: 0,
                };
                let fits = |t: &PaintTexture| {
                    let size = t.texture.size();
                    origin.x + width <= size.width && origin.y + height <= size.height
                };
                let Some(old) = self.textures.remove(&id).filter(|t| fits(t)) else {
                    // (An unfitting patch drops the texture: egui draws nothing with it rather
                    // than wrong texels.)
                    log::warn!("egui patched a texture it never set, or beyond its edge: {id:?}");
                    return;
                };
                let same_options = old.options == delta.options;
                (old.texture, origin, same_options.then_some(old.bind_group))
            }
            None => {
                let texture = gpu.device.create_texture(&wgpu::TextureDescriptor {
                    label: Some("EguiPainter::texture"),
                    size: wgpu::Extent3d {
                        width,
                        height,
                        depth_or_array_layers: 1,
                    },
                    mip_level_count: 1,
                    sample_count: 1,
                    dimension: wgpu::TextureDimension::D2,
                    format: wgpu::TextureFormat::Rgba8Unorm,
                    usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
                    view_formats: &[],
                });
                (texture, wgpu::Origin3d::ZERO, None)
            }
        };
        gpu.queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture: &texture,
                mip_level: 0,
                origin,
                aspect: wgpu::TextureAspect::All,
            },
            bytemuck::cast_slice(&image.pixels),
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(4 * width),
                rows_per_image: Some(height),
            },
            wgpu::Extent3d {
                width,
                height,
                depth_or_array_layers: 1,
            },
        );
        let bind_group =
            kept_bind_group.unwrap_or_else(|| self.bind_texture(gpu, &texture, delta.options));
        let options = delta.options;
        self.textures.insert(
            id,
            PaintTexture {
                texture,
                options,
                bind_group,
            },
        );
    }

    fn bind_texture(
        &mut self,
        gpu: &Gpu,
        texture: &wgpu::Texture,
        options: egui::TextureOptions,
    ) -> wgpu::BindGroup {
        let sampler = self
            .samplers
            .entry(options)
            .or_insert_with(|| sampler_for(&gpu.device, options));
        gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("EguiPainter::texture_bind_group"),
            layout: &self.texture_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::TextureView(
                        &texture.create_view(&Default::default()),
                    ),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::Sampler(sampler),
                },
            ],
        })
    }

    pub fn free_texture(&mut self, id: &egui::TextureId) {
        self.textures.remove(id);
    }

    /// Uploads the meshes of `jobs` for a target of `size_px` pixels at `pixels_per_point`, for
    /// [`EguiPainter::paint`]. Paint callbacks are not drawn (the overlay makes none).
    pub fn prepare(
        &mut self,
        gpu: &Gpu,
        jobs: &[egui::ClippedPrimitive],
        size_px: (u32, u32),
        pixels_per_point: f32,
    ) {
        let size_points = [
            size_px.0 as f32 / pixels_per_point,
            size_px.1 as f32 / pixels_per_point,
            0.0,
            0.0,
        ];
        gpu.queue
            .write_buffer(&self.screen, 0, bytemuck::cast_slice(&size_points));
        self.size_px = size_px;
        self.draws.clear();
        let mut vertices: Vec<u8> = Vec::new();
        let mut indices: Vec<u32> = Vec::new();
        for job in jobs {
            let egui::epaint::Primitive::Mesh(mesh) = &job.primitive else {
                continue;
            };
            let scissor = scissor_px(job.clip_rect, pixels_per_point, size_px);
            if scissor.2 == 0 || scissor.3 == 0 || mesh.indices.is_empty() {
                continue;
            }
            let first = indices.len() as u32;
            let base_vertex = (vertices.len() as u64 / VERTEX_BYTES) as i32;
            vertices.extend_from_slice(bytemuck::cast_slice(&mesh.vertices));
            indices.extend_from_slice(&mesh.indices);
            self.draws.push(MeshDraw {
                scissor,
                texture: mesh.texture_id,
                indices: first..indices.len() as u32,
                base_vertex,
            });
        }
        upload(
            gpu,
            &mut self.vertices,
            &vertices,
            wgpu::BufferUsages::VERTEX,
        );
        upload(
            gpu,
            &mut self.indices,
            bytemuck::cast_slice(&indices),
            wgpu::BufferUsages::INDEX,
        );
    }

    /// Draws the meshes last prepared into `pass`, whose target has the size they were prepared for.
    pub fn paint(&self, pass: &mut wgpu::RenderPass<'_>) {
        let (Some(vertices), Some(indices)) = (&self.vertices, &self.indices) else {
            return;
        };
        if self.draws.is_empty() {
            return;
        }
        pass.set_pipeline(&self.pipeline);
        let (w, h) = (self.size_px.0 as f32, self.size_px.1 as f32);
        pass.set_viewport(0.0, 0.0, w, h, 0.0, 1.0);
        pass.set_bind_group(0, &self.screen_bind_group, &[]);
        pass.set_vertex_buffer(0, vertices.slice(..));
        pass.set_index_buffer(indices.slice(..), wgpu::IndexFormat::Uint32);
        for draw in &self.draws {
            let Some(texture) = self.textures.get(&draw.texture) else {
                log::warn!("egui drew with a texture it never set: {:?}", draw.texture);
                continue;
            };
            let (x, y, w, h) = draw.scissor;
            pass.set_scissor_rect(x, y, w, h);
            pass.set_bind_group(1, &texture.bind_group, &[]);
            pass.draw_indexed(draw.indices.clone(), draw.base_vertex, 0..1);
        }
        pass.set_scissor_rect(0, 0, self.size_px.0, self.size_px.1);
    }
}

/// Writes `bytes` into `buffer`, made (or made larger, in powers of two) first where it does not fit.
fn upload(gpu: &Gpu, buffer: &mut Option<wgpu::Buffer>, bytes: &[u8], usage: wgpu::BufferUsages) {
    // Buffer writes are whole multiples of 4 bytes (vertices and indices already are).
    let needed = (bytes.len() as u64).max(4).next_power_of_two();
    if buffer.as_ref().is_none_or(|b| b.size() < needed) {
        *buffer = Some(gpu.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("EguiPainter::buffer"),
            size: needed,
            usage: usage | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        }));
    }
    if let Some(buffer) = buffer.as_ref().filter(|_| !bytes.is_empty()) {
        gpu.queue.write_buffer(buffer, 0, bytes);
    }
}

/// A clip rectangle in points as a scissor in pixels: rounded, then clamped to the target.
pub fn scissor_px(
    clip: egui::Rect,
    pixels_per_point: f32,
    size_px: (u32, u32),
) -> (u32, u32, u32, u32) {
    let px = |v: f32, limit: u32| ((v * pixels_per_point).round().max(0.0) as u32).min(limit);
    let (x0, y0) = (px(clip.min.x, size_px.0), px(clip.min.y, size_px.1));
    let (x1, y1) = (
        px(clip.max.x, size_px.0).max(x0),
        px(clip.max.y, size_px.1).max(y0),
    );
    (x0, y0, x1 - x0, y1 - y0)
}

fn sampler_for(device: &wgpu::Device, options: egui::TextureOptions) -> wgpu::Sampler {
    let filter = |f: egui::TextureFilter| match f {
        egui::TextureFilter::Nearest => wgpu::FilterMode::Nearest,
        egui::TextureFilter::Linear => wgpu::FilterMode::Linear,
    };
    let address_mode = match options.wrap_mode {
        egui::TextureWrapMode::ClampToEdge => wgpu::AddressMode::ClampToEdge,
        egui::TextureWrapMode::Repeat => wgpu::AddressMode::Repeat,
        egui::TextureWrapMode::MirroredRepeat => wgpu::AddressMode::MirrorRepeat,
    };
    device.create_sampler(&wgpu::SamplerDescriptor {
        label: Some("EguiPainter::sampler"),
        mag_filter: filter(options.magnification),
        min_filter: filter(options.minification),
        address_mode_u: address_mode,
        address_mode_v: address_mode,
        ..Default::default()
    })
}

fn paint_pipeline(
    gpu: &Gpu,
    format: wgpu::TextureFormat,
    layouts: &[&wgpu::BindGroupLayout],
) -> wgpu::RenderPipeline {
    let device = &gpu.device;
    let layouts: Vec<Option<&wgpu::BindGroupLayout>> = layouts.iter().map(|l| Some(*l)).collect();
    let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("EguiPainter::pipeline_layout"),
        bind_group_layouts: &layouts,
        immediate_size: 0,
    });
    let module = EGUI_PAINT.module(device);
    // Premultiplied colour over the target; alpha accumulates coverage (as egui-wgpu blends).
    let blend = wgpu::BlendState {
        color: wgpu::BlendComponent {
            src_factor: wgpu::BlendFactor::One,
            dst_factor: wgpu::BlendFactor::OneMinusSrcAlpha,
            operation: wgpu::BlendOperation::Add,
        },
        alpha: wgpu::BlendComponent {
            src_factor: wgpu::BlendFactor::OneMinusDstAlpha,
            dst_factor: wgpu::BlendFactor::One,
            operation: wgpu::BlendOperation::Add,
        },
    };
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("EguiPainter::pipeline"),
        layout: Some(&layout),
        vertex: wgpu::VertexState {
            module: &module,
            entry_point: Some("vs_paint"),
            compilation_options: Default::default(),
            buffers: &[Some(wgpu::VertexBufferLayout {
                array_stride: VERTEX_BYTES,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &wgpu::vertex_attr_array![0 => Float32x2, 1 => Float32x2, 2 => Uint32],
            })],
        },
        primitive: wgpu::PrimitiveState::default(),
        depth_stencil: None,
        multisample: wgpu::MultisampleState::default(),
        fragment: Some(wgpu::FragmentState {
            module: &module,
            entry_point: Some(if format.is_srgb() {
                "fs_srgb_target"
            } else {
                "fs_encoded_target"
            }),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format,
                blend: Some(blend),
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        multiview_mask: None,
        cache: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_vertex_is_the_bytes_the_pipeline_reads() {
        assert_eq!(
            std::mem::size_of::<egui::epaint::Vertex>() as u64,
            VERTEX_BYTES
        );
    }

    /// A 4×4 white texture patched red in its bottom-right 2×2, drawn over an 8×8 target (one texel
    /// to 2×2 pixels) through a clip that leaves the bottom two rows out.
    #[test]
    fn patches_land_where_egui_puts_them_and_clips_hold() {
        use egui::{pos2, Color32, ColorImage, Rect, TextureId, TextureOptions};
        let gpu = Gpu::headless().unwrap_or_else(|e| panic!("GPU tests need an adapter: {e}"));
        let format = wgpu::TextureFormat::Rgba8Unorm;
        let mut painter = EguiPainter::new(&gpu, format);
        let (id, nearest) = (TextureId::Managed(7), TextureOptions::NEAREST);
        let delta = |pos: Option<[usize; 2]>, image: ColorImage| egui::epaint::ImageDelta {
            image: image.into(),
            options: nearest,
            pos,
        };
        painter.update_texture(
            &gpu,
            id,
            &delta(None, ColorImage::filled([4, 4], Color32::WHITE)),
        );
        let red = ColorImage::filled([2, 2], Color32::RED);
        painter.update_texture(&gpu, id, &delta(Some([2, 2]), red.clone()));
        // A patch of a texture never set, and one past the edge, are refused.
        let unknown = TextureId::Managed(8);
        painter.update_texture(&gpu, unknown, &delta(Some([0, 0]), red.clone()));
        assert!(!painter.textures.contains_key(&unknown));
        let mut mesh = egui::Mesh::with_texture(id);
        let whole = Rect::from_min_max(pos2(0.0, 0.0), pos2(1.0, 1.0));
        mesh.add_rect_with_uv(
            Rect::from_min_max(pos2(0.0, 0.0), pos2(8.0, 8.0)),
            whole,
            Color32::WHITE,
        );
        let clip = Rect::from_min_max(pos2(0.0, 0.0), pos2(8.0, 6.0));
        let jobs = [egui::ClippedPrimitive {
            clip_rect: clip,
            primitive: egui::epaint::Primitive::Mesh(mesh),
        }];
        let usage = wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC;
        let target = super::super::target::target_texture(&gpu, "test", (8, 8), format, usage, &[]);
        let view = target.create_view(&Default::default());
        painter.prepare(&gpu, &jobs, (8, 8), 1.0);
        let mut encoder = gpu.device.create_command_encoder(&Default::default());
        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: None,
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: None,
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            painter.paint(&mut pass);
        }
        gpu.queue.submit([encoder.finish()]);
        let image = super::super::target::read_texture_rgba(&gpu, &target).unwrap();
        for (x, y, pixel) in image.enumerate_pixels() {
            let want = match (x, y) {
                (_, 6..) => [0, 0, 0, 0],
                (4.., 4..) => [255, 0, 0, 255],
                _ => [255; 4],
            };
            assert_eq!(pixel.0, want, "pixel ({x}, {y})");
        }
        // A patch beyond the edge is refused, and the texture with it: none is better than wrong
        // texels.
        painter.update_texture(&gpu, id, &delta(Some([3, 3]), red));
        assert!(!painter.textures.contains_key(&id));
    }

    #[test]
    fn scissors_round_and_stay_inside_the_target() {
        let rect =
            |x0, y0, x1, y1| egui::Rect::from_min_max(egui::pos2(x0, y0), egui::pos2(x1, y1));
        assert_eq!(
            scissor_px(rect(10.2, 5.6, 20.5, 9.4), 1.0, (100, 100)),
            (10, 6, 11, 3)
        );
        assert_eq!(
            scissor_px(rect(10.0, 5.0, 20.0, 9.0), 2.0, (100, 100)),
            (20, 10, 20, 8)
        );
        // Outside the target on every side: clamped, and empty where nothing is left.
        assert_eq!(
            scissor_px(rect(-5.0, -5.0, 500.0, 50.0), 1.0, (100, 40)),
            (0, 0, 100, 40)
        );
        assert_eq!(
            scissor_px(rect(150.0, 10.0, 200.0, 20.0), 1.0, (100, 40)).2,
            0
        );
        // An infinite clip (egui's "no clip") is the whole target.
        assert_eq!(
            scissor_px(egui::Rect::EVERYTHING, 1.0, (64, 32)),
            (0, 0, 64, 32)
        );
    }
}
