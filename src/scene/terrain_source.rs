//! Where a scene's terrain samples come from: the `[terrain]` section's heightmap file, its sidecar
//! and the section's overrides.

use std::path::Path;

use glam::{DVec2, DVec3};

use super::file::{EncodingName, RawFormatName, Spacing, TerrainSection};
use super::{sidecar, SceneError};
use crate::terrain::heightmap::{HeightSource, Heightmap, RawFormat, RgbEncoding};
use crate::terrain::imagery::{self, ImageryPlacement};
use crate::terrain::Terrain;

/// The memory budget for draped imagery: 2^28 texels (1 GiB as RGBA, e.g. 16384²); larger images
/// are halved to fit. Images over the adapter's texture side are tiled, not halved.
pub const IMAGERY_MAX_TEXELS: u64 = 1 << 28;

/// Loads an orthophoto and drapes it over `terrain`: placed by its georeference, or by `bounds`
/// (world [west x, north z, east x, south z], metres) where given.
pub(super) fn attach_imagery(
    terrain: &mut Terrain,
    path: &Path,
    bounds: Option<[f64; 4]>,
) -> Result<(), SceneError> {
    let placement = match bounds {
        Some([w, n, e, s]) => ImageryPlacement::WorldBounds {
            north_west_m: DVec2::new(w, n),
            south_east_m: DVec2::new(e, s),
        },
        None => ImageryPlacement::FromFile,
    };
    let loaded = imagery::load(path, placement, &terrain.heightmap, IMAGERY_MAX_TEXELS)?;
    terrain.imagery = Some(std::sync::Arc::new(loaded));
    Ok(())
}

/// Loads the heightmap a `[terrain]` section names, with its sidecar and overrides.
pub(super) fn load_heightmap(
    scene: &Path,
    base: &Path,
    t: &TerrainSection,
) -> Result<(Heightmap, String), SceneError> {
    let Some(heightmap) = &t.heightmap else {
        return Err(SceneError::Parse {
            path: scene.to_path_buf(),
            message: "[terrain] needs `heightmap` or `tiles`".into(),
        });
    };
    let heightmap_path = base.join(heightmap);
    let mut options = sidecar::options_for(&heightmap_path)?;
    options.vertical_scale = t.vertical_scale.or(options.vertical_scale);
    options.vertical_offset_m = t.vertical_offset_m.or(options.vertical_offset_m);
    if t.spacing_m.is_some() {
        options.spacing_given_by = "scene key spacing_m";
    }
    match t.spacing_m {
        Some(Spacing::Both(s)) => options.spacing_m = Some(DVec2::splat(s)),
        Some(Spacing::Xz([x, z])) => options.spacing_m = Some(DVec2::new(x, z)),
        None => {}
    }
    if let Some(o) = t.origin_m {
        options.origin_m = DVec3::from_array(o);
    }
    let encoding = t.encoding.map(|e| match e {
        EncodingName::Terrarium => RgbEncoding::Terrarium,
        EncodingName::Mapbox => RgbEncoding::Mapbox,
    });
    let source = match (t.raw_format, t.raw_size, encoding) {
        (None, None, Some(encoding)) => HeightSource::Encoded {
            path: heightmap_path.clone(),
            encoding,
        },
        (None, None, None) => HeightSource::Image(heightmap_path.clone()),
        (Some(format), Some([width, height]), None) => HeightSource::Raw {
            path: heightmap_path.clone(),
            format: match format {
                RawFormatName::F32 => RawFormat::F32,
                RawFormatName::U16 => RawFormat::U16,
            },
            width,
            height,
        },
        (_, _, Some(_)) => {
            return Err(SceneError::Parse {
                path: scene.to_path_buf(),
                message: "[terrain] encoding is for RGB PNGs, not raw files".into(),
            })
        }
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
    Ok((Heightmap::load(&source, &options)?, label))
}
