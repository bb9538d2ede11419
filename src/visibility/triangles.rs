//! Triangle counts of what the instance stage hands the renderer: whole levels, clusters and the
//! impostor's quad.

use super::instances::{cluster_keys, BatchLevel, DeferredTree, InstanceBatch};
use crate::scene::Objects;

/// Triangles the batches draw, every instance.
pub(super) fn batch_triangles(objects: &Objects, batches: &[InstanceBatch]) -> u64 {
    batches
        .iter()
        .map(|b| draw_triangles(objects, b.model, b.level, b.cluster) * b.instances.len() as u64)
        .sum()
}

/// Triangles the waiting part of a deferred tree would draw: all of it, or its clusters (those
/// in the frustum, where it lies across its edge).
pub(super) fn deferred_triangles(objects: &Objects, tree: &DeferredTree) -> u64 {
    let clusters = cluster_keys(tree.drawn_parts(&tree.clusters));
    tree.draws
        .iter()
        .flat_map(|(model, level, _)| {
            clusters
                .iter()
                .map(|c| draw_triangles(objects, *model, *level, *c))
        })
        .sum()
}

/// Triangles one instance of `model` draws at `level`, whole or only its `cluster`.
pub fn draw_triangles(
    objects: &Objects,
    model: u32,
    level: BatchLevel,
    cluster: Option<u8>,
) -> u64 {
    let model = &objects.models[model as usize];
    match (level, cluster) {
        (BatchLevel::Mesh(l), None) => model.chain.levels[l as usize].mesh.triangle_count(),
        (BatchLevel::Mesh(l), Some(k)) => model
            .drawn_clusters(l as usize)
            .get(k as usize)
            .map_or(0, |c| u64::from(c.index_count) / 3),
        (BatchLevel::Impostor, _) => IMPOSTOR_TRIANGLES,
    }
}

/// An impostor is one quad (its view's card).
pub const IMPOSTOR_TRIANGLES: u64 = 2;
