//! Writing a tile set a band of rows at a time: memory holds one band (its rows and the rows the
//! coarser levels keep of it), never the whole grid. A run that stops leaves `tileset.partial.json`
//! and whole tiles only; running it again with the same source resumes, keeping the tiles written.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use glam::DVec2;
use rayon::prelude::*;

use super::index::{self, LevelSummary, TileSetIndex, TileSetParams};
use super::measure::{band_rows, measure_band};
use super::source::{Band, HeightRows};
use super::{tile_tiff, TileId, TileLayout};
use crate::terrain::pyramid::{NodeId, Pyramid};

/// How to cut the set.
#[derive(Clone, Copy, Debug)]
pub struct TileOptions {
    /// Cells per tile side (rounded up to a power of two, capped at the grid).
    pub tile_cells: u32,
    /// Cells per pyramid node side (the selection's patch).
    pub patch_cells: u32,
    /// Replace a finished or different set in the folder.
    pub overwrite: bool,
    /// Stop after this many bands, leaving a set to resume (splits a long run; tests use it).
    pub max_bands: Option<u32>,
}

impl Default for TileOptions {
    fn default() -> Self {
        Self {
            tile_cells: super::DEFAULT_TILE_CELLS,
            patch_cells: crate::terrain::pyramid::DEFAULT_PATCH_CELLS,
            overwrite: false,
            max_bands: None,
        }
    }
}

/// What a run did.
#[derive(Clone, Debug)]
pub struct TileReport {
    /// The index written, `None` when the run stopped before the end.
    pub index: Option<TileSetIndex>,
    pub bands_done: u32,
    pub bands: u32,
    pub tiles_written: u64,
    /// Tiles an earlier, unfinished run had written and this one kept.
    pub tiles_kept: u64,
    pub bytes_written: u64,
    pub seconds: f64,
    /// Seconds spent making rows (reading or up-sampling), measuring node bounds, and cutting,
    /// encoding and writing tiles.
    pub stage_seconds: StageSeconds,
}

/// Where a run's time went.
#[derive(Clone, Copy, Debug, Default)]
pub struct StageSeconds {
    pub rows: f64,
    pub bounds: f64,
    pub tiles: f64,
}

/// Writes (or resumes) the tile set of `source` into `dir`.
pub fn write_tileset(
    source: &impl HeightRows,
    dir: &Path,
    options: &TileOptions,
) -> Result<TileReport> {
    let start = Instant::now();
    let params = params_of(source, options);
    let layout = params.layout();
    if layout.tile_cells < params.patch_cells {
        anyhow::bail!(
            "tiles of {} cells are smaller than the {}-cell pyramid patch; ask for at least {} (--tile-cells)",
            layout.tile_cells,
            params.patch_cells,
            params.patch_cells
        );
    }
    let resume = prepare_dir(dir, &params, options.overwrite)?;
    let mut pyramid = Pyramid::empty(params.side, params.patch_cells);
    let band = band_rows(&pyramid);
    let bands = (params.side - 1) / band;
    let mut levels: Vec<LevelRows> = (0..layout.levels())
        .map(|l| LevelRows::new(&layout, l))
        .collect();
    let mut writer = TileWriter {
        dir,
        params: &params,
        layout,
        resume,
        written: vec![0; layout.levels() as usize],
        kept: 0,
        bytes: 0,
    };
    let samples = u64::from(params.side).pow(2);
    let progress = if samples >= crate::progress::BAR_FROM_SAMPLES {
        crate::progress::bar(u64::from(bands), "bands")
    } else {
        indicatif::ProgressBar::hidden()
    };
    progress.set_message(format!(
        "tiling {}² samples into {}",
        params.side,
        dir.display()
    ));
    let mut bands_done = 0;
    let mut data_nulls = 0u64;
    let mut stages = StageSeconds::default();
    for k in 0..bands {
        if options.max_bands.is_some_and(|m| bands_done >= m) {
            break;
        }
        let t = Instant::now();
        let rows = Band::read(source, k * band, band);
        source.check()?;
        stages.rows += t.elapsed().as_secs_f64();
        let t = Instant::now();
        if rows.first_row < params.data_size[1] {
            measure_band(&mut pyramid, &rows);
        }
        stages.bounds += t.elapsed().as_secs_f64();
        let t = Instant::now();
        let last = if k + 1 == bands { band } else { band - 1 };
        data_nulls += data_nulls_in(
            &rows,
            rows.first_row..=rows.first_row + last,
            params.data_size,
        );
        for z in rows.first_row..=rows.first_row + last {
            for level in &mut levels {
                if let Some((y, samples)) = level.push(z, rows.row(z)) {
                    writer.write_tile_row(&pyramid, (level.level, y), &samples)?;
                }
            }
        }
        if k + 1 == bands {
            for level in &mut levels {
                if let Some((y, samples)) = level.finish() {
                    writer.write_tile_row(&pyramid, (level.level, y), &samples)?;
                }
            }
        }
        stages.tiles += t.elapsed().as_secs_f64();
        bands_done += 1;
        progress.inc(1);
    }
    progress.finish_and_clear();
    let index = (bands_done == bands)
        .then(|| writer.finish(pyramid, data_nulls))
        .transpose()?;
    Ok(TileReport {
        index,
        bands_done,
        bands,
        tiles_written: writer.written.iter().sum(),
        tiles_kept: writer.kept,
        bytes_written: writer.bytes,
        seconds: start.elapsed().as_secs_f64(),
        stage_seconds: stages,
    })
}

