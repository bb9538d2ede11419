//! `FILE.json` beside a heightmap `FILE.png` says how to read it: vertical scale and offset and the
//! horizontal sample spacing (one value for both axes, or a pair). Unknown keys are ignored (real
//! sidecars carry provenance too). What a sidecar gives wins over the file's own georeference.

use std::path::{Path, PathBuf};

use glam::DVec2;
use serde::Deserialize;

use super::SceneError;
use crate::terrain::heightmap::LoadOptions;

#[derive(Debug, Deserialize)]
struct Sidecar {
    #[serde(alias = "scale_m")]
    vertical_scale: Option<f64>,
    #[serde(alias = "offset_m")]
    vertical_offset_m: Option<f64>,
    /// [x, z] metres or one value for both; `cell_size_m_approx` is the name in the bundled DEM's
    /// sidecar.
    #[serde(alias = "cell_size_m_approx")]
    spacing_m: Option<OneOrPair>,
}

#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum OneOrPair {
    One(f64),
    Pair([f64; 2]),
}

/// The sidecar path for a heightmap: same name with `.json`.
pub fn sidecar_path(heightmap: &Path) -> PathBuf {
    heightmap.with_extension("json")
}

/// The values the heightmap's sidecar gives, if it has one (each `None` where it is silent).
pub fn options_for(heightmap: &Path) -> Result<LoadOptions, SceneError> {
    let path = sidecar_path(heightmap);
    let mut spec = LoadOptions::default();
    if !path.exists() || path == heightmap {
        return Ok(spec);
    }
    let text = std::fs::read_to_string(&path).map_err(|error| SceneError::Io {
        path: path.clone(),
        error,
        hint: String::new(),
    })?;
    let sidecar: Sidecar = serde_json::from_str(&text).map_err(|e| SceneError::Sidecar {
        path: path.clone(),
        message: format!("{e} (line {}, column {})", e.line(), e.column()),
    })?;
    spec.vertical_scale = sidecar.vertical_scale;
    spec.vertical_offset_m = sidecar.vertical_offset_m;
    spec.spacing_given_by = "sidecar";
    spec.spacing_m = sidecar.spacing_m.map(|s| match s {
        OneOrPair::One(s) => DVec2::splat(s),
        OneOrPair::Pair([x, z]) => DVec2::new(x, z),
    });
    Ok(spec)
}
