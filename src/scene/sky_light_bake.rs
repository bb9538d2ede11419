//! Baking the sky light ([`super::sky_light`]) once per scene: every probe in a cell and near a
//! surface casts rays over the sphere against the buildings' opaque triangles and the terrain.
//! Probes outside every cell (walls, the attic, outdoors) are not baked and never used; probes whose
//! rays mostly meet back faces lie inside a solid (a wall's core, furniture) and are marked unusable,
//! so interpolation does not pull a wall's darkness into the room beside it.

use std::time::Instant;

use glam::DVec3;
use rayon::prelude::*;

use super::collision::building_triangles;
use super::cpg::Cpg;
use super::sky_light::{Probe, SkyLight, SkyVolume};
use super::sky_light_cache;
use super::Objects;
use crate::mesh::bvh::TriangleBvh;
use crate::mesh::{alpha_mode, AlphaMode};
use crate::terrain::ambient_reference::blocked;
use crate::terrain::heightmap::Heightmap;

/// Finest probe spacing, metres. Measured on the house's interior views (README): 0.25 m and 256
/// rays err by 0.056 over 7 path views, 0.35 m and 128 rays by 0.058 in a fifth of the bake time.
pub const FINEST_SPACING_M: f64 = 0.35;
/// Most probes one volume may hold (coarser spacing beyond): ~1 MiB of texture at 8 bytes a probe.
const MAX_PROBES: f64 = 160_000.0;
/// Rays per probe, spread over the whole sphere (about 64 in each hemisphere, cosine-weighted).
pub const RAYS_PER_PROBE: usize = 128;
/// A probe whose rays meet back faces this often is inside a solid.
const SOLID_BACK_FACE_SHARE: f64 = 0.2;

/// The sky light of every building's cells against the buildings' opaque triangles and the terrain,
/// for AO radius `radius_m`: read from the cache when this scene was baked before, else baked (and
/// stored for the next run).
pub fn bake(objects: &Objects, terrain: &Heightmap, radius_m: f64) -> SkyLight {
    let clock = Instant::now();
    let Some(cpg) = &objects.cpg else {
        return SkyLight::default();
    };
    let origin_m = cpg.enclosures.first().map_or(DVec3::ZERO, |b| b.0);
    let opaque = |vs: [&crate::mesh::Vertex; 3]| {
        vs.iter()
            .all(|v| alpha_mode(v.material) == AlphaMode::Opaque)
    };
    let triangles = building_triangles(objects, origin_m, opaque);
    let groups = cell_groups(cpg);
    let key = cache_key(cpg, &triangles, &groups, terrain, radius_m);
    let path = sky_light_cache::cache_path(key);
    if let Some(light) = path.as_deref().and_then(sky_light_cache::read) {
        return light;
    }
    let bvh = TriangleBvh::new(triangles.clone());
    let scene = Occluders {
        triangles: &triangles,
        bvh: &bvh,
        origin_m,
        terrain,
        radius_m,
    };
    let directions = sphere_directions(RAYS_PER_PROBE);
    let volumes: Vec<SkyVolume> = groups
        .into_iter()
        .map(|(lo, hi)| bake_volume(cpg, &scene, &directions, lo, hi))
        .collect();
    let light = SkyLight {
        baked_probes: volumes
            .iter()
            .map(|v| v.probes.iter().filter(|p| p.usable).count())
            .sum(),
        volumes,
        radius_m,
        bake_ms: clock.elapsed().as_secs_f64() * 1e3,
        cached: None,
    };
    if let Some(path) = path {
        // A cache that cannot be written costs the next run a bake, nothing else.
        let _ = sky_light_cache::write(&path, &light);
    }
    light
}