fn params_of(source: &impl HeightRows, options: &TileOptions) -> TileSetParams {
    let side = source.side();
    let (w, h) = source.data_size();
    let patch = Pyramid::empty(side, options.patch_cells).patch_cells();
    let spacing = source.spacing_m();
    let origin = source.origin_m();
    TileSetParams {
        format: index::FORMAT.into(),
        version: index::VERSION,
        source: source.describe(),
        data_size: [w, h],
        side,
        tile_cells: TileLayout::new(side, options.tile_cells).tile_cells,
        patch_cells: patch,
        spacing_m: [spacing.x, spacing.y],
        origin_m: [origin.x, origin.y, origin.z],
    }
}

/// Checks the folder may take this set; `true` when an unfinished run of the same set is resumed.
fn prepare_dir(dir: &Path, params: &TileSetParams, overwrite: bool) -> Result<bool> {
    let index_path = dir.join(index::INDEX_FILE);
    let partial_path = dir.join(index::PARTIAL_FILE);
    let mut resume = false;
    if index_path.exists() {
        if !overwrite {
            anyhow::bail!(
                "{}: already holds a finished tile set; pass --overwrite to replace it",
                dir.display()
            );
        }
        clear_set(dir)?;
    } else if partial_path.exists() {
        let earlier: TileSetParams = index::read_json(&partial_path)?;
        if earlier == *params && !overwrite {
            resume = true;
        } else if !overwrite {
            anyhow::bail!(
                "{}: holds an unfinished tile set of other data ({}; {}² samples, {}-cell tiles); pass --overwrite to replace it",
                dir.display(),
                earlier.source,
                earlier.side,
                earlier.tile_cells
            );
        } else {
            clear_set(dir)?;
        }
    } else if dir.read_dir().is_ok_and(|mut d| d.next().is_some()) {
        anyhow::bail!(
            "{}: is not empty and holds no tile set; choose a new or empty folder",
            dir.display()
        );
    }
    std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    index::write_json(&partial_path, params)?;
    Ok(resume)
}

