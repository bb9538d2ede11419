//! The cell-and-portal graph (CPG): rooms (cells) as boxes, openings (portals) as boxes joining two
//! cells, and the outdoors as cell 0. Built for a building from its IFC parts: `IfcSpace` volumes are
//! the cells, doors and windows listed in the building's portals file are the portals (an opening
//! listing one room leads outdoors), a stair joins every room it comes near, and rooms whose volumes
//! touch are joined through their shared face (an open doorway). A building without room volumes (the
//! temple) has its cells drawn by hand instead (`cells_file`). World metres.

use std::collections::HashMap;
use std::path::Path;

use glam::{DVec3, Vec3};

use super::instance::Instance;
use crate::mesh::{Aabb, Mesh, Part};

/// The outdoors.
pub const OUTDOORS: usize = 0;
/// Openings are grown by this much on every side (window frames sit mid-wall; the hole is as wide).
const PORTAL_MARGIN_M: f64 = 0.15;
/// Room volumes closer than this touch (no wall between them).
const TOUCH_M: f64 = 0.05;
/// A part this far outside a cell's box still counts as inside it (models' floors sit on the box).
const PART_SLACK_M: f64 = 0.1;
/// A stair joins rooms within this distance of its box.
const STAIR_REACH_M: f64 = 0.5;

#[derive(Clone, Debug, PartialEq)]
pub struct Cell {
    pub name: String,
    /// The cell's volume (empty for the outdoors).
    pub boxes: Vec<(DVec3, DVec3)>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Portal {
    pub name: String,
    pub cells: [usize; 2],
    pub min_m: DVec3,
    pub max_m: DVec3,
    /// For a portal in a face of a convex cell: a line of sight enters the cell through it only
    /// from outside that face (`None`: from anywhere).
    pub entry: Option<Entry>,
}

/// The face a portal opens in: the cell, the face's outward normal and `normal · x` on the face.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Entry {
    pub cell: usize,
    pub normal: DVec3,
    pub offset: f64,
}

impl Entry {
    /// True when an eye at `eye_m` can look into the cell through this face (on it counts).
    pub fn admits(&self, eye_m: DVec3) -> bool {
        self.normal.dot(eye_m) >= self.offset - FACE_TOLERANCE_M
    }
}

/// An eye this close inside a portal's face still counts as outside it (rounding of the boxes).
const FACE_TOLERANCE_M: f64 = 1e-3;

/// Where a point is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Location {
    Cell(usize),
    /// Inside a building but in no cell (a wall, the attic): portal culling must not be used.
    Unknown,
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct Cpg {
    pub cells: Vec<Cell>,
    pub portals: Vec<Portal>,
    /// Whole-building boxes: outside all of them is outdoors.
    pub enclosures: Vec<(DVec3, DVec3)>,
}

fn contains(b: &(DVec3, DVec3), p: DVec3) -> bool {
    p.cmpge(b.0).all() && p.cmple(b.1).all()
}

impl Cpg {
    pub fn new() -> Self {
        Self {
            cells: vec![Cell {
                name: "outdoors".into(),
                boxes: Vec::new(),
            }],
            ..Self::default()
        }
    }

    pub fn locate(&self, p: DVec3) -> Location {
        for (i, c) in self.cells.iter().enumerate().skip(1) {
            if c.boxes.iter().any(|b| contains(b, p)) {
                return Location::Cell(i);
            }
        }
        if self.enclosures.iter().any(|b| contains(b, p)) {
            Location::Unknown
        } else {
            Location::Cell(OUTDOORS)
        }
    }

