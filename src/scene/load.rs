//! Loading a scene file: the terrain samples, the buildings (which level their sites first), then
//! the pyramid, the forests placed around the buildings, the movers and the cameras.

use std::path::{Path, PathBuf};
use std::time::Instant;

use glam::{DVec2, Vec3};

use super::building;
use super::camera_path::{self, CameraPath};
use super::cpg::Cpg;
use super::file::{toml_error, BuildingSection, ForestSection, MoverSection, SceneFile};
use super::forest::Footprint;
use super::forest::{self, ForestParams};
use super::instance::{Instance, InstanceGrid};
use super::model::{Model, ModelRole};
use super::movers::{self, Mover, MoverKind, Route};
use super::on_tile_set;
use super::on_tile_set::{open_tile_set, HeldLevel, OpenedTileSet};
use super::{
    placement_warnings, sidecar, terrain_source, Building, Objects, Scene, SceneError,
    SceneShading, BUNDLED_SCENES, TREE_GRID_CELL_M,
};
use crate::mesh::gltf_load::MeshError;
use crate::mesh::lod::LodChain;
use crate::mesh::tree_gen::{TreeParams, PAPER_TREE_TRIANGLES};
use crate::terrain::detail::{upsample_with_detail, DetailParams};
use crate::terrain::heightmap::Heightmap;
use crate::terrain::tiles::fetch::is_url;
use crate::terrain::tiles::ground::FinestGround;
use crate::terrain::tiles::stream::StreamBudget;
use crate::terrain::Terrain;

/// Reads and loads a scene file (a tile set under the default budgets).
pub fn load_scene(path: &Path) -> Result<Scene, SceneError> {
    load_scene_with(path, &StreamBudget::default())
}

/// Reads and loads a scene file, streaming a `[terrain] tiles` set under `budget`.
pub fn load_scene_with(path: &Path, budget: &StreamBudget) -> Result<Scene, SceneError> {
    let mut clock = Clock::new();
    let (mut file, base) = read_scene_file(path)?;
    let at = SceneFileAt {
        path,
        base: &base,
        budget,
    };
    if let Some(why) = on_tile_set::refuse_levelling(&file) {
        return Err(at.parse_error(why));
    }
    // Terrain samples (not yet the pyramid: building sites are levelled first).
    let (mut heightmap, terrain_label, stream) = at.heightmap(&file, &mut clock)?;
    super::crs_positions::resolve(&mut file, &heightmap, path)?;
    let mut models: Vec<Model> = Vec::new();
    let finest = stream.as_ref().filter(|s| s.held_is_coarser);
    let mut finest_ground = finest.map(|s| FinestGround::new(&s.stream.set));
    let placed = at.buildings(
        &file.building,
        &mut heightmap,
        finest_ground.as_mut(),
        &mut models,
    )?;
    clock.lap("buildings");
    let mut terrain = Terrain::new(heightmap, terrain_label);
    terrain.stream = stream.as_ref().map(|s| s.stream.clone());
    clock.lap("pyramid");
    if let Some(imagery) = &file.terrain.imagery {
        let bounds = file.terrain.imagery_bounds_m;
        super::terrain_source::attach_imagery(&mut terrain, &base.join(imagery), bounds)?;
        clock.lap("imagery");
    }
    let mut warnings = Vec::new();
    let trees = at.forests(
        &file.forest,
        &terrain,
        (&placed.footprints, finest_ground.as_mut()),
        &mut models,
        &mut warnings,
    )?;
    let tree_grid = InstanceGrid::build(&trees, TREE_GRID_CELL_M);
    clock.lap("forest");
    let movers = add_movers(&file.mover, &mut models);
    for (i, m) in file.mover.iter().enumerate() {
        let route = mover_route(m, 0.0);
        warnings.extend(placement_warnings::mover_group(
            i,
            m.count,
            &route,
            &terrain.heightmap,
        ));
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
    if let (Some(p), Some(name)) = (&camera_path, &file.camera_path) {
        warnings.extend(placement_warnings::camera_path(
            &name.display().to_string(),
            p,
        ));
    }
    warnings.extend(placed.warnings.iter().cloned());
    let start_camera = at.start_camera(&file, &terrain, camera_path.as_ref())?;
    let shading = SceneShading::from_file(file.shading.as_ref());
    let mut objects = Objects {
        models,
        trees,
        tree_grid,
        buildings: placed.buildings,
        movers,
        cpg: placed.cpg,
        sky_light: Default::default(),
    };
    let radius_m = shading
        .ao_radius_m
        .unwrap_or(crate::settings::DEFAULT_AO_RADIUS_M);
    objects.sky_light =
        super::sky_light_bake::bake(&objects, &terrain.heightmap, f64::from(radius_m));
    clock.lap("sky light");
    Ok(Scene {
        label: file.label.clone().unwrap_or_else(|| terrain.label.clone()),
        terrain,
        start_camera,
        sun_direction: file.sun_direction.map(Vec3::from_array),
        shading,
        objects,
        camera_path,
        load_times_ms: clock.laps,
        source_files: source_files(path, &base, &file),
        warnings,
    })
}

/// The parsed and checked file, and the folder its paths are relative to.
fn read_scene_file(path: &Path) -> Result<(SceneFile, PathBuf), SceneError> {
    let text = std::fs::read_to_string(path).map_err(|error| SceneError::Io {
        path: path.to_path_buf(),
        hint: if error.kind() == std::io::ErrorKind::NotFound {
            let typed = path.file_stem().and_then(|s| s.to_str()).unwrap_or("");
            let names: Vec<&str> = BUNDLED_SCENES.iter().copied().chain(["real-dem"]).collect();
            match crate::suggest::nearest(typed, &names) {
                Some(near) => format!(
                    " (did you mean `{near}`? a bundled scene can be named alone: {})",
                    BUNDLED_SCENES.join(", ")
                ),
                None => format!(
                    " (a bundled scene can be named alone: {})",
                    BUNDLED_SCENES.join(", ")
                ),
            }
        } else {
            String::new()
        },
        error,
    })?;
    let parse_error = |message: String| SceneError::Parse {
        path: path.to_path_buf(),
        message,
    };
    // The key table first (every value's range, every table's rules), then serde's typed read.
    super::key_check::check(&text, super::keys::SCENE_KEYS).map_err(parse_error)?;
    let file: SceneFile = toml::from_str(&text).map_err(|e| parse_error(toml_error(&text, &e)))?;
    let base = path.parent().unwrap_or(Path::new(".")).to_path_buf();
    Ok((file, base))
}

/// A scene file's path (for errors) and folder (for the paths it names).
struct SceneFileAt<'a> {
    path: &'a Path,
    base: &'a Path,
    budget: &'a StreamBudget,
}

