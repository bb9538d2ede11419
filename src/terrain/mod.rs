//! Terrain: heightmap ingest, the quadtree LOD pyramid and per-frame node selection. CPU only.

pub mod ambient_reference;
pub mod detail;
pub mod heightmap;
pub mod normals;
pub mod pyramid;
pub mod resample;
pub mod select;
pub mod sun_shadow;

use heightmap::Heightmap;
use pyramid::Pyramid;

/// A loaded terrain: its samples, its pyramid and what it is.
#[derive(Clone, Debug)]
pub struct Terrain {
    pub heightmap: Heightmap,
    pub pyramid: Pyramid,
    /// What the data is, shown to the user (e.g. "real DEM: Jacksboro fault, USGS 3″").
    pub label: String,
}

impl Terrain {
    pub fn new(heightmap: Heightmap, label: impl Into<String>) -> Self {
        let pyramid = Pyramid::build(&heightmap);
        Self {
            heightmap,
            pyramid,
            label: label.into(),
        }
    }

    /// Triangles drawn when every leaf is drawn (the full-resolution count the LOD is compared with).
    pub fn full_resolution_triangles(&self) -> u64 {
        let leaves = 1u64 << (2 * self.pyramid.leaf_depth());
        leaves * 2 * u64::from(self.pyramid.patch_cells()).pow(2)
    }
}
