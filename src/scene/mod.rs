//! Scene files (`assets/scenes/*.toml`): what world to load. Every path is relative to the scene file.
//! A scene has a terrain (optionally up-sampled with synthetic detail), and may have forests, buildings,
//! movers, a sun direction, a start camera and a camera path. What a scene lacks costs nothing: no
//! forest means no tree models, no movers means no dynamic objects, and the renderer builds its passes
//! from what is here.

pub mod building;
pub mod camera_path;
pub mod cells_file;
pub mod cpg;
pub mod file;
pub mod forest;
pub mod instance;
pub mod model;
pub mod movers;
pub mod sidecar;
mod terrain_source;

use std::path::{Path, PathBuf};
use std::time::Instant;

use glam::{DVec2, Vec3};

use crate::ao_quality::AoQuality;
use crate::mesh::gltf_load::MeshError;
use crate::mesh::lod::LodChain;
use crate::mesh::tree_gen::{TreeParams, PAPER_TREE_TRIANGLES};
use crate::terrain::detail::{upsample_with_detail, DetailParams};
use crate::terrain::heightmap::{HeightSource, Heightmap, HeightmapError, HeightmapSpec};
use crate::terrain::Terrain;
use camera_path::{CameraPath, PathError};
use cpg::Cpg;
pub use file::toml_error;
use file::{validate, ForestSection, MoverSection, SceneFile};
use forest::ForestParams;
use instance::{Instance, InstanceGrid};
use model::{Model, ModelRole};
use movers::{Mover, MoverKind, Route};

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

/// The six bundled benchmark scenes, in the paper's order of growing content.
pub const BUNDLED_SCENES: [&str; 6] = [
    "terrain",
    "forest",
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
    pub spec: HeightmapSpec,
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
}

/// A scene's AO and shadow settings; the command line overrides each one it names.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SceneShading {
    /// `Some(None)`: AO off; `Some(Some(q))`: AO at quality `q`.
    pub ao: Option<Option<AoQuality>>,
    pub ao_radius_m: Option<f32>,
    pub shadows: Option<bool>,
}

