//! `heritage-lod tile`: a DEM (optionally up-sampled with synthetic detail, computed a band at a
//! time) into a tiled pyramid on disk (`terrain::tiles`).

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

use crate::scene::sidecar;
use crate::terrain::detail::{DetailParams, DetailSampler};
use crate::terrain::heightmap::{HeightSource, Heightmap};
use crate::terrain::tiles::windowed::WindowedDem;
use crate::terrain::tiles::write::{write_tileset, TileOptions, TileReport};

#[derive(Debug, Args)]
pub struct TileArgs {
    /// The DEM (`.tif`, `.hgt`, `.asc`, `.png`; a sidecar `.toml` beside it is read as for scenes).
    pub dem: PathBuf,
    /// The folder to write (`{z}/{x}/{y}.tif`, `nodes.bin`, `tileset.json`).
    #[arg(long)]
    pub out: PathBuf,
    /// Up-sample the DEM to this many samples along its longer side first, with synthetic detail
    /// below its own resolution (as scenes' `terrain.upsample`); computed band by band, never held.
    #[arg(long, value_parser = clap::value_parser!(u32).range(2..=1_048_577))]
    pub upsample: Option<u32>,
    /// Seed of the synthetic detail.
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    /// Cells per tile side (a power of two; a tile has one more sample a side).
    #[arg(long, default_value_t = crate::terrain::tiles::DEFAULT_TILE_CELLS, value_parser = clap::value_parser!(u32).range(1..=4096))]
    pub tile_cells: u32,
    /// Replace a finished tile set, or an unfinished one of other data, in `--out`.
    #[arg(long)]
    pub overwrite: bool,
    /// Stop after this many bands of rows (run again to resume).
    #[arg(long)]
    pub max_bands: Option<u32>,
}

pub(super) fn run_tile(args: &TileArgs) -> Result<()> {
    let load = sidecar::options_for(&args.dem)?;
    let options = TileOptions {
        tile_cells: args.tile_cells,
        overwrite: args.overwrite,
        max_bands: args.max_bands,
        ..TileOptions::default()
    };
    // A TIFF is read a chunk row at a time, never held (unless it must be reprojected or
    // up-sampled, which needs it whole).
    if args.upsample.is_none() && is_tiff(&args.dem) {
        if let Some(windowed) = WindowedDem::open(&args.dem, &load)? {
            for note in &windowed.notes {
                eprintln!("{note}");
            }
            let report = write_tileset(&windowed, &args.out, &options)?;
            print_report(&args.out, &report);
            return Ok(());
        }
    }
    let map = Heightmap::load(&HeightSource::Image(args.dem.clone()), &load)?;
    map.check_drawable()?;
    let report = match args.upsample {
        Some(side) => {
            let params = DetailParams {
                side,
                seed: args.seed,
                ..DetailParams::default()
            };
            write_tileset(&DetailSampler::new(&map, &params), &args.out, &options)?
        }
        None => write_tileset(&map, &args.out, &options)?,
    };
    print_report(&args.out, &report);
    Ok(())
}

fn is_tiff(path: &std::path::Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("tif") || e.eq_ignore_ascii_case("tiff"))
}

fn print_report(out: &std::path::Path, report: &TileReport) {
    let kept = if report.tiles_kept > 0 {
        format!(" ({} kept from the unfinished run)", report.tiles_kept)
    } else {
        String::new()
    };
    let stages = &report.stage_seconds;
    println!(
        "{}: {} of {} bands, {} tiles{kept}, {:.1} MiB written in {:.1} s (rows {:.1} s, node bounds {:.1} s, tiles {:.1} s)",
        out.display(),
        report.bands_done,
        report.bands,
        report.tiles_written,
        report.bytes_written as f64 / f64::from(1u32 << 20),
        report.seconds,
        stages.rows,
        stages.bounds,
        stages.tiles
    );
    let Some(index) = &report.index else {
        println!("  unfinished: run the same command again to resume");
        return;
    };
    let p = &index.params;
    println!(
        "  {}² grid ({}×{} samples of data) at {:.2} × {:.2} m, heights {:.1} .. {:.1} m, {} nodes of {} cells",
        p.side,
        p.data_size[0],
        p.data_size[1],
        p.spacing_m[0],
        p.spacing_m[1],
        index.height_range_m[0],
        index.height_range_m[1],
        index.nodes,
        p.patch_cells
    );
    for level in &index.levels {
        println!(
            "  level {}: stride {}, {} of {}² tiles, geometric error ≤ {:.3} m",
            level.level, level.stride, level.tiles_written, level.tiles_per_side, level.max_error_m
        );
    }
}
