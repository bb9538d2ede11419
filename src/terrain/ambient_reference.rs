//! Ground truth for the AO pass: the cosine-weighted visibility `(1/π) ∫Ω+ V cosθ dω` of a point on the
//! drawn terrain surface, where a direction counts as blocked when its ray meets the terrain within
//! `radius_m` (the AO pass's definition). Integrated by ray-marching the heightmap along stratified
//! cosine-weighted directions. CPU only, slow, exact up to its sampling noise (≈ 0.5/√rays).

use glam::DVec3;

use super::heightmap::Heightmap;
use super::pyramid::quad_surface_height;

/// Height of the drawn (triangulated, full-resolution) surface at a world (x, z); `None` on null
/// samples or outside the grid.
pub fn surface_height(hm: &Heightmap, x_m: f64, z_m: f64) -> Option<f64> {
    let (cell, u, v) = cell_at(hm, x_m, z_m)?;
    let [h00, h10, h01, h11] = cell;
    Some(f64::from(quad_surface_height(
        h00, h10, h01, h11, u as f32, v as f32,
    )))
}

/// Geometric normal of the surface triangle under a world (x, z).
pub fn surface_normal(hm: &Heightmap, x_m: f64, z_m: f64) -> Option<DVec3> {
    let (cell, u, v) = cell_at(hm, x_m, z_m)?;
    let [h00, h10, h01, h11] = cell.map(f64::from);
    let s = hm.spacing_m();
    // Gradient of the triangle's plane (see `quad_surface_height`).
    let (dh_du, dh_dv) = if u >= v {
        (h10 - h00, h11 - h10)
    } else {
        (h11 - h01, h01 - h00)
    };
    Some(DVec3::new(-dh_du / s.x, 1.0, -dh_dv / s.y).normalize())
}

/// The grid cell's corner heights (00, 10, 01, 11) and the position (u, v) inside it.
fn cell_at(hm: &Heightmap, x_m: f64, z_m: f64) -> Option<([f32; 4], f64, f64)> {
    let o = hm.origin_m();
    let s = hm.spacing_m();
    let gx = (x_m - o.x) / s.x;
    let gz = (z_m - o.z) / s.y;
    let last = f64::from(hm.side() - 1);
    if !(gx >= 0.0 && gz >= 0.0 && gx <= last && gz <= last) {
        return None;
    }
    let x0 = (gx.floor() as u32).min(hm.side() - 2);
    let z0 = (gz.floor() as u32).min(hm.side() - 2);
    let corners = [
        hm.get(x0, z0)?,
        hm.get(x0 + 1, z0)?,
        hm.get(x0, z0 + 1)?,
        hm.get(x0 + 1, z0 + 1)?,
    ];
    Some((corners, gx - f64::from(x0), gz - f64::from(z0)))
}

/// First point where the ray from `origin` along unit `dir` goes below the surface, within `max_m`:
/// marched in steps of a quarter of a cell, then refined by bisection.
pub fn cast_ray(hm: &Heightmap, origin: DVec3, dir: DVec3, max_m: f64) -> Option<DVec3> {
    let step = 0.25 * hm.spacing_m().min_element();
    let below = |t: f64| {
        let p = origin + dir * t;
        surface_height(hm, p.x, p.z).is_some_and(|h| p.y < h)
    };
    let mut t0 = 0.0;
    let mut t = step;
    while t <= max_m {
        if below(t) {
            let mut t1 = t;
            for _ in 0..40 {
                let mid = 0.5 * (t0 + t1);
                if below(mid) {
                    t1 = mid;
                } else {
                    t0 = mid;
                }
            }
            return Some(origin + dir * t1);
        }
        t0 = t;
        t += step;
    }
    None
}

/// Whether the ray meets the surface within `max_m` (marched at a quarter cell, or finer for short
/// rays).
pub fn blocked(hm: &Heightmap, origin: DVec3, dir: DVec3, max_m: f64) -> bool {
    let step = (0.25 * hm.spacing_m().min_element()).min(max_m / 16.0);
    let mut t = step;
    while t <= max_m {
        let p = origin + dir * t;
        if surface_height(hm, p.x, p.z).is_some_and(|h| p.y < h) {
            return true;
        }
        t += step;
    }
    false
}

/// `(1/π) ∫Ω+ V cosθ dω` at `point` with unit `normal`: the fraction of `rays` cosine-weighted
/// directions (stratified on a √rays × √rays grid, Malley's method) that meet no terrain within
/// `radius_m`.
pub fn ambient_visibility(
    hm: &Heightmap,
    point: DVec3,
    normal: DVec3,
    radius_m: f64,
    rays: u32,
) -> f64 {
    ambient_visibility_with(point, normal, radius_m, rays, |o, d, max| {
        blocked(hm, o, d, max)
    })
}

