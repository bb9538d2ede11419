//! Level-of-detail chains for models: an artist's chain (errors measured here), or one built with
//! meshoptimizer at about ¼, 1/16 and 1/64 of the triangles (errors as the simplifier reports them;
//! for buildings, the larger of that and the measured surface distance).
//! Every level carries a geometric error in model metres, so a level is chosen by its projected error
//! in pixels against the same budget τ as the terrain.

use std::collections::HashMap;

use rayon::prelude::*;

use super::billboard_cloud::billboard_cloud;
use super::distance::{two_sided_distance, two_sided_surface_distance};
use super::foliage::{split_foliage, thin_cards};
use super::{Aabb, Mesh, Vertex};

/// How a level was made (reported with its error).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LevelOrigin {
    /// The model as loaded: error 0.
    Original,
    /// An artist-made level; error = measured two-sided vertex-to-surface distance to level 0.
    Authored,
    /// meshopt `simplify` (topology-preserving); error reported by the simplifier (a building's:
    /// at least the measured surface distance too, [`LodChain::building`]).
    Simplified,
    /// meshopt `simplify_sloppy` (used where topology blocks the target).
    SimplifiedSloppy,
    /// Leaf cards only, thinned; error measured as for authored levels.
    CardThinning,
    /// Leaf cards only, as a billboard cloud; error bounded by construction (see
    /// [`super::billboard_cloud`]).
    BillboardCloud,
}

/// One level: vertices and indices (textures live in the chain), and its geometric error.
#[derive(Clone, Debug)]
pub struct LodLevel {
    pub mesh: Mesh,
    /// Largest distance, model metres, between this level's surface and level 0's. Non-decreasing
    /// along the chain.
    pub error_m: f32,
    pub origin: LevelOrigin,
}

/// A model's levels, finest first, sharing one texture list.
#[derive(Clone, Debug)]
pub struct LodChain {
    pub levels: Vec<LodLevel>,
    pub textures: Vec<image::RgbaImage>,
    /// Bounds of level 0, model space.
    pub bounds: Aabb,
    /// Billboard clouds' atlas layers (colour, then its normals), a texture array of their own: their
    /// 512² slots would otherwise set the size every layer of `textures` is resampled to, and so
    /// change level 0's leaves.
    pub atlas: Vec<image::RgbaImage>,
}

/// Default triangle fractions for built chains: about ¼, 1/16, 1/64 of level 0.
pub const BUILT_FRACTIONS: [f32; 3] = [0.25, 1.0 / 16.0, 1.0 / 64.0];

/// Buildings with fewer triangles than this keep one level (a room's furniture, a hut).
pub const MIN_BUILT_BUILDING_TRIANGLES: u64 = 2048;
/// A building level is kept only when it has at most this share of the last level kept's
/// triangles.
pub const MAX_LEVEL_SHARE: f32 = 0.75;

/// How a built chain makes its coarser foliage (alpha-masked leaf cards).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FoliageLevels {
    /// Every level keeps a share of the cards, grown to keep the crown's area
    /// ([`super::foliage`]).
    ThinnedCards,
    /// Billboard clouds ([`super::billboard_cloud`]) where [`CLOUD_EPSILON_SHARES`] names one,
    /// thinned cards elsewhere. The default since their levels got pipelines of their own (the
    /// atlas code had run under masks in every level's fragments): a picture at least as close to
    /// full detail at every τ, fewer triangles wherever coarse levels are drawn (dense-forest, all
    /// near trees, draws 2 % more), and on lavapipe a faster frame (README, "Billboard clouds").
    #[default]
    BillboardClouds,
}

/// Per built level, the billboard cloud's plane distance ε as a share of the foliage's largest side
/// (a 14 m broadleaf: 0.42 and 0.98 m), or `None` where the level keeps thinned cards. Level 1 stays
/// thinned: as a cloud (ε 0.16 m, error 0.27 m against the thinned level's 0.34 m) it is chosen
/// nearer, and at τ = 1 px it cost the forest FLIP 0.0064 → 0.0092 (same frames, own references).
pub const CLOUD_EPSILON_SHARES: [Option<f32>; 3] = [None, Some(0.03), Some(0.07)];

impl LodChain {
    /// A chain of one level (buildings, movers).
    pub fn single(mut mesh: Mesh) -> Self {
        let textures = std::mem::take(&mut mesh.textures);
        let bounds = mesh.bounds();
        Self {
            levels: vec![LodLevel {
                mesh,
                error_m: 0.0,
                origin: LevelOrigin::Original,
            }],
            textures,
            bounds,
            atlas: Vec::new(),
        }
    }

