//! The indoor sky light is baked once per scene, not once per run: the bake is stored in the user's
//! cache folder (`~/.cache/heritage-lod/sky-light/KEY.bin`), keyed by a hash of everything it
//! depends on (the buildings' opaque triangles, the cells, the terrain under the cells' volumes, the
//! radius and the bake's own parameters). A file that does not read back exactly is ignored and baked
//! again; one that cannot be written costs only the next load's bake. The folder keeps at most
//! [`MAX_CACHE_BYTES`], least recently used first out ([`crate::cache_files`]).

use std::hash::Hasher;
use std::path::{Path, PathBuf};

use glam::DVec3;

use super::sky_light::{Probe, SkyLight, SkyVolume};

/// Bumped whenever the bake's result for the same inputs changes.
const FORMAT: &[u8; 8] = b"HLSKY001";

/// The folder's budget (a bake is 0.2–1.5 MB); the least recently used go first.
const MAX_CACHE_BYTES: u64 = 64 << 20;

/// The cache file for `key`, if the platform has a cache folder.
pub fn cache_path(key: u64) -> Option<PathBuf> {
    dirs::cache_dir().map(|d| {
        d.join("heritage-lod")
            .join("sky-light")
            .join(format!("{key:016x}.bin"))
    })
}

/// A hash of the bake's inputs, fed in order by the caller.
pub struct KeyHasher(std::collections::hash_map::DefaultHasher);

impl KeyHasher {
    pub fn new() -> Self {
        let mut h = std::collections::hash_map::DefaultHasher::new();
        h.write(FORMAT);
        Self(h)
    }

    pub fn f64s(&mut self, values: impl IntoIterator<Item = f64>) {
        for v in values {
            self.0.write_u64(v.to_bits());
        }
    }

    pub fn f32s(&mut self, values: impl IntoIterator<Item = f32>) {
        for v in values {
            self.0.write_u32(v.to_bits());
        }
    }

    pub fn finish(&self) -> u64 {
        self.0.finish()
    }
}

impl Default for KeyHasher {
    fn default() -> Self {
        Self::new()
    }
}

/// The stored bake at `path`, if it is there and whole.
pub fn read(path: &Path) -> Option<SkyLight> {
    let bytes = crate::cache_files::load(path)?;
    let mut r = Reader(&bytes);
    if r.take(8)? != FORMAT {
        return None;
    }
    let radius_m = r.f64()?;
    let count = r.u32()?;
    let mut volumes = Vec::new();
    let mut baked_probes = 0;
    for _ in 0..count {
        let origin_m = DVec3::new(r.f64()?, r.f64()?, r.f64()?);
        let spacing_m = r.f64()?;
        let dims = [r.u32()?, r.u32()?, r.u32()?];
        let n = dims
            .iter()
            .try_fold(1usize, |a, &d| a.checked_mul(d as usize))?;
        let raw = r.take(n.checked_mul(7)?)?;
        let probes: Vec<Probe> = raw
            .chunks_exact(7)
            .map(|c| Probe {
                faces: [c[0], c[1], c[2], c[3], c[4], c[5]],
                usable: c[6] == 1,
            })
            .collect();
        baked_probes += probes.iter().filter(|p| p.usable).count();
        volumes.push(SkyVolume {
            origin_m,
            spacing_m,
            dims,
            probes,
        });
    }
    r.0.is_empty().then_some(SkyLight {
        volumes,
        radius_m,
        bake_ms: 0.0,
        baked_probes,
        cached: Some(path.to_path_buf()),
    })
}

/// Stores `light` at `path` through a temporary file (a reader never sees half a file).
pub fn write(path: &Path, light: &SkyLight) -> std::io::Result<()> {
    let mut out = FORMAT.to_vec();
    out.extend(light.radius_m.to_le_bytes());
    out.extend((light.volumes.len() as u32).to_le_bytes());
    for v in &light.volumes {
        for x in [v.origin_m.x, v.origin_m.y, v.origin_m.z, v.spacing_m] {
            out.extend(x.to_le_bytes());
        }
        for d in v.dims {
            out.extend(d.to_le_bytes());
        }
        for p in &v.probes {
            out.extend(p.faces);
            out.push(u8::from(p.usable));
        }
    }
    crate::cache_files::store(path, &out, MAX_CACHE_BYTES)
}

struct Reader<'a>(&'a [u8]);

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        if self.0.len() < n {
            return None;
        }
        let (head, tail) = self.0.split_at(n);
        self.0 = tail;
        Some(head)
    }

    fn f64(&mut self) -> Option<f64> {
        Some(f64::from_le_bytes(self.take(8)?.try_into().ok()?))
    }

    fn u32(&mut self) -> Option<u32> {
        Some(u32::from_le_bytes(self.take(4)?.try_into().ok()?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bake_reads_back_as_written_and_a_cut_file_is_refused() {
        let light = SkyLight {
            volumes: vec![SkyVolume {
                origin_m: DVec3::new(1.5, -2.0, 1e4),
                spacing_m: 0.35,
                dims: [2, 1, 3],
                probes: (0..6)
                    .map(|i| Probe {
                        faces: [i, 2, 3, 4, 5, 250],
                        usable: i % 2 == 0,
                    })
                    .collect(),
            }],
            radius_m: 8.0,
            bake_ms: 12.0,
            baked_probes: 3,
            cached: None,
        };
        let dir = std::env::temp_dir().join(format!("hl-sky-cache-{}", std::process::id()));
        let path = dir.join("k.bin");
        write(&path, &light).unwrap();
        let back = read(&path).unwrap();
        assert_eq!(back.volumes, light.volumes);
        assert_eq!((back.radius_m, back.baked_probes), (8.0, 3));
        assert_eq!(back.cached.as_deref(), Some(path.as_path()));
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() - 1]).unwrap();
        assert!(read(&path).is_none(), "a cut file is not a bake");
        std::fs::write(&path, [&bytes[..], &[0]].concat()).unwrap();
        assert!(read(&path).is_none(), "nor is one with bytes left over");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
