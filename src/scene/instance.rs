//! Placed copies of models, and a uniform grid over them so frustum culling visits cells first: a cell
//! wholly inside the frustum accepts its instances untested, a cell outside rejects them all, so the
//! cost grows with the visible cells, not with the instance count.

use glam::{DVec2, DVec3, Quat, Vec3};

use super::model::Model;
use crate::mesh::Aabb;

/// One placed model: position of its origin (world metres), heading about +y, uniform scale, its
/// bounding sphere and its culling box in world space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Instance {
    pub model: u32,
    pub position_m: DVec3,
    pub yaw_rad: f32,
    pub scale: f32,
    pub sphere_centre_m: DVec3,
    pub sphere_radius_m: f32,
    /// Box around everything the instance can draw: every level, turned, and its impostor.
    pub box_min_m: DVec3,
    pub box_max_m: DVec3,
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
        let (box_min_m, box_max_m) = culling_box(model, position_m, yaw_rad, scale);
        Self {
            model: model_index,
            position_m,
            yaw_rad,
            scale,
            sphere_centre_m: position_m + centre.as_dvec3(),
            sphere_radius_m: model.bounding_radius() * scale,
            box_min_m,
            box_max_m,
        }
    }

    /// World-space box around everything the instance draws (tighter than the sphere's cube: a tree
    /// is taller than it is wide).
    pub fn box_m(&self) -> (DVec3, DVec3) {
        (self.box_min_m, self.box_max_m)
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

/// World box of a model-space box turned by `yaw_rad`, scaled and placed at `position_m` (empty
/// stays empty): the turned centre, and the half-extents through the rotation's absolute values —
/// the box of the eight turned corners without turning each (the frame-depth test boxes every
/// cluster of every tree it tests with this, each frame).
pub fn world_box(b: Aabb, position_m: DVec3, yaw_rad: f32, scale: f32) -> (DVec3, DVec3) {
    Placement::new(position_m, yaw_rad, scale).world_box(b)
}

/// An instance's turn, scale and place, made once to box many parts of it ([`world_box`]): the
/// turn's sine and cosine cost more than a box.
pub struct Placement {
    position_m: DVec3,
    rotation: Quat,
    x_axis: Vec3,
    z_axis: Vec3,
    scale: f32,
}

impl Placement {
    pub fn new(position_m: DVec3, yaw_rad: f32, scale: f32) -> Self {
        let rotation = Quat::from_rotation_y(yaw_rad);
        Self {
            position_m,
            rotation,
            x_axis: rotation * Vec3::X,
            z_axis: rotation * Vec3::Z,
            scale,
        }
    }

    /// The world box around model-space box `b` placed so (empty stays empty).
    pub fn world_box(&self, b: Aabb) -> (DVec3, DVec3) {
        if b.is_empty() {
            return (DVec3::INFINITY, DVec3::NEG_INFINITY);
        }
        let centre = self.position_m + (self.rotation * (b.centre() * self.scale)).as_dvec3();
        let half = (b.max - b.min) * (0.5 * self.scale.abs());
        let (x_axis, z_axis) = (self.x_axis, self.z_axis);
        let reach = Vec3::new(
            x_axis.x.abs() * half.x + z_axis.x.abs() * half.z,
            half.y,
            x_axis.z.abs() * half.x + z_axis.z.abs() * half.z,
        );
        // Slack for the rounding that turning each corner would have had instead.
        let reach = reach.as_dvec3() * (1.0 + 1e-6);
        (centre - reach, centre + reach)
    }
}

/// World box of the impostor's cards (every view's), turned, scaled and placed; a point where the
/// model has none.
fn impostor_box(model: &Model, position_m: DVec3, yaw_rad: f32, scale: f32) -> (DVec3, DVec3) {
    match model.impostor_cards() {
        Some(cards) => world_box(cards.bounds, position_m, yaw_rad, scale),
        None => (position_m, position_m),
    }
}

/// World box of what drawing `model` at `level` draws (`None`: its impostor), turned, scaled
/// and placed: tighter than the culling box, which holds every level and the impostor.
pub fn level_box(
    model: &Model,
    level: Option<usize>,
    position_m: DVec3,
    yaw_rad: f32,
    scale: f32,
) -> (DVec3, DVec3) {
    match level.map(|l| model.level_bounds.get(l).copied()) {
        None => impostor_box(model, position_m, yaw_rad, scale),
        Some(Some(b)) if !b.is_empty() => world_box(b, position_m, yaw_rad, scale),
        // A level the model lacks, or an empty one: the box of everything.
        Some(_) => culling_box(model, position_m, yaw_rad, scale),
    }
}

/// The box an instance is culled by: every level turned, and the impostor's cards, when the model
/// has them. An empty model is a point.
fn culling_box(model: &Model, position_m: DVec3, yaw_rad: f32, scale: f32) -> (DVec3, DVec3) {
    let b = model.levels_bounds;
    if b.is_empty() {
        return (position_m, position_m);
    }
    let (mut lo, mut hi) = world_box(b, position_m, yaw_rad, scale);
    if model.impostor_cards().is_some() {
        let (card_lo, card_hi) = impostor_box(model, position_m, yaw_rad, scale);
        lo = lo.min(card_lo);
        hi = hi.max(card_hi);
    }
    (lo, hi)
}

/// One grid cell: the box around its instances' culling boxes and its range in [`InstanceGrid::order`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridCell {
    pub min_m: DVec3,
    pub max_m: DVec3,
    pub first: u32,
    pub count: u32,
}

