//! Placed copies of models, and a uniform grid over them so frustum culling visits cells first: a cell
//! wholly inside the frustum accepts its instances untested, a cell outside rejects them all, so the
//! cost grows with the visible cells, not with the instance count.

use glam::{DVec2, DVec3, Quat, Vec3};

use super::model::Model;

/// One placed model: position of its origin (world metres), heading about +y, uniform scale, and its
/// bounding sphere in world space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Instance {
    pub model: u32,
    pub position_m: DVec3,
    pub yaw_rad: f32,
    pub scale: f32,
    pub sphere_centre_m: DVec3,
    pub sphere_radius_m: f32,
}

impl Instance {
    pub fn new(
        model_index: u32,
        model: &Model,
        position_m: DVec3,
        yaw_rad: f32,
        scale: f32,
    ) -> Self {
        let rotation = Quat::from_rotation_y(yaw_rad);
        let centre = rotation * (model.bounds_centre() * scale);
        Self {
            model: model_index,
            position_m,
            yaw_rad,
            scale,
            sphere_centre_m: position_m + centre.as_dvec3(),
            sphere_radius_m: model.bounding_radius() * scale,
        }
    }

    /// World-space box around the bounding sphere.
    pub fn box_m(&self) -> (DVec3, DVec3) {
        let r = DVec3::splat(f64::from(self.sphere_radius_m));
        (self.sphere_centre_m - r, self.sphere_centre_m + r)
    }

    /// Rotation and scale applied to model-space points.
    pub fn rotation(&self) -> Quat {
        Quat::from_rotation_y(self.yaw_rad)
    }

    /// A model-space point in world space.
    pub fn to_world(&self, p: Vec3) -> DVec3 {
        self.position_m + (self.rotation() * (p * self.scale)).as_dvec3()
    }
}

/// One grid cell: the box around its instances' spheres and its range in [`InstanceGrid::order`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridCell {
    pub min_m: DVec3,
    pub max_m: DVec3,
    pub first: u32,
    pub count: u32,
}

/// Instances bucketed by the xz cell of their sphere centre. Only non-empty cells are stored.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct InstanceGrid {
    pub cell_size_m: f64,
    pub cells: Vec<GridCell>,
    /// Instance indices, grouped by cell.
    pub order: Vec<u32>,
}

impl InstanceGrid {
    /// Builds a grid with cells of `cell_size_m` (about 8 instances per cell suits the forests here).
    pub fn build(instances: &[Instance], cell_size_m: f64) -> Self {
        let cell_size_m = cell_size_m.max(1.0);
        let key = |i: &Instance| {
            let c = DVec2::new(i.sphere_centre_m.x, i.sphere_centre_m.z) / cell_size_m;
            (c.y.floor() as i64, c.x.floor() as i64)
        };
        let mut order: Vec<u32> = (0..instances.len() as u32).collect();
        order.sort_by_key(|&i| key(&instances[i as usize]));
        let mut cells: Vec<GridCell> = Vec::new();
        let mut current = None;
        for (slot, &i) in order.iter().enumerate() {
            let inst = &instances[i as usize];
            let (lo, hi) = inst.box_m();
            let k = key(inst);
            match cells.last_mut() {
                Some(cell) if current == Some(k) => {
                    cell.min_m = cell.min_m.min(lo);
                    cell.max_m = cell.max_m.max(hi);
                    cell.count += 1;
                }
                _ => {
                    current = Some(k);
                    cells.push(GridCell {
                        min_m: lo,
                        max_m: hi,
                        first: slot as u32,
                        count: 1,
                    });
                }
            }
        }
        Self {
            cell_size_m,
            cells,
            order,
        }
    }

    /// The instances of one cell.
    pub fn cell_instances(&self, cell: &GridCell) -> &[u32] {
        &self.order[cell.first as usize..(cell.first + cell.count) as usize]
    }
}
