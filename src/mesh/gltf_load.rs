//! glTF 2.0 binary (`.glb`) import through the `gltf` crate: every mesh node of the default scene, with
//! its world transform, flattened into one [`Mesh`]. Base colour factor and texture, alpha mode and
//! per-node names are kept; normals are computed (flat, as the spec requires) when absent.
//! Bad files give a [`MeshError`] naming the file; nothing here panics on input.

use std::path::{Path, PathBuf};

use glam::{Mat3, Mat4, Vec3, Vec4};

use super::{material_word, with_flat_normals, AlphaMode, Mesh, Part, Vertex};

/// A model file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: not a valid glTF file: {message}")]
    Gltf { path: PathBuf, message: String },
    #[error("{path}: {message}")]
    Invalid { path: PathBuf, message: String },
}

/// The most images a model may have in its texture array: 256 layers is WebGPU's least
/// `max_texture_array_layers`, and one is left spare (the impostor lived there until 2026-12-24).
pub const MAX_MODEL_IMAGES: usize = 255;

/// Loads a `.glb` (or `.gltf` with its buffers) file.
pub fn load_gltf(path: &Path) -> Result<Mesh, MeshError> {
    // The gltf crate unwraps what it assumes validation guaranteed; the known holes are checked
    // first (`check_before_validation`), and any other panic becomes this file's error.
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| load_unguarded(path))).unwrap_or_else(
        |panic| {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_default();
            Err(MeshError::Gltf {
                path: path.to_path_buf(),
                message: format!("the glTF importer failed on it ({what})"),
            })
        },
    )
}

fn load_unguarded(path: &Path) -> Result<Mesh, MeshError> {
    let bytes = std::fs::read(path).map_err(|source| MeshError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let gltf_error = |e: gltf::Error| MeshError::Gltf {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    // Parsed without validation first: gltf-json 1.4's validation indexes a primitive's POSITION
    // accessor before checking it exists, and panics on a dangling one (found by fuzzing, as was
    // the image check).
    let unchecked = gltf::Gltf::from_slice_without_validation(&bytes).map_err(gltf_error)?;
    check_before_validation(unchecked.document.as_json()).map_err(|message| MeshError::Gltf {
        path: path.to_path_buf(),
        message,
    })?;
    let gltf = gltf::Gltf {
        document: gltf::Document::from_json(unchecked.document.into_json()).map_err(gltf_error)?,
        blob: unchecked.blob,
    };
    let base = path.parent();
    let buffers =
        gltf::import_buffers(&gltf.document, base, gltf.blob.clone()).map_err(gltf_error)?;
    // Counted before any image is decoded: each is a layer of the model's one texture array.
    let image_count = gltf.document.images().count();
    if image_count > MAX_MODEL_IMAGES {
        return Err(MeshError::Invalid {
            path: path.to_path_buf(),
            message: format!(
                "has {image_count} images; at most {MAX_MODEL_IMAGES} are drawn (a model's textures are one texture array of at most 256 layers, the least every adapter takes)"
            ),
        });
    }
    let images = gltf::import_images(&gltf.document, base, &buffers).map_err(gltf_error)?;
    let mut loader = Loader {
        path,
        buffers: &buffers,
        mesh: Mesh::default(),
    };
    for (i, data) in images.iter().enumerate() {
        let texture = to_rgba(data).ok_or_else(|| {
            loader.invalid(format!(
                "image {i} has an unsupported pixel format {:?}",
                data.format
            ))
        })?;
        loader.mesh.textures.push(texture);
    }
    let scene = gltf
        .document
        .default_scene()
        .or_else(|| gltf.document.scenes().next())
        .ok_or_else(|| loader.invalid("has no scene"))?;
    for node in scene.nodes() {
        loader.node(&node, Mat4::IDENTITY, 0)?;
    }
    if loader.mesh.indices.is_empty() {
        return Err(loader.invalid("contains no triangles"));
    }
    Ok(loader.mesh)
}

/// What gltf 1.4 assumes without checking (found by fuzzing): every accessor a mesh primitive names
/// (attributes, indices, morph targets) exists, and every image has a URI or a buffer view with a
/// MIME type.
fn check_before_validation(root: &gltf::json::Root) -> Result<(), String> {
    // gltf unwraps the percent-decoding of a relative URI as UTF-8.
    let uris = root.buffers.iter().filter_map(|b| b.uri.as_deref());
    for uri in uris.chain(root.images.iter().filter_map(|i| i.uri.as_deref())) {
        if !uri.contains(':') && !percent_decodes_to_utf8(uri) {
            return Err(format!("URI {uri:?} does not decode to UTF-8"));
        }
    }
    for (i, image) in root.images.iter().enumerate() {
        match (&image.buffer_view, &image.mime_type, &image.uri) {
            (Some(view), Some(_), _) if view.value() < root.buffer_views.len() => {}
            (Some(_), Some(_), _) => return Err(format!("image {i} names a missing buffer view")),
            (Some(_), None, _) => {
                return Err(format!("image {i} is in a buffer view but has no mimeType"))
            }
            (None, _, Some(_)) => {}
            (None, _, None) => return Err(format!("image {i} has neither a uri nor a bufferView")),
        }
    }
    let count = root.accessors.len();
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, primitive) in mesh.primitives.iter().enumerate() {
            let targets = primitive.targets.iter().flatten().flat_map(|t| {
                [&t.positions, &t.normals, &t.tangents]
                    .into_iter()
                    .flatten()
                    .copied()
            });
            let named = primitive
                .attributes
                .values()
                .copied()
                .chain(primitive.indices)
                .chain(targets);
            for index in named {
                if index.value() >= count {
                    return Err(format!(
                        "mesh {m} primitive {p} names accessor {} of {count}",
                        index.value()
                    ));
                }
            }
        }
    }
    Ok(())
}