/// A square of up to [`BLOCK_CELLS`]² cells: the box around theirs, its range in
/// [`InstanceGrid::cells`] and how many instances they hold.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridBlock {
    pub min_m: DVec3,
    pub max_m: DVec3,
    pub first_cell: u32,
    pub cell_count: u32,
    pub instances: u32,
}

/// Cells per side of a [`GridBlock`]. Culling tests a block's box before its cells', so what lies
/// wholly outside the view or behind the occluders costs a test per block, not per instance.
pub const BLOCK_CELLS: i64 = 8;

/// Instances bucketed by the xz cell of their sphere centre (each cell's box holds its instances'
/// boxes), and cells grouped into blocks. Only non-empty cells and blocks are stored; a block's cells,
/// and a cell's instances, are contiguous.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct InstanceGrid {
    pub cell_size_m: f64,
    pub blocks: Vec<GridBlock>,
    pub cells: Vec<GridCell>,
    /// Instance indices, grouped by cell.
    pub order: Vec<u32>,
}

impl InstanceGrid {
    /// Builds a grid with cells of `cell_size_m` (about 8 instances per cell suits the forests here).
    pub fn build(instances: &[Instance], cell_size_m: f64) -> Self {
        let cell_size_m = cell_size_m.max(1.0);
        let cell_key = |i: &Instance| {
            let c = DVec2::new(i.sphere_centre_m.x, i.sphere_centre_m.z) / cell_size_m;
            (c.y.floor() as i64, c.x.floor() as i64)
        };
        let block_key = |(z, x): (i64, i64)| (z.div_euclid(BLOCK_CELLS), x.div_euclid(BLOCK_CELLS));
        let key = |i: &Instance| {
            let cell = cell_key(i);
            (block_key(cell), cell)
        };
        let mut order: Vec<u32> = (0..instances.len() as u32).collect();
        order.sort_by_key(|&i| key(&instances[i as usize]));
        let mut cells: Vec<GridCell> = Vec::new();
        let mut blocks: Vec<GridBlock> = Vec::new();
        let mut current = None;
        for (slot, &i) in order.iter().enumerate() {
            let inst = &instances[i as usize];
            let k = key(inst);
            if current.map(|c: ((i64, i64), (i64, i64))| c.0) != Some(k.0) {
                blocks.push(GridBlock {
                    min_m: DVec3::INFINITY,
                    max_m: DVec3::NEG_INFINITY,
                    first_cell: cells.len() as u32,
                    cell_count: 0,
                    instances: 0,
                });
            }
            if current != Some(k) {
                cells.push(GridCell {
                    min_m: DVec3::INFINITY,
                    max_m: DVec3::NEG_INFINITY,
                    first: slot as u32,
                    count: 0,
                });
                if let Some(block) = blocks.last_mut() {
                    block.cell_count += 1;
                }
            }
            current = Some(k);
            let (lo, hi) = inst.box_m();
            if let (Some(cell), Some(block)) = (cells.last_mut(), blocks.last_mut()) {
                cell.min_m = cell.min_m.min(lo);
                cell.max_m = cell.max_m.max(hi);
                cell.count += 1;
                block.min_m = block.min_m.min(lo);
                block.max_m = block.max_m.max(hi);
                block.instances += 1;
            }
        }
        Self {
            cell_size_m,
            blocks,
            cells,
            order,
        }
    }

    /// The cells of one block.
    pub fn block_cells(&self, block: &GridBlock) -> &[GridCell] {
        &self.cells[block.first_cell as usize..(block.first_cell + block.cell_count) as usize]
    }

