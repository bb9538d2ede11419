//! `WorldArgs`: which world a command loads.

use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::Args;
use glam::DVec2;

use super::values::{bounds, spacing};
use crate::scene::{HeightmapOverrides, WorldSource};
use crate::terrain::heightmap::{RawFormat, RgbEncoding};

/// Which world to load: a scene file, or a bare heightmap.
#[derive(Debug, Args, Clone, Default)]
pub struct WorldArgs {
    /// Scene file, or a bundled scene by name (`temple`, `forest`, ...); default: `shennongjia`.
    pub scene: Option<PathBuf>,
    /// Load a heightmap directly: GeoTIFF/TIFF, SRTM .hgt, Esri .asc, grayscale PNG, an RGB-encoded
    /// PNG with --encoding, or raw with --raw-format/--raw-size. Spacing and units come from the
    /// file's georeference; a `FILE.json` sidecar or the flags below override them.
    #[arg(long, conflicts_with = "scene")]
    pub heightmap: Option<PathBuf>,
    /// Metres per raw height unit.
    #[arg(long, value_parser = super::values::vertical_scale)]
    pub vertical_scale: Option<f64>,
    /// Metres added to every height.
    #[arg(long, allow_hyphen_values = true, value_parser = super::values::vertical_offset)]
    pub vertical_offset: Option<f64>,
    /// Horizontal sample spacing in metres: `X` or `X,Z`.
    #[arg(long, value_parser = spacing)]
    pub spacing: Option<DVec2>,
    /// Raw sample format (little-endian).
    #[arg(long, value_enum, requires = "raw_size")]
    pub raw_format: Option<RawFormat>,
    /// Raw size: WIDTHxHEIGHT.
    #[arg(long, requires = "raw_format", value_parser = super::values::raw_size)]
    pub raw_size: Option<(u32, u32)>,
    /// How an RGB PNG encodes heights (Terrarium or Mapbox Terrain-RGB); never guessed.
    #[arg(long, value_enum, conflicts_with = "raw_format")]
    pub encoding: Option<RgbEncoding>,
    /// An orthophoto to drape over the --heightmap: an RGB(A) GeoTIFF in the DEM's CRS, or a
    /// PNG/JPEG with a world file (.pgw/.jgw/.wld) or --imagery-bounds.
    #[arg(long, requires = "heightmap")]
    pub imagery: Option<PathBuf>,
    /// World bounds of the imagery's outer edges: WEST_X,NORTH_Z,EAST_X,SOUTH_Z in metres.
    #[arg(long, requires = "imagery", value_parser = bounds, allow_hyphen_values = true)]
    pub imagery_bounds: Option<[f64; 4]>,
}

impl WorldArgs {
    pub fn source(&self) -> Result<WorldSource> {
        let Some(path) = &self.heightmap else {
            return Ok(WorldSource::Scene(self.scene.clone()));
        };
        let raw = match (self.raw_format, &self.raw_size) {
            (Some(format), Some(size)) => Some((format, *size)),
            (None, None) => None,
            _ => bail!("--raw-format and --raw-size must be given together"),
        };
        Ok(WorldSource::Heightmap {
            path: path.clone(),
            overrides: HeightmapOverrides {
                vertical_scale: self.vertical_scale,
                vertical_offset_m: self.vertical_offset,
                spacing_m: self.spacing,
                raw,
                encoding: self.encoding,
                imagery: self.imagery.clone().map(|p| (p, self.imagery_bounds)),
            },
        })
    }
}
