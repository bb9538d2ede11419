//! The full-screen passes' common parts (AO, composite, upscale, the exposure meter): a pipeline
//! with no vertex buffers into one target, and the pass it draws in.

/// A pipeline drawing one full-screen triangle (`vs_fullscreen`) with fragment entry `entry` into one
/// target; its bind group layouts are derived from the shader, each entry point's own bindings only.
pub fn fullscreen_pipeline(
    device: &wgpu::Device,
    module: &wgpu::ShaderModule,
    entry: &str,
    format: wgpu::TextureFormat,
) -> wgpu::RenderPipeline {
    fullscreen_pipeline_from(device, module, "vs_fullscreen", entry, format)
}

/// [`fullscreen_pipeline`] with vertex entry point `vertex`.
pub fn fullscreen_pipeline_from(
    device: &wgpu::Device,
    module: &wgpu::ShaderModule,
    vertex: &str,
    entry: &str,
    format: wgpu::TextureFormat,
) -> wgpu::RenderPipeline {
    let entries = (vertex, entry);
    fullscreen_pipeline_in(device, (entry, None), module, entries, format)
}

/// [`fullscreen_pipeline_from`] labelled `label`, with `layout` (`None`: derived from the shader)
/// and the vertex and fragment entry points `entries`.
pub fn fullscreen_pipeline_in(
    device: &wgpu::Device,
    (label, layout): (&str, Option<&wgpu::PipelineLayout>),
    module: &wgpu::ShaderModule,
    (vertex, entry): (&str, &str),
    format: wgpu::TextureFormat,
) -> wgpu::RenderPipeline {
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(label),
        layout,
        vertex: wgpu::VertexState {
            module,
            entry_point: Some(vertex),
            compilation_options: Default::default(),
            buffers: &[],
        },
        primitive: Default::default(),
        depth_stencil: None,
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module,
            entry_point: Some(entry),
            compilation_options: Default::default(),
            targets: &[Some(format.into())],
        }),
        multiview_mask: None,
        cache: None,
    })
}

/// A render pass into one colour target, cleared to black, without depth: what the full-screen
/// passes (composite, upscale) draw in.
pub fn fullscreen_pass<'e>(
    encoder: &'e mut wgpu::CommandEncoder,
    label: &str,
    target: &wgpu::TextureView,
    timestamp_writes: Option<wgpu::RenderPassTimestampWrites<'_>>,
) -> wgpu::RenderPass<'e> {
    let clear = wgpu::LoadOp::Clear(wgpu::Color::BLACK);
    colour_pass(encoder, label, (target, clear), timestamp_writes)
}

/// [`fullscreen_pass`] keeping what the target holds: for passes that draw over part of it.
pub fn pass_over<'e>(
    encoder: &'e mut wgpu::CommandEncoder,
    label: &str,
    target: &wgpu::TextureView,
    timestamp_writes: Option<wgpu::RenderPassTimestampWrites<'_>>,
) -> wgpu::RenderPass<'e> {
    colour_pass(
        encoder,
        label,
        (target, wgpu::LoadOp::Load),
        timestamp_writes,
    )
}

fn colour_pass<'e>(
    encoder: &'e mut wgpu::CommandEncoder,
    label: &str,
    (target, load): (&wgpu::TextureView, wgpu::LoadOp<wgpu::Color>),
    timestamp_writes: Option<wgpu::RenderPassTimestampWrites<'_>>,
) -> wgpu::RenderPass<'e> {
    encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
        label: Some(label),
        color_attachments: &[Some(wgpu::RenderPassColorAttachment {
            view: target,
            depth_slice: None,
            resolve_target: None,
            ops: wgpu::Operations {
                load,
                store: wgpu::StoreOp::Store,
            },
        })],
        depth_stencil_attachment: None,
        timestamp_writes,
        occlusion_query_set: None,
        multiview_mask: None,
    })
}