/// Everything the bake reads: its parameters, the radius, the triangles, the cells and the terrain
/// heights within the radius of the cells.
fn cache_key(
    cpg: &Cpg,
    triangles: &[[glam::Vec3; 3]],
    groups: &[(DVec3, DVec3)],
    terrain: &Heightmap,
    radius_m: f64,
) -> u64 {
    let mut h = sky_light_cache::KeyHasher::new();
    h.f64s([
        radius_m,
        FINEST_SPACING_M,
        MAX_PROBES,
        RAYS_PER_PROBE as f64,
        SOLID_BACK_FACE_SHARE,
        REACH_SPACINGS,
    ]);
    h.f64s(
        cpg.enclosures
            .iter()
            .flat_map(|b| [b.0, b.1])
            .flat_map(|v| v.to_array()),
    );
    h.f64s(
        cpg.cells
            .iter()
            .flat_map(|c| &c.boxes)
            .flat_map(|b| [b.0, b.1])
            .flat_map(|v| v.to_array()),
    );
    h.f32s(triangles.iter().flatten().flat_map(|v| v.to_array()));
    let (o, s) = (terrain.origin_m(), terrain.spacing_m());
    h.f64s([o.x, o.y, o.z, s.x, s.y]);
    let last = f64::from(terrain.side() - 1);
    for (lo, hi) in groups {
        let index = |w: f64, o: f64, s: f64| ((w - o) / s).clamp(0.0, last) as u32;
        let (x0, x1) = (
            index(lo.x - radius_m, o.x, s.x),
            index(hi.x + radius_m, o.x, s.x) + 1,
        );
        let (z0, z1) = (
            index(lo.z - radius_m, o.z, s.y),
            index(hi.z + radius_m, o.z, s.y) + 1,
        );
        for z in z0..=z1.min(terrain.side() - 1) {
            h.f32s(
                (x0..=x1.min(terrain.side() - 1)).map(|x| terrain.get(x, z).unwrap_or(f32::NAN)),
            );
        }
    }
    h.finish()
}

/// What blocks a probe's rays.
struct Occluders<'a> {
    /// The triangles of `bvh`, relative to `origin_m`.
    triangles: &'a [[glam::Vec3; 3]],
    bvh: &'a TriangleBvh,
    origin_m: DVec3,
    terrain: &'a Heightmap,
    radius_m: f64,
}

/// How a ray from a probe ends.
enum RayEnd {
    Sky,
    Blocked,
    /// It met the back of a triangle first.
    Inside,
}

impl Occluders<'_> {
    fn cast(&self, from: DVec3, dir: DVec3) -> RayEnd {
        let o = (from - self.origin_m).as_vec3();
        if let Some(hit) = self.bvh.first_hit(o, dir.as_vec3(), self.radius_m as f32) {
            return if hit.back_face {
                RayEnd::Inside
            } else {
                RayEnd::Blocked
            };
        }
        if blocked(self.terrain, from, dir, self.radius_m) {
            RayEnd::Blocked
        } else {
            RayEnd::Sky
        }
    }
}

/// The box of every enclosure's cells (one per building with cells; cells outside every enclosure,
/// as hand-drawn cells files make, form one more group).
fn cell_groups(cpg: &Cpg) -> Vec<(DVec3, DVec3)> {
    let inside = |b: &(DVec3, DVec3), e: &(DVec3, DVec3)| {
        let c = (b.0 + b.1) * 0.5;
        c.cmpge(e.0).all() && c.cmple(e.1).all()
    };
    let boxes: Vec<(DVec3, DVec3)> = cpg.cells.iter().flat_map(|c| c.boxes.clone()).collect();
    let mut groups: Vec<Option<(DVec3, DVec3)>> = vec![None; cpg.enclosures.len() + 1];
    for b in &boxes {
        let g = cpg
            .enclosures
            .iter()
            .position(|e| inside(b, e))
            .unwrap_or(cpg.enclosures.len());
        let grown = groups[g].map_or(*b, |(lo, hi)| (lo.min(b.0), hi.max(b.1)));
        groups[g] = Some(grown);
    }
    groups.into_iter().flatten().collect()
}

/// Bakes the probes over one group's box.
fn bake_volume(
    cpg: &Cpg,
    scene: &Occluders,
    directions: &[DVec3],
    lo: DVec3,
    hi: DVec3,
) -> SkyVolume {
    let extent = (hi - lo).max(DVec3::splat(FINEST_SPACING_M));
    let spacing_m = (extent.x * extent.y * extent.z / MAX_PROBES)
        .cbrt()
        .max(FINEST_SPACING_M);
    // One spacing of margin on every side, so a surface on the cells' boundary has probes around it.
    let origin_m = lo - DVec3::splat(spacing_m);
    let dims = ((extent / spacing_m).ceil() + 3.0).as_uvec3().to_array();
    let count = (dims[0] * dims[1] * dims[2]) as usize;
    let near = near_surfaces(scene, origin_m, spacing_m, dims);
    let probes: Vec<Option<Probe>> = (0..count)
        .into_par_iter()
        .map(|index| {
            let i = index as u32 % dims[0];
            let j = index as u32 / dims[0] % dims[1];
            let k = index as u32 / (dims[0] * dims[1]);
            let p = origin_m + DVec3::new(f64::from(i), f64::from(j), f64::from(k)) * spacing_m;
            (near[index] && in_a_cell(cpg, p))
                .then(|| bake_probe(scene, directions, p, index as u32))
        })
        .collect();
    SkyVolume {
        origin_m,
        spacing_m,
        dims,
        probes: probes.into_iter().map(Option::unwrap_or_default).collect(),
    }
}

