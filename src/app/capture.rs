//! Screenshots from the viewer: reading a presented frame back, also from a surface that cannot be
//! copied. (Their timestamped names are `crate::output_files`'.)

use anyhow::{Context, Result};

use crate::render::gpu::Gpu;
use crate::render::target::{read_texture_rgba, target_texture};

/// Where a frame that is to be saved is drawn when the window's surface cannot be copied (GL
/// surfaces offer no `COPY_SRC`): a texture of the surface's format and size that can, shown on
/// the surface by a blit in the same encoder.
struct ShotTarget {
    texture: wgpu::Texture,
    view: wgpu::TextureView,
    /// In the overlay's format (see [`Gpu::overlay_format`]).
    overlay_view: wgpu::TextureView,
}

impl ShotTarget {
    fn new(
        gpu: &Gpu,
        config: &wgpu::SurfaceConfiguration,
        overlay_format: wgpu::TextureFormat,
    ) -> Self {
        let texture = target_texture(
            gpu,
            "screenshot target",
            (config.width, config.height),
            config.format,
            wgpu::TextureUsages::RENDER_ATTACHMENT
                | wgpu::TextureUsages::COPY_SRC
                | wgpu::TextureUsages::TEXTURE_BINDING,
            &config.view_formats,
        );
        Self {
            view: texture.create_view(&Default::default()),
            overlay_view: texture.create_view(&wgpu::TextureViewDescriptor {
                format: Some(overlay_format),
                ..Default::default()
            }),
            texture,
        }
    }

    /// Records the drawn frame's blit onto the surface's `view` of `format` (same size, so texel
    /// for texel).
    fn show_on(
        &self,
        gpu: &Gpu,
        encoder: &mut wgpu::CommandEncoder,
        view: &wgpu::TextureView,
        format: wgpu::TextureFormat,
    ) {
        wgpu::util::TextureBlitter::new(&gpu.device, format).copy(
            &gpu.device,
            encoder,
            &self.view,
            view,
        );
    }
}

/// Where one viewer frame is drawn: the surface (its view and the overlay's view of it), or, when
/// the frame is to be saved and the surface cannot be copied, a [`ShotTarget`] shown on it.
pub struct FrameTargets<'t> {
    surface_texture: &'t wgpu::Texture,
    surface_format: wgpu::TextureFormat,
    surface_view: wgpu::TextureView,
    surface_overlay_view: wgpu::TextureView,
    shot: Option<ShotTarget>,
}

impl<'t> FrameTargets<'t> {
    pub fn new(
        gpu: &Gpu,
        config: &wgpu::SurfaceConfiguration,
        surface_texture: &'t wgpu::Texture,
        saving: bool,
    ) -> Self {
        let overlay_format = gpu.overlay_format(config.format, true);
        let copyable = config.usage.contains(wgpu::TextureUsages::COPY_SRC);
        Self {
            surface_format: config.format,
            surface_view: surface_texture.create_view(&Default::default()),
            surface_overlay_view: surface_texture.create_view(&wgpu::TextureViewDescriptor {
                format: Some(overlay_format),
                ..Default::default()
            }),
            shot: (saving && !copyable).then(|| ShotTarget::new(gpu, config, overlay_format)),
            surface_texture,
        }
    }

    /// The views the scene and the overlay draw into.
    pub fn views(&self) -> (&wgpu::TextureView, &wgpu::TextureView) {
        match &self.shot {
            Some(s) => (&s.view, &s.overlay_view),
            None => (&self.surface_view, &self.surface_overlay_view),
        }
    }

    /// Records the blit of an offscreen frame onto the surface (nothing when drawn on it).
    pub fn show_on_surface(&self, gpu: &Gpu, encoder: &mut wgpu::CommandEncoder) {
        if let Some(shot) = &self.shot {
            shot.show_on(gpu, encoder, &self.surface_view, self.surface_format);
        }
    }

    /// The texture holding the drawn frame, to read back.
    pub fn drawn_texture(&self) -> &wgpu::Texture {
        self.shot
            .as_ref()
            .map_or(self.surface_texture, |s| &s.texture)
    }
}

/// Copies a surface texture about to be presented (configured with `COPY_SRC`) into an image.
pub fn read_surface(gpu: &Gpu, texture: &wgpu::Texture) -> Result<image::RgbaImage> {
    let mut img = read_texture_rgba(gpu, texture).context("waiting for the screenshot copy")?;
    for p in img.pixels_mut() {
        p[3] = 255; // a surface's alpha means nothing on screen
    }
    Ok(img)
}