    /// Adds a building's cells and portals from its parts and portals file; returns, per part of
    /// `mesh`, the cell it lies wholly inside (`None`: it spans cells, like walls, and is always drawn).
    pub fn add_ifc_building(
        &mut self,
        mesh: &Mesh,
        instance: &Instance,
        portals_file: &Path,
    ) -> Result<Vec<Option<usize>>, String> {
        let text = std::fs::read_to_string(portals_file)
            .map_err(|e| format!("{}: cannot read: {e}", portals_file.display()))?;
        let openings: HashMap<String, Vec<String>> = serde_json::from_str(&text).map_err(|e| {
            format!(
                "{}: not a portals file ({{\"opening\": [rooms]}}): {e}",
                portals_file.display()
            )
        })?;
        let world_box = |p: &Part| part_world_box(mesh, p, instance);
        let id = |name: &str| name.split(':').next().unwrap_or(name).to_string();
        let first_cell = self.cells.len();
        let mut cell_of_id: HashMap<String, usize> = HashMap::new();
        for p in mesh.parts.iter().filter(|p| p.name.starts_with("IfcSpace")) {
            cell_of_id.insert(id(&p.name), self.cells.len());
            self.cells.push(Cell {
                name: p.name.clone(),
                boxes: vec![world_box(p)],
            });
        }
        if self.cells.len() == first_cell {
            return Err(format!(
                "{}: the model has no IfcSpace parts to make cells from",
                portals_file.display()
            ));
        }
        let part_by_id: HashMap<String, &Part> =
            mesh.parts.iter().map(|p| (id(&p.name), p)).collect();
        let grow = DVec3::splat(PORTAL_MARGIN_M);
        let mut names: Vec<&String> = openings.keys().collect();
        names.sort();
        for opening in names {
            let rooms = &openings[opening];
            let part = part_by_id.get(&id(opening)).ok_or_else(|| {
                format!(
                    "{}: opening {opening} is not a part of the model",
                    portals_file.display()
                )
            })?;
            let mut cells = Vec::new();
            for r in rooms {
                let c = cell_of_id.get(&id(r)).ok_or_else(|| {
                    format!(
                        "{}: room {r} of {opening} is not an IfcSpace of the model",
                        portals_file.display()
                    )
                })?;
                cells.push(*c);
            }
            let pair = match cells[..] {
                [a] => [a, OUTDOORS],
                [a, b] => [a, b],
                _ => {
                    return Err(format!(
                        "{}: {opening} must join one or two rooms",
                        portals_file.display()
                    ))
                }
            };
            let (lo, hi) = world_box(part);
            self.portals.push(Portal {
                name: opening.clone(),
                cells: pair,
                min_m: lo - grow,
                max_m: hi + grow,
                entry: None,
            });
        }
        self.add_stair_portals(mesh, instance, first_cell);
        self.add_touching_room_portals(first_cell);
        let bounds = world_aabb(instance, mesh.bounds());
        self.enclosures.push((bounds.0 - grow, bounds.1 + grow));
        Ok(self.cell_of_each_part(mesh, instance, first_cell))
    }

    /// Stairs join every room (from `first_cell` on) they come near: the stairwell is an opening
    /// no file lists.
    fn add_stair_portals(&mut self, mesh: &Mesh, instance: &Instance, first_cell: usize) {
        for p in mesh.parts.iter().filter(|p| p.name.starts_with("IfcStair")) {
            let (lo, hi) = part_world_box(mesh, p, instance);
            let reach = DVec3::splat(STAIR_REACH_M);
            let near: Vec<usize> = (first_cell..self.cells.len())
                .filter(|&c| {
                    self.cells[c]
                        .boxes
                        .iter()
                        .any(|b| b.0.cmple(hi + reach).all() && b.1.cmpge(lo - reach).all())
                })
                .collect();
            for (i, &a) in near.iter().enumerate() {
                for &b in &near[i + 1..] {
                    self.portals.push(Portal {
                        name: p.name.clone(),
                        cells: [a, b],
                        min_m: lo - reach,
                        max_m: hi + reach,
                        entry: None,
                    });
                }
            }
        }
    }

    /// Rooms (from `first_cell` on) whose volumes touch have no wall between them (an open
    /// doorway): the shared face is a portal no file lists.
    fn add_touching_room_portals(&mut self, first_cell: usize) {
        let grow = DVec3::splat(PORTAL_MARGIN_M);
        for a in first_cell..self.cells.len() {
            for b in a + 1..self.cells.len() {
                let (ba, bb) = (self.cells[a].boxes[0], self.cells[b].boxes[0]);
                let lo = ba.0.max(bb.0);
                let hi = ba.1.min(bb.1);
                if (lo - hi).max_element() <= TOUCH_M {
                    self.portals.push(Portal {
                        name: format!("open {} / {}", self.cells[a].name, self.cells[b].name),
                        cells: [a, b],
                        min_m: lo.min(hi) - grow,
                        max_m: hi.max(lo) + grow,
                        entry: None,
                    });
                }
            }
        }
    }

    /// Per part of `mesh`, the first cell from `first_cell` on whose box holds the part wholly (give
    /// or take [`PART_SLACK_M`]); `None`: the part crosses a cell boundary.
    pub(super) fn cell_of_each_part(
        &self,
        mesh: &Mesh,
        instance: &Instance,
        first_cell: usize,
    ) -> Vec<Option<usize>> {
        let slack = DVec3::splat(PART_SLACK_M);
        mesh.parts
            .iter()
            .map(|p| {
                let (lo, hi) = part_world_box(mesh, p, instance);
                (first_cell..self.cells.len()).find(|&c| {
                    self.cells[c]
                        .boxes
                        .iter()
                        .any(|b| lo.cmpge(b.0 - slack).all() && hi.cmple(b.1 + slack).all())
                })
            })
            .collect()
    }
}

/// World box of one part of a mesh under an instance's yaw and scale.
fn part_world_box(mesh: &Mesh, part: &Part, instance: &Instance) -> (DVec3, DVec3) {
    let mut b = Aabb::EMPTY;
    let range = part.first_index as usize..(part.first_index + part.index_count) as usize;
    for &i in &mesh.indices[range] {
        b.include(Vec3::from_array(mesh.vertices[i as usize].position));
    }
    world_aabb(instance, b)
}

/// World box of a model-space box under an instance's yaw and scale.
pub(super) fn world_aabb(instance: &Instance, b: Aabb) -> (DVec3, DVec3) {
    super::instance::world_box(b, instance.position_m, instance.yaw_rad, instance.scale)
}