/// The buildings as placed: their instances, the cells and portals, their footprints (which the
/// forests keep clear of).
struct PlacedBuildings {
    buildings: Vec<Building>,
    cpg: Option<Cpg>,
    footprints: Vec<Footprint>,
    /// Footprints partly off the terrain.
    warnings: Vec<String>,
}

impl SceneFileAt<'_> {
    fn parse_error(&self, message: String) -> SceneError {
        SceneError::Parse {
            path: self.path.to_path_buf(),
            message,
        }
    }

    fn model_error(&self, source: MeshError) -> SceneError {
        SceneError::Model {
            scene: self.path.to_path_buf(),
            source,
        }
    }

    /// The terrain's samples, with synthetic detail where the file asks for it, and its label;
    /// for a tile set, the level held whole and the stream.
    fn heightmap(
        &self,
        file: &SceneFile,
        clock: &mut Clock,
    ) -> Result<(Heightmap, String, Option<OpenedTileSet>), SceneError> {
        if let Some(location) = &file.terrain.tiles {
            let location = on_tile_set::tile_set_location(self.base, location);
            let (held, opened) = open_tile_set(&location, HeldLevel::WholeIfSmall, self.budget)?;
            clock.lap("tile set");
            let label = file.terrain.label.clone().unwrap_or(opened.label.clone());
            return Ok((held, label, Some(opened)));
        }
        let (heightmap, label) =
            terrain_source::load_heightmap(self.path, self.base, &file.terrain)?;
        heightmap.check_drawable()?;
        clock.lap("heightmap");
        let Some(up) = &file.terrain.upsample else {
            return Ok((heightmap, label, None));
        };
        let params = DetailParams {
            side: up.side,
            seed: up.seed,
            relief_fraction: up
                .relief_fraction
                .unwrap_or(DetailParams::default().relief_fraction),
        };
        let detailed = upsample_with_detail(&heightmap, &params)?;
        let label = format!(
            "real DEM + synthetic detail ({}², seed {}): {label}",
            detailed.side(),
            up.seed
        );
        clock.lap("synthetic detail");
        Ok((detailed, label, None))
    }

    /// Places every building on the terrain (levelling its site where asked), its models added
    /// to `models`.
    fn buildings(
        &self,
        sections: &[BuildingSection],
        heightmap: &mut Heightmap,
        mut finest: Option<&mut FinestGround>,
        models: &mut Vec<Model>,
    ) -> Result<PlacedBuildings, SceneError> {
        let mut placed = PlacedBuildings {
            buildings: Vec::new(),
            cpg: None,
            footprints: Vec::new(),
            warnings: Vec::new(),
        };
        for b in sections {
            self.building(b, heightmap, finest.as_deref_mut(), models, &mut placed)?;
        }
        Ok(placed)
    }

    fn building(
        &self,
        b: &BuildingSection,
        heightmap: &mut Heightmap,
        finest: Option<&mut FinestGround>,
        models: &mut Vec<Model>,
        placed: &mut PlacedBuildings,
    ) -> Result<(), SceneError> {
        let model_path = self.base.join(&b.model);
        let full_mesh =
            crate::mesh::gltf_load::load_gltf(&model_path).map_err(|e| self.model_error(e))?;
        let mut mesh = full_mesh.clone();
        mesh.remove_parts(|name| b.hide_parts.iter().any(|p| name.starts_with(p.as_str())));
        let name = name_of(&model_path);
        let model = Model::new(&name, ModelRole::Building, LodChain::single(mesh.clone()));
        let placement = building::Placement {
            ground_m: DVec2::from_array(b.ground_m),
            height_m: b.height_m,
            yaw_rad: b.yaw_deg.to_radians(),
            scale: b.scale,
        };
        let print = building::footprint(&model, &placement);
        let ground = match finest {
            Some(finest) => on_tile_set::mean_ground(heightmap.spacing_m(), &print, finest)
                .map_err(|e| self.parse_error(format!("[terrain] tiles: {e:#}")))?,
            None => building::mean_ground_m(heightmap, &print),
        };
        let ground = ground.ok_or_else(|| {
            self.parse_error(format!(
                "[[building]] {}: ground_m {:?} is not on the terrain",
                b.model.display(),
                b.ground_m
            ))
        })?;
        placed
            .warnings
            .extend(placement_warnings::building(&name, &print, heightmap));
        if b.level_site {
            building::level_site(heightmap, &print, ground, b.site_margin_m.unwrap_or(30.0));
        }
        let origin = building::origin_on_ground(&model, &placement, ground);
        let at = |index: usize, model: &Model| {
            Instance::new(
                index as u32,
                model,
                origin,
                placement.yaw_rad,
                placement.scale,
            )
        };
        placed.footprints.push(print);
        let cells_source = b.portals.as_ref().or(b.cells.as_ref());
        let Some(portals) = cells_source.map(|p| self.base.join(p)) else {
            // Its coarser levels only now: a building with cells builds them per cell's model.
            let model = Model::new(&name, ModelRole::Building, LodChain::building(mesh));
            placed.buildings.push(Building {
                instance: at(models.len(), &model),
                portals: None,
                cell: None,
            });
            models.push(model);
            return Ok(());
        };
        // With cells: one model per cell's contents, plus the shell (parts spanning cells).
        let instance = at(models.len(), &model);
        let graph = placed.cpg.get_or_insert_with(Cpg::new);
        let cells_of_full = if b.cells.is_some() {
            graph.add_cells_file(&full_mesh, &instance, &portals)
        } else {
            graph.add_ifc_building(&full_mesh, &instance, &portals)
        }
        .map_err(|m| self.parse_error(m))?;
        let parts = building::split_by_cell(
            &full_mesh,
            &mesh,
            &cells_of_full,
            b.cells.is_some(),
            graph,
            &name,
        );
        for (cell, sub_model) in parts {
            placed.buildings.push(Building {
                instance: at(models.len(), &sub_model),
                portals: Some(portals.clone()),
                cell,
            });
            models.push(sub_model);
        }
        Ok(())
    }

    /// Every forest placed on the terrain clear of the buildings' footprints, its model added to
    /// `models`; on a tile set finer than the level held, its trees then stand on the finest tiles.
    fn forests(
        &self,
        sections: &[ForestSection],
        terrain: &Terrain,
        (footprints, mut finest): (&[Footprint], Option<&mut FinestGround>),
        models: &mut Vec<Model>,
        warnings: &mut Vec<String>,
    ) -> Result<Vec<Instance>, SceneError> {
        let mut trees = Vec::new();
        for (i, f) in sections.iter().enumerate() {
            if !disc_touches_terrain(&terrain.heightmap, f.centre_m, f.radius_m) {
                // Nothing to place: the model is not built (a large one takes seconds).
                let [x, z] = f.centre_m;
                warnings.push(format!(
                    "[[forest]] {}: placed 0 of {} trees (its disc around ({x}, {z}) m is off the terrain)",
                    i + 1,
                    f.count
                ));
                continue;
            }
            let model = forest_model(self.base, f).map_err(|e| self.model_error(e))?;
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
            let mut placed =
                forest::place_forest(&terrain.heightmap, &params, index, &model, footprints);
            if let Some(ground) = finest.as_deref_mut() {
                on_tile_set::settle_trees(&mut placed, &model, ground)
                    .map_err(|e| self.parse_error(format!("[terrain] tiles: {e:#}")))?;
            }
            if f.count == 0 {
                warnings.push(format!("[[forest]] {}: count = 0 places no trees", i + 1));
            } else if (placed.len() as u32) < f.count {
                let [x, z] = f.centre_m;
                let why = if terrain.heightmap.height_at_world(x, z).is_none() {
                    format!("its centre ({x}, {z}) m is off the terrain")
                } else {
                    "the area is too small, steep or crowded".to_string()
                };
                warnings.push(format!(
                    "[[forest]] {}: placed {} of {} trees ({why})",
                    i + 1,
                    placed.len(),
                    f.count
                ));
            }
            trees.extend(placed);
            models.push(model);
        }
        Ok(trees)
    }

    /// The file's `[camera]`, else the camera path's first key.
    fn start_camera(
        &self,
        file: &SceneFile,
        terrain: &Terrain,
        camera_path: Option<&CameraPath>,
    ) -> Result<Option<camera_path::Key>, SceneError> {
        let Some(c) = &file.camera else {
            return Ok(camera_path.and_then(|p| p.keys.first().copied()));
        };
        let position_m = camera_path::resolve_position(
            c.position_m,
            c.ground_m,
            c.above_ground_m,
            &terrain.heightmap,
        )
        .map_err(|m| self.parse_error(format!("[camera]: {m}")))?;
        Ok(Some(camera_path::Key {
            t_s: 0.0,
            position_m,
            yaw_deg: c.yaw_deg,
            pitch_deg: c.pitch_deg,
        }))
    }
}

