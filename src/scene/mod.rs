//! Scene files (`assets/scenes/*.toml`): what world to load. Every path is relative to the scene file.
//! For now a scene holds a terrain and an optional start camera; forests, buildings and movers come
//! with issue #3.

pub mod sidecar;

use std::path::{Path, PathBuf};

use glam::{DVec2, DVec3};
use serde::Deserialize;

use crate::terrain::heightmap::{
    HeightSource, Heightmap, HeightmapError, HeightmapSpec, RawFormat,
};
use crate::terrain::Terrain;

/// The bundled default scene (the real Jacksboro fault DEM).
pub fn default_scene_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/default.toml")
}

/// A scene file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// The toml message carries the line and column.
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error(transparent)]
    Heightmap(#[from] HeightmapError),
    #[error("{path}: {message}")]
    Sidecar { path: PathBuf, message: String },
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    label: Option<String>,
    terrain: TerrainSection,
    camera: Option<CameraSection>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TerrainSection {
    heightmap: PathBuf,
    /// Metres per raw unit (default: from the sidecar, else 1).
    vertical_scale: Option<f64>,
    vertical_offset_m: Option<f64>,
    /// One value for both axes, or [x, z].
    spacing_m: Option<Spacing>,
    origin_m: Option<[f64; 3]>,
    raw_format: Option<RawFormatName>,
    raw_size: Option<[u32; 2]>,
    label: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum Spacing {
    Both(f64),
    Xz([f64; 2]),
}

#[derive(Debug, Deserialize, Clone, Copy)]
#[serde(rename_all = "lowercase")]
enum RawFormatName {
    F32,
    U16,
}

/// Camera start pose: position (m) and heading/elevation (degrees).
#[derive(Debug, Deserialize, Clone, Copy, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CameraSection {
    pub position_m: [f64; 3],
    pub yaw_deg: f32,
    pub pitch_deg: f32,
}

/// Everything needed to load a terrain; built from a scene file or from the CLI.
#[derive(Clone, Debug, PartialEq)]
pub struct TerrainConfig {
    pub source: HeightSource,
    pub spec: HeightmapSpec,
    pub label: String,
}

/// A loaded scene.
pub struct Scene {
    pub label: String,
    pub terrain: Terrain,
    pub start_camera: Option<CameraSection>,
}

impl TerrainConfig {
    pub fn load(&self) -> Result<Terrain, HeightmapError> {
        let heightmap = Heightmap::load(&self.source, &self.spec)?;
        Ok(Terrain::new(heightmap, self.label.clone()))
    }
}

/// Reads and loads a scene file.
pub fn load_scene(path: &Path) -> Result<Scene, SceneError> {
    let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let file: SceneFile = toml::from_str(&text).map_err(|e| SceneError::Parse {
        path: path.to_path_buf(),
        message: match e.span() {
            Some(span) => {
                let (line, column) = line_column(&text, span.start);
                format!(
                    "line {line}, column {column}: {}",
                    e.message().replace('\n', " ")
                )
            }
            None => e.message().replace('\n', " "),
        },
    })?;
    let base = path.parent().unwrap_or(Path::new("."));
    let t = &file.terrain;
    let heightmap_path = base.join(&t.heightmap);
    let mut spec = sidecar::spec_for(&heightmap_path)?;
    if let Some(s) = t.vertical_scale {
        spec.vertical_scale = s;
    }
    if let Some(o) = t.vertical_offset_m {
        spec.vertical_offset_m = o;
    }
    match t.spacing_m {
        Some(Spacing::Both(s)) => spec.spacing_m = DVec2::splat(s),
        Some(Spacing::Xz([x, z])) => spec.spacing_m = DVec2::new(x, z),
        None => {}
    }
    if let Some(o) = t.origin_m {
        spec.origin_m = DVec3::from_array(o);
    }
    let source = match (t.raw_format, t.raw_size) {
        (Some(format), Some([width, height])) => HeightSource::Raw {
            path: heightmap_path.clone(),
            format: match format {
                RawFormatName::F32 => RawFormat::F32,
                RawFormatName::U16 => RawFormat::U16,
            },
            width,
            height,
        },
        (None, None) => HeightSource::Image(heightmap_path.clone()),
        _ => {
            return Err(SceneError::Parse {
                path: path.to_path_buf(),
                message: "[terrain] raw_format and raw_size must be given together".into(),
            })
        }
    };
    let label = t
        .label
        .clone()
        .unwrap_or_else(|| format!("heightmap {}", heightmap_path.display()));
    let config = TerrainConfig {
        source,
        spec,
        label,
    };
    let terrain = config.load()?;
    Ok(Scene {
        label: file.label.unwrap_or_else(|| terrain.label.clone()),
        terrain,
        start_camera: file.camera,
    })
}

/// 1-based line and column of a byte offset.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
    (line, column)
}
