//! One level of a tile set as an ordinary heightmap: the finest level that fits the sample budget,
//! so `render --heightmap DIR` draws a map larger than memory at a level it can hold (the finest
//! level of a map that fits is the original, sample for sample). The level's own distance from the
//! full-resolution surface is stated in the load report; it is not in the pyramid's errors.

use std::path::{Path, PathBuf};

use glam::{DVec2, DVec3};

use super::read::TileSet;
use super::TileId;
use crate::terrain::heightmap::{padded_side, Heightmap, HeightmapError, HeightmapSpec};

/// One tile read: its samples, `None` without data.
type TileRead = anyhow::Result<Option<Vec<f32>>>;

/// Threads reading a level's tiles.
const READERS: usize = 8;

/// Tiles read before they are copied (bounds the memory of tiles in flight: 64 × 264 KiB).
const READ_AT_ONCE: usize = 64;

impl TileSet {
    /// The finest level whose padded grid holds at most `max_samples` samples.
    pub fn finest_level_within(&self, max_samples: u64) -> u32 {
        (0..self.layout.levels())
            .rev()
            .find(|&l| {
                let (w, h) = self.level_data_size(l);
                padded_side(w, h).pow(2) <= max_samples
            })
            .unwrap_or(0)
    }

    /// Columns and rows of data at a level.
    pub fn level_data_size(&self, level: u32) -> (u32, u32) {
        let stride = self.layout.stride(level);
        let [w, h] = self.index.params.data_size;
        ((w - 1) / stride + 1, (h - 1) / stride + 1)
    }

    /// `ids`' tiles, read by up to [`READERS`] threads at once (over HTTP a read is mostly waiting).
    fn read_tiles(&self, ids: &[TileId]) -> Vec<TileRead> {
        let next = std::sync::atomic::AtomicUsize::new(0);
        let results: Vec<std::sync::Mutex<Option<TileRead>>> =
            ids.iter().map(|_| std::sync::Mutex::new(None)).collect();
        std::thread::scope(|scope| {
            for _ in 0..READERS.min(ids.len()) {
                scope.spawn(|| loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some(id) = ids.get(i) else { break };
                    let read = self.read_tile(*id);
                    *results[i].lock().unwrap_or_else(|e| e.into_inner()) = Some(read);
                });
            }
        });
        results
            .into_iter()
            .map(|r| {
                r.into_inner()
                    .unwrap_or_else(|e| e.into_inner())
                    .unwrap_or_else(|| Err(anyhow::anyhow!("tile not read")))
            })
            .collect()
    }

    /// A level's samples as a heightmap placed where the set says (spacing × stride).
    pub fn assemble_level(&self, level: u32) -> Result<Heightmap, HeightmapError> {
        let path = PathBuf::from(&self.location);
        let (w, h) = self.level_data_size(level);
        let n = self.layout.tile_cells as usize;
        let mut samples = vec![f32::NAN; w as usize * h as usize];
        let ids: Vec<TileId> = self.layout.tiles(level).collect();
        for chunk in ids.chunks(READ_AT_ONCE) {
            for (id, tile) in chunk.iter().zip(self.read_tiles(chunk)) {
                let tile = tile.map_err(|e| bad(&path, format!("{e:#}")))?;
                if let Some(tile) = tile {
                    copy_tile(
                        &mut samples,
                        (w, h),
                        &tile,
                        self.origin_in_level(*id),
                        n + 1,
                    );
                }
            }
        }
        let p = &self.index.params;
        let stride = f64::from(self.layout.stride(level));
        let spec = HeightmapSpec {
            spacing_m: DVec2::from(p.spacing_m) * stride,
            origin_m: DVec3::from(p.origin_m),
            ..HeightmapSpec::default()
        };
        let mut map = Heightmap::from_samples(Path::new(&self.location), w, h, &samples, &spec)?;
        let error = self
            .index
            .levels
            .get(level as usize)
            .map_or(0.0, |l| l.max_error_m);
        map.add_note(format!(
            "tile set level {level} of 0–{} (stride {stride}): up to {error:.3} m from the full-resolution surface",
            self.layout.levels() - 1
        ));
        Ok(map)
    }

    /// A tile's first sample in its level's grid.
    fn origin_in_level(&self, id: TileId) -> (usize, usize) {
        let n = self.layout.tile_cells as usize;
        (id.x as usize * n, id.y as usize * n)
    }
}

/// Copies the part of a tile inside the level's data.
fn copy_tile(
    dst: &mut [f32],
    (w, h): (u32, u32),
    tile: &[f32],
    (x0, z0): (usize, usize),
    side: usize,
) {
    let (w, h) = (w as usize, h as usize);
    for r in 0..side.min(h.saturating_sub(z0)) {
        let cols = side.min(w.saturating_sub(x0));
        let from = r * side;
        let to = (z0 + r) * w + x0;
        dst[to..to + cols].copy_from_slice(&tile[from..from + cols]);
    }
}

fn bad(path: &Path, detail: String) -> HeightmapError {
    HeightmapError::BadSpec {
        path: path.to_path_buf(),
        detail,
    }
}
