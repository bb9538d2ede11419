//! Billboard clouds: the error a cloud reports bounds, both ways, how far its leaves are from the
//! tree's, measured on sampled points (leaf points of the cards as the alpha test keeps them, and the
//! centres of the cloud's opaque texels).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::HashMap;

use glam::{IVec3, Vec2, Vec3};
use heritage_lod::mesh::billboard_cloud::{billboard_cloud, TEXEL_PER_EPSILON};
use heritage_lod::mesh::foliage::split_foliage;
use heritage_lod::mesh::tree_gen::{generate_tree, TreeKind, TreeParams};
use heritage_lod::mesh::{Mesh, Vertex};
use image::RgbaImage;

fn alpha_at(texture: &RgbaImage, uv: Vec2) -> u8 {
    let x = ((uv.x.rem_euclid(1.0) * texture.width() as f32) as u32).min(texture.width() - 1);
    let y = ((uv.y.rem_euclid(1.0) * texture.height() as f32) as u32).min(texture.height() - 1);
    texture.get_pixel(x, y)[3]
}

/// Points of `mesh`'s triangles on a barycentric lattice of `steps` per edge whose texel (layer of
/// `textures` by the material word) passes the alpha test.
fn opaque_points(mesh: &Mesh, textures: &[RgbaImage], steps: u32) -> Vec<Vec3> {
    let mut out = Vec::new();
    for tri in mesh.indices.chunks_exact(3) {
        let v: [Vertex; 3] = std::array::from_fn(|k| mesh.vertices[tri[k] as usize]);
        let layer = (v[0].material & 0xffff) as usize;
        let texture = &textures[layer - 1];
        for i in 0..=steps {
            for j in 0..=steps - i {
                let (a, b) = (i as f32 / steps as f32, j as f32 / steps as f32);
                let w = [1.0 - a - b, a, b];
                let uv = (0..3).map(|k| Vec2::from_array(v[k].uv) * w[k]).sum();
                if alpha_at(texture, uv) >= 128 {
                    out.push((0..3).map(|k| Vec3::from_array(v[k].position) * w[k]).sum());
                }
            }
        }
    }
    out
}

/// Largest distance from any of `from` to its nearest point of `to` (a hash grid of `cell`).
fn largest_nearest_distance(from: &[Vec3], to: &[Vec3], cell: f32) -> f32 {
    let key = |p: Vec3| (p / cell).floor().as_ivec3();
    let mut grid: HashMap<IVec3, Vec<Vec3>> = HashMap::new();
    for &p in to {
        grid.entry(key(p)).or_default().push(p);
    }
    let mut largest = 0.0f32;
    for &p in from {
        let k = key(p);
        let mut nearest = f32::INFINITY;
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    if let Some(points) = grid.get(&(k + IVec3::new(dx, dy, dz))) {
                        for q in points {
                            nearest = nearest.min(p.distance(*q));
                        }
                    }
                }
            }
        }
        largest = largest.max(nearest);
    }
    largest
}

#[test]
fn a_clouds_error_bounds_its_leaves_both_ways() {
    let tree = generate_tree(&TreeParams {
        kind: TreeKind::Broadleaf,
        seed: 4,
        target_triangles: 6_000,
        height_m: 14.0,
    });
    let (_, foliage) = split_foliage(&tree);
    let epsilon = 0.3;
    let cloud = billboard_cloud(
        &foliage,
        &tree.textures,
        epsilon,
        tree.textures.len() as u32,
    );
    let cards = foliage.triangle_count() / 2;
    println!(
        "{} cards → {} planes, {} cards kept, {} triangles, {} layers, error {:.3} m",
        cards,
        cloud.planes,
        cloud.kept_cards,
        cloud.mesh.triangle_count(),
        cloud.textures.len(),
        cloud.error_m
    );
    assert!(cloud.planes > 0 && cloud.planes < cards as usize / 4);
    assert!(cloud.mesh.triangle_count() < foliage.triangle_count() / 4);
    let texel = epsilon * TEXEL_PER_EPSILON;
    assert!(cloud.error_m > texel && cloud.error_m <= epsilon + texel * 1.5);

    let mut all_textures = tree.textures.clone();
    all_textures.extend(cloud.textures.iter().cloned());
    // Leaf points 1.2 cm apart or closer (a card is 0.42 m wide, 32 steps a side).
    let leaves = opaque_points(&foliage, &tree.textures, 32);
    let spacing = 0.42 * 1.5 / 32.0;
    // The cloud's opaque texels, sampled at about their own pitch.
    let texels = opaque_points(&cloud.mesh, &all_textures, 64);
    assert!(leaves.len() > 10_000 && texels.len() > 10_000);

    let leaf_to_cloud = largest_nearest_distance(&leaves, &texels, cloud.error_m);
    let cloud_to_leaf = largest_nearest_distance(&texels, &leaves, cloud.error_m);
    println!("measured: leaves → cloud {leaf_to_cloud:.3} m, cloud → leaves {cloud_to_leaf:.3} m");
    // The texel samples lie a lattice step apart: allow that step (a quad is at most 28 texels).
    let texel_step = 28.0 * epsilon * TEXEL_PER_EPSILON * std::f32::consts::SQRT_2 / 64.0;
    assert!(
        leaf_to_cloud <= cloud.error_m + texel_step,
        "a leaf point {leaf_to_cloud} m from the cloud (error {})",
        cloud.error_m
    );
    assert!(
        cloud_to_leaf <= cloud.error_m + spacing,
        "an opaque texel {cloud_to_leaf} m from any leaf (error {})",
        cloud.error_m
    );
    // And the bound is not loose: some leaf really moves by more than half of it.
    assert!(leaf_to_cloud > cloud.error_m * 0.5, "{leaf_to_cloud}");
}