/// Probes within this many spacings of a surface can be read (a lookup lands 0.6 spacing off a
/// surface and reads the probes around it); the others, in the air of a room or a courtyard, are not
/// baked.
const REACH_SPACINGS: f64 = 2.0;

/// Which probes of the grid lie within `REACH_SPACINGS` of a building triangle's box or the terrain.
fn near_surfaces(scene: &Occluders, origin_m: DVec3, spacing_m: f64, dims: [u32; 3]) -> Vec<bool> {
    let [nx, ny, nz] = dims;
    let mut near = vec![false; (nx * ny * nz) as usize];
    let top = DVec3::new(f64::from(nx - 1), f64::from(ny - 1), f64::from(nz - 1));
    let mut mark = |lo: DVec3, hi: DVec3| {
        let lo = (lo - REACH_SPACINGS).ceil().max(DVec3::ZERO);
        let hi = (hi + REACH_SPACINGS).floor().min(top);
        if lo.cmpgt(hi).any() {
            return;
        }
        let (lo, hi) = (lo.as_uvec3(), hi.as_uvec3());
        for k in lo.z..=hi.z {
            for j in lo.y..=hi.y {
                let row = (nx * (j + ny * k)) as usize;
                near[row + lo.x as usize..=row + hi.x as usize].fill(true);
            }
        }
    };
    let to_grid = |p: DVec3| (p - origin_m) / spacing_m;
    for t in scene.triangles {
        let w = t.map(|v| to_grid(scene.origin_m + v.as_dvec3()));
        mark(w[0].min(w[1]).min(w[2]), w[0].max(w[1]).max(w[2]));
    }
    for k in 0..nz {
        for i in 0..nx {
            let p = origin_m + DVec3::new(f64::from(i), 0.0, f64::from(k)) * spacing_m;
            if let Some(h) = scene.terrain.height_at_world(p.x, p.z) {
                let g = to_grid(DVec3::new(p.x, h, p.z));
                mark(g, g);
            }
        }
    }
    near
}

fn in_a_cell(cpg: &Cpg, p: DVec3) -> bool {
    cpg.cells
        .iter()
        .skip(1)
        .flat_map(|c| &c.boxes)
        .any(|b| p.cmpge(b.0).all() && p.cmple(b.1).all())
}

/// One probe's six hemispheres from `directions` turned about y by a per-probe angle (so neighbouring
/// probes' sampling errors do not line up).
fn bake_probe(scene: &Occluders, directions: &[DVec3], p: DVec3, seed: u32) -> Probe {
    let turn = (crate::rng::mix64(u64::from(seed)) >> 11) as f64 / (1u64 << 53) as f64
        * std::f64::consts::TAU;
    let (s, c) = turn.sin_cos();
    let axes = [
        DVec3::X,
        DVec3::NEG_X,
        DVec3::Y,
        DVec3::NEG_Y,
        DVec3::Z,
        DVec3::NEG_Z,
    ];
    let (mut open, mut weight) = ([0.0f64; 6], [0.0f64; 6]);
    let mut inside = 0usize;
    for d in directions {
        let dir = DVec3::new(c * d.x + s * d.z, d.y, -s * d.x + c * d.z);
        let end = scene.cast(p, dir);
        inside += usize::from(matches!(end, RayEnd::Inside));
        let sky = f64::from(u8::from(matches!(end, RayEnd::Sky)));
        for (a, axis) in axes.iter().enumerate() {
            let w = dir.dot(*axis).max(0.0);
            open[a] += w * sky;
            weight[a] += w;
        }
    }
    let usable = (inside as f64) < SOLID_BACK_FACE_SHARE * directions.len() as f64;
    Probe {
        faces: std::array::from_fn(|a| (open[a] / weight[a].max(1e-9) * 255.0).round() as u8),
        usable,
    }
}