/// Every mover group, its model added to `models`.
fn add_movers(sections: &[MoverSection], models: &mut Vec<Model>) -> Vec<Mover> {
    let mut movers = Vec::new();
    for m in sections {
        let index = models.len() as u32;
        let kind_name = format!("{:?}", m.kind).to_lowercase();
        models.push(Model::new(
            &kind_name,
            ModelRole::Mover,
            LodChain::single(movers::mover_mesh(m.kind)),
        ));
        movers.extend(mover_group(m, index));
    }
    movers
}

/// The files a scene file names, itself first; a heightmap's sidecar where there is one (a local
/// tile set's index).
fn source_files(path: &Path, base: &Path, file: &SceneFile) -> Vec<PathBuf> {
    let mut files = vec![path.to_path_buf()];
    if let Some(heightmap) = &file.terrain.heightmap {
        let heightmap = base.join(heightmap);
        files.push(sidecar::sidecar_path(&heightmap));
        files.push(heightmap);
    }
    // A local set's index (a served one is not a file here).
    if let Some(tiles) = file.terrain.tiles.as_deref().filter(|t| !is_url(t)) {
        files.push(
            base.join(tiles)
                .join(crate::terrain::tiles::index::INDEX_FILE),
        );
    }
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
            Model::from_gltf(
                &name_of(&path),
                ModelRole::Tree,
                &path,
                &lod_refs,
                Some(f.foliage_levels),
            )?
        }
        (None, Some(p)) => {
            let params = TreeParams {
                kind: p.kind,
                seed: p.seed,
                target_triangles: p.triangles.unwrap_or(PAPER_TREE_TRIANGLES),
                height_m: p.height_m.unwrap_or(TreeParams::default().height_m),
            };
            Model::procedural_tree(
                &format!("procedural {:?} #{}", p.kind, p.seed),
                &params,
                f.foliage_levels,
            )
        }
        (None, None) => unreachable!("key_check: a forest has a model or procedural"),
    };
    if let Some(px) = f.impostor_below_px {
        model.impostor_below_px = (px > 0.0).then_some(px);
    }
    Ok(model)
}

/// Whether a forest's disc overlaps the terrain's data rectangle at all.
fn disc_touches_terrain(map: &Heightmap, [x, z]: [f64; 2], radius_m: f64) -> bool {
    let lo = map.origin_m();
    let hi = DVec2::new(lo.x, lo.z) + map.data_extent_m();
    let nearest = DVec2::new(x.clamp(lo.x, hi.x), z.clamp(lo.z, hi.y));
    nearest.distance(DVec2::new(x, z)) <= radius_m
}

/// A group's route, moved `lane` metres across (its lane).
fn mover_route(m: &MoverSection, lane: f64) -> Route {
    match (&m.waypoints, m.centre_m, m.radius_m) {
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
        // key_check gives every group one route; this only keeps the match whole.
        _ => Route::Loop(vec![DVec2::ZERO, DVec2::X]),
    }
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
            let route = mover_route(m, lane);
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
