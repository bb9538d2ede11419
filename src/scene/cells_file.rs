//! Hand-authored cells and portals for a building whose model has no room volumes (the temple): a
//! TOML file of boxes in the model's own space (metres, y up), placed with the building.
//!
//! ```toml
//! [[cell]]
//! name = "courtyard"
//! box = [[-33.5, 1.75, -33.4], [26.4, 31.0, 33.4]]
//!
//! [[portal]]
//! name = "over the south wall"
//! cell = "courtyard"          # joined to `to`, the outdoors when left out
//! face = "+z"                 # the cell face it opens: entered from outside that face only
//! box = [[-38.5, 8.0, 33.4], [31.5, 31.0, 38.5]]
//!
//! [[unknown]]                 # where a camera is in no cell (inside the walls): portal culling is off
//! box = [[-38.5, 0.0, -38.5], [31.5, 9.5, 38.5]]
//! ```
//!
//! What makes a file correct: every opaque-free line of sight into a cell from outside it crosses one
//! of its portals (checked by ray casts over the model in `tests/cells_file.rs`), each cell box lies
//! inside its walls, and the `unknown` boxes cover the walls' thickness on both sides of the cell
//! boundary, so a camera is never "in the courtyard" while standing outside its wall or the reverse.

use std::collections::HashMap;
use std::path::Path;

use glam::DVec3;
use serde::Deserialize;

use super::cpg::{world_aabb as world_box, Cell, Cpg, Entry, Portal, OUTDOORS};
use super::instance::Instance;
use crate::mesh::Aabb;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CellsFile {
    #[serde(default)]
    cell: Vec<CellSection>,
    #[serde(default)]
    portal: Vec<PortalSection>,
    #[serde(default)]
    unknown: Vec<BoxSection>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CellSection {
    name: String,
    #[serde(rename = "box")]
    bounds: [[f64; 3]; 2],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PortalSection {
    name: String,
    cell: String,
    to: Option<String>,
    face: Option<String>,
    #[serde(rename = "box")]
    bounds: [[f64; 3]; 2],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct BoxSection {
    #[serde(rename = "box")]
    bounds: [[f64; 3]; 2],
}

/// A box as given: finite, min ≤ max on every axis.
fn model_box(b: &[[f64; 3]; 2], what: &str) -> Result<Aabb, String> {
    let (lo, hi) = (DVec3::from_array(b[0]), DVec3::from_array(b[1]));
    if !(lo.is_finite() && hi.is_finite()) {
        return Err(format!("{what}: box corners must be finite numbers"));
    }
    if lo.cmpgt(hi).any() {
        return Err(format!(
            "{what}: box [{:?}, {:?}] has min above max",
            b[0], b[1]
        ));
    }
    Ok(Aabb {
        min: lo.as_vec3(),
        max: hi.as_vec3(),
    })
}

/// Unit outward normal of a face named `+x`, `-x`, `+y`, `-y`, `+z` or `-z`.
fn face_normal(face: &str) -> Option<DVec3> {
    Some(match face {
        "+x" => DVec3::X,
        "-x" => DVec3::NEG_X,
        "+y" => DVec3::Y,
        "-y" => DVec3::NEG_Y,
        "+z" => DVec3::Z,
        "-z" => DVec3::NEG_Z,
        _ => return None,
    })
}

impl Cpg {
    /// Adds a building's cells and portals from a cells file; returns, per part of `mesh`, the cell
    /// it lies wholly inside (`None`: it crosses a cell boundary, and is always drawn).
    pub fn add_cells_file(
        &mut self,
        mesh: &crate::mesh::Mesh,
        instance: &Instance,
        cells_file: &Path,
    ) -> Result<Vec<Option<usize>>, String> {
        let at = |m: String| format!("{}: {m}", cells_file.display());
        let text =
            std::fs::read_to_string(cells_file).map_err(|e| at(format!("cannot read: {e}")))?;
        let file: CellsFile =
            toml::from_str(&text).map_err(|e| at(super::file::toml_error(&text, &e)))?;
        if file.cell.is_empty() {
            return Err(at(
                "no [[cell]]: a cells file needs at least one cell".into()
            ));
        }
        // Faces stay axis-aligned only under quarter turns (other yaws would grow the boxes).
        let quarters = f64::from(instance.yaw_rad) / std::f64::consts::FRAC_PI_2;
        if (quarters - quarters.round()).abs() > 1e-4
            && file.portal.iter().any(|p| p.face.is_some())
        {
            return Err(at(
                "portal faces need the building's yaw_deg to be a multiple of 90".into(),
            ));
        }
        let first_cell = self.cells.len();
        let mut by_name: HashMap<&str, usize> = HashMap::from([("outdoors", OUTDOORS)]);
        for (i, c) in file.cell.iter().enumerate() {
            let b =
                model_box(&c.bounds, &format!("[[cell]] {} ({})", i + 1, c.name)).map_err(at)?;
            if by_name.insert(c.name.as_str(), self.cells.len()).is_some() {
                return Err(at(format!(
                    "[[cell]] {}: the name {:?} is used twice",
                    i + 1,
                    c.name
                )));
            }
            self.cells.push(Cell {
                name: c.name.clone(),
                boxes: vec![world_box(instance, b)],
            });
        }
        let cell_named = |name: &str, what: &str| {
            by_name.get(name).copied().ok_or_else(|| {
                at(format!(
                    "{what}: no cell named {name:?} (cells: outdoors and those in [[cell]])"
                ))
            })
        };
        for (i, p) in file.portal.iter().enumerate() {
            let what = format!("[[portal]] {} ({})", i + 1, p.name);
            let b = world_box(instance, model_box(&p.bounds, &what).map_err(at)?);
            let a = cell_named(&p.cell, &what)?;
            let other = cell_named(p.to.as_deref().unwrap_or("outdoors"), &what)?;
            if a == other {
                return Err(at(format!("{what}: joins {:?} to itself", p.cell)));
            }
            let entry = match &p.face {
                None => None,
                Some(face) => {
                    let n = face_normal(face).ok_or_else(|| {
                        at(format!(
                            "{what}: face {face:?} is not one of +x -x +y -y +z -z"
                        ))
                    })?;
                    if a == OUTDOORS {
                        return Err(at(format!(
                            "{what}: the outdoors has no faces; name the cell as `cell`"
                        )));
                    }
                    // The model-space face, turned with the building (a quarter turn maps faces to faces).
                    let world_n = instance.rotation().as_dquat() * n;
                    let (lo, hi) = self.cells[a].boxes[0];
                    let corner = DVec3::select(world_n.cmpgt(DVec3::ZERO), hi, lo);
                    Some(Entry {
                        cell: a,
                        normal: world_n,
                        offset: world_n.dot(corner),
                    })
                }
            };
            self.portals.push(Portal {
                name: p.name.clone(),
                cells: [a, other],
                min_m: b.0,
                max_m: b.1,
                entry,
            });
        }
        for (i, u) in file.unknown.iter().enumerate() {
            let b = model_box(&u.bounds, &format!("[[unknown]] {}", i + 1)).map_err(at)?;
            self.enclosures.push(world_box(instance, b));
        }
        Ok(self.cell_of_each_part(mesh, instance, first_cell))
    }
}