    /// An artist-made chain, finest first. Each level's error is measured against level 0.
    pub fn authored(meshes: Vec<Mesh>) -> Self {
        let mut chain: Option<LodChain> = None;
        for mesh in meshes {
            match &mut chain {
                None => chain = Some(Self::single(mesh)),
                Some(c) => {
                    let layer_base = c.textures.len() as u32;
                    let mut level = mesh;
                    for v in &mut level.vertices {
                        if v.material & 0xffff != 0 {
                            v.material += layer_base;
                        }
                    }
                    c.textures.append(&mut level.textures);
                    let measured = two_sided_distance(&c.levels[0].mesh, &level);
                    let error_m = measured.max(c.levels.last().map_or(0.0, |l| l.error_m));
                    c.levels.push(LodLevel {
                        mesh: level,
                        error_m,
                        origin: LevelOrigin::Authored,
                    });
                }
            }
        }
        chain.unwrap_or_else(|| Self::single(Mesh::default()))
    }

    /// Builds coarser levels of `mesh` at the given triangle fractions: its solid part with
    /// meshoptimizer, its alpha-masked leaf cards by card thinning at the same fractions or, with
    /// [`FoliageLevels::BillboardClouds`], as a billboard cloud where [`CLOUD_EPSILON_SHARES`]
    /// names one.
    pub fn simplified(mesh: Mesh, fractions: &[f32], foliage_levels: FoliageLevels) -> Self {
        let mut chain = Self::single(mesh);
        let (solid, foliage) = split_foliage(&chain.levels[0].mesh);
        let foliage_side = foliage.bounds().size().max_element();
        for (k, &fraction) in fractions.iter().enumerate() {
            let (mut level, mut error, mut origin) = simplify_solid(&solid, fraction, false);
            if !foliage.indices.is_empty() {
                let cloud_share = match foliage_levels {
                    FoliageLevels::ThinnedCards => None,
                    FoliageLevels::BillboardClouds => {
                        CLOUD_EPSILON_SHARES.get(k).copied().flatten()
                    }
                };
                let (leaves, leaf_error, leaf_origin) = match cloud_share {
                    Some(share) => {
                        let layer_base = chain.atlas.len() as u32;
                        let epsilon = share * foliage_side;
                        let cloud = billboard_cloud(&foliage, &chain.textures, epsilon, layer_base);
                        chain.atlas.extend(cloud.textures);
                        (cloud.mesh, cloud.error_m, LevelOrigin::BillboardCloud)
                    }
                    None => {
                        let thinned = thin_cards(&foliage, fraction, k as u64 + 1);
                        let measured = two_sided_distance(&foliage, &thinned);
                        (thinned, measured, LevelOrigin::CardThinning)
                    }
                };
                error = error.max(leaf_error);
                level.append(&leaves);
                if solid.indices.is_empty() {
                    origin = leaf_origin;
                }
            }
            let previous = chain.levels.last().map_or(0.0, |l| l.error_m);
            chain.levels.push(LodLevel {
                mesh: level,
                error_m: error.max(previous),
                origin,
            });
        }
        chain
    }

    /// A building's chain: its solid triangles simplified with meshoptimizer at about
    /// [`BUILT_FRACTIONS`] (alpha-tested ones, a fence or a hedge, kept whole in every level), each
    /// level's error the larger of the simplifier's estimate and the measured two-sided surface
    /// distance to level 0 (sampled at vertices, edge midpoints and centroids, so it can fall a
    /// little short between them). A building of fewer than [`MIN_BUILT_BUILDING_TRIANGLES`] keeps
    /// one level, and a level with more than [`MAX_LEVEL_SHARE`] of the last one kept's triangles
    /// is left out: neither saves more than the draw and the error it adds.
    pub fn building(mesh: Mesh) -> Self {
        let mut chain = Self::single(mesh);
        if chain.full_detail_triangles() < MIN_BUILT_BUILDING_TRIANGLES {
            return chain;
        }
        let full = &chain.levels[0].mesh;
        let (solid, masked) = split_foliage(full);
        // Each level from level 0 (from the level before, the shell's level 2 measured 12.5 m
        // instead of 6.0), all three at once: weighing normals makes meshopt's collapse ranking
        // the largest cost of loading a scene with the temple.
        let built: Vec<(Mesh, f32, LevelOrigin)> = BUILT_FRACTIONS
            .par_iter()
            .map(|&fraction| {
                let (mut level, simplifier_error, origin) = simplify_solid(&solid, fraction, true);
                level.append(&masked);
                let measured = two_sided_surface_distance(full, &level);
                (level, simplifier_error.max(measured), origin)
            })
            .collect();
        let mut levels = Vec::new();
        let mut previous = (full.triangle_count(), 0.0f32);
        for (level, error_m, origin) in built {
            let triangles = level.triangle_count();
            if triangles as f32 > previous.0 as f32 * MAX_LEVEL_SHARE {
                continue;
            }
            let error_m = error_m.max(previous.1);
            previous = (triangles, error_m);
            levels.push(LodLevel {
                mesh: level,
                error_m,
                origin,
            });
        }
        chain.levels.extend(levels);
        chain
    }

