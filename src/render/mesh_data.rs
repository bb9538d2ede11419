//! What every mesh pass shares (the colour pass, the impostor capture, the shadow casters): the
//! vertex layouts, a model's levels in its buffers, instance rows as uploaded, the model uniform.

use wgpu::util::DeviceExt;

use super::gpu::Gpu;
use super::gpu_data::{MeshInstance, ModelUniform};
use crate::camera::Camera;
use crate::mesh::impostor_views::{VIEWS_PER_LAYER_SIDE, VIEWS_PER_SIDE, VIEW_GUTTER, VIEW_TEXELS};
use crate::mesh::Vertex;
use crate::scene::model::Model;
use crate::visibility::instances::{BatchLevel, InstanceBatch, InstanceDraw};
use crate::visibility::DrawList;

pub(super) struct LevelRange {
    pub(super) first_index: u32,
    pub(super) index_count: u32,
    pub(super) base_vertex: i32,
    /// Whether the level reads the billboard clouds' atlas (a cloud level: `BAKED_NORMALS`
    /// materials), so it is drawn with the pipelines that carry the atlas code.
    pub(super) reads_atlas: bool,
    /// The level's clusters as (first index within the level, index count); empty when it has none.
    pub(super) clusters: Vec<(u32, u32)>,
}

impl LevelRange {
    /// The indices that draw the level, or only its cluster `cluster`: first index, count.
    pub(super) fn indices(&self, cluster: Option<u8>) -> (u32, u32) {
        match cluster.map(|k| self.clusters.get(k as usize)) {
            None => (self.first_index, self.index_count),
            Some(Some(&(first, count))) => (self.first_index + first, count),
            // A cluster of a level without one: never made (the instance stage clusters only
            // clustered levels); drawing the level whole would draw it once per cluster.
            Some(None) => (self.first_index, 0),
        }
    }
}

/// A batch's instances as uploaded: camera-relative (computed in f64), nearest first.
pub(super) fn instance_rows(batch: &InstanceBatch, camera: &Camera) -> Vec<MeshInstance> {
    rows_nearest_first(batch.instances.iter(), camera)
}

pub(super) fn rows_nearest_first<'a>(
    instances: impl Iterator<Item = &'a InstanceDraw>,
    camera: &Camera,
) -> Vec<MeshInstance> {
    let mut rows: Vec<(f64, MeshInstance)> = instances
        .map(|i| {
            let rel = i.position_m - camera.position_m;
            let (s, c) = i.yaw_rad.sin_cos();
            let row = MeshInstance {
                rel_pos_scale: [rel.x as f32, rel.y as f32, rel.z as f32, i.scale],
                rotation_fade: [c, s, i.fade[0], i.fade[1]],
            };
            (rel.length_squared(), row)
        })
        .collect();
    rows.sort_by(|a, b| a.0.total_cmp(&b.0));
    rows.into_iter().map(|(_, r)| r).collect()
}

pub(super) fn level_key(level: BatchLevel) -> u64 {
    match level {
        BatchLevel::Mesh(l) => u64::from(l),
        BatchLevel::Impostor => u64::MAX,
    }
}

/// A model's uniform: its impostor's cards (zero views where it has none); their atlas layer is
/// set once they are captured.
pub(super) fn model_uniform(model: &Model) -> ModelUniform {
    let mut uniform: ModelUniform = bytemuck::Zeroable::zeroed();
    if let Some(cards) = model.impostor_cards() {
        uniform.impostor_centre = cards.centre.into();
        uniform.impostor_views = VIEWS_PER_SIDE;
        uniform.impostor_views_per_layer_side = VIEWS_PER_LAYER_SIDE;
        uniform.impostor_inset = VIEW_GUTTER as f32 / VIEW_TEXELS as f32;
        for (to, rect) in uniform.impostor_rects.iter_mut().zip(&cards.rects) {
            *to = *rect;
        }
    }
    uniform
}