/// `n` unit directions spread evenly over the sphere (a Fibonacci spiral about y).
pub fn sphere_directions(n: usize) -> Vec<DVec3> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|k| {
            let y = 1.0 - (2.0 * k as f64 + 1.0) / n as f64;
            let r = (1.0 - y * y).max(0.0).sqrt();
            let phi = golden * k as f64;
            DVec3::new(r * phi.cos(), y, r * phi.sin())
        })
        .collect()
}
#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::heightmap::test_map;
    use glam::Vec3;

    /// A closed box's twelve triangles, wound outward.
    fn solid(lo: Vec3, hi: Vec3) -> Vec<[Vec3; 3]> {
        let c = (lo + hi) * 0.5;
        let mut out = Vec::new();
        for axis in 0..3 {
            for side in [lo[axis], hi[axis]] {
                let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
                let corner = |a: f32, b: f32| {
                    let mut p = Vec3::ZERO;
                    p[axis] = side;
                    p[u] = a;
                    p[v] = b;
                    p
                };
                let q = [
                    corner(lo[u], lo[v]),
                    corner(hi[u], lo[v]),
                    corner(hi[u], hi[v]),
                    corner(lo[u], hi[v]),
                ];
                for t in [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] {
                    let outward = (t[1] - t[0]).cross(t[2] - t[0]).dot(t[0] - c) > 0.0;
                    out.push(if outward { t } else { [t[0], t[2], t[1]] });
                }
            }
        }
        out
    }

    /// A 4 × 3 × 4 m room (inside from (0, 0, 0)) of 0.2 m slabs; its ceiling leaves a `hole` m
    /// square open over the middle.
    fn room(hole: f32) -> TriangleBvh {
        let t = 0.2;
        let mut tris = Vec::new();
        let mut slab = |lo: [f32; 3], hi: [f32; 3]| {
            tris.extend(solid(Vec3::from_array(lo), Vec3::from_array(hi)))
        };
        slab([-t, -t, -t], [4.0 + t, 0.0, 4.0 + t]);
        slab([-t, 0.0, -t], [0.0, 3.0, 4.0 + t]);
        slab([4.0, 0.0, -t], [4.0 + t, 3.0, 4.0 + t]);
        slab([0.0, 0.0, -t], [4.0, 3.0, 0.0]);
        slab([0.0, 0.0, 4.0], [4.0, 3.0, 4.0 + t]);
        let (a, b) = (2.0 - hole / 2.0, 2.0 + hole / 2.0);
        slab([-t, 3.0, -t], [a, 3.0 + t, 4.0 + t]);
        slab([b, 3.0, -t], [4.0 + t, 3.0 + t, 4.0 + t]);
        slab([a, 3.0, -t], [b, 3.0 + t, a]);
        slab([a, 3.0, b], [b, 3.0 + t, 4.0 + t]);
        TriangleBvh::new(tris)
    }

    fn probe_in(bvh: &TriangleBvh, p: DVec3) -> Probe {
        let ground = test_map(9, |_, _| -50.0);
        let scene = Occluders {
            triangles: &[],
            bvh,
            origin_m: DVec3::ZERO,
            terrain: &ground,
            radius_m: 8.0,
        };
        bake_probe(&scene, &sphere_directions(1024), p, 7)
    }

    #[test]
    fn a_closed_room_sees_no_sky_and_a_hole_in_its_ceiling_lets_some_in_from_above() {
        let closed = probe_in(&room(0.0), DVec3::new(2.0, 1.0, 2.0));
        assert!(closed.usable);
        assert_eq!(closed.faces, [0; 6]);
        let open = probe_in(&room(2.0), DVec3::new(2.0, 1.0, 2.0));
        assert!(open.usable);
        // A 2 m square 2 m overhead: about the form factor of the disc of its area, r²/(r² + h²)
        // = 0.24; sideways and downwards still nothing.
        let up = f64::from(open.faces[2]) / 255.0;
        assert!((0.17..0.32).contains(&up), "+y {up}");
        assert_eq!(open.faces[3], 0);
        assert!(open.faces[0] < 40 && open.faces[0] > 0, "{:?}", open.faces);
        assert_eq!(open.visibility(DVec3::Y), up);
    }

    #[test]
    fn a_probe_inside_a_wall_is_not_used() {
        let wall = probe_in(&room(0.0), DVec3::new(-0.1, 1.0, 2.0));
        assert!(!wall.usable);
        // Interpolation skips it: a volume whose only usable probe says 0.5 gives 0.5 everywhere.
        let mut probes = vec![Probe::default(); 8];
        probes[7] = Probe {
            faces: [128; 6],
            usable: true,
        };
        let volume = SkyVolume {
            origin_m: DVec3::ZERO,
            spacing_m: 1.0,
            dims: [2, 2, 2],
            probes,
        };
        let v = volume.visibility_at(DVec3::splat(0.2), DVec3::Y);
        assert!((v.unwrap_or(0.0) - 128.0 / 255.0).abs() < 1e-9, "{v:?}");
        assert_eq!(volume.visibility_at(DVec3::splat(3.0), DVec3::Y), None);
    }

    #[test]
    fn sphere_directions_are_unit_and_balanced() {
        let d = sphere_directions(256);
        assert!(d.iter().all(|v| (v.length() - 1.0).abs() < 1e-12));
        let mean = d.iter().sum::<DVec3>() / 256.0;
        assert!(mean.length() < 0.01, "{mean}");
    }
}
