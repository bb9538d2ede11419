//! A mesh's triangles grouped into spatial clusters, so that occlusion can skip part of a model.
//!
//! A tree seen through a gap in the canopy shows a few branches; the rest of its crown is behind
//! nearer trees. Testing the tree as one box draws all of it. Here each level's triangles are
//! sorted (stably, so the order within a cluster is the one the level was optimised with) by the
//! cell of a grid over the model's box that holds their centroid; each cell's triangles are then
//! one contiguous index range with its own box (around the whole triangles, which may reach past
//! the cell). The grid is the same for every level of a model, so cluster `k` is the same part of
//! the model whichever level draws it, and what was seen of it at one level carries to the next.
//! The shadow map's bands draw clusters too: a tree's, and a sorted copy of a building's indices
//! ([`clustered_indices`]; the building keeps its own order for the colour pass).

use glam::Vec3;

use super::{Aabb, Mesh};

/// Cells of the cluster grid along x, y and z (model space, y up): the model's box split into
/// 2 × 2 × 2 octants, each split again into 4 × 1 × 4. Clusters are named by a bit in a
/// [`ClusterMask`], so there are at most 128. Why fine across and coarse in height: on the
/// closed-canopy stand 8 × 2 × 8 and 4 × 8 × 4 hide the same triangles over its path, but at
/// walking height, where a trunk or a crown hides a column of the tree behind, 8 × 2 × 8 draws 28 %
/// fewer (README, "Trees in parts").
pub const CLUSTER_GRID: [u32; 3] = [8, 2, 8];

/// A set of clusters of one model, bit `k` for cluster `k`.
pub type ClusterMask = u128;

/// Clusters per model.
pub const CLUSTERS: usize = (CLUSTER_GRID[0] * CLUSTER_GRID[1] * CLUSTER_GRID[2]) as usize;

/// Octants per model. Cluster `k` lies in octant `k / CLUSTERS_PER_OCTANT` (clusters are numbered
/// octant by octant), so an octant's clusters are consecutive bits of a mask and its triangles one
/// index range; the test tries an octant's box before its clusters'.
pub const OCTANTS: usize = 8;

/// Clusters in each octant.
pub const CLUSTERS_PER_OCTANT: usize = CLUSTERS / OCTANTS;

const _: () = assert!(CLUSTERS <= 128);
const _: () = assert!(CLUSTER_GRID[0].is_multiple_of(2) && CLUSTER_GRID[1].is_multiple_of(2));
const _: () = assert!(CLUSTER_GRID[2].is_multiple_of(2) && CLUSTERS.is_multiple_of(OCTANTS));

/// The octant holding cluster `cluster`.
pub fn octant_of(cluster: u8) -> u8 {
    cluster / CLUSTERS_PER_OCTANT as u8
}

/// One cluster of a level: its index range within the level and the box around its triangles
/// (empty when the cell holds none).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cluster {
    pub first_index: u32,
    pub index_count: u32,
    pub bounds: Aabb,
}

/// Reorders `mesh`'s triangles by the cluster of their centroid in a [`CLUSTER_GRID`] over
/// `grid_box`, and returns the [`CLUSTERS`] clusters in index order. The triangle set is unchanged.
pub fn cluster_mesh(mesh: &mut Mesh, grid_box: Aabb) -> Vec<Cluster> {
    let (indices, clusters) = clustered_indices(mesh, grid_box);
    mesh.indices = indices;
    clusters
}

/// `mesh`'s indices sorted as [`cluster_mesh`] sorts them, and their clusters, leaving the mesh
/// as it is (a building keeps its own order for the colour pass: see `Model::caster_clusters`).
pub fn clustered_indices(mesh: &Mesh, grid_box: Aabb) -> (Vec<u32>, Vec<Cluster>) {
    let position = |i: u32| Vec3::from_array(mesh.vertices[i as usize].position);
    let cell_of = |t: &[u32]| {
        let centroid = (position(t[0]) + position(t[1]) + position(t[2])) / 3.0;
        cluster_of(centroid, grid_box)
    };
    let mut triangles: Vec<(usize, [u32; 3])> = mesh
        .indices
        .chunks_exact(3)
        .map(|t| (cell_of(t), [t[0], t[1], t[2]]))
        .collect();
    triangles.sort_by_key(|(cell, _)| *cell);
    let mut clusters = vec![
        Cluster {
            first_index: 0,
            index_count: 0,
            bounds: Aabb::EMPTY,
        };
        CLUSTERS
    ];
    let mut indices = Vec::with_capacity(mesh.indices.len());
    for (cell, triangle) in &triangles {
        let cluster = &mut clusters[*cell];
        if cluster.index_count == 0 {
            cluster.first_index = indices.len() as u32;
        }
        cluster.index_count += 3;
        for &i in triangle {
            cluster.bounds.include(position(i));
        }
        indices.extend_from_slice(triangle);
    }
    // Empty clusters sit where the next would start, so the ranges stay in order.
    let mut next = 0;
    for cluster in &mut clusters {
        if cluster.index_count == 0 {
            cluster.first_index = next;
        }
        next = cluster.first_index + cluster.index_count;
    }
    (indices, clusters)
}

