//! Scene files (`assets/scenes/*.toml`): what world to load. Every path is relative to the scene file.
//! A scene has a terrain (optionally up-sampled with synthetic detail), and may have forests, buildings,
//! movers, a sun direction, a start camera and a camera path. What a scene lacks costs nothing: no
//! forest means no tree models, no movers means no dynamic objects, and the renderer builds its passes
//! from what is here.

pub mod building;
pub mod camera_path;
pub mod cells_file;
pub mod collision;
pub mod cpg;
mod crs_positions;
pub mod file;
pub mod forest;
pub mod instance;
mod key_check;
pub mod keys;
mod load;
mod on_tile_set;
mod placement_warnings;
pub use placement_warnings::camera_path as camera_path_warning;
pub mod model;
pub mod movers;
pub mod sidecar;
pub mod sky_light;
pub mod sky_light_bake;
mod sky_light_cache;
mod terrain_source;
pub mod world_source;

use std::path::{Path, PathBuf};

use glam::Vec3;

use crate::mesh::gltf_load::MeshError;
use crate::settings::AoQuality;
use crate::terrain::heightmap::{HeightSource, Heightmap, HeightmapError, LoadOptions};
use crate::terrain::Terrain;
use camera_path::{CameraPath, PathError};
use cpg::Cpg;
pub use file::toml_error;
use instance::{Instance, InstanceGrid};
pub use load::{load_scene, load_scene_with};
use model::Model;
use movers::Mover;
pub use world_source::{HeightmapOverrides, WorldSource};

/// The bundled default scene (the full heritage site: terrain, forest, temple, house, movers).
pub fn default_scene_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/shennongjia.toml")
}

/// The real DEM alone, unmodified (no up-sampling, no objects).
pub fn real_dem_scene_path() -> PathBuf {
    bundled_scenes_dir().join("real-dem.toml")
}

/// A bundled scene by name (`terrain`, `forest`, ...).
pub fn bundled_scene_path(name: &str) -> PathBuf {
    bundled_scenes_dir().join(format!("{name}.toml"))
}

/// A scene argument as given, or the bundled scene of that name (`temple`) when no such file exists.
pub fn resolve_scene_path(arg: &Path) -> PathBuf {
    let name = arg.to_str().unwrap_or("");
    if !arg.exists() && (BUNDLED_SCENES.contains(&name) || name == "real-dem") {
        bundled_scene_path(name)
    } else {
        arg.to_path_buf()
    }
}

/// Folder of the bundled scenes.
pub fn bundled_scenes_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes")
}

/// The bundled benchmark scenes, in the paper's order of growing content (`dense-forest` is the
/// closed-canopy twin of the open-grown `forest`).
pub const BUNDLED_SCENES: [&str; 7] = [
    "terrain",
    "forest",
    "dense-forest",
    "temple",
    "house",
    "movers",
    "shennongjia",
];

/// A scene file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    // Not `source`: the message already carries it, and a source would print it twice.
    #[error("{path}: cannot read: {error}{hint}")]
    Io {
        path: PathBuf,
        error: std::io::Error,
        /// What to try instead (the bundled scene names, for a name that is not a file).
        hint: String,
    },
    /// The toml message carries the line and column.
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error(transparent)]
    Heightmap(#[from] HeightmapError),
    #[error("{path}: {message}")]
    Sidecar { path: PathBuf, message: String },
    #[error("{scene}: {source}")]
    Model { scene: PathBuf, source: MeshError },
    #[error("{scene}: camera path: {source}")]
    Path { scene: PathBuf, source: PathError },
}

/// Everything needed to load a terrain; built from a scene file or from the CLI.
#[derive(Clone, Debug, PartialEq)]
pub struct TerrainConfig {
    pub source: HeightSource,
    pub options: LoadOptions,
    pub label: String,
}

/// A placed building and its cell-and-portal file, if any.
#[derive(Clone, Debug)]
pub struct Building {
    pub instance: Instance,
    pub portals: Option<PathBuf>,
    /// The CPG cell whose contents this is; `None`: always drawn (no cells, or the shell).
    pub cell: Option<usize>,
}

