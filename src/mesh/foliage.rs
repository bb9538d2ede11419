//! Leaf cards need their own reduction: an edge-collapse simplifier shrinks each separate card to
//! nothing, so a crown would go bald at distance while the reported error stays tiny (the cards are
//! small). Instead, coarser levels keep a fraction `f` of the cards, each grown by `1/√f` about its
//! centre so the crown keeps its covered area, and the error is measured (two-sided distance).

use glam::Vec3;

use super::{Mesh, Vertex};
use crate::rng::mix64;

/// Splits `mesh` into its solid part and its alpha-masked part (foliage), both without textures.
pub fn split_foliage(mesh: &Mesh) -> (Mesh, Mesh) {
    let (mut solid, mut foliage) = (Mesh::default(), Mesh::default());
    for tri in mesh.indices.chunks_exact(3) {
        let masked =
            super::alpha_mode(mesh.vertices[tri[0] as usize].material) == super::AlphaMode::Mask;
        let into = if masked { &mut foliage } else { &mut solid };
        into.indices.extend_from_slice(tri);
    }
    for part in [&mut solid, &mut foliage] {
        part.vertices = mesh.vertices.clone();
        part.compact();
    }
    (solid, foliage)
}

/// Keeps about `fraction` of the cards (connected pieces, vertices joined by position), grown by
/// `1/√fraction`. Deterministic for a seed.
pub fn thin_cards(foliage: &Mesh, fraction: f32, seed: u64) -> Mesh {
    let fraction = fraction.clamp(1e-4, 1.0);
    let components = cards(foliage);
    let grow = 1.0 / fraction.sqrt();
    let mut out = Mesh::default();
    for (c, triangles) in components.iter().enumerate() {
        let keep = (mix64(seed ^ c as u64) >> 40) as f32 / (1u64 << 24) as f32 <= fraction;
        if !keep {
            continue;
        }
        let mut used: Vec<u32> = triangles
            .iter()
            .flat_map(|&t| {
                foliage.indices[t as usize * 3..t as usize * 3 + 3]
                    .iter()
                    .copied()
            })
            .collect();
        let centre = used
            .iter()
            .map(|&i| Vec3::from_array(foliage.vertices[i as usize].position))
            .sum::<Vec3>()
            / used.len().max(1) as f32;
        used.sort_unstable();
        used.dedup();
        let base = out.vertices.len() as u32;
        for &i in &used {
            let v = foliage.vertices[i as usize];
            let p = centre + (Vec3::from_array(v.position) - centre) * grow;
            out.vertices.push(Vertex {
                position: p.to_array(),
                ..v
            });
        }
        for &t in triangles {
            for &i in &foliage.indices[t as usize * 3..t as usize * 3 + 3] {
                let local = used.binary_search(&i).unwrap_or(0) as u32;
                out.indices.push(base + local);
            }
        }
    }
    out
}

/// Triangle lists of the connected pieces (union-find over vertices with equal positions).
pub(super) fn cards(mesh: &Mesh) -> Vec<Vec<u32>> {
    let n = mesh.vertices.len();
    let mut parent: Vec<u32> = (0..n as u32).collect();
    fn find(parent: &mut [u32], mut x: u32) -> u32 {
        while parent[x as usize] != x {
            parent[x as usize] = parent[parent[x as usize] as usize];
            x = parent[x as usize];
        }
        x
    }
    let union = |parent: &mut Vec<u32>, a: u32, b: u32| {
        let (ra, rb) = (find(parent, a), find(parent, b));
        if ra != rb {
            parent[ra as usize] = rb;
        }
    };
    // Join vertices at the same position.
    let mut by_position: Vec<(u32, [u32; 3])> = mesh
        .vertices
        .iter()
        .enumerate()
        .map(|(i, v)| (i as u32, v.position.map(f32::to_bits)))
        .collect();
    by_position.sort_unstable_by_key(|&(_, p)| p);
    for pair in by_position.windows(2) {
        if pair[0].1 == pair[1].1 {
            union(&mut parent, pair[0].0, pair[1].0);
        }
    }
    for tri in mesh.indices.chunks_exact(3) {
        union(&mut parent, tri[0], tri[1]);
        union(&mut parent, tri[0], tri[2]);
    }
    let mut groups: std::collections::BTreeMap<u32, Vec<u32>> = Default::default();
    for (t, tri) in mesh.indices.chunks_exact(3).enumerate() {
        groups
            .entry(find(&mut parent, tri[0]))
            .or_default()
            .push(t as u32);
    }
    groups.into_values().collect()
}