/// The cluster of a model-space point (clamped to the grid): its octant's number, then its cell's
/// within the octant.
fn cluster_of(p: Vec3, grid_box: Aabb) -> usize {
    let size = grid_box.size().max(Vec3::splat(1e-6));
    let t = (p - grid_box.min) / size;
    let cell = |t: f32, n: u32| ((t * n as f32) as i64).clamp(0, i64::from(n) - 1) as usize;
    let [nx, ny, nz] = CLUSTER_GRID;
    let (x, y, z) = (cell(t.x, nx), cell(t.y, ny), cell(t.z, nz));
    let [hx, hy, hz] = CLUSTER_GRID.map(|n| n as usize / 2);
    let octant = usize::from(x >= hx) | usize::from(y >= hy) << 1 | usize::from(z >= hz) << 2;
    let (x, y, z) = (x % hx, y % hy, z % hz);
    octant * CLUSTERS_PER_OCTANT + (z * hy + y) * hx + x
}

/// The clusters of `clusters` that hold triangles.
pub fn non_empty(clusters: &[Cluster]) -> ClusterMask {
    clusters
        .iter()
        .enumerate()
        .filter(|(_, c)| c.index_count > 0)
        .fold(0, |mask, (k, _)| mask | 1 << k)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Vertex;

    /// Triangles scattered through a 10 m cube, some long enough to cross cells.
    fn scattered() -> Mesh {
        let mut vertices = Vec::new();
        let mut indices = Vec::new();
        let mut state = 12345u32;
        let mut next = || {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (state >> 8) as f32 / (1u32 << 24) as f32 * 10.0
        };
        for i in 0..3000u32 {
            let base = Vec3::new(next(), next(), next());
            let reach = if i % 10 == 0 { 4.0 } else { 0.3 };
            for corner in [Vec3::ZERO, Vec3::X * reach, Vec3::Y * reach] {
                indices.push(vertices.len() as u32);
                vertices.push(Vertex {
                    position: (base + corner).min(Vec3::splat(10.0)).to_array(),
                    ..Vertex::default()
                });
            }
        }
        Mesh {
            vertices,
            indices,
            ..Mesh::default()
        }
    }

    fn sorted_triangles(indices: &[u32]) -> Vec<[u32; 3]> {
        let mut t: Vec<[u32; 3]> = indices
            .chunks_exact(3)
            .map(|t| [t[0], t[1], t[2]])
            .collect();
        t.sort();
        t
    }

    #[test]
    fn clusters_cover_every_triangle_once_and_box_it() {
        let mut mesh = scattered();
        let before = sorted_triangles(&mesh.indices);
        let grid_box = mesh.bounds();
        let clusters = cluster_mesh(&mut mesh, grid_box);
        assert_eq!(sorted_triangles(&mesh.indices), before);
        assert_eq!(clusters.len(), CLUSTERS);
        let mut next = 0;
        for (k, cluster) in clusters.iter().enumerate() {
            assert_eq!(cluster.first_index, next, "cluster {k} out of order");
            next += cluster.index_count;
            let range = cluster.first_index as usize..next as usize;
            for &i in &mesh.indices[range] {
                let p = Vec3::from_array(mesh.vertices[i as usize].position);
                assert!(
                    p.cmpge(cluster.bounds.min).all() && p.cmple(cluster.bounds.max).all(),
                    "a vertex of cluster {k} lies outside its box"
                );
            }
        }
        assert_eq!(next as usize, mesh.indices.len());
        // Scattered through the whole box, every cell holds some, and each box is smaller than
        // the model's.
        assert_eq!(non_empty(&clusters).count_ones() as usize, CLUSTERS);
        for cluster in &clusters {
            assert!(cluster.bounds.size().x < grid_box.size().x * 0.8);
        }
    }

    #[test]
    fn an_empty_cell_has_an_empty_range_and_box() {
        // Every triangle in the low-x half: the high-x cells are empty.
        let mut mesh = scattered();
        for v in &mut mesh.vertices {
            v.position[0] *= 0.45;
        }
        let clusters = cluster_mesh(&mut mesh, scattered().bounds());
        let empty: Vec<_> = clusters.iter().filter(|c| c.index_count == 0).collect();
        assert_eq!(empty.len(), CLUSTERS / 2);
        assert!(empty.iter().all(|c| c.bounds.is_empty()));
        // The high-x half is the odd octants, whole: an octant's clusters are numbered together.
        for (k, cluster) in clusters.iter().enumerate() {
            let high_x = octant_of(k as u8) % 2 == 1;
            assert_eq!(cluster.index_count == 0, high_x, "cluster {k}");
        }
        assert_eq!(
            non_empty(&clusters).count_ones() as usize,
            CLUSTERS - empty.len()
        );
    }
}