/// A loaded scene: the world the visibility stage and the renderer work on.
#[derive(Clone)]
pub struct Scene {
    pub label: String,
    pub terrain: Terrain,
    /// Start pose: the scene's `[camera]`, else its camera path's first key.
    pub start_camera: Option<camera_path::Key>,
    pub sun_direction: Option<Vec3>,
    /// The scene's `[shading]` settings, each `None` where it leaves the default.
    pub shading: SceneShading,
    pub objects: Objects,
    pub camera_path: Option<CameraPath>,
    /// Time of each load stage, milliseconds.
    pub load_times_ms: Vec<(&'static str, f64)>,
    /// Every file the scene was made from (scene file first), for the benchmark's scene hash.
    pub source_files: Vec<PathBuf>,
    /// What the file asked for but could not be placed (a forest off the map, …): shown by
    /// `render`, `view` (and its overlay) and `inspect`.
    pub warnings: Vec<String>,
}

/// A scene's AO and shadow settings; the command line overrides each one it names.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SceneShading {
    pub ao: Option<AoQuality>,
    pub ao_radius_m: Option<f32>,
    pub shadows: Option<bool>,
}

impl SceneShading {
    fn from_file(section: Option<&file::ShadingSection>) -> Self {
        let Some(s) = section else {
            return Self::default();
        };
        Self {
            ao: s.ao,
            ao_radius_m: s.ao_radius_m,
            shadows: s.shadows,
        }
    }
}

/// Towards the sun when a scene names none: south-west (x east, y up, z south), 35° up.
pub const DEFAULT_SUN_DIRECTION: Vec3 = Vec3::new(-0.55, 0.57, 0.6);

/// Everything on the terrain: models and their instances.
#[derive(Clone, Debug, Default)]
pub struct Objects {
    /// Every model any instance refers to (by index).
    pub models: Vec<Model>,
    /// Static tree instances, and the grid over them.
    pub trees: Vec<Instance>,
    pub tree_grid: InstanceGrid,
    pub buildings: Vec<Building>,
    pub movers: Vec<Mover>,
    /// Cells and portals, when any building has them (everything else is outdoors).
    pub cpg: Option<Cpg>,
    /// Sky light inside the cells, baked at load (empty without cells).
    pub sky_light: sky_light::SkyLight,
}

/// Grid cell for tree culling: about eight trees of 15 m spacing per cell.
pub const TREE_GRID_CELL_M: f64 = 48.0;

impl Scene {
    /// What `render` and `view` print after loading: the terrain's summary and notes, then a
    /// "warning:" line for each thing the scene could not place.
    pub fn load_report(&self) -> Vec<String> {
        let mut lines = self.terrain.load_report();
        lines.extend(self.warnings.iter().map(|w| format!("warning: {w}")));
        lines
    }

    /// A scene of a bare terrain.
    pub fn terrain_only(terrain: Terrain) -> Self {
        Self {
            label: terrain.label.clone(),
            terrain,
            start_camera: None,
            sun_direction: None,
            shading: SceneShading::default(),
            objects: Objects::default(),
            camera_path: None,
            load_times_ms: Vec::new(),
            source_files: Vec::new(),
            warnings: Vec::new(),
        }
    }

    /// Unit vector towards the sun: the scene's, else [`DEFAULT_SUN_DIRECTION`].
    pub fn sun(&self) -> Vec3 {
        self.sun_direction
            .unwrap_or(DEFAULT_SUN_DIRECTION)
            .normalize_or(Vec3::Y)
    }

    /// Triangles drawn with every object at its finest level and the terrain at full resolution.
    pub fn full_detail_triangles(&self) -> u64 {
        self.terrain.full_resolution_triangles() + self.objects.full_detail_triangles()
    }
}

impl Objects {
    /// Triangles of every object at its finest level.
    pub fn full_detail_triangles(&self) -> u64 {
        let model = |i: &Instance| self.models[i.model as usize].full_detail_triangles();
        self.trees.iter().map(model).sum::<u64>()
            + self
                .buildings
                .iter()
                .map(|b| model(&b.instance))
                .sum::<u64>()
            + self
                .movers
                .iter()
                .map(|m| self.models[m.model as usize].full_detail_triangles())
                .sum::<u64>()
    }

    /// Mover poses at time `t_s`.
    pub fn mover_instances(&self, t_s: f64, terrain: &Heightmap) -> Vec<Instance> {
        self.movers
            .iter()
            .map(|m| m.instance_at(t_s, &self.models[m.model as usize], terrain))
            .collect()
    }
}

impl TerrainConfig {
    pub fn load(&self) -> Result<Terrain, HeightmapError> {
        let heightmap = Heightmap::load(&self.source, &self.options)?;
        heightmap.check_drawable()?;
        Ok(Terrain::new(heightmap, self.label.clone()))
    }
}
