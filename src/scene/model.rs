//! Models a scene draws: each a LOD chain (one level for buildings and movers) plus how it is used.

use std::path::Path;

use glam::Vec3;

use crate::mesh::clusters::{cluster_mesh, clustered_indices, Cluster};
use crate::mesh::gltf_load::{load_gltf, MeshError};
use crate::mesh::impostor_views::ImpostorCards;
use crate::mesh::lod::{FoliageLevels, LodChain, BUILT_FRACTIONS};
use crate::mesh::tree_gen::{generate_tree, TreeParams};
use crate::mesh::Aabb;

/// What a model is for: decides its pass, its culling and whether it moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModelRole {
    Tree,
    Building,
    Mover,
}

/// A drawable model.
#[derive(Clone, Debug)]
pub struct Model {
    pub name: String,
    pub role: ModelRole,
    pub chain: LodChain,
    /// Below this projected height (pixels) the model is drawn as an impostor, and farther
    /// wherever the impostor's error is within τ; `None`: never an impostor.
    pub impostor_below_px: Option<f32>,
    /// Its impostor's cards, captured from level 0 along a grid of views (trees only).
    pub impostor: Option<ImpostorCards>,
    /// Box around every level (a thinned level's cards may reach past level 0's), model space:
    /// what an instance's culling box is made from.
    pub levels_bounds: Aabb,
    /// Each mesh level's own box, model space: what the frame-depth test tests a tree by, since it
    /// knows which levels the tree is drawn at.
    pub level_bounds: Vec<Aabb>,
    /// Per mesh level, its clusters ([`crate::mesh::clusters`]): trees only, which the
    /// frame-depth test culls in parts; empty for other models, for a level with named parts and
    /// for one of fewer than [`MIN_CLUSTERED_TRIANGLES`].
    pub level_clusters: Vec<Vec<Cluster>>,
    /// Per mesh level, a building's triangles sorted into clusters for the shadow map's bands only
    /// (a band that touches a corner of the temple draws that corner's clusters, not its whole
    /// level). A copy beside the level's own order, which the colour pass keeps: where two of a
    /// building's faces lie at one depth, the one drawn first wins. The instance stage and the
    /// frame-depth test take buildings whole, as they are always drawn first. `None` for other
    /// models and for levels of fewer than [`MIN_CLUSTERED_TRIANGLES`].
    pub caster_clusters: Vec<Option<CasterClusters>>,
}

/// A level's indices sorted by cluster, and those clusters' ranges within them.
#[derive(Clone, Debug)]
pub struct CasterClusters {
    pub indices: Vec<u32>,
    pub clusters: Vec<Cluster>,
}

/// A tree or building level with fewer triangles is drawn whole: its parts (128 clusters, some 16
/// triangles each at this size) would save less than the draw calls and box tests they cost.
pub const MIN_CLUSTERED_TRIANGLES: u64 = 2048;

/// Default impostor switch: a tree smaller than this on screen is a billboard.
pub const DEFAULT_IMPOSTOR_BELOW_PX: f32 = 24.0;

impl Model {
    /// The clusters mesh level `level` can be drawn by (a tree's or, in the shadow map, a
    /// building's); empty when it is drawn whole.
    pub fn drawn_clusters(&self, level: usize) -> &[Cluster] {
        match self.level_clusters.get(level) {
            Some(tree) if !tree.is_empty() => tree,
            _ => self
                .caster_clusters
                .get(level)
                .and_then(Option::as_ref)
                .map_or(&[], |c| &c.clusters),
        }
    }

    /// Radius of the sphere around level 0's box, about the box centre, model units.
    pub fn bounding_radius(&self) -> f32 {
        self.chain.bounds.size().length() * 0.5
    }
    pub fn bounds_centre(&self) -> Vec3 {
        self.chain.bounds.centre()
    }
    /// The impostor's cards, where the model is drawn as one.
    pub fn impostor_cards(&self) -> Option<&ImpostorCards> {
        self.impostor_below_px.and(self.impostor.as_ref())
    }
    /// Where a tree's shadow stamp sits (around level 0); `None` for other models, which cast
    /// their mesh levels.
    pub fn shadow_stamp(&self) -> Option<crate::mesh::shadow_stamp::StampFrame> {
        if self.role != ModelRole::Tree {
            return None;
        }
        crate::mesh::shadow_stamp::StampFrame::of(&self.chain.levels.first()?.mesh)
    }
    pub fn full_detail_triangles(&self) -> u64 {
        self.chain.full_detail_triangles()
    }

    /// A glTF model with an authored chain (`lod_paths` coarser levels, finest first), or with a chain
    /// built (meshoptimizer, and `foliage` for its leaf cards) when `build_chain` names how and no
    /// authored levels are given.
    pub fn from_gltf(
        name: &str,
        role: ModelRole,
        path: &Path,
        lod_paths: &[&Path],
        build_chain: Option<FoliageLevels>,
    ) -> Result<Self, MeshError> {
        let base = load_gltf(path)?;
        let chain = if !lod_paths.is_empty() {
            let mut meshes = vec![base];
            for p in lod_paths {
                meshes.push(load_gltf(p)?);
            }
            LodChain::authored(meshes)
        } else if let Some(foliage) = build_chain {
            LodChain::simplified(base, &BUILT_FRACTIONS, foliage)
        } else {
            LodChain::single(base)
        };
        Ok(Self::new(name, role, chain))
    }

    /// A procedural tree with a built chain (meshoptimizer for the wood, `foliage` for the leaves).
    pub fn procedural_tree(name: &str, params: &TreeParams, foliage: FoliageLevels) -> Self {
        let chain = LodChain::simplified(generate_tree(params), &BUILT_FRACTIONS, foliage);
        Self::new(name, ModelRole::Tree, chain)
    }

    pub fn new(name: &str, role: ModelRole, mut chain: LodChain) -> Self {
        let levels_bounds = chain
            .levels
            .iter()
            .fold(chain.bounds, |b, level| b.union(level.mesh.bounds()));
        let mut level_clusters = Vec::new();
        let mut caster_clusters = Vec::new();
        for level in &mut chain.levels {
            let large = level.mesh.triangle_count() >= MIN_CLUSTERED_TRIANGLES;
            let (tree, building) = match role {
                ModelRole::Tree if large && level.mesh.parts.is_empty() => {
                    (cluster_mesh(&mut level.mesh, levels_bounds), None)
                }
                ModelRole::Building if large => {
                    let (indices, clusters) = clustered_indices(&level.mesh, levels_bounds);
                    (Vec::new(), Some(CasterClusters { indices, clusters }))
                }
                _ => (Vec::new(), None),
            };
            level_clusters.push(tree);
            caster_clusters.push(building);
        }
        Self {
            levels_bounds,
            level_clusters,
            caster_clusters,
            level_bounds: chain.levels.iter().map(|l| l.mesh.bounds()).collect(),
            name: name.to_string(),
            role,
            impostor: (role == ModelRole::Tree)
                .then(|| {
                    chain
                        .levels
                        .first()
                        .and_then(|l| ImpostorCards::of(&l.mesh))
                })
                .flatten(),
            chain,
            impostor_below_px: (role == ModelRole::Tree).then_some(DEFAULT_IMPOSTOR_BELOW_PX),
        }
    }
}
