//! Triangle meshes as plain CPU data: the one vertex layout every model (tree, building, mover) uses, so
//! each (model, LOD level) is one vertex range and one instanced draw whatever its materials are.
//!
//! Materials are baked into the vertices: a base colour (factor × vertex colour) and a packed material
//! word (texture layer, alpha mode), and a model's textures become one texture array. That is what lets
//! a multi-material glTF draw in a single call.

pub mod billboard_cloud;
pub mod bvh;
mod cloud_bake;
pub mod clusters;
pub mod distance;
pub mod foliage;
pub mod glb_write;
pub mod gltf_load;
pub mod impostor_views;
pub mod lod;
pub mod shadow_stamp;
pub mod tree_gen;

use bytemuck::{Pod, Zeroable};
use glam::Vec3;

/// One vertex, `Vertex` in `mesh.wgsl` (40 bytes).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Vertex {
    pub position: [f32; 3],
    pub normal: [f32; 3],
    pub uv: [f32; 2],
    /// Linear base colour and opacity, 0–255.
    pub color: [u8; 4],
    /// [`material_word`]: texture layer + 1 (0: untextured) in the low 16 bits, alpha mode above.
    pub material: u32,
}

/// Material flag: keep the vertex normal on back faces too (leaf cards whose normals point out of the
/// crown, not along the card).
pub const FOLIAGE_NORMALS: u32 = 1 << 18;

/// Material flag: the texture layer is one of the model's atlas layers (billboard clouds' planes,
/// `LodChain::atlas`), and the atlas layer after it holds model-space normals, sRGB-encoded
/// `(n + 1) / 2`, so every leaf keeps its own card's normal.
pub const BAKED_NORMALS: u32 = 1 << 19;

/// How a material's alpha is used.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum AlphaMode {
    #[default]
    Opaque,
    /// Alpha-tested at 0.5 (foliage cards).
    Mask,
    /// Partly transparent (glass): drawn as screen-door transparency, so it needs no sorting.
    Dither,
}

/// Packs a texture layer and alpha mode into the vertex material word.
pub fn material_word(texture_layer: Option<u32>, alpha: AlphaMode) -> u32 {
    let layer = texture_layer.map_or(0, |l| (l + 1).min(0xffff));
    let mode = match alpha {
        AlphaMode::Opaque => 0,
        AlphaMode::Mask => 1,
        AlphaMode::Dither => 2,
    };
    layer | (mode << 16)
}

/// The alpha mode packed into a material word by [`material_word`].
pub fn alpha_mode(word: u32) -> AlphaMode {
    match (word >> 16) & 3 {
        1 => AlphaMode::Mask,
        2 => AlphaMode::Dither,
        _ => AlphaMode::Opaque,
    }
}

/// Axis-aligned box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    pub min: Vec3,
    pub max: Vec3,
}

impl Aabb {
    pub const EMPTY: Aabb = Aabb {
        min: Vec3::splat(f32::INFINITY),
        max: Vec3::splat(f32::NEG_INFINITY),
    };
    pub fn include(&mut self, p: Vec3) {
        self.min = self.min.min(p);
        self.max = self.max.max(p);
    }
    pub fn is_empty(&self) -> bool {
        self.min.x > self.max.x
    }
    pub fn size(&self) -> Vec3 {
        if self.is_empty() {
            Vec3::ZERO
        } else {
            self.max - self.min
        }
    }
    pub fn centre(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }
    pub fn union(self, other: Aabb) -> Aabb {
        Aabb {
            min: self.min.min(other.min),
            max: self.max.max(other.max),
        }
    }
}

/// An indexed triangle list with its textures (RGBA8, sRGB-encoded, as glTF stores them).
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    pub vertices: Vec<Vertex>,
    pub indices: Vec<u32>,
    pub textures: Vec<image::RgbaImage>,
    /// Named index ranges (glTF nodes), for culling parts of a building separately.
    pub parts: Vec<Part>,
}