/// Removes what a tile set consists of (its index files and level folders), nothing else.
fn clear_set(dir: &Path) -> Result<()> {
    for name in [index::INDEX_FILE, index::NODES_FILE, index::PARTIAL_FILE] {
        let path = dir.join(name);
        if path.exists() {
            std::fs::remove_file(&path)
                .with_context(|| format!("{}: cannot remove", path.display()))?;
        }
    }
    for entry in dir.read_dir()?.flatten() {
        let name = entry.file_name();
        let is_level = name.to_str().is_some_and(|n| n.parse::<u32>().is_ok());
        if is_level && entry.path().is_dir() {
            std::fs::remove_dir_all(entry.path())
                .with_context(|| format!("{}: cannot remove", entry.path().display()))?;
        }
    }
    Ok(())
}

/// The rows one level keeps until a row of its tiles is complete, with the apron: a tile row is
/// the `tile_cells + 1` rows it covers and one more on either side (NaN beyond the grid).
struct LevelRows {
    level: u32,
    stride: u32,
    tile_cells: u32,
    /// Samples per kept row.
    width: usize,
    rows: Vec<f32>,
    tile_row: u32,
}

impl LevelRows {
    fn new(layout: &TileLayout, level: u32) -> Self {
        let stride = layout.stride(level);
        let width = ((layout.side - 1) / stride + 1) as usize;
        let mut rows = Vec::with_capacity(width * (layout.tile_cells as usize + 3));
        // The first tile row's apron above: off the grid.
        rows.resize(width, f32::NAN);
        Self {
            level,
            stride,
            tile_cells: layout.tile_cells,
            width,
            rows,
            tile_row: 0,
        }
    }

    /// Takes grid row `z` (rows arrive in order); returns a completed row of tiles (its index and
    /// its `tile_cells + 3` kept rows), keeping the last three rows (the next one's apron above,
    /// the shared row, and its second row).
    fn push(&mut self, z: u32, row: &[f32]) -> Option<(u32, Vec<f32>)> {
        if !z.is_multiple_of(self.stride) {
            return None;
        }
        self.push_kept(
            row.iter()
                .step_by(self.stride as usize)
                .take(self.width)
                .copied(),
        )
    }

    /// Completes the last tile row with its apron below (off the grid).
    fn finish(&mut self) -> Option<(u32, Vec<f32>)> {
        self.push_kept(std::iter::repeat_n(f32::NAN, self.width))
    }

    fn push_kept(&mut self, row: impl Iterator<Item = f32>) -> Option<(u32, Vec<f32>)> {
        self.rows.extend(row);
        if self.rows.len() < self.width * (self.tile_cells as usize + 3) {
            return None;
        }
        let keep = self.rows[self.rows.len() - 3 * self.width..].to_vec();
        let done = std::mem::replace(&mut self.rows, keep);
        self.tile_row += 1;
        Some((self.tile_row - 1, done))
    }
}

struct TileWriter<'a> {
    dir: &'a Path,
    params: &'a TileSetParams,
    layout: TileLayout,
    resume: bool,
    /// Tiles with data per level (written now or kept from an earlier run).
    written: Vec<u64>,
    kept: u64,
    bytes: u64,
}

