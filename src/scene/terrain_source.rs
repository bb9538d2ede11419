//! Where a scene's terrain samples come from: the `[terrain]` section's heightmap file, its sidecar
//! and the section's overrides.

use std::path::Path;

use glam::{DVec2, DVec3};

use super::file::{RawFormatName, Spacing, TerrainSection};
use super::{sidecar, SceneError};
use crate::terrain::heightmap::{HeightSource, Heightmap, RawFormat};

/// Loads the heightmap a `[terrain]` section names, with its sidecar and overrides.
pub(super) fn load_heightmap(
    scene: &Path,
    base: &Path,
    t: &TerrainSection,
) -> Result<(Heightmap, String), SceneError> {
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
                path: scene.to_path_buf(),
                message: "[terrain] raw_format and raw_size must be given together".into(),
            })
        }
    };
    let label = t
        .label
        .clone()
        .unwrap_or_else(|| format!("heightmap {}", heightmap_path.display()));
    Ok((Heightmap::load(&source, &spec)?, label))
}