/// A named range of a mesh's index list.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Part {
    pub name: String,
    pub first_index: u32,
    pub index_count: u32,
}

impl Mesh {
    pub fn triangle_count(&self) -> u64 {
        self.indices.len() as u64 / 3
    }

    pub fn bounds(&self) -> Aabb {
        let mut b = Aabb::EMPTY;
        for v in &self.vertices {
            b.include(Vec3::from_array(v.position));
        }
        b
    }

    /// Appends `other`, re-basing its indices and texture layers.
    pub fn append(&mut self, other: &Mesh) {
        let base = self.vertices.len() as u32;
        let layer_base = self.textures.len() as u32;
        self.vertices.extend(other.vertices.iter().map(|v| {
            let mut v = *v;
            if v.material & 0xffff != 0 {
                v.material += layer_base;
            }
            v
        }));
        let index_base = self.indices.len() as u32;
        self.indices.extend(other.indices.iter().map(|i| i + base));
        self.parts.extend(other.parts.iter().map(|p| Part {
            first_index: p.first_index + index_base,
            ..p.clone()
        }));
        self.textures.extend(other.textures.iter().cloned());
    }

    /// Drops the named parts whose name matches `hide` (their triangles and unused vertices).
    pub fn remove_parts(&mut self, hide: impl Fn(&str) -> bool) {
        if !self.parts.iter().any(|p| hide(&p.name)) {
            return;
        }
        let mut indices = Vec::with_capacity(self.indices.len());
        let mut parts = Vec::new();
        for p in &self.parts {
            if hide(&p.name) {
                continue;
            }
            let range = p.first_index as usize..(p.first_index + p.index_count) as usize;
            parts.push(Part {
                first_index: indices.len() as u32,
                ..p.clone()
            });
            indices.extend_from_slice(&self.indices[range]);
        }
        self.indices = indices;
        self.parts = parts;
        self.compact();
    }

    /// A mesh of the given parts only (by index into `parts`), with its own compact vertices.
    pub fn subset(&self, parts: &[usize]) -> Mesh {
        let mut out = Mesh {
            vertices: self.vertices.clone(),
            textures: self.textures.clone(),
            ..Mesh::default()
        };
        for &i in parts {
            let p = &self.parts[i];
            let range = p.first_index as usize..(p.first_index + p.index_count) as usize;
            out.parts.push(Part {
                first_index: out.indices.len() as u32,
                ..p.clone()
            });
            out.indices.extend_from_slice(&self.indices[range]);
        }
        out.compact();
        out
    }

    /// Keeps only the vertices the indices use, in first-use order.
    pub fn compact(&mut self) {
        let mut remap = vec![u32::MAX; self.vertices.len()];
        let mut vertices = Vec::new();
        for i in &mut self.indices {
            let slot = &mut remap[*i as usize];
            if *slot == u32::MAX {
                *slot = vertices.len() as u32;
                vertices.push(self.vertices[*i as usize]);
            }
            *i = *slot;
        }
        self.vertices = vertices;
    }
}

/// Flat normals for a model that carries none, as glTF 2.0 requires (§3.7.2.1): every triangle gets
/// its own three vertices with its face normal. A degenerate triangle gets +y.
pub fn with_flat_normals(vertices: &[Vertex], indices: &[u32]) -> (Vec<Vertex>, Vec<u32>) {
    let mut out = Vec::with_capacity(indices.len());
    for tri in indices.chunks_exact(3) {
        let corners = [tri[0], tri[1], tri[2]].map(|i| vertices[i as usize]);
        let p = corners.map(|v| Vec3::from_array(v.position));
        let n = (p[1] - p[0]).cross(p[2] - p[0]).normalize_or(Vec3::Y);
        for mut v in corners {
            v.normal = n.to_array();
            out.push(v);
        }
    }
    let indices = (0..out.len() as u32).collect();
    (out, indices)
}
