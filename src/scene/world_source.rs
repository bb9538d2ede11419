//! Which world a command loads: a scene file (or a bundled scene by name), or a bare heightmap with
//! its sidecar and any values the command line puts in place of the sidecar's.

use std::path::PathBuf;

use glam::DVec2;

use super::{sidecar, Scene, SceneError, TerrainConfig};
use crate::terrain::heightmap::{HeightSource, RawFormat, RgbEncoding};
use crate::terrain::tiles::stream::StreamBudget;

pub use super::on_tile_set::{
    streamed_terrain, HeldLevel, HOLD_WHOLE_MAX_SAMPLES, STREAM_PROXY_MAX_SAMPLES,
};

/// Values given in place of a heightmap sidecar's (each `None`: the sidecar's, else the default).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct HeightmapOverrides {
    /// Metres per raw height unit.
    pub vertical_scale: Option<f64>,
    /// Metres added to every height.
    pub vertical_offset_m: Option<f64>,
    /// Horizontal sample spacing, metres (x, z).
    pub spacing_m: Option<DVec2>,
    /// A headerless raw file's sample format and size; `None`: the format its extension names.
    pub raw: Option<(RawFormat, (u32, u32))>,
    /// How an RGB PNG encodes heights (never guessed).
    pub encoding: Option<RgbEncoding>,
    /// An orthophoto to drape, and its world bounds [west x, north z, east x, south z] where the
    /// file has no georeference.
    pub imagery: Option<(PathBuf, Option<[f64; 4]>)>,
}

/// What to load.
#[derive(Clone, Debug, PartialEq)]
pub enum WorldSource {
    /// A scene file or bundled scene name; `None`: the bundled default.
    Scene(Option<PathBuf>),
    Heightmap {
        path: PathBuf,
        overrides: HeightmapOverrides,
    },
}

impl Default for WorldSource {
    fn default() -> Self {
        Self::Scene(None)
    }
}

impl WorldSource {
    /// Loads the scene, the heightmap, or the bundled default (a tile set under the default
    /// budgets).
    pub fn load(&self) -> Result<Scene, SceneError> {
        self.load_with(&StreamBudget::default())
    }

    /// Loads it, streaming a tile set under `budget`.
    pub fn load_with(&self, budget: &StreamBudget) -> Result<Scene, SceneError> {
        match self {
            WorldSource::Scene(name) => {
                let path = name
                    .as_deref()
                    .map_or_else(super::default_scene_path, super::resolve_scene_path);
                super::load::load_scene_with(&path, budget)
            }
            WorldSource::Heightmap { path, overrides } if is_tile_set(path) => {
                let mut terrain = tile_set_terrain(path, budget)?;
                if let Some((imagery, bounds)) = &overrides.imagery {
                    super::terrain_source::attach_imagery(&mut terrain, imagery, *bounds)?;
                }
                Ok(Scene::terrain_only(terrain))
            }
            WorldSource::Heightmap { path, overrides } => {
                let mut terrain = heightmap_config(path, overrides)?.load()?;
                if let Some((imagery, bounds)) = &overrides.imagery {
                    super::terrain_source::attach_imagery(&mut terrain, imagery, *bounds)?;
                }
                Ok(Scene::terrain_only(terrain))
            }
        }
    }

    /// The named file's stem (a short name for reports); `None` for the bundled default.
    pub fn file_stem(&self) -> Option<String> {
        let path = match self {
            WorldSource::Scene(name) => name.as_ref()?,
            WorldSource::Heightmap { path, .. } => path,
        };
        Some(path.file_stem()?.to_string_lossy().into_owned())
    }

    /// Whether this names a world rather than leaving the default.
    pub fn is_named(&self) -> bool {
        !matches!(self, WorldSource::Scene(None))
    }
}

/// A folder (a tile set is the only folder `--heightmap` takes) or an `http(s)://` base URL.
fn is_tile_set(path: &std::path::Path) -> bool {
    path.is_dir()
        || path
            .to_str()
            .is_some_and(crate::terrain::tiles::fetch::is_url)
}

/// A tile set alone, drawn as it streams; the CPU holds its finest level within
/// [`STREAM_PROXY_MAX_SAMPLES`] (with no objects to place, holding a 4097² set whole would cost
/// frame time and memory for nothing: the streaming bench's 4097² flight, p95 1.27× the in-memory
/// path's and 516 MiB held whole, against 1.06× and 352 MiB).
fn tile_set_terrain(
    location: &std::path::Path,
    budget: &StreamBudget,
) -> Result<crate::terrain::Terrain, SceneError> {
    Ok(streamed_terrain(
        &location.to_string_lossy(),
        HeldLevel::Within(STREAM_PROXY_MAX_SAMPLES),
        budget,
    )?)
}

fn heightmap_config(
    path: &std::path::Path,
    overrides: &HeightmapOverrides,
) -> Result<TerrainConfig, SceneError> {
    let mut options = sidecar::options_for(path)?;
    options.vertical_scale = overrides.vertical_scale.or(options.vertical_scale);
    options.vertical_offset_m = overrides.vertical_offset_m.or(options.vertical_offset_m);
    if overrides.spacing_m.is_some() {
        options.spacing_m = overrides.spacing_m;
        options.spacing_given_by = "--spacing";
    }
    let source = match (overrides.raw, overrides.encoding) {
        (Some((format, (width, height))), _) => HeightSource::Raw {
            path: path.to_path_buf(),
            format,
            width,
            height,
        },
        (None, Some(encoding)) => HeightSource::Encoded {
            path: path.to_path_buf(),
            encoding,
        },
        (None, None) => HeightSource::Image(path.to_path_buf()),
    };
    Ok(TerrainConfig {
        source,
        options,
        label: format!("heightmap {}", path.display()),
    })
}