impl TileWriter<'_> {
    /// Cuts a completed row of a level into tiles and writes those holding data (in parallel). A
    /// tile holds data when a leaf under its node does (every band below the row's last sample has
    /// been measured by then), so the index's node bounds say which tiles have files.
    fn write_tile_row(
        &mut self,
        pyramid: &Pyramid,
        (level, y): (u32, u32),
        rows: &[f32],
    ) -> Result<()> {
        let n = self.layout.tile_cells as usize + 1;
        // With the apron: n + 2 rows and columns a tile.
        let (stored, width) = (n + 2, rows.len() / (n + 2));
        let stride = self.layout.stride(level);
        let spacing = DVec2::from(self.params.spacing_m);
        let origin = DVec2::new(self.params.origin_m[0], self.params.origin_m[2]);
        let results: Vec<Result<Option<(bool, u64)>>> = (0..self.layout.tiles_per_side(level))
            .into_par_iter()
            .map(|x| {
                let id = TileId { level, x, y };
                if !leaves_hold_data(pyramid, id) {
                    return Ok(None);
                }
                // Columns x0 - 1 ..= x0 + n - 1 + 1 of the level, NaN off the grid.
                let x0 = x as usize * (n - 1);
                let samples: Vec<f32> = (0..stored)
                    .flat_map(|r| {
                        (0..stored).map(move |c| {
                            let column = (x0 + c).checked_sub(1).filter(|&col| col < width);
                            column.map_or(f32::NAN, |col| rows[r * width + col])
                        })
                    })
                    .collect();
                let path = index::tile_path(self.dir, id);
                if self.resume && path.exists() {
                    return Ok(Some((true, 0)));
                }
                let (sx, sz) = self.layout.origin_sample(id);
                let step = spacing * f64::from(stride);
                // The file's first sample is the apron's, one step before the tile's.
                let at = origin + DVec2::new(f64::from(sx), f64::from(sz)) * spacing - step;
                let bytes = tile_tiff::encode(&samples, stored as u32, at, step)?;
                index::write_atomically(&path, &bytes)?;
                Ok(Some((false, bytes.len() as u64)))
            })
            .collect();
        for result in results {
            if let Some((kept, bytes)) = result? {
                self.written[level as usize] += 1;
                self.kept += u64::from(kept);
                self.bytes += bytes;
            }
        }
        Ok(())
    }

    /// Writes the node bounds and the index (last), and drops the partial marker.
    fn finish(&self, mut pyramid: Pyramid, data_nulls: u64) -> Result<TileSetIndex> {
        pyramid.finish_from_leaves();
        index::write_nodes(&self.dir.join(index::NODES_FILE), &pyramid)?;
        let finer = (self.layout.tile_cells / pyramid.patch_cells()).trailing_zeros();
        let levels = (0..self.layout.levels())
            .map(|level| {
                let depth = (level + finer).min(pyramid.leaf_depth());
                let n = 1u32 << depth;
                let max_error_m = (0..n * n)
                    .map(|i| {
                        let id = NodeId {
                            depth,
                            x: i % n,
                            z: i / n,
                        };
                        pyramid.bounds(id).error_m
                    })
                    .fold(0.0f32, f32::max);
                LevelSummary {
                    level,
                    stride: self.layout.stride(level),
                    tiles_per_side: self.layout.tiles_per_side(level),
                    tiles_written: self.written[level as usize] as u32,
                    max_error_m,
                }
            })
            .collect();
        let root = pyramid.nodes()[0];
        let index = TileSetIndex {
            params: self.params.clone(),
            height_range_m: [root.min_m, root.max_m],
            levels,
            nodes: pyramid.node_count(),
            data_nulls: Some(data_nulls),
        };
        index::write_json(&self.dir.join(index::INDEX_FILE), &index)?;
        std::fs::remove_file(self.dir.join(index::PARTIAL_FILE))?;
        Ok(index)
    }
}

/// Null samples of `rows` inside the data rectangle (`data_size` columns × rows).
fn data_nulls_in(band: &Band, rows: std::ops::RangeInclusive<u32>, data_size: [u32; 2]) -> u64 {
    rows.filter(|z| *z < data_size[1])
        .map(|z| {
            let row = &band.row(z)[..data_size[0] as usize];
            row.iter().filter(|h| !h.is_finite()).count() as u64
        })
        .sum()
}

/// Whether any leaf under the tile's node covers a non-null sample.
fn leaves_hold_data(pyramid: &Pyramid, id: TileId) -> bool {
    let depth = pyramid.leaf_depth();
    let span = 1u32 << (depth - id.level);
    (id.y * span..(id.y + 1) * span).any(|z| {
        (id.x * span..(id.x + 1) * span).any(|x| !pyramid.bounds(NodeId { depth, x, z }).is_empty())
    })
}
