//! The two texture arrays of a streamed terrain's tile atlas (heights and normals), one layer a
//! slot, grown by a quarter as tiles arrive: memory follows what is loaded, not the budget (on a
//! CPU adapter GPU memory is the process's, and while the arrays grow both copies are held, so
//! the steps are small).

use super::gpu::Gpu;
use super::texture_array::array_layer_count;

/// Slots an atlas starts with.
const FIRST_SLOTS: u32 = 32;

pub struct TileSlots {
    heights: wgpu::Texture,
    normals: wgpu::Texture,
    pub heights_view: wgpu::TextureView,
    pub normals_view: wgpu::TextureView,
    tile_side: u32,
    /// Slots usable now (the textures may have one more layer, for GL).
    pub slots: u32,
}

impl TileSlots {
    /// The first arrays, `min(FIRST_SLOTS, most)` slots of `tile_side²` texels.
    pub fn new(gpu: &Gpu, tile_side: u32, most: u32) -> Self {
        Self::with_slots(gpu, tile_side, FIRST_SLOTS.min(most))
    }

    fn with_slots(gpu: &Gpu, tile_side: u32, slots: u32) -> Self {
        let array = |label: &str, format: wgpu::TextureFormat| {
            gpu.device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d {
                    width: tile_side,
                    height: tile_side,
                    depth_or_array_layers: array_layer_count(slots),
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage: wgpu::TextureUsages::TEXTURE_BINDING
                    | wgpu::TextureUsages::COPY_DST
                    | wgpu::TextureUsages::COPY_SRC,
                view_formats: &[],
            })
        };
        let heights = array("TileSlots::heights", wgpu::TextureFormat::R32Float);
        let normals = array("TileSlots::normals", wgpu::TextureFormat::Rgba8Snorm);
        let view = |t: &wgpu::Texture| {
            t.create_view(&wgpu::TextureViewDescriptor {
                dimension: Some(wgpu::TextureViewDimension::D2Array),
                ..Default::default()
            })
        };
        Self {
            heights_view: view(&heights),
            normals_view: view(&normals),
            heights,
            normals,
            tile_side,
            slots,
        }
    }

    /// Arrays of a quarter more slots (at most `most`) holding what these hold; `None` at `most`.
    pub fn grown(&self, gpu: &Gpu, most: u32) -> Option<Self> {
        if self.slots >= most {
            return None;
        }
        let more = (self.slots / 4).max(8);
        let bigger = Self::with_slots(gpu, self.tile_side, (self.slots + more).min(most));
        let mut encoder = gpu.device.create_command_encoder(&Default::default());
        let size = wgpu::Extent3d {
            width: self.tile_side,
            height: self.tile_side,
            depth_or_array_layers: self.slots,
        };
        for (from, to) in [
            (&self.heights, &bigger.heights),
            (&self.normals, &bigger.normals),
        ] {
            encoder.copy_texture_to_texture(from.as_image_copy(), to.as_image_copy(), size);
        }
        gpu.queue.submit([encoder.finish()]);
        Some(bigger)
    }

    /// Writes a tile's heights (f32) and packed normals into `slot`.
    pub fn write(&self, gpu: &Gpu, slot: u32, heights: &[f32], normals: &[[i8; 4]]) {
        write_layer(
            gpu,
            &self.heights,
            slot,
            self.tile_side,
            bytemuck::cast_slice(heights),
        );
        write_layer(
            gpu,
            &self.normals,
            slot,
            self.tile_side,
            bytemuck::cast_slice(normals),
        );
    }
}

/// Writes layer `layer` (`side²` texels of four bytes) of `texture`.
pub fn write_layer(gpu: &Gpu, texture: &wgpu::Texture, layer: u32, side: u32, data: &[u8]) {
    gpu.queue.write_texture(
        wgpu::TexelCopyTextureInfo {
            texture,
            mip_level: 0,
            origin: wgpu::Origin3d {
                x: 0,
                y: 0,
                z: layer,
            },
            aspect: wgpu::TextureAspect::All,
        },
        data,
        wgpu::TexelCopyBufferLayout {
            offset: 0,
            bytes_per_row: Some(side * 4),
            rows_per_image: Some(side),
        },
        wgpu::Extent3d {
            width: side,
            height: side,
            depth_or_array_layers: 1,
        },
    );
}
