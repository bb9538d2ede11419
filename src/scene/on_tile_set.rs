//! A streamed tile set as a world's terrain (`--heightmap DIR|URL`, `[terrain] tiles`): opening
//! it with the level the CPU holds whole, and standing the objects placed on that level onto the
//! full-resolution surface drawn.

use std::path::{Path, PathBuf};

use glam::{DVec2, DVec3};

use super::building;
use super::file::SceneFile;
use super::forest::Footprint;
use super::instance::Instance;
use super::model::Model;
use crate::terrain::heightmap::HeightmapError;
use crate::terrain::tiles::ground::FinestGround;
use crate::terrain::tiles::stream::StreamBudget;

/// A `[terrain] tiles` value: a URL as it is, a folder relative to the scene file.
pub(super) fn tile_set_location(base: &Path, location: &str) -> String {
    if crate::terrain::tiles::fetch::is_url(location) {
        location.to_string()
    } else {
        base.join(location).to_string_lossy().into_owned()
    }
}

/// Why a scene on a tile set cannot load, checked before anything is read: a streamed set's
/// ground cannot be edited, so no building may level its site.
pub(super) fn refuse_levelling(file: &SceneFile) -> Option<String> {
    file.terrain.tiles.as_ref()?;
    let b = file.building.iter().find(|b| b.level_site)?;
    Some(format!(
        "[[building]] {}: level_site cannot level a streamed tile set's ground; level the DEM before `heritage-lod tile`, or set level_site = false",
        b.model.display()
    ))
}

/// Sets every tree on the full-resolution surface at its trunk (they were placed, and their
/// slopes judged, on the coarser level held whole).
pub(super) fn settle_trees(
    trees: &mut [Instance],
    model: &Model,
    ground: &mut FinestGround,
) -> anyhow::Result<()> {
    for tree in trees.iter_mut() {
        let p = tree.position_m;
        if let Some(h) = ground.height_at(p.x, p.z)? {
            *tree = Instance::new(
                tree.model,
                model,
                DVec3::new(p.x, h, p.z),
                tree.yaw_rad,
                tree.scale,
            );
        }
    }
    Ok(())
}

/// The drawn surface's mean over a building's footprint, at the held level's `spacing_m`.
pub(super) fn mean_ground(
    spacing_m: DVec2,
    print: &Footprint,
    finest: &mut FinestGround,
) -> anyhow::Result<Option<f64>> {
    let mut failed = None;
    let mean = building::mean_ground_by(spacing_m, print, |x, z| {
        finest.height_at(x, z).unwrap_or_else(|e| {
            failed.get_or_insert(e);
            None
        })
    });
    match failed {
        Some(e) => Err(e),
        None => Ok(mean),
    }
}

/// Which level of a tile set the CPU holds whole (placement, movers, camera paths, the sun's
/// horizon).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HeldLevel {
    /// The finest level if the set is at most [`HOLD_WHOLE_MAX_SAMPLES`] (what the in-memory path
    /// holds of it anyway, so a scene on such a set gives the in-memory scene's results: objects,
    /// paths, movers and shading — drawn with the same patch size), else its finest level within [`STREAM_PROXY_MAX_SAMPLES`].
    /// What scenes use.
    WholeIfSmall,
    /// Its finest level within this many samples.
    Within(u64),
}

/// A tile set (a folder or an `http(s)://` base URL) as a terrain drawn as it streams under
/// `budget`, over the level `held` chooses, held whole for the CPU.
pub fn streamed_terrain(
    location: &str,
    held: HeldLevel,
    budget: &StreamBudget,
) -> Result<crate::terrain::Terrain, HeightmapError> {
    let (held, opened) = open_tile_set(location, held, budget)?;
    let mut terrain = crate::terrain::Terrain::new(held, opened.label);
    terrain.stream = Some(opened.stream);
    Ok(terrain)
}

/// A tile set opened for streaming (beside the level the CPU holds whole).
pub(super) struct OpenedTileSet {
    pub label: String,
    pub stream: std::sync::Arc<crate::terrain::tiles::stream::StreamedTerrain>,
    /// Whether the held level is coarser than the set's finest (objects then need
    /// [`crate::terrain::tiles::ground::FinestGround`] to stand on what is drawn).
    pub held_is_coarser: bool,
}

pub(super) fn open_tile_set(
    location: &str,
    held: HeldLevel,
    budget: &StreamBudget,
) -> Result<(crate::terrain::heightmap::Heightmap, OpenedTileSet), HeightmapError> {
    use crate::terrain::tiles::stream::StreamedTerrain;
    let set = crate::terrain::tiles::read::TileSet::open_location(location).map_err(|e| {
        HeightmapError::BadSpec {
            path: PathBuf::from(location),
            detail: format!("{e:#}"),
        }
    })?;
    let max_samples = match held {
        HeldLevel::Within(samples) => samples,
        HeldLevel::WholeIfSmall if u64::from(set.layout.side).pow(2) <= HOLD_WHOLE_MAX_SAMPLES => {
            u64::MAX
        }
        HeldLevel::WholeIfSmall => STREAM_PROXY_MAX_SAMPLES,
    };
    let level = set.finest_level_within(max_samples);
    let mut held = set.assemble_level(level)?;
    held.check_drawable()?;
    held.add_note(
        "drawn at full resolution as its tiles stream; this level, held whole, serves the sun's horizon, movers and camera paths (collisions, objects and terrain occlusion read the full-resolution tiles)"
            .to_string(),
    );
    let held_is_coarser = level + 1 < set.layout.levels();
    let opened = OpenedTileSet {
        label: format!("tile set {location} (streamed)"),
        stream: std::sync::Arc::new(StreamedTerrain::with_budget(
            std::sync::Arc::new(set),
            budget,
        )),
        held_is_coarser,
    };
    Ok((held, opened))
}

/// Samples of the level of a large tile set the CPU holds whole (placement, movers, sun horizon):
/// 2049². Each held sample costs about 12 bytes (heights, and normals on the GPU, which a CPU
/// adapter keeps in RAM): 4097² would add 150 MiB to a process that streams in 128.
pub const STREAM_PROXY_MAX_SAMPLES: u64 = 2049 * 2049;

/// A set this small (4097², the bundled scenes' largest) is held whole by default: about 200 MB,
/// what the in-memory path spends on it.
pub const HOLD_WHOLE_MAX_SAMPLES: u64 = 4097 * 4097;