/// Whether `%XX` escapes in `uri` decode to valid UTF-8 (malformed escapes stay as they are).
fn percent_decodes_to_utf8(uri: &str) -> bool {
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        let hex = |b: u8| (b as char).to_digit(16);
        match (
            bytes[i],
            bytes.get(i + 1).copied().and_then(hex),
            bytes.get(i + 2).copied().and_then(hex),
        ) {
            (b'%', Some(hi), Some(lo)) => {
                out.push((hi * 16 + lo) as u8);
                i += 3;
            }
            (b, _, _) => {
                out.push(b);
                i += 1;
            }
        }
    }
    std::str::from_utf8(&out).is_ok()
}

struct Loader<'a> {
    path: &'a Path,
    buffers: &'a [gltf::buffer::Data],
    mesh: Mesh,
}

impl Loader<'_> {
    fn invalid(&self, message: impl Into<String>) -> MeshError {
        MeshError::Invalid {
            path: self.path.to_path_buf(),
            message: message.into(),
        }
    }

    fn node(&mut self, node: &gltf::Node<'_>, parent: Mat4, depth: u32) -> Result<(), MeshError> {
        if depth > 64 {
            return Err(self.invalid("node hierarchy deeper than 64 (a cycle?)"));
        }
        let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        if let Some(mesh) = node.mesh() {
            let first_index = self.mesh.indices.len() as u32;
            for primitive in mesh.primitives() {
                self.primitive(&primitive, world, node.name().unwrap_or(""))?;
            }
            self.mesh.parts.push(Part {
                name: node.name().unwrap_or("").to_string(),
                first_index,
                index_count: self.mesh.indices.len() as u32 - first_index,
            });
        }
        for child in node.children() {
            self.node(&child, world, depth + 1)?;
        }
        Ok(())
    }

    /// The component types and shapes the spec allows for the attributes read here; gltf 1.4's
    /// readers hit `unreachable!` on any other (found by fuzzing).
    fn check_attribute_types(
        &self,
        primitive: &gltf::Primitive<'_>,
        node_name: &str,
    ) -> Result<(), MeshError> {
        use gltf::accessor::{DataType as T, Dimensions as D};
        use gltf::Semantic as S;
        let allowed = |semantic: &S, t: T, d: D| match semantic {
            S::Positions | S::Normals => (t, d) == (T::F32, D::Vec3),
            S::TexCoords(_) => matches!(t, T::U8 | T::U16 | T::F32) && d == D::Vec2,
            S::Colors(_) => matches!(t, T::U8 | T::U16 | T::F32) && matches!(d, D::Vec3 | D::Vec4),
            _ => true, // not read
        };
        for (semantic, accessor) in primitive.attributes() {
            if !allowed(&semantic, accessor.data_type(), accessor.dimensions()) {
                return Err(self.invalid(format!(
                    "node {node_name:?}: attribute {semantic:?} is {:?} {:?}, which glTF does not allow",
                    accessor.data_type(),
                    accessor.dimensions()
                )));
            }
        }
        if let Some(indices) = primitive.indices() {
            if !matches!(indices.data_type(), T::U8 | T::U16 | T::U32)
                || indices.dimensions() != D::Scalar
            {
                return Err(self.invalid(format!(
                    "node {node_name:?}: indices are {:?} {:?}, not unsigned integer scalars",
                    indices.data_type(),
                    indices.dimensions()
                )));
            }
        }
        Ok(())
    }

    fn primitive(
        &mut self,
        primitive: &gltf::Primitive<'_>,
        world: Mat4,
        node_name: &str,
    ) -> Result<(), MeshError> {
        if primitive.mode() != gltf::mesh::Mode::Triangles {
            return Ok(()); // Lines and points are not surfaces; nothing to draw or occlude.
        }
        self.check_attribute_types(primitive, node_name)?;
        let reader = primitive.reader(|b| self.buffers.get(b.index()).map(|d| &d.0[..]));
        let positions: Vec<[f32; 3]> = reader
            .read_positions()
            .ok_or_else(|| {
                self.invalid(format!("node {node_name:?}: a primitive has no POSITION"))
            })?
            .collect();
        if positions.iter().flatten().any(|v| !v.is_finite()) {
            return Err(self.invalid(format!(
                "node {node_name:?}: non-finite (NaN or infinite) vertex position"
            )));
        }
        let indices: Vec<u32> = match reader.read_indices() {
            Some(i) => i.into_u32().collect(),
            None => (0..positions.len() as u32).collect(),
        };
        if let Some(bad) = indices.iter().find(|&&i| i as usize >= positions.len()) {
            return Err(self.invalid(format!(
                "node {node_name:?}: index {bad} out of range (the primitive has {} vertices)",
                positions.len()
            )));
        }
        if !indices.len().is_multiple_of(3) {
            return Err(self.invalid(format!(
                "node {node_name:?}: {} indices is not a whole number of triangles",
                indices.len()
            )));
        }
        let normals: Option<Vec<[f32; 3]>> = reader.read_normals().map(|n| n.collect());
        let uvs: Option<Vec<[f32; 2]>> = reader.read_tex_coords(0).map(|t| t.into_f32().collect());
        let colors: Option<Vec<[f32; 4]>> =
            reader.read_colors(0).map(|c| c.into_rgba_f32().collect());
        for (what, len) in [
            ("NORMAL", normals.as_ref().map(Vec::len)),
            ("TEXCOORD_0", uvs.as_ref().map(Vec::len)),
            ("COLOR_0", colors.as_ref().map(Vec::len)),
        ] {
            if len.is_some_and(|l| l != positions.len()) {
                return Err(self.invalid(format!(
                    "node {node_name:?}: {what} count differs from POSITION count"
                )));
            }
        }

        let (factor, word) = self.material_of(primitive);
        let normal_matrix = Mat3::from_mat4(world).inverse().transpose();
        let mirrored = Mat3::from_mat4(world).determinant() < 0.0;

        let mut vertices: Vec<Vertex> = positions
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let colour = factor
                    * colors
                        .as_ref()
                        .map_or(Vec4::ONE, |c| Vec4::from_array(c[i]));
                Vertex {
                    position: world.transform_point3(Vec3::from_array(*p)).to_array(),
                    normal: normals.as_ref().map_or([0.0, 1.0, 0.0], |n| {
                        (normal_matrix * Vec3::from_array(n[i]))
                            .normalize_or(Vec3::Y)
                            .to_array()
                    }),
                    uv: uvs.as_ref().map_or([0.0; 2], |t| t[i]),
                    color: (colour.clamp(Vec4::ZERO, Vec4::ONE) * 255.0)
                        .round()
                        .to_array()
                        .map(|c| c as u8),
                    material: word,
                }
            })
            .collect();
        let mut indices = indices;
        if mirrored {
            for tri in indices.chunks_exact_mut(3) {
                tri.swap(1, 2);
            }
        }
        if normals.is_none() {
            (vertices, indices) = with_flat_normals(&vertices, &indices);
        }
        let base = self.mesh.vertices.len() as u32;
        self.mesh.vertices.extend(vertices);
        self.mesh.indices.extend(indices.iter().map(|i| i + base));
        Ok(())
    }

    /// A primitive's base colour factor and vertex material word (texture layer, alpha mode).
    fn material_of(&self, primitive: &gltf::Primitive<'_>) -> (Vec4, u32) {
        let material = primitive.material();
        let pbr = material.pbr_metallic_roughness();
        let factor = Vec4::from_array(pbr.base_color_factor());
        let texture = pbr
            .base_color_texture()
            .map(|t| t.texture().source().index() as u32)
            .filter(|&i| (i as usize) < self.mesh.textures.len());
        let alpha = match material.alpha_mode() {
            gltf::material::AlphaMode::Opaque => AlphaMode::Opaque,
            gltf::material::AlphaMode::Mask => AlphaMode::Mask,
            gltf::material::AlphaMode::Blend => AlphaMode::Dither,
        };
        (factor, material_word(texture, alpha))
    }
}

