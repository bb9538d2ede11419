//! Distances on the WGS84 ellipsoid for geographic grids: the meridian arc (north–south) and the
//! radius of a parallel (east–west). Closed forms and a series accurate to well under a millimetre.

const A: f64 = 6_378_137.0;
const F: f64 = 1.0 / 298.257_223_563;
const E2: f64 = F * (2.0 - F);

/// Radius of the parallel at latitude `lat_deg`: metres per radian of longitude.
pub fn parallel_radius_m(lat_deg: f64) -> f64 {
    let phi = lat_deg.to_radians();
    let n = A / (1.0 - E2 * phi.sin().powi(2)).sqrt();
    n * phi.cos()
}

/// Distance along the meridian from the equator to latitude `lat_deg`, metres (negative south).
pub fn meridian_arc_m(lat_deg: f64) -> f64 {
    let phi = lat_deg.to_radians();
    let (e4, e6) = (E2 * E2, E2 * E2 * E2);
    A * ((1.0 - E2 / 4.0 - 3.0 * e4 / 64.0 - 5.0 * e6 / 256.0) * phi
        - (3.0 * E2 / 8.0 + 3.0 * e4 / 32.0 + 45.0 * e6 / 1024.0) * (2.0 * phi).sin()
        + (15.0 * e4 / 256.0 + 45.0 * e6 / 1024.0) * (4.0 * phi).sin()
        - (35.0 * e6 / 3072.0) * (6.0 * phi).sin())
}

/// East–west and north–south size of a cell `dlon_deg × dlat_deg` centred on latitude `lat_deg`.
pub fn cell_size_m(lat_deg: f64, dlon_deg: f64, dlat_deg: f64) -> (f64, f64) {
    let east = parallel_radius_m(lat_deg) * dlon_deg.abs().to_radians();
    let north = (meridian_arc_m(lat_deg + dlat_deg.abs() / 2.0)
        - meridian_arc_m(lat_deg - dlat_deg.abs() / 2.0))
    .abs();
    (east, north)
}