    /// The instances of one cell.
    pub fn cell_instances(&self, cell: &GridCell) -> &[u32] {
        &self.order[cell.first as usize..(cell.first + cell.count) as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::lod::{FoliageLevels, LodChain, BUILT_FRACTIONS};
    use crate::mesh::tree_gen::{generate_tree, TreeParams};
    use crate::scene::model::ModelRole;

    /// The world corners of every view's impostor card of instance `i`.
    fn card_corners(model: &Model, i: &Instance) -> Vec<DVec3> {
        use crate::mesh::impostor_views::{view_basis, view_direction};
        let cards = model.impostor_cards().expect("a tree has cards");
        let mut corners = Vec::new();
        for (view, r) in cards.rects.iter().enumerate() {
            let (right, up) = view_basis(view_direction(view as u32));
            for (x, y) in [(r[0], r[2]), (r[1], r[2]), (r[0], r[3]), (r[1], r[3])] {
                corners.push(i.to_world(cards.centre + right * x + up * y));
            }
        }
        corners
    }

    #[test]
    fn a_world_box_is_the_box_of_the_turned_corners() {
        let b = Aabb {
            min: Vec3::new(-1.5, 0.2, -4.0),
            max: Vec3::new(3.0, 9.0, 0.5),
        };
        let position = DVec3::new(1000.0, 40.0, -2000.0);
        for yaw_deg in [0.0f32, 10.0, 45.0, 90.0, 135.0, 200.0, 333.0] {
            let yaw = yaw_deg.to_radians();
            let rotation = Quat::from_rotation_y(yaw);
            let (lo, hi) = world_box(b, position, yaw, 1.7);
            let (mut clo, mut chi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
            for i in 0..8 {
                let p = Vec3::new(
                    if i & 1 == 0 { b.min.x } else { b.max.x },
                    if i & 2 == 0 { b.min.y } else { b.max.y },
                    if i & 4 == 0 { b.min.z } else { b.max.z },
                );
                let w = position + (rotation * (p * 1.7)).as_dvec3();
                assert!(
                    w.cmpge(lo).all() && w.cmple(hi).all(),
                    "yaw {yaw_deg}: {w} outside"
                );
                (clo, chi) = (clo.min(w), chi.max(w));
            }
            assert!(
                (lo - clo).abs().max_element() < 1e-3,
                "yaw {yaw_deg}: {lo} vs {clo}"
            );
            assert!(
                (hi - chi).abs().max_element() < 1e-3,
                "yaw {yaw_deg}: {hi} vs {chi}"
            );
        }
        assert_eq!(
            world_box(Aabb::EMPTY, position, 0.3, 1.0),
            (DVec3::INFINITY, DVec3::NEG_INFINITY)
        );
    }

    #[test]
    fn a_level_box_holds_that_level_and_no_more_than_the_culling_box() {
        let mesh = generate_tree(&TreeParams {
            target_triangles: 4000,
            ..Default::default()
        });
        let model = Model::new(
            "tree",
            ModelRole::Tree,
            LodChain::simplified(mesh, &BUILT_FRACTIONS, FoliageLevels::BillboardClouds),
        );
        let position = DVec3::new(120.0, 35.0, -40.0);
        let mut tighter = 0;
        for yaw_deg in [0.0f32, 17.0, 45.0, 133.0, 260.0] {
            let yaw = yaw_deg.to_radians();
            let i = Instance::new(0, &model, position, yaw, 1.3);
            let (clo, chi) = i.box_m();
            for (l, level) in model.chain.levels.iter().enumerate() {
                let (lo, hi) = level_box(&model, Some(l), position, yaw, 1.3);
                let inside = |p: DVec3| p.cmpge(lo - 1e-4).all() && p.cmple(hi + 1e-4).all();
                for v in &level.mesh.vertices {
                    let p = i.to_world(Vec3::from(v.position));
                    assert!(
                        inside(p),
                        "level {l}, yaw {yaw_deg}: vertex {p} outside {lo}..{hi}"
                    );
                }
                assert!(lo.cmpge(clo - 1e-4).all() && hi.cmple(chi + 1e-4).all());
                tighter +=
                    usize::from((hi - lo).element_product() < 0.9 * (chi - clo).element_product());
            }
            // The impostor's: every view's card.
            let (lo, hi) = level_box(&model, None, position, yaw, 1.3);
            for p in card_corners(&model, &i) {
                assert!(p.cmpge(lo - 1e-4).all() && p.cmple(hi + 1e-4).all());
            }
        }
        assert!(tighter > 0, "no level box is tighter than the culling box");
    }

    #[test]
    fn the_culling_box_holds_every_level_and_the_impostor_and_is_lower_than_the_spheres_cube() {
        let mesh = generate_tree(&TreeParams {
            target_triangles: 4000,
            ..Default::default()
        });
        let model = Model::new(
            "tree",
            ModelRole::Tree,
            LodChain::simplified(mesh, &BUILT_FRACTIONS, FoliageLevels::ThinnedCards),
        );
        assert!(model.impostor_below_px.is_some());
        let position = DVec3::new(120.0, 35.0, -40.0);
        for yaw_deg in [0.0f32, 17.0, 45.0, 133.0, 260.0] {
            let yaw = yaw_deg.to_radians();
            let i = Instance::new(0, &model, position, yaw, 1.3);
            let (lo, hi) = i.box_m();
            let inside = |p: DVec3| p.cmpge(lo - 1e-4).all() && p.cmple(hi + 1e-4).all();
            for level in &model.chain.levels {
                for v in &level.mesh.vertices {
                    let p = i.to_world(Vec3::from(v.position));
                    assert!(inside(p), "yaw {yaw_deg}: vertex {p} outside {lo}..{hi}");
                }
            }
            // The impostor's cards, one per view.
            for p in card_corners(&model, &i) {
                assert!(inside(p), "impostor corner {p} outside {lo}..{hi}");
            }
            // Tighter than the sphere's cube where it matters for a tree: its height.
            let (slo, shi) = {
                let r = DVec3::splat(f64::from(i.sphere_radius_m));
                (i.sphere_centre_m - r, i.sphere_centre_m + r)
            };
            assert!(
                hi.y - lo.y < 0.8 * (shi.y - slo.y),
                "{lo}..{hi} against {slo}..{shi}"
            );
        }
    }

    #[test]
    fn grid_blocks_hold_their_cells_and_every_instance_is_in_one_cell() {
        let mesh = generate_tree(&TreeParams {
            target_triangles: 500,
            ..Default::default()
        });
        let model = Model::new("tree", ModelRole::Tree, LodChain::single(mesh));
        let mut rng = crate::rng::Rng::new(5);
        // Negative and positive coordinates, so blocks straddle the origin's cell rows.
        let trees: Vec<Instance> = (0..3000)
            .map(|_| {
                let p = DVec3::new(
                    rng.range_f64(-900.0, 700.0),
                    rng.range_f64(0.0, 50.0),
                    rng.range_f64(-600.0, 800.0),
                );
                Instance::new(0, &model, p, 0.0, 1.0)
            })
            .collect();
        let grid = InstanceGrid::build(&trees, 20.0);
        let contains =
            |lo: DVec3, hi: DVec3, (a, b): (DVec3, DVec3)| a.cmpge(lo).all() && b.cmple(hi).all();
        let mut seen = vec![0u32; trees.len()];
        let mut cells_seen = 0;
        for block in &grid.blocks {
            let cells = grid.block_cells(block);
            assert!(cells.len() as i64 <= BLOCK_CELLS * BLOCK_CELLS);
            assert_eq!(cells.iter().map(|c| c.count).sum::<u32>(), block.instances);
            // A block spans at most BLOCK_CELLS cells a side (plus the instances' reach).
            let reach = 2.0 * f64::from(trees[0].sphere_radius_m);
            let extent = BLOCK_CELLS as f64 * grid.cell_size_m + reach;
            assert!(block.max_m.x - block.min_m.x <= extent);
            assert!(block.max_m.z - block.min_m.z <= extent);
            for cell in cells {
                assert!(contains(block.min_m, block.max_m, (cell.min_m, cell.max_m)));
                for &i in grid.cell_instances(cell) {
                    assert!(contains(cell.min_m, cell.max_m, trees[i as usize].box_m()));
                    seen[i as usize] += 1;
                }
            }
            cells_seen += cells.len();
        }
        assert_eq!(cells_seen, grid.cells.len());
        assert!(
            seen.iter().all(|&n| n == 1),
            "an instance in no cell or in two"
        );
        assert!(grid.blocks.len() > 4 && grid.blocks.len() < grid.cells.len() / 4);
    }

    #[test]
    fn an_empty_model_is_culled_as_a_point() {
        let model = Model::new(
            "empty",
            ModelRole::Building,
            LodChain::single(crate::mesh::Mesh::default()),
        );
        let p = DVec3::new(1.0, 2.0, 3.0);
        let i = Instance::new(0, &model, p, 0.3, 2.0);
        assert_eq!(i.box_m(), (p, p));
    }
}