    pub fn full_detail_triangles(&self) -> u64 {
        self.levels.first().map_or(0, |l| l.mesh.triangle_count())
    }

    /// Coarsest level whose error, scaled by `metres_to_px`, stays within `tau_px`.
    pub fn choose_level(&self, metres_to_px: f32, tau_px: f32) -> usize {
        self.levels
            .iter()
            .rposition(|l| l.error_m * metres_to_px <= tau_px)
            .unwrap_or(0)
    }
}

/// meshopt simplification of a solid mesh to about `fraction` of its triangles; falls back to the
/// sloppy simplifier when topology stops the exact one far above the target. `across_seams` lets it
/// collapse across texture seams (meshopt's `Permissive`, [`simplify_across_seams`]): the temple's
/// shell, hundreds of pieces each with its own seams, otherwise stops at 96 % of its triangles, and
/// the sloppy fallback then costs it 4.2 m at ¼ where this costs 1.8 m (measured), so it has no
/// sloppy fallback. Returns the level, the simplifier's error estimate in model metres, and how it
/// was made.
fn simplify_solid(mesh: &Mesh, fraction: f32, across_seams: bool) -> (Mesh, f32, LevelOrigin) {
    if mesh.indices.is_empty() {
        return (Mesh::default(), 0.0, LevelOrigin::Simplified);
    }
    let bytes: &[u8] = bytemuck::cast_slice(&mesh.vertices);
    let Ok(adapter) = meshopt::VertexDataAdapter::new(bytes, std::mem::size_of::<Vertex>(), 0)
    else {
        return (mesh.clone(), 0.0, LevelOrigin::Original);
    };
    let target = ((mesh.indices.len() as f32 * fraction) as usize / 3).max(1) * 3;
    let mut error = 0.0f32;
    let mut indices = if across_seams {
        simplify_across_seams(mesh, &adapter, target, &mut error)
    } else {
        meshopt::simplify(
            &mesh.indices,
            &adapter,
            target,
            f32::MAX,
            meshopt::SimplifyOptions::ErrorAbsolute,
            Some(&mut error),
        )
    };
    let mut origin = LevelOrigin::Simplified;
    if !across_seams && indices.len() > target + target / 3 {
        let mut relative = 0.0f32;
        indices = meshopt::simplify_sloppy(
            &mesh.indices,
            &adapter,
            target,
            f32::MAX,
            Some(&mut relative),
        );
        error = relative * meshopt::simplify_scale(&adapter);
        origin = LevelOrigin::SimplifiedSloppy;
    }
    let mut level = Mesh {
        vertices: mesh.vertices.clone(),
        indices,
        ..Mesh::default()
    };
    level.compact();
    (level, error, origin)
}

/// Weight of a vertex normal's change against a metre of displacement, in the simplifier's error.
const NORMAL_WEIGHT: f32 = 0.5;

/// meshopt's `Permissive` simplification: edges may collapse across texture seams, weighing the
/// change of normals, but never across a change of material. A vertex whose copies at its
/// position differ in material word (texture layer, alpha mode) is protected, since a collapsed
/// wedge takes its target's attributes and a wall triangle could otherwise take a window's
/// dithered glass or another texture.
fn simplify_across_seams(
    mesh: &Mesh,
    adapter: &meshopt::VertexDataAdapter<'_>,
    target: usize,
    error: &mut f32,
) -> Vec<u32> {
    let mut materials: HashMap<[u32; 3], (u32, bool)> = HashMap::new();
    for v in &mesh.vertices {
        let key = v.position.map(f32::to_bits);
        let entry = materials.entry(key).or_insert((v.material, false));
        entry.1 |= entry.0 != v.material;
    }
    let locks: Vec<meshopt::SimplifyVertex> = mesh
        .vertices
        .iter()
        .map(|v| match materials[&v.position.map(f32::to_bits)] {
            (_, true) => meshopt::SimplifyVertex::Protect,
            _ => meshopt::SimplifyVertex::None,
        })
        .collect();
    let normals: Vec<f32> = mesh.vertices.iter().flat_map(|v| v.normal).collect();
    meshopt::simplify_with_attributes_and_locks(
        &mesh.indices,
        adapter,
        &normals,
        &[NORMAL_WEIGHT; 3],
        3 * std::mem::size_of::<f32>(),
        &locks,
        target,
        f32::MAX,
        meshopt::SimplifyOptions::ErrorAbsolute | meshopt::SimplifyOptions::Permissive,
        Some(error),
    )
}