/// [`ambient_visibility`] against any occluders: `is_blocked(origin, dir, max_m)` says whether a ray
/// meets one within `max_m` (the terrain, meshes, or both).
pub fn ambient_visibility_with(
    point: DVec3,
    normal: DVec3,
    radius_m: f64,
    rays: u32,
    is_blocked: impl Fn(DVec3, DVec3, f64) -> bool,
) -> f64 {
    let side = (f64::from(rays).sqrt().ceil() as u32).max(1);
    // An orthonormal frame around the normal.
    let helper = if normal.y.abs() < 0.9 {
        DVec3::Y
    } else {
        DVec3::X
    };
    let tangent = normal.cross(helper).normalize();
    let bitangent = normal.cross(tangent);
    // Start just off the surface so the ray does not meet the triangle it leaves.
    let origin = point + normal * 1e-3 * radius_m.max(1.0);
    let mut open = 0u32;
    for j in 0..side {
        for i in 0..side {
            // A fixed per-cell offset keeps the estimate deterministic.
            let u = (f64::from(i) + 0.5) / f64::from(side);
            let v = (f64::from(j) + 0.5) / f64::from(side);
            let r = u.sqrt();
            let phi = std::f64::consts::TAU * v;
            let dir = (tangent * (r * phi.cos())
                + bitangent * (r * phi.sin())
                + normal * (1.0 - u).max(0.0).sqrt())
            .normalize();
            if !is_blocked(origin, dir, radius_m) {
                open += 1;
            }
        }
    }
    f64::from(open) / f64::from(side * side)
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::terrain::heightmap::test_map as map;

    #[test]
    fn a_flat_plane_is_fully_visible() {
        let hm = map(33, |_, _| 5.0);
        let p = DVec3::new(16.3, 5.0, 16.7);
        let n = surface_normal(&hm, p.x, p.z).unwrap_or_default();
        assert!((n - DVec3::Y).length() < 1e-12);
        assert_eq!(ambient_visibility(&hm, p, n, 8.0, 256), 1.0);
    }

    #[test]
    fn a_pit_bottom_sees_less_sky_than_a_wide_floor() {
        // A 4 m deep square pit: its floor samples span ±2 m and its walls slope over one more cell, so
        // its mouth is ±3 m. From the centre of the floor, a round mouth of radius 3 m would leave
        // sin²(atan(3/4)) = 0.36 of the cosine-weighted hemisphere open; the square's corners add a
        // little.
        let hm = map(65, |x, z| {
            if x.abs_diff(32) <= 2 && z.abs_diff(32) <= 2 {
                0.0
            } else {
                4.0
            }
        });
        let p = DVec3::new(32.0, 0.0, 32.0);
        let v = ambient_visibility(&hm, p, DVec3::Y, 30.0, 4096);
        assert!(v > 0.36 && v < 0.5, "pit bottom visibility {v}");
        let rim = DVec3::new(10.0, 4.0, 10.0);
        assert_eq!(ambient_visibility(&hm, rim, DVec3::Y, 30.0, 1024), 1.0);
    }

    #[test]
    fn a_ray_finds_the_surface_it_points_at() {
        let hm = map(33, |x, _| x as f32 * 0.5);
        let origin = DVec3::new(2.0, 50.0, 10.0);
        let hit = cast_ray(&hm, origin, DVec3::NEG_Y, 100.0).unwrap_or_default();
        assert!((hit.y - 1.0).abs() < 1e-6, "{hit}");
        assert!(cast_ray(&hm, origin, DVec3::Y, 100.0).is_none());
    }

    #[test]
    fn mesh_occluders_close_the_sky_inside_a_box_and_an_opening_lets_it_in() {
        use crate::mesh::bvh::TriangleBvh;
        use glam::Vec3;
        // A 4 m cube around the origin; its roof (+y face) is the last two triangles.
        let tris = crate::mesh::bvh::cube(Vec3::ZERO, 2.0);
        let closed = TriangleBvh::new(tris.clone());
        let open = TriangleBvh::new(tris[..10].to_vec());
        let floor = DVec3::new(0.0, -2.0, 0.0);
        let v_of = |bvh: &TriangleBvh| {
            ambient_visibility_with(floor, DVec3::Y, 8.0, 256, |o, d, max| {
                bvh.any_hit(o.as_vec3(), d.as_vec3(), max as f32)
            })
        };
        assert_eq!(v_of(&closed), 0.0);
        // Through a 4 m square opening 4 m up: its form factor from the floor's centre, about 0.22
        // (0.24 for the disc of the same area, r² / (r² + h²)).
        let through_roof = v_of(&open);
        assert!(
            (0.19..0.25).contains(&through_roof),
            "V through the opening {through_roof}"
        );
        // Beyond the radius nothing counts: a roof 10 m up is ignored with R = 8 m.
        let far = TriangleBvh::new(vec![[
            Vec3::new(-100.0, 10.0, -100.0),
            Vec3::new(100.0, 10.0, -100.0),
            Vec3::new(0.0, 10.0, 200.0),
        ]]);
        assert_eq!(v_of(&far), 1.0);
    }
}
