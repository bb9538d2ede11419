//! The terrain nodes of the second pass: those the frame-depth test could not hide of the nodes
//! that waited for it. They are drawn after the first pass, depth and a mark where they win, and
//! the deferred shading then runs again over the marked pixels only (GL, which shades the terrain
//! as drawn, draws them shaded).

use super::gpu::Gpu;
use super::gpu_data::NodeInstance;
use super::instance_buffer::InstanceBuffer;
use super::terrain_pipeline::{create_pipeline, Fragment, NodePass};
use super::terrain_program::TerrainProgram;
use crate::visibility::frame_depth::{NodeBox, TerrainDeferral};

pub(super) struct LateNodes {
    /// Every node of this frame as the shader takes it, by its index in the selection.
    all: Vec<NodeInstance>,
    instances: InstanceBuffer<NodeInstance>,
    count: u32,
    /// The grid cells their shading runs over (`terrain_shade::grid_cells`; empty: none).
    pub(super) cells: Vec<std::ops::Range<u32>>,
    /// Depth and mark, made the first time nodes are drawn second with deferred shading.
    marked_pipeline: Option<wgpu::RenderPipeline>,
    /// Shaded as drawn, made the first time nodes are drawn second where the terrain is so
    /// shaded (GL).
    forward_pipeline: Option<wgpu::RenderPipeline>,
}

impl LateNodes {
    pub(super) fn new(gpu: &Gpu) -> Self {
        Self {
            all: Vec::new(),
            instances: InstanceBuffer::new(gpu, "TerrainPass::late_instances", 64),
            count: 0,
            cells: Vec::new(),
            marked_pipeline: None,
            forward_pipeline: None,
        }
    }

    /// The pipeline the nodes are drawn with: shaded as drawn (`forward`), or depth and mark.
    pub(super) fn pipeline(&self, forward: bool) -> Option<&wgpu::RenderPipeline> {
        match forward {
            true => self.forward_pipeline.as_ref(),
            false => self.marked_pipeline.as_ref(),
        }
    }

    /// Makes the pipeline the nodes are drawn with for `fragment` (shaded as drawn, or depth and
    /// mark) the first time it is needed, winning depth ties (`NodePass::Second`).
    pub(super) fn make_pipeline(
        &mut self,
        gpu: &Gpu,
        (layout, depth_format, program): (
            &wgpu::PipelineLayout,
            wgpu::TextureFormat,
            TerrainProgram,
        ),
        fragment: Fragment,
    ) {
        let pipeline = match fragment {
            Fragment::Shaded { .. } => &mut self.forward_pipeline,
            _ => &mut self.marked_pipeline,
        };
        if pipeline.is_none() {
            *pipeline = Some(create_pipeline(
                gpu,
                layout,
                depth_format,
                NodePass::Second,
                wgpu::PolygonMode::Fill,
                fragment,
                program,
            ));
        }
    }

    /// This frame's nodes (`all`, in the selection's order): returns the first pass's, those not
    /// in `deferral`'s waiting list, and keeps all for [`LateNodes::prepare`]. Until then no node
    /// is drawn second.
    pub(super) fn split(
        &mut self,
        all: Vec<NodeInstance>,
        deferral: &TerrainDeferral,
    ) -> Vec<NodeInstance> {
        self.count = 0;
        self.all.clear();
        if deferral.deferred.is_empty() {
            return all;
        }
        let mut waits = vec![false; all.len()];
        for node in &deferral.deferred {
            waits[node.index as usize] = true;
        }
        let first = all
            .iter()
            .zip(&waits)
            .filter(|(_, &w)| !w)
            .map(|(n, _)| *n)
            .collect();
        self.all = all;
        first
    }

    /// Uploads the nodes the frame-depth test left (`survivors`, of this frame's waiting ones),
    /// which cover `pixels` of a `size` screen (and no others).
    pub(super) fn prepare(
        &mut self,
        gpu: &Gpu,
        survivors: &[NodeBox],
        pixels: &[[u32; 4]],
        size: (u32, u32),
    ) {
        self.cells = super::terrain_shade::grid_cells(pixels, size);
        let nodes: Vec<NodeInstance> = survivors
            .iter()
            .filter_map(|n| self.all.get(n.index as usize).copied())
            .collect();
        self.instances.write(gpu, &nodes);
        self.count = nodes.len() as u32;
    }

    /// Nodes to draw in the second pass.
    pub(super) fn count(&self) -> u32 {
        self.count
    }

    pub(super) fn slice(&self) -> wgpu::BufferSlice<'_> {
        self.instances.slice()
    }
}
