//! Writes a [`Mesh`] as glTF 2.0 binary, one primitive per material word, so a generated tree can be
//! opened in any glTF viewer (and read back by [`super::gltf_load`]).

use std::io::Write;
use std::path::Path;

use serde_json::{json, Value};

use super::{Aabb, AlphaMode, Mesh, Vertex, FOLIAGE_NORMALS};
use glam::Vec3;

/// The binary chunk with its buffer views and accessors, as they are appended.
#[derive(Default)]
struct Chunks {
    bin: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

impl Chunks {
    fn view(&mut self, bytes: &[u8], target: Option<u32>) -> usize {
        pad(&mut self.bin, 0);
        let mut view =
            json!({ "buffer": 0, "byteOffset": self.bin.len(), "byteLength": bytes.len() });
        if let Some(t) = target {
            view["target"] = json!(t);
        }
        self.bin.extend_from_slice(bytes);
        self.views.push(view);
        self.views.len() - 1
    }

    /// A vertex attribute accessor over `count` elements; `extra` adds type, component type, bounds.
    fn attribute(&mut self, bytes: &[u8], count: usize, extra: Value) -> usize {
        let view = self.view(bytes, Some(34962));
        let mut accessor = json!({ "bufferView": view, "count": count });
        merge(&mut accessor, extra);
        self.accessors.push(accessor);
        self.accessors.len() - 1
    }
}

/// Encodes `mesh` as `.glb` bytes.
pub fn glb_bytes(mesh: &Mesh) -> Vec<u8> {
    let mut chunks = Chunks::default();
    let mut images = Vec::new();
    for texture in &mesh.textures {
        let mut png = Vec::new();
        let ok = image::DynamicImage::ImageRgba8(texture.clone())
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .is_ok();
        if ok {
            let view = chunks.view(&png, None);
            images.push(json!({ "bufferView": view, "mimeType": "image/png" }));
        }
    }

    let mut words: Vec<u32> = mesh.vertices.iter().map(|v| v.material).collect();
    words.sort_unstable();
    words.dedup();
    let mut primitives = Vec::new();
    let mut materials = Vec::new();
    for word in words {
        let tris: Vec<u32> = mesh
            .indices
            .chunks_exact(3)
            .filter(|t| mesh.vertices[t[0] as usize].material == word)
            .flatten()
            .copied()
            .collect();
        if tris.is_empty() {
            continue;
        }
        let mut part = Mesh {
            vertices: mesh.vertices.clone(),
            indices: tris,
            ..Mesh::default()
        };
        part.compact();
        let bounds = part.bounds();
        let v = &part.vertices;
        let n = v.len();
        let pos = chunks.attribute(
            &floats(v, |v| v.position.to_vec()),
            n,
            json!({ "componentType": 5126, "type": "VEC3", "min": vec3(bounds, false), "max": vec3(bounds, true) }),
        );
        let nrm = chunks.attribute(
            &floats(v, |v| v.normal.to_vec()),
            n,
            json!({ "componentType": 5126, "type": "VEC3" }),
        );
        let uv = chunks.attribute(
            &floats(v, |v| v.uv.to_vec()),
            n,
            json!({ "componentType": 5126, "type": "VEC2" }),
        );
        let colours: Vec<u8> = v.iter().flat_map(|v| v.color).collect();
        let col = chunks.attribute(
            &colours,
            n,
            json!({ "componentType": 5121, "normalized": true, "type": "VEC4" }),
        );
        let view = chunks.view(bytemuck::cast_slice(&part.indices), Some(34963));
        chunks.accessors.push(json!({ "bufferView": view, "componentType": 5125, "count": part.indices.len(), "type": "SCALAR" }));
        let idx = chunks.accessors.len() - 1;

        let material = material_for(word, images.len());
        materials.push(material);
        primitives.push(json!({
            "attributes": { "POSITION": pos, "NORMAL": nrm, "TEXCOORD_0": uv, "COLOR_0": col },
            "indices": idx,
            "material": materials.len() - 1,
        }));
    }
    let Chunks {
        mut bin,
        views,
        accessors,
    } = chunks;
    let textures: Vec<Value> = (0..images.len()).map(|i| json!({ "source": i })).collect();
    let mut document = json!({
        "asset": { "version": "2.0", "generator": "heritage-lod" },
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [{ "mesh": 0, "name": "tree" }],
        "meshes": [{ "primitives": primitives }],
        "materials": materials,
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{ "byteLength": bin.len() }],
    });
    if !images.is_empty() {
        document["images"] = json!(images);
        document["textures"] = json!(textures);
    }
    let mut text = document.to_string().into_bytes();
    pad(&mut text, b' ');
    pad(&mut bin, 0);
    glb_container(&text, &bin)
}

/// The glTF material of a vertex material word: its alpha mode, sidedness and texture layer.
fn material_for(word: u32, image_count: usize) -> Value {
    let layer = word & 0xffff;
    let alpha = match (word >> 16) & 3 {
        1 => AlphaMode::Mask,
        2 => AlphaMode::Dither,
        _ => AlphaMode::Opaque,
    };
    let mut material = json!({
        "pbrMetallicRoughness": { "metallicFactor": 0.0, "roughnessFactor": 1.0 },
        "alphaMode": match alpha { AlphaMode::Opaque => "OPAQUE", AlphaMode::Mask => "MASK", AlphaMode::Dither => "BLEND" },
        "doubleSided": alpha != AlphaMode::Opaque || word & FOLIAGE_NORMALS != 0,
    });
    if layer > 0 && (layer as usize) <= image_count {
        material["pbrMetallicRoughness"]["baseColorTexture"] = json!({ "index": layer - 1 });
    }
    material
}

/// The GLB container around a JSON chunk and a binary chunk (both padded to 4 bytes by the caller).
pub fn glb_container(json: &[u8], bin: &[u8]) -> Vec<u8> {
    let total = 12 + 8 + json.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(json);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(bin);
    out
}

/// Writes `mesh` to `path` through a temporary file (no partial output on failure).
pub fn write_glb(mesh: &Mesh, path: &Path) -> std::io::Result<()> {
    let tmp = path.with_extension("glb.partial");
    std::fs::File::create(&tmp)?.write_all(&glb_bytes(mesh))?;
    std::fs::rename(&tmp, path)
}

/// Pads to a multiple of 4 bytes, as GLB chunks and buffer views require.
fn pad(bytes: &mut Vec<u8>, with: u8) {
    while !bytes.len().is_multiple_of(4) {
        bytes.push(with);
    }
}

fn floats(vertices: &[Vertex], f: impl Fn(&Vertex) -> Vec<f32>) -> Vec<u8> {
    vertices
        .iter()
        .flat_map(f)
        .flat_map(f32::to_le_bytes)
        .collect()
}

fn vec3(b: Aabb, max: bool) -> Value {
    let v: Vec3 = if max { b.max } else { b.min };
    json!([v.x, v.y, v.z])
}

fn merge(into: &mut Value, extra: Value) {
    if let (Some(a), Value::Object(b)) = (into.as_object_mut(), extra) {
        a.extend(b);
    }
}
