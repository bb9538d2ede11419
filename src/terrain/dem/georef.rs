//! Where a grid's samples lie: its coordinate system, units and the affine step from sample to sample.

use glam::DVec2;

/// The kind of coordinate system a file declares.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Crs {
    /// Planar coordinates (UTM, a national grid, …) in a linear unit.
    Projected { epsg: Option<u16> },
    /// Longitude and latitude in degrees, on WGS84 or a datum close enough to it for distances
    /// (every common one: NAD83, ETRS89, GDA are within 1 m of WGS84's shape).
    Geographic { epsg: Option<u16> },
    /// The file gives a grid step but no coordinate system.
    Unknown,
}

/// A linear unit by name and size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearUnit {
    pub name: &'static str,
    pub metres: f64,
}

pub const METRE: LinearUnit = LinearUnit {
    name: "metre",
    metres: 1.0,
};
pub const FOOT: LinearUnit = LinearUnit {
    name: "foot",
    metres: 0.3048,
};
pub const US_SURVEY_FOOT: LinearUnit = LinearUnit {
    name: "US survey foot",
    metres: 1200.0 / 3937.0,
};

/// The EPSG linear unit codes GeoTIFF uses (GeoKeys ProjLinearUnits, VerticalUnits).
pub fn linear_unit_from_epsg(code: u16) -> Option<LinearUnit> {
    Some(match code {
        9001 => METRE,
        9002 => FOOT,
        9003 => US_SURVEY_FOOT,
        9036 => LinearUnit {
            name: "kilometre",
            metres: 1000.0,
        },
        9005 => LinearUnit {
            name: "Clarke's foot",
            metres: 0.304_797_265_4,
        },
        9014 => LinearUnit {
            name: "fathom",
            metres: 1.8288,
        },
        9030 => LinearUnit {
            name: "nautical mile",
            metres: 1852.0,
        },
        9035 => LinearUnit {
            name: "statute mile",
            metres: 1609.344,
        },
        _ => return None,
    })
}

/// A grid's georeference: sample (col, row) lies at `sample0 + (col·step.x, row·step.y)` in CRS units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Georef {
    pub crs: Crs,
    /// The horizontal unit of a projected (or unknown) CRS; geographic coordinates are degrees.
    pub unit: LinearUnit,
    /// The heights' unit where the file says (GeoTIFF VerticalUnitsGeoKey); `None`: not stated.
    pub vertical_unit: Option<LinearUnit>,
    /// CRS coordinates of the centre of sample (0, 0): x (easting or longitude), y (northing or latitude).
    pub sample0: DVec2,
    /// CRS units from a sample to the next column (x) and the next row (y; negative when row 0 is north).
    pub step: DVec2,
    /// The file's raster type: samples are points (PixelIsPoint) rather than cell areas.
    pub pixel_is_point: bool,
}

impl Georef {
    /// One line for `inspect` and the load summary, e.g. "EPSG:26915 (projected, metre)".
    pub fn crs_summary(&self) -> String {
        let code =
            |epsg: Option<u16>| epsg.map_or_else(|| "no EPSG code".into(), |e| format!("EPSG:{e}"));
        match self.crs {
            Crs::Projected { epsg } => format!("{} (projected, {})", code(epsg), self.unit.name),
            Crs::Geographic { epsg } => format!("{} (geographic, degrees)", code(epsg)),
            Crs::Unknown => format!("no coordinate system (cells read as {}s)", self.unit.name),
        }
    }

    /// CRS coordinates of the outer corners of the grid's cells: (west/left, north/top) and
    /// (east/right, south/bottom) for a north-up grid of `width × height` samples.
    pub fn bounds(&self, width: u32, height: u32) -> (DVec2, DVec2) {
        let last =
            self.sample0 + DVec2::new(f64::from(width) - 1.0, f64::from(height) - 1.0) * self.step;
        let half = self.step * 0.5;
        (self.sample0 - half, last + half)
    }
}
