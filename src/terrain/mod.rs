//! Terrain: heightmap ingest, the quadtree LOD pyramid and per-frame node selection. CPU only.

pub mod ambient_reference;
pub mod dem;
pub mod detail;
pub mod heightmap;
pub mod imagery;
pub mod normals;
pub mod pyramid;
pub mod resample;
pub mod select;
pub mod sun_shadow;
pub mod tiles;

use std::sync::Arc;

use heightmap::Heightmap;
use pyramid::Pyramid;
use tiles::stream::StreamedTerrain;

/// A loaded terrain: its samples, its pyramid and what it is.
#[derive(Clone, Debug)]
pub struct Terrain {
    /// The samples the CPU works on (placement, collisions, shadows, culling). For a streamed
    /// terrain, a coarse level of its tile set held whole.
    pub heightmap: Heightmap,
    pub pyramid: Pyramid,
    /// Drawn from this tile set as it streams, not from `heightmap`.
    pub stream: Option<Arc<StreamedTerrain>>,
    /// What the data is, shown to the user (e.g. "real DEM: Jacksboro fault, USGS 3″").
    pub label: String,
    /// An orthophoto draped over the ground, if the scene or command line gives one.
    pub imagery: Option<std::sync::Arc<imagery::Imagery>>,
}

impl Terrain {
    pub fn new(heightmap: Heightmap, label: impl Into<String>) -> Self {
        let pyramid = Pyramid::build(&heightmap);
        Self {
            heightmap,
            pyramid,
            label: label.into(),
            imagery: None,
            stream: None,
        }
    }

    /// Draws an in-memory terrain in patches of `patch_cells` (a power of two, capped at the map's
    /// cells), rebuilding the pyramid if it has another size; returns the patch size drawn. A
    /// streamed terrain keeps the size its tile set was written with.
    pub fn use_patch_cells(&mut self, patch_cells: u32) -> u32 {
        if self.stream.is_none() {
            let wanted = Pyramid::patch_cells_for(self.heightmap.side(), patch_cells);
            if wanted != self.pyramid.patch_cells() {
                self.pyramid = Pyramid::build_with_patch(&self.heightmap, wanted);
            }
        }
        self.drawn_pyramid().patch_cells()
    }

    /// The pyramid the terrain is drawn from: the tile set's when streamed (full resolution), else
    /// the heightmap's.
    pub fn drawn_pyramid(&self) -> &Pyramid {
        match &self.stream {
            Some(s) => &s.set.pyramid,
            None => &self.pyramid,
        }
    }

    /// The ground under world (x, z): a streamed terrain's finest loaded tile there, else the
    /// heightmap's; `None` off the data or over null.
    pub fn ground_height_m(&self, x_m: f64, z_m: f64) -> Option<f64> {
        self.stream
            .as_ref()
            .and_then(|s| s.height_at(x_m, z_m))
            .or_else(|| self.heightmap.height_at_world(x_m, z_m))
    }

    /// World box of a node of [`Terrain::drawn_pyramid`]; `None` where it holds no data.
    pub fn node_aabb(&self, id: pyramid::NodeId) -> Option<(glam::DVec3, glam::DVec3)> {
        match &self.stream {
            Some(s) => s.set.pyramid.world_aabb(&s.frame, id),
            None => self.pyramid.world_aabb(&self.heightmap, id),
        }
    }

    /// World box of a selected node's triangles as drawn: [`Terrain::node_aabb`], its heights
    /// widened where stitching lays an edge on a T-junction (a neighbour so much coarser that its
    /// cell is wider than this node: the edge's heights are then interpolated between two samples
    /// of that cell, outside this node but inside its ancestor of the cell's size).
    pub fn drawn_node_aabb(
        &self,
        node: &select::SelectedNode,
    ) -> Option<(glam::DVec3, glam::DVec3)> {
        let (mut lo, mut hi) = self.node_aabb(node.id)?;
        let patch = self.drawn_pyramid().patch_cells();
        let coarsest = node.neighbour_coarser_by.into_iter().max().unwrap_or(0);
        // The neighbour's cell is 2^k of this node's strides: wider than the node when 2^k > patch.
        let up = coarsest.saturating_sub(patch.ilog2()).min(node.id.depth);
        if up > 0 {
            let ancestor = pyramid::NodeId {
                depth: node.id.depth - up,
                x: node.id.x >> up,
                z: node.id.z >> up,
            };
            if let Some((a_lo, a_hi)) = self.node_aabb(ancestor) {
                lo.y = lo.y.min(a_lo.y);
                hi.y = hi.y.max(a_hi.y);
            }
        }
        Some((lo, hi))
    }

    /// What `render` and `view` print after loading: the heightmap's summary and notes, then the
    /// imagery's.
    pub fn load_report(&self) -> Vec<String> {
        let mut lines = self.heightmap.load_report();
        if let Some(i) = &self.imagery {
            lines.push(format!(
                "imagery: {} ({}×{} texels) over x {:.1} .. {:.1} m, z {:.1} .. {:.1} m ({:.2} × {:.2} m per texel)",
                i.path.display(),
                i.width,
                i.height,
                i.min_m.x,
                i.max_m.x,
                i.min_m.y,
                i.max_m.y,
                (i.max_m.x - i.min_m.x) / f64::from(i.width),
                (i.max_m.y - i.min_m.y) / f64::from(i.height)
            ));
            lines.extend(i.notes.iter().cloned());
        }
        lines
    }

    /// Triangles drawn when every leaf is drawn (the full-resolution count the LOD is compared with).
    pub fn full_resolution_triangles(&self) -> u64 {
        let pyramid = self.drawn_pyramid();
        let leaves = 1u64 << (2 * pyramid.leaf_depth());
        leaves * 2 * u64::from(pyramid.patch_cells()).pow(2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_node_on_a_t_junction_takes_its_ancestors_heights() {
        // 64 cells a side in patches of 4: leaves at depth 4, 4 samples wide. A spike inside
        // the depth-3 node (0, 0) but outside its leaf (1, 0).
        let map = heightmap::test_map(65, |x, z| if (x, z) == (6, 7) { 100.0 } else { 0.0 });
        let mut terrain = Terrain::new(map, "test");
        assert_eq!(terrain.use_patch_cells(4), 4);
        let node = |coarser: u32| select::SelectedNode {
            id: pyramid::NodeId {
                depth: 4,
                x: 1,
                z: 0,
            },
            error_px: 0.0,
            neighbour_coarser_by: [coarser, 0, 0, 0],
            min_height_m: 0.0,
            distance_m: 0.0,
        };
        let own = terrain.node_aabb(node(0).id).expect("data");
        assert_eq!(terrain.drawn_node_aabb(&node(0)), Some(own));
        // A neighbour 2 levels coarser has cells 4 strides wide, the node's width: no T-junction.
        assert_eq!(terrain.drawn_node_aabb(&node(2)), Some(own));
        // 3 levels: 8 strides, wider than the node; its edge is interpolated inside the ancestor.
        let (lo, hi) = terrain.drawn_node_aabb(&node(3)).expect("data");
        assert_eq!(
            (lo.x, lo.z, hi.x, hi.z),
            (own.0.x, own.0.z, own.1.x, own.1.z)
        );
        assert!(own.1.y < 100.0 && hi.y >= 100.0, "{own:?} → {hi}");
    }
}
