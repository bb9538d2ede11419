//! The scene file format (TOML, serde): the sections as written, and the checks serde cannot make.
//! Loading them into a [`super::Scene`] is `super::load_scene`'s job.

use std::path::PathBuf;

use serde::Deserialize;

use super::movers::MoverKind;
use crate::mesh::tree_gen::TreeKind;
use crate::settings::AoQuality;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct SceneFile {
    pub(super) label: Option<String>,
    /// "crs": horizontal positions in this file are the DEM's own coordinates (easting, northing
    /// or longitude, latitude), not local metres.
    pub(super) coordinates: Option<CoordinatesName>,
    pub(super) terrain: TerrainSection,
    pub(super) camera: Option<CameraSection>,
    /// Direction towards the sun (x east, y up, z south).
    #[serde(default)]
    pub(super) sun_direction: Option<[f32; 3]>,
    /// Camera path file for the benchmark and `view --path`.
    pub(super) camera_path: Option<PathBuf>,
    #[serde(default)]
    pub(super) forest: Vec<ForestSection>,
    #[serde(default)]
    pub(super) building: Vec<BuildingSection>,
    #[serde(default)]
    pub(super) mover: Vec<MoverSection>,
    pub(super) shading: Option<ShadingSection>,
}

/// `[shading]`: the scene's AO and shadow settings (the command line overrides them).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct ShadingSection {
    pub(super) ao: Option<AoQuality>,
    pub(super) ao_radius_m: Option<f32>,
    pub(super) shadows: Option<bool>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct TerrainSection {
    /// The elevation file; `None` with `tiles`.
    pub(super) heightmap: Option<PathBuf>,
    /// A tile set (folder or `http(s)://` base URL) drawn as it streams.
    pub(super) tiles: Option<String>,
    /// Metres per raw unit (default: from the sidecar, else 1).
    pub(super) vertical_scale: Option<f64>,
    pub(super) vertical_offset_m: Option<f64>,
    /// One value for both axes, or [x, z].
    pub(super) spacing_m: Option<Spacing>,
    pub(super) origin_m: Option<[f64; 3]>,
    pub(super) raw_format: Option<RawFormatName>,
    pub(super) raw_size: Option<[u32; 2]>,
    /// How an RGB PNG encodes heights: "terrarium" or "mapbox".
    pub(super) encoding: Option<EncodingName>,
    /// An orthophoto to drape: a GeoTIFF, or PNG/JPEG with a world file or `imagery_bounds_m`.
    pub(super) imagery: Option<PathBuf>,
    /// World [west x, north z, east x, south z] of the imagery's outer edges, metres.
    pub(super) imagery_bounds_m: Option<[f64; 4]>,
    pub(super) label: Option<String>,
    pub(super) upsample: Option<UpsampleSection>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct UpsampleSection {
    pub(super) side: u32,
    #[serde(default = "default_seed")]
    pub(super) seed: u64,
    pub(super) relief_fraction: Option<f64>,
}

pub(super) fn default_seed() -> u64 {
    1
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct ForestSection {
    /// A glTF tree, or `procedural`.
    pub(super) model: Option<PathBuf>,
    /// Authored coarser levels of `model`, finest first. Without them a chain is built.
    #[serde(default)]
    pub(super) lod_chain: Vec<PathBuf>,
    pub(super) procedural: Option<ProceduralTree>,
    pub(super) count: u32,
    #[serde(default = "default_seed")]
    pub(super) seed: u64,
    pub(super) centre_m: [f64; 2],
    pub(super) radius_m: f64,
    #[serde(default = "default_max_slope")]
    pub(super) max_slope_deg: f64,
    pub(super) elevation_m: Option<[f64; 2]>,
    pub(super) scale: Option<[f32; 2]>,
    pub(super) min_spacing_m: Option<f64>,
    /// Draw as an impostor below this projected height in pixels (0: never).
    pub(super) impostor_below_px: Option<f32>,
    /// How a built chain makes the coarser leaf cards.
    #[serde(default)]
    pub(super) foliage_levels: crate::mesh::lod::FoliageLevels,
}

pub(super) fn default_max_slope() -> f64 {
    35.0
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct ProceduralTree {
    pub(super) kind: TreeKind,
    #[serde(default = "default_seed")]
    pub(super) seed: u64,
    #[serde(default)]
    pub(super) triangles: Option<u32>,
    pub(super) height_m: Option<f32>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct BuildingSection {
    pub(super) model: PathBuf,
    /// Ground point (x, z) of the model origin.
    pub(super) ground_m: [f64; 2],
    /// Origin height; default: the model's lowest point on the (levelled) ground.
    pub(super) height_m: Option<f64>,
    #[serde(default)]
    pub(super) yaw_deg: f32,
    #[serde(default = "one")]
    pub(super) scale: f32,
    /// Flatten the ground under the footprint (blended over `site_margin_m`).
    #[serde(default)]
    pub(super) level_site: bool,
    pub(super) site_margin_m: Option<f64>,
    /// Cell-and-portal description from the model's IFC rooms: a JSON file of openings and rooms.
    pub(super) portals: Option<PathBuf>,
    /// Cell-and-portal description as hand-made boxes in model space (`scene::cells_file`).
    pub(super) cells: Option<PathBuf>,
    /// Parts (glTF node names) not drawn, by name prefix, e.g. IFC space volumes and site plots.
    #[serde(default)]
    pub(super) hide_parts: Vec<String>,
}

pub(super) fn one() -> f32 {
    1.0
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct MoverSection {
    pub(super) kind: MoverKind,
    pub(super) count: u32,
    #[serde(default = "default_seed")]
    pub(super) seed: u64,
    pub(super) speed_mps: f64,
    #[serde(default)]
    pub(super) above_ground_m: f64,
    /// A circle route...
    pub(super) centre_m: Option<[f64; 2]>,
    pub(super) radius_m: Option<f64>,
    /// ...or a closed loop of waypoints (x, z).
    pub(super) waypoints: Option<Vec<[f64; 2]>>,
    /// Spread of the movers across parallel lanes, metres.
    #[serde(default)]
    pub(super) spread_m: f64,
}

#[derive(Debug, Deserialize)]
#[serde(untagged)]
pub(super) enum Spacing {
    Both(f64),
    Xz([f64; 2]),
}

#[derive(Debug, Deserialize, serde::Serialize, Clone, Copy, PartialEq)]
#[serde(rename_all = "lowercase")]
pub(super) enum CoordinatesName {
    Local,
    Crs,
}

#[derive(Debug, Deserialize, Clone, Copy)]
#[serde(rename_all = "lowercase")]
pub(super) enum EncodingName {
    Terrarium,
    Mapbox,
}

#[derive(Debug, Deserialize, Clone, Copy)]
#[serde(rename_all = "lowercase")]
pub(super) enum RawFormatName {
    F32,
    U16,
}

/// Camera start pose: `position_m = [x, y, z]`, or `ground_m = [x, z]` with `above_ground_m`; heading
/// and elevation in degrees.
#[derive(Debug, Deserialize, Clone, Copy, PartialEq)]
#[serde(deny_unknown_fields)]
pub(super) struct CameraSection {
    pub(super) position_m: Option<[f64; 3]>,
    pub(super) ground_m: Option<[f64; 2]>,
    pub(super) above_ground_m: Option<f64>,
    pub(super) yaw_deg: f32,
    pub(super) pitch_deg: f32,
}

/// Formats a toml error as "line L, column C (`the line`): message", so the key is always named.
pub fn toml_error(text: &str, e: &toml::de::Error) -> String {
    match e.span() {
        Some(span) => {
            let (line, column) = line_column(text, span.start);
            let source = text.lines().nth(line - 1).unwrap_or("").trim();
            format!(
                "line {line}, column {column} (`{source}`): {}",
                e.message().replace('\n', " ")
            )
        }
        None => e.message().replace('\n', " "),
    }
}

/// 1-based line and column of a byte offset.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
    (line, column)
}
