//! A tree's shadow stamps are captured once per model, sun and adapter, not once per run: 128
//! turns of a 49 k-triangle tree cost about 4 s on a CPU rasteriser. They are stored in the user's
//! cache folder (`~/.cache/heritage-lod/shadow-stamps/KEY.bin`), keyed by what the capture reads
//! ([`super::impostor_cache::hash_capture_source`]), the stamps' grid and the light's axes. A file
//! that does not read back whole is ignored and captured again; the folder keeps at most
//! [`MAX_CACHE_BYTES`], least recently used first out ([`crate::cache_files`]).

use std::hash::Hasher;
use std::path::{Path, PathBuf};

use glam::DVec3;

use super::gpu::Gpu;
use crate::mesh::shadow_stamp::{StampFrame, STAMP_BUCKETS, STAMP_TEXELS};
use crate::scene::model::Model;

/// Bumped whenever the capture's result for the same inputs changes.
const FORMAT: &[u8; 8] = b"HLSTP001";

/// The folder's budget: 8 MiB a model and sun.
const MAX_CACHE_BYTES: u64 = 256 << 20;

/// The bytes of one model's stamps: every turn's texels, 4 bytes each.
pub(super) const STAMP_BYTES: usize = (STAMP_BUCKETS * STAMP_TEXELS * STAMP_TEXELS * 4) as usize;

/// What `model`'s stamps depend on apart from the sun: what the capture reads, the stamps' grid,
/// their frame (which the capture's projection and the stamp pass both take) and the shader that
/// reads them.
pub(super) fn model_key(gpu: &Gpu, model: &Model, frame: &StampFrame) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    h.write(FORMAT);
    super::impostor_cache::hash_capture_source(&mut h, gpu, model);
    h.write_u32(STAMP_BUCKETS);
    h.write_u32(STAMP_TEXELS);
    for v in [frame.centre_y, frame.half_extent] {
        h.write_u32(v.to_bits());
    }
    h.write(super::shaders::SHADOW_STAMP.code.as_bytes());
    h.finish()
}

/// The key of the stamps of the model with `model_key` under the light `axes`.
fn sun_key(model_key: u64, axes: [DVec3; 3]) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    h.write_u64(model_key);
    for axis in axes {
        for v in axis.to_array() {
            h.write_u64(v.to_bits());
        }
    }
    h.finish()
}

/// The cache file of the stamps of the model with `model_key` under the light `axes`.
pub(super) fn cache_path(model_key: u64, axes: [DVec3; 3]) -> Option<PathBuf> {
    let key = sun_key(model_key, axes);
    dirs::cache_dir().map(|d| {
        d.join("heritage-lod")
            .join("shadow-stamps")
            .join(format!("{key:016x}.bin"))
    })
}

/// The stored stamps at `path`, if they are there and whole.
pub(super) fn read(path: &Path) -> Option<Vec<u8>> {
    let bytes = crate::cache_files::load(path)?;
    let (format, rest) = bytes.split_at_checked(FORMAT.len())?;
    (format == FORMAT && rest.len() == STAMP_BYTES).then(|| rest.to_vec())
}

/// Stores `stamps` at `path`.
pub(super) fn write(path: &Path, stamps: &[u8]) -> std::io::Result<()> {
    let mut out = FORMAT.to_vec();
    out.extend_from_slice(stamps);
    crate::cache_files::store(path, &out, MAX_CACHE_BYTES)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_read_back_as_written_and_a_short_or_foreign_file_is_ignored() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("0123456789abcdef.bin");
        let stamps: Vec<u8> = (0..STAMP_BYTES).map(|i| (i % 251) as u8).collect();
        write(&path, &stamps).unwrap();
        assert_eq!(read(&path).as_deref(), Some(&stamps[..]));
        let mut bytes = std::fs::read(&path).unwrap();
        bytes.pop();
        std::fs::write(&path, &bytes).unwrap();
        assert!(read(&path).is_none(), "a short file");
        bytes.push(0);
        bytes[0] = b'X';
        std::fs::write(&path, &bytes).unwrap();
        assert!(read(&path).is_none(), "another format");
    }

    #[test]
    fn another_sun_is_another_file() {
        let axes = [DVec3::X, DVec3::Y, DVec3::Z];
        let turned = [DVec3::Z, DVec3::Y, -DVec3::X];
        assert_ne!(sun_key(1, axes), sun_key(1, turned));
        assert_ne!(sun_key(1, axes), sun_key(2, axes));
        assert_eq!(sun_key(1, axes), sun_key(1, axes));
    }
}