/// Concatenates the model's levels into one vertex and one index buffer. A building level sorted
/// into clusters for the shadow map has that copy right after its own indices, and its clusters
/// point into it.
pub(super) fn upload_levels(
    gpu: &Gpu,
    model: &Model,
) -> (wgpu::Buffer, wgpu::Buffer, Vec<LevelRange>) {
    let mut vertices: Vec<Vertex> = Vec::new();
    let mut indices: Vec<u32> = Vec::new();
    let mut levels = Vec::new();
    for (l, level) in model.chain.levels.iter().enumerate() {
        let first_index = indices.len() as u32;
        indices.extend_from_slice(&level.mesh.indices);
        let sorted = model.caster_clusters.get(l).and_then(Option::as_ref);
        // Cluster ranges are within the level (`LevelRange::indices` adds its first index).
        let cluster_base = match sorted {
            Some(c) => {
                let base = indices.len() as u32 - first_index;
                indices.extend_from_slice(&c.indices);
                base
            }
            None => 0,
        };
        let clusters = model
            .drawn_clusters(l)
            .iter()
            .map(|c| (cluster_base + c.first_index, c.index_count))
            .collect();
        levels.push(LevelRange {
            clusters,
            first_index,
            index_count: level.mesh.indices.len() as u32,
            base_vertex: vertices.len() as i32,
            reads_atlas: level
                .mesh
                .vertices
                .iter()
                .any(|v| v.material & crate::mesh::BAKED_NORMALS != 0),
        });
        vertices.extend_from_slice(&level.mesh.vertices);
    }
    if vertices.is_empty() {
        vertices.push(Vertex::default());
        indices.extend_from_slice(&[0, 0, 0]);
    }
    let vb = gpu
        .device
        .create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(&format!("MeshPass::vertices {}", model.name)),
            contents: bytemuck::cast_slice(&vertices),
            usage: wgpu::BufferUsages::VERTEX,
        });
    let ib = gpu
        .device
        .create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(&format!("MeshPass::indices {}", model.name)),
            contents: bytemuck::cast_slice(&indices),
            usage: wgpu::BufferUsages::INDEX,
        });
    (vb, ib, levels)
}

const VERTEX_ATTRIBUTES: [wgpu::VertexAttribute; 5] = wgpu::vertex_attr_array![
    0 => Float32x3,
    1 => Float32x3,
    2 => Float32x2,
    3 => Unorm8x4,
    4 => Uint32,
];
const INSTANCE_ATTRIBUTES: [wgpu::VertexAttribute; 2] =
    wgpu::vertex_attr_array![5 => Float32x4, 6 => Float32x4];

/// The mesh vertex buffer (slot 0) and the per-instance buffer (slot 1) of every mesh pipeline.
pub(super) fn vertex_layouts() -> [wgpu::VertexBufferLayout<'static>; 2] {
    [
        wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<Vertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &VERTEX_ATTRIBUTES,
        },
        wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<MeshInstance>() as u64,
            step_mode: wgpu::VertexStepMode::Instance,
            attributes: &INSTANCE_ATTRIBUTES,
        },
    ]
}

/// What the static layer's instances show, whichever pass draws them: every static batch and every
/// tree deferred to the frame-depth test, as (model, level, camera-relative row), sorted, each
/// once. The test only leaves out trees and clusters that no pixel shows, so the split between the
/// passes and between a tree's clusters (which moves from frame to frame as what was seen
/// changes) does not change the image, and must not make a still camera's static layer look
/// changed; a tree drawn in parts is in several batches with the same row, counted once.
pub(super) fn static_snapshot(
    draw_list: &DrawList,
    camera: &Camera,
    is_dynamic: impl Fn(usize) -> bool,
) -> Vec<u8> {
    let mut merged: Vec<InstanceBatch> = draw_list
        .batches
        .iter()
        .filter(|b| !is_dynamic(b.model as usize))
        .cloned()
        .collect();
    crate::visibility::frame_depth::add_whole_draws(&mut merged, &draw_list.deferred);
    let mut rows: Vec<[u8; 16 + std::mem::size_of::<MeshInstance>()]> = Vec::new();
    for batch in &merged {
        let key = [u64::from(batch.model), level_key(batch.level)];
        for row in rows_nearest_first(batch.instances.iter(), camera) {
            let mut entry = [0u8; 16 + std::mem::size_of::<MeshInstance>()];
            entry[..16].copy_from_slice(bytemuck::cast_slice(&key));
            entry[16..].copy_from_slice(bytemuck::bytes_of(&row));
            rows.push(entry);
        }
    }
    rows.sort_unstable();
    rows.dedup();
    rows.concat()
}
