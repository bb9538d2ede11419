//! `FILE.json` beside a heightmap `FILE.png` says how to read it: vertical scale and offset and the
//! horizontal sample spacing. Unknown keys are ignored (real sidecars carry provenance too).

use std::path::{Path, PathBuf};

use glam::DVec2;
use serde::Deserialize;

use super::SceneError;
use crate::terrain::heightmap::HeightmapSpec;

#[derive(Debug, Deserialize)]
struct Sidecar {
    #[serde(alias = "scale_m")]
    vertical_scale: Option<f64>,
    #[serde(alias = "offset_m")]
    vertical_offset_m: Option<f64>,
    /// [x, z] metres; `cell_size_m_approx` is the name in the bundled DEM's sidecar.
    #[serde(alias = "cell_size_m_approx")]
    spacing_m: Option<[f64; 2]>,
}

/// The sidecar path for a heightmap: same name with `.json`.
pub fn sidecar_path(heightmap: &Path) -> PathBuf {
    heightmap.with_extension("json")
}

/// The spec from the heightmap's sidecar if it has one, else defaults (1 m per unit, 1 m spacing).
pub fn spec_for(heightmap: &Path) -> Result<HeightmapSpec, SceneError> {
    let path = sidecar_path(heightmap);
    let mut spec = HeightmapSpec::default();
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
    if let Some(s) = sidecar.vertical_scale {
        spec.vertical_scale = s;
    }
    if let Some(o) = sidecar.vertical_offset_m {
        spec.vertical_offset_m = o;
    }
    if let Some([x, z]) = sidecar.spacing_m {
        spec.spacing_m = DVec2::new(x, z);
    }
    Ok(spec)
}
