//! A tree's impostor views are captured once per model and adapter, not once per run: 576 views of
//! a 49 k-triangle tree cost about 11 s on a CPU rasteriser. They are stored in the user's cache
//! folder (`~/.cache/heritage-lod/impostors/KEY.bin`), keyed by a hash of what the capture reads
//! (level 0's vertices, indices and textures, the views' cards, the grid, the mesh shader's source
//! and this crate's version) and of the adapter, whose rasteriser decides the texels. `FORMAT` is
//! bumped when the capture's code changes in a way none of those show. A file that does not read back whole is ignored and captured again; one that
//! cannot be written costs only the next load's capture. The folder keeps at most
//! [`MAX_CACHE_BYTES`], least recently used first out ([`crate::cache_files`]).

use std::hash::Hasher;
use std::path::{Path, PathBuf};

use image::RgbaImage;

use super::gpu::Gpu;
use crate::mesh::impostor_views::{
    COLOUR_LAYERS, LAYER_TEXELS, VIEWS_PER_SIDE, VIEW_GUTTER, VIEW_TEXELS,
};
use crate::scene::model::Model;

/// Bumped whenever the capture's result for the same inputs changes.
const FORMAT: &[u8; 8] = b"HLIMP002";

/// The folder's budget: about 28 models' views (18 MB each); the least recently used go first.
const MAX_CACHE_BYTES: u64 = 512 << 20;

/// The cache file of `model`'s views on `gpu`'s adapter, if the platform has a cache folder.
pub(super) fn cache_path(gpu: &Gpu, model: &Model) -> Option<PathBuf> {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    h.write(FORMAT);
    hash_capture_source(&mut h, gpu, model);
    for n in [
        VIEWS_PER_SIDE,
        VIEW_TEXELS,
        VIEW_GUTTER,
        LAYER_TEXELS,
        COLOUR_LAYERS,
    ] {
        h.write_u32(n);
    }
    if let Some(cards) = model.impostor_cards() {
        for rect in &cards.rects {
            h.write(bytemuck::cast_slice(rect));
        }
    }
    let key = h.finish();
    dirs::cache_dir().map(|d| {
        d.join("heritage-lod")
            .join("impostors")
            .join(format!("{key:016x}.bin"))
    })
}

/// What any capture of `model`'s level 0 reads, into `h`: the adapter (whose rasteriser decides
/// the texels), the mesh shader's source, this crate's version, level 0's mesh and the textures.
pub(super) fn hash_capture_source(h: &mut impl Hasher, gpu: &Gpu, model: &Model) {
    let info = gpu.adapter.get_info();
    h.write(format!("{} {:?} {}", info.name, info.backend, info.driver_info).as_bytes());
    h.write(super::shaders::MESH.code.as_bytes());
    h.write(env!("CARGO_PKG_VERSION").as_bytes());
    if let Some(level) = model.chain.levels.first() {
        h.write(bytemuck::cast_slice(&level.mesh.indices));
        for v in &level.mesh.vertices {
            h.write(bytemuck::cast_slice(&v.position));
            h.write(bytemuck::cast_slice(&v.normal));
            h.write(bytemuck::cast_slice(&v.uv));
            h.write(&v.color);
            h.write_u32(v.material);
        }
    }
    for texture in &model.chain.textures {
        h.write_u32(texture.width());
        h.write(texture.as_raw());
    }
}

/// The stored views at `path`, if they are there and whole.
pub(super) fn read(path: &Path) -> Option<Vec<RgbaImage>> {
    let bytes = crate::cache_files::load(path)?;
    let (format, rest) = bytes.split_at_checked(FORMAT.len())?;
    if format != FORMAT {
        return None;
    }
    let side = LAYER_TEXELS as usize;
    let layer_bytes = side * side * 4;
    let layers = 2 * COLOUR_LAYERS as usize;
    if rest.len() != layers * layer_bytes {
        return None;
    }
    rest.chunks_exact(layer_bytes)
        .map(|raw| RgbaImage::from_raw(LAYER_TEXELS, LAYER_TEXELS, raw.to_vec()))
        .collect()
}

/// Stores `views` at `path`.
pub(super) fn write(path: &Path, views: &[RgbaImage]) -> std::io::Result<()> {
    let mut out = FORMAT.to_vec();
    for view in views {
        out.extend_from_slice(view.as_raw());
    }
    crate::cache_files::store(path, &out, MAX_CACHE_BYTES)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn views_read_back_as_written_and_a_short_or_foreign_file_is_ignored() {
        let dir = std::env::temp_dir().join(format!("hl-impostor-cache-{}", std::process::id()));
        let path = dir.join("k.bin");
        let views: Vec<RgbaImage> = (0..2 * COLOUR_LAYERS)
            .map(|i| {
                RgbaImage::from_pixel(LAYER_TEXELS, LAYER_TEXELS, image::Rgba([i as u8, 1, 2, 3]))
            })
            .collect();
        write(&path, &views).unwrap();
        assert_eq!(read(&path).as_deref(), Some(&views[..]));
        let mut bytes = std::fs::read(&path).unwrap();
        bytes.pop();
        std::fs::write(&path, &bytes).unwrap();
        assert!(read(&path).is_none(), "a short file");
        bytes.push(0);
        bytes[0] = b'X';
        std::fs::write(&path, &bytes).unwrap();
        assert!(read(&path).is_none(), "another format");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