impl SceneShading {
    fn from_file(section: Option<&file::ShadingSection>) -> Self {
        let Some(s) = section else {
            return Self::default();
        };
        Self {
            ao: s.ao.map(|name| match name {
                file::AoName::Off => None,
                file::AoName::Low => Some(AoQuality::Low),
                file::AoName::Medium => Some(AoQuality::Medium),
                file::AoName::High => Some(AoQuality::High),
                file::AoName::Ultra => Some(AoQuality::Ultra),
            }),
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
}

/// Grid cell for tree culling: about eight trees of 15 m spacing per cell.
pub const TREE_GRID_CELL_M: f64 = 48.0;

impl Scene {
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
        let heightmap = Heightmap::load(&self.source, &self.spec)?;
        Ok(Terrain::new(heightmap, self.label.clone()))
    }
}

/// Reads and loads a scene file.
pub fn load_scene(path: &Path) -> Result<Scene, SceneError> {
    let mut clock = Clock::new();
    let text = std::fs::read_to_string(path).map_err(|error| SceneError::Io {
        path: path.to_path_buf(),
        hint: if error.kind() == std::io::ErrorKind::NotFound {
            format!(
                " (a bundled scene can be named alone: {})",
                BUNDLED_SCENES.join(", ")
            )
        } else {
            String::new()
        },
        error,
    })?;
    let parse_error = |message: String| SceneError::Parse {
        path: path.to_path_buf(),
        message,
    };
    let file: SceneFile = toml::from_str(&text).map_err(|e| parse_error(toml_error(&text, &e)))?;
    validate(&file).map_err(parse_error)?;
    let base = path.parent().unwrap_or(Path::new("."));
    let model_error = |source: MeshError| SceneError::Model {
        scene: path.to_path_buf(),
        source,
    };

    // Terrain samples (not yet the pyramid: building sites are levelled first).
    let (mut heightmap, mut terrain_label) =
        terrain_source::load_heightmap(path, base, &file.terrain)?;
    clock.lap("heightmap");
    if let Some(up) = &file.terrain.upsample {
        let params = DetailParams {
            side: up.side,
            seed: up.seed,
            relief_fraction: up
                .relief_fraction
                .unwrap_or(DetailParams::default().relief_fraction),
        };
        heightmap = upsample_with_detail(&heightmap, &params)?;
        terrain_label = format!(
            "real DEM + synthetic detail ({}², seed {}): {terrain_label}",
            heightmap.side(),
            up.seed
        );
        clock.lap("synthetic detail");
    }

    let mut models: Vec<Model> = Vec::new();
    let mut buildings = Vec::new();
    let mut cpg: Option<Cpg> = None;
    let mut footprints = Vec::new();
    for b in &file.building {
        let model_path = base.join(&b.model);
        let full_mesh = crate::mesh::gltf_load::load_gltf(&model_path).map_err(model_error)?;
        let mut mesh = full_mesh.clone();
        mesh.remove_parts(|name| b.hide_parts.iter().any(|p| name.starts_with(p.as_str())));
        let model = Model::new(
            &name_of(&model_path),
            ModelRole::Building,
            LodChain::single(mesh.clone()),
        );
        let placement = building::Placement {
            ground_m: DVec2::from_array(b.ground_m),
            height_m: b.height_m,
            yaw_rad: b.yaw_deg.to_radians(),
            scale: b.scale,
        };
        let print = building::footprint(&model, &placement);
        let ground = building::mean_ground_m(&heightmap, &print).ok_or_else(|| {
            parse_error(format!(
                "[[building]] {}: ground_m {:?} is not on the terrain",
                b.model.display(),
                b.ground_m
            ))
        })?;
        if b.level_site {
            building::level_site(
                &mut heightmap,
                &print,
                ground,
                b.site_margin_m.unwrap_or(30.0),
            );
        }
        let origin = building::origin_on_ground(&model, &placement, ground);
        let index = models.len() as u32;
        let instance = Instance::new(index, &model, origin, placement.yaw_rad, placement.scale);
        footprints.push(print);
        let cells_source = b
            .portals
            .as_ref()
            .or(b.cells.as_ref())
            .map(|p| base.join(p));
        let Some(portals) = cells_source else {
            buildings.push(Building {
                instance,
                portals: None,
                cell: None,
            });
            models.push(model);
            continue;
        };
        // With cells: one model per cell's contents, plus the shell (parts spanning cells).
        let graph = cpg.get_or_insert_with(Cpg::new);
        let cells_of_full = if b.cells.is_some() {
            graph.add_cells_file(&full_mesh, &instance, &portals)
        } else {
            graph.add_ifc_building(&full_mesh, &instance, &portals)
        }
        .map_err(parse_error)?;
        let name = name_of(&model_path);
        for (cell, sub_model) in building::split_by_cell(
            &full_mesh,
            &mesh,
            &cells_of_full,
            b.cells.is_some(),
            graph,
            &name,
        ) {
            let index = models.len() as u32;
            buildings.push(Building {
                instance: Instance::new(
                    index,
                    &sub_model,
                    origin,
                    placement.yaw_rad,
                    placement.scale,
                ),
                portals: Some(portals.clone()),
                cell,
            });
            models.push(sub_model);
        }
    }
    clock.lap("buildings");
    let terrain = Terrain::new(heightmap, terrain_label);
    clock.lap("pyramid");

    let mut trees = Vec::new();
    for f in &file.forest {
        let model = forest_model(base, f).map_err(model_error)?;
        let index = models.len() as u32;
        let crown = f64::from(model.chain.bounds.size().x.max(model.chain.bounds.size().z));
        let params = ForestParams {
            count: f.count,
            seed: f.seed,
            centre_m: DVec2::from_array(f.centre_m),
            radius_m: f.radius_m,
            max_slope_deg: f.max_slope_deg,
            elevation_m: f.elevation_m.map_or((f64::MIN, f64::MAX), |[a, b]| (a, b)),
            scale: f.scale.map_or((0.85, 1.15), |[a, b]| (a, b)),
            min_spacing_m: f.min_spacing_m.unwrap_or(crown * 0.45),
        };
        trees.extend(forest::place_forest(
            &terrain.heightmap,
            &params,
            index,
            &model,
            &footprints,
        ));
        models.push(model);
    }
    let tree_grid = InstanceGrid::build(&trees, TREE_GRID_CELL_M);
    clock.lap("forest");

    let mut movers = Vec::new();
    for m in &file.mover {
        let index = models.len() as u32;
        let kind_name = format!("{:?}", m.kind).to_lowercase();
        models.push(Model::new(
            &kind_name,
            ModelRole::Mover,
            LodChain::single(movers::mover_mesh(m.kind)),
        ));
        movers.extend(mover_group(m, index));
    }
    clock.lap("movers");

    let camera_path =
        match &file.camera_path {
            Some(p) => Some(CameraPath::load(&base.join(p), &terrain.heightmap).map_err(
                |source| SceneError::Path {
                    scene: path.to_path_buf(),
                    source,
                },
            )?),
            None => None,
        };
    let start_camera = match file.camera {
        Some(c) => {
            let position_m = camera_path::resolve_position(
                c.position_m,
                c.ground_m,
                c.above_ground_m,
                &terrain.heightmap,
            )
            .map_err(|m| parse_error(format!("[camera]: {m}")))?;
            Some(camera_path::Key {
                t_s: 0.0,
                position_m,
                yaw_deg: c.yaw_deg,
                pitch_deg: c.pitch_deg,
            })
        }
        None => camera_path.as_ref().and_then(|p| p.keys.first().copied()),
    };
    let source_files = source_files(path, base, &file);
    Ok(Scene {
        label: file.label.unwrap_or_else(|| terrain.label.clone()),
        terrain,
        start_camera,
        sun_direction: file.sun_direction.map(Vec3::from_array),
        shading: SceneShading::from_file(file.shading.as_ref()),
        objects: Objects {
            models,
            trees,
            tree_grid,
            buildings,
            movers,
            cpg,
        },
        camera_path,
        load_times_ms: clock.laps,
        source_files,
    })
}

/// The files a scene file names, itself first; a heightmap's sidecar where there is one.
fn source_files(path: &Path, base: &Path, file: &SceneFile) -> Vec<PathBuf> {
    let heightmap = base.join(&file.terrain.heightmap);
    let mut files = vec![
        path.to_path_buf(),
        sidecar::sidecar_path(&heightmap),
        heightmap,
    ];
    for b in &file.building {
        files.push(base.join(&b.model));
        files.extend(b.portals.iter().chain(&b.cells).map(|p| base.join(p)));
    }
    for f in &file.forest {
        files.extend(f.model.iter().chain(&f.lod_chain).map(|p| base.join(p)));
    }
    files.extend(file.camera_path.iter().map(|p| base.join(p)));
    files.retain(|f| f.is_file());
    files
}

fn forest_model(base: &Path, f: &ForestSection) -> Result<Model, MeshError> {
    let mut model = match (&f.model, &f.procedural) {
        (Some(path), _) => {
            let path = base.join(path);
            let lods: Vec<PathBuf> = f.lod_chain.iter().map(|p| base.join(p)).collect();
            let lod_refs: Vec<&Path> = lods.iter().map(PathBuf::as_path).collect();
            Model::from_gltf(&name_of(&path), ModelRole::Tree, &path, &lod_refs, true)?
        }
        (None, Some(p)) => {
            let params = TreeParams {
                kind: p.kind,
                seed: p.seed,
                target_triangles: p.triangles.unwrap_or(PAPER_TREE_TRIANGLES),
                height_m: p.height_m.unwrap_or(TreeParams::default().height_m),
            };
            Model::procedural_tree(&format!("procedural {:?} #{}", p.kind, p.seed), &params)
        }
        (None, None) => unreachable!("validated: a forest has a model"),
    };
    if let Some(px) = f.impostor_below_px {
        model.impostor_below_px = (px > 0.0).then_some(px);
    }
    Ok(model)
}

fn mover_group(m: &MoverSection, model: u32) -> Vec<Mover> {
    let mut rng = crate::rng::Rng::new(m.seed);
    (0..m.count)
        .map(|i| {
            let lane = if m.count > 1 {
                (f64::from(i) / f64::from(m.count - 1) - 0.5) * m.spread_m
            } else {
                0.0
            };
            let route = match (&m.waypoints, m.centre_m, m.radius_m) {
                (Some(points), _, _) => Route::Loop(
                    points
                        .iter()
                        .map(|p| DVec2::from_array(*p) + DVec2::splat(lane))
                        .collect(),
                ),
                (None, Some(c), Some(r)) => Route::Circle {
                    centre_m: DVec2::from_array(c),
                    radius_m: r + lane,
                },
                _ => Route::Loop(vec![DVec2::ZERO, DVec2::X]),
            };
            let length = route.length_m();
            Mover {
                model,
                phase_m: length * f64::from(i) / f64::from(m.count.max(1))
                    + rng.range_f64(0.0, 3.0),
                route,
                speed_mps: m.speed_mps * rng.range_f64(0.85, 1.15),
                above_ground_m: m.above_ground_m,
                bob_m: if m.kind == MoverKind::Bird { 2.0 } else { 0.0 },
            }
        })
        .collect()
}

fn name_of(path: &Path) -> String {
    path.file_stem().map_or_else(
        || path.display().to_string(),
        |s| s.to_string_lossy().into_owned(),
    )
}

/// Stage timer for the load report.
struct Clock {
    last: Instant,
    laps: Vec<(&'static str, f64)>,
}

impl Clock {
    fn new() -> Self {
        Self {
            last: Instant::now(),
            laps: Vec::new(),
        }
    }
    fn lap(&mut self, name: &'static str) {
        let now = Instant::now();
        self.laps
            .push((name, (now - self.last).as_secs_f64() * 1e3));
        self.last = now;
    }
}
