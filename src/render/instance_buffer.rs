//! A per-frame instance vertex buffer that grows (to the next power of two) when a frame needs more,
//! shared by every instanced pass.

use super::gpu::Gpu;

pub struct InstanceBuffer<T> {
    label: &'static str,
    buffer: wgpu::Buffer,
    capacity: usize,
    _element: std::marker::PhantomData<T>,
}

impl<T: bytemuck::Pod> InstanceBuffer<T> {
    pub fn new(gpu: &Gpu, label: &'static str, capacity: usize) -> Self {
        Self {
            label,
            buffer: create(gpu, label, capacity.max(1) * std::mem::size_of::<T>()),
            capacity: capacity.max(1),
            _element: std::marker::PhantomData,
        }
    }

    /// Uploads this frame's instances, growing the buffer first if they do not fit.
    pub fn write(&mut self, gpu: &Gpu, data: &[T]) {
        if data.len() > self.capacity {
            self.capacity = data.len().next_power_of_two();
            self.buffer = create(gpu, self.label, self.capacity * std::mem::size_of::<T>());
        }
        gpu.queue
            .write_buffer(&self.buffer, 0, bytemuck::cast_slice(data));
    }

    pub fn slice(&self) -> wgpu::BufferSlice<'_> {
        self.buffer.slice(..)
    }
}

fn create(gpu: &Gpu, label: &str, size: usize) -> wgpu::Buffer {
    gpu.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: size as u64,
        usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}