fn to_rgba(data: &gltf::image::Data) -> Option<image::RgbaImage> {
    use gltf::image::Format;
    let (w, h) = (data.width, data.height);
    let px = &data.pixels;
    let rgba: Vec<u8> = match data.format {
        Format::R8G8B8A8 => px.clone(),
        Format::R8G8B8 => px
            .chunks_exact(3)
            .flat_map(|c| [c[0], c[1], c[2], 255])
            .collect(),
        Format::R8G8 => px
            .chunks_exact(2)
            .flat_map(|c| [c[0], c[0], c[0], c[1]])
            .collect(),
        Format::R8 => px.iter().flat_map(|&c| [c, c, c, 255]).collect(),
        // 16-bit and float images: keep the high byte of each channel.
        Format::R16G16B16A16 => px.chunks_exact(2).map(|c| c[1]).collect(),
        Format::R16G16B16 => px
            .chunks_exact(6)
            .flat_map(|c| [c[1], c[3], c[5], 255])
            .collect(),
        _ => return None,
    };
    image::RgbaImage::from_raw(w, h, rgba)
}

#[cfg(test)]
mod tests {
    use super::percent_decodes_to_utf8;

    #[test]
    fn percent_escapes_are_checked_for_utf8() {
        assert!(percent_decodes_to_utf8("tree%20bark.png"));
        assert!(percent_decodes_to_utf8("caf%C3%A9.png"));
        assert!(percent_decodes_to_utf8("50%.png") && percent_decodes_to_utf8("%zz"));
        assert!(!percent_decodes_to_utf8("bad%AA.png"));
    }
}
