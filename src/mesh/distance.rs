//! Distances between meshes, for measuring the geometric error of LOD levels that no simplifier
//! reported (authored levels, thinned leaf cards). Exact point-to-triangle distances, accelerated by a
//! uniform grid over the target triangles.

use std::sync::atomic::{AtomicU32, Ordering};

use glam::{IVec3, Vec3};
use rayon::prelude::*;

use super::Mesh;

/// Largest distance from either mesh's vertices to the other mesh's surface: a vertex-sampled
/// Hausdorff distance (exact at the vertices; between vertices it can under-estimate by at most half
/// a triangle's size).
pub fn two_sided_distance(a: &Mesh, b: &Mesh) -> f32 {
    one_sided(a, b).max(one_sided(b, a))
}

/// Largest distance from either mesh's surface to the other's, sampled at every vertex, edge
/// midpoint and triangle centroid: a simplified level's vertices all lie on the original, so
/// vertices alone would miss a new triangle spanning a removed feature (a building's large
/// triangles); the midpoints and centroids see it.
pub fn two_sided_surface_distance(a: &Mesh, b: &Mesh) -> f32 {
    largest_distance(surface_point_bits(a), b).max(largest_distance(surface_point_bits(b), a))
}

/// Every vertex of `mesh`, the midpoints of its edges and the centroids of its triangles, as the
/// bits of their coordinates.
fn surface_point_bits(mesh: &Mesh) -> Vec<[u32; 3]> {
    let position = |i: u32| Vec3::from_array(mesh.vertices[i as usize].position);
    let mut points: Vec<Vec3> = mesh.vertices.iter().map(|v| v.position.into()).collect();
    for t in mesh.indices.chunks_exact(3) {
        let [a, b, c] = [t[0], t[1], t[2]].map(position);
        points.extend([
            (a + b) * 0.5,
            (b + c) * 0.5,
            (c + a) * 0.5,
            (a + b + c) / 3.0,
        ]);
    }
    points
        .iter()
        .map(|p| p.to_array().map(f32::to_bits))
        .collect()
}

/// Largest distance from `from`'s vertices to `to`'s surface. 0 when either is empty.
///
/// Exact, with the early break of Taha and Hanbury (2015): a point's search stops as soon as a
/// triangle lies within the largest distance found so far, since that point cannot raise it. Points
/// go in a shuffled order so a large distance is found early. A 1M-triangle tree's levels took
/// 335 s without it.
pub fn one_sided(from: &Mesh, to: &Mesh) -> f32 {
    let points = from
        .vertices
        .iter()
        .map(|v| v.position.map(f32::to_bits))
        .collect();
    largest_distance(points, to)
}

/// Largest distance from `points` (as bits) to `to`'s surface. 0 when either is empty.
fn largest_distance(mut points: Vec<[u32; 3]>, to: &Mesh) -> f32 {
    points.sort_unstable();
    points.dedup();
    let grid = TriangleGrid::new(to);
    if grid.triangles.is_empty() {
        return 0.0;
    }
    shuffle(&mut points);
    // Non-negative floats order as their bits do.
    let largest = AtomicU32::new(0);
    points.par_iter().for_each(|p| {
        let floor = f32::from_bits(largest.load(Ordering::Relaxed));
        if let Some(d) = grid.distance_above(Vec3::from_array(p.map(f32::from_bits)), floor) {
            largest.fetch_max(d.to_bits(), Ordering::Relaxed);
        }
    });
    f32::from_bits(largest.into_inner())
}

/// A fixed-seed Fisher-Yates shuffle (the result does not depend on the order; the time does).
fn shuffle<T>(items: &mut [T]) {
    let mut rng = crate::rng::Rng::new(0x5eed);
    for i in (1..items.len()).rev() {
        let j = (rng.next_u64() % (i as u64 + 1)) as usize;
        items.swap(i, j);
    }
}

/// Triangles binned into cubic cells by their boxes.
struct TriangleGrid {
    triangles: Vec<[Vec3; 3]>,
    origin: Vec3,
    cell: f32,
    dims: IVec3,
    /// Per cell: range into `items`.
    starts: Vec<u32>,
    items: Vec<u32>,
}

impl TriangleGrid {
    fn new(mesh: &Mesh) -> Self {
        let triangles: Vec<[Vec3; 3]> = mesh
            .indices
            .chunks_exact(3)
            .map(|t| {
                [t[0], t[1], t[2]].map(|i| Vec3::from_array(mesh.vertices[i as usize].position))
            })
            .collect();
        let bounds = mesh.bounds();
        let size = bounds.size().max(Vec3::splat(1e-3));
        // Fine cells (about 8 per triangle on average, at most 96³): a point's nearest triangles are
        // then found in a few small cells.
        let n = ((triangles.len().max(1) as f32).cbrt() * 2.0).clamp(1.0, 96.0);
        let cell = size.max_element() / n;
        let dims = ((size / cell).ceil().as_ivec3() + IVec3::ONE).min(IVec3::splat(97));
        let origin = bounds.min;
        let cell_of = |p: Vec3| {
            ((p - origin) / cell)
                .floor()
                .as_ivec3()
                .clamp(IVec3::ZERO, dims - 1)
        };
        let index = |c: IVec3| (c.x + dims.x * (c.y + dims.y * c.z)) as usize;
        let cells = (dims.x * dims.y * dims.z) as usize;
        let mut counts = vec![0u32; cells + 1];
        let ranges: Vec<(IVec3, IVec3)> = triangles
            .iter()
            .map(|t| {
                let lo = t[0].min(t[1]).min(t[2]);
                let hi = t[0].max(t[1]).max(t[2]);
                (cell_of(lo), cell_of(hi))
            })
            .collect();
        for (lo, hi) in &ranges {
            for z in lo.z..=hi.z {
                for y in lo.y..=hi.y {
                    for x in lo.x..=hi.x {
                        counts[index(IVec3::new(x, y, z)) + 1] += 1;
                    }
                }
            }
        }
        for i in 1..counts.len() {
            counts[i] += counts[i - 1];
        }
        let mut fill = counts.clone();
        let mut items = vec![0u32; counts[cells] as usize];
        for (t, (lo, hi)) in ranges.iter().enumerate() {
            for z in lo.z..=hi.z {
                for y in lo.y..=hi.y {
                    for x in lo.x..=hi.x {
                        let c = index(IVec3::new(x, y, z));
                        items[fill[c] as usize] = t as u32;
                        fill[c] += 1;
                    }
                }
            }
        }
        Self {
            triangles,
            origin,
            cell,
            dims,
            starts: counts,
            items,
        }
    }

    /// Distance from `p` to the nearest triangle if it is above `floor`, else `None` (found as soon
    /// as any triangle is within `floor`): searches shells of cells around `p` until the best
    /// distance found is no more than the distance to the next shell.
    fn distance_above(&self, p: Vec3, floor: f32) -> Option<f32> {
        let centre = ((p - self.origin) / self.cell).floor().as_ivec3();
        let floor_sq = floor * floor;
        let mut best = f32::INFINITY;
        let max_ring = self.dims.max_element() + centre.abs().max_element() + 1;
        for ring in 0..=max_ring {
            // Any triangle in a cell of this ring or beyond is at least this far from p.
            let reach = (ring - 1).max(0) as f32 * self.cell;
            if best.sqrt() <= reach {
                break;
            }
            for z in -ring..=ring {
                for y in -ring..=ring {
                    for x in -ring..=ring {
                        if x.abs().max(y.abs()).max(z.abs()) != ring {
                            continue;
                        }
                        let c = centre + IVec3::new(x, y, z);
                        if c.cmplt(IVec3::ZERO).any() || c.cmpge(self.dims).any() {
                            continue;
                        }
                        // Skip cells whose box is already farther than the best triangle.
                        let lo = self.origin + c.as_vec3() * self.cell;
                        let gap = (lo - p).max(p - (lo + self.cell)).max(Vec3::ZERO);
                        if gap.length_squared() >= best {
                            continue;
                        }
                        let i = (c.x + self.dims.x * (c.y + self.dims.y * c.z)) as usize;
                        for &t in &self.items[self.starts[i] as usize..self.starts[i + 1] as usize]
                        {
                            best = best
                                .min(point_triangle_distance_sq(p, &self.triangles[t as usize]));
                            if best <= floor_sq {
                                return None;
                            }
                        }
                    }
                }
            }
        }
        Some(best.sqrt())
    }
}

/// Squared distance from `p` to triangle `t` (Ericson, Real-Time Collision Detection §5.1.5).
pub fn point_triangle_distance_sq(p: Vec3, t: &[Vec3; 3]) -> f32 {
    let [a, b, c] = *t;
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return ap.length_squared();
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return bp.length_squared();
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (p - (a + ab * v)).length_squared();
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return cp.length_squared();
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (p - (a + ac * w)).length_squared();
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (p - (b + (c - b) * w)).length_squared();
    }
    let denom = va + vb + vc;
    if denom.abs() < f32::MIN_POSITIVE {
        // Degenerate triangle: distance to its longest edge's end points is good enough.
        return ap
            .length_squared()
            .min(bp.length_squared())
            .min(cp.length_squared());
    }
    let (v, w) = (vb / denom, vc / denom);
    (p - (a + ab * v + ac * w)).length_squared()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Vertex;

    /// A cloud of random small triangles (leaf cards, roughly).
    fn cloud(seed: u64, triangles: usize, spread: f32) -> Mesh {
        let mut rng = crate::rng::Rng::new(seed);
        let mut mesh = Mesh::default();
        for t in 0..triangles {
            let centre = Vec3::new(rng.unit(), rng.unit(), rng.unit()) * spread;
            for _ in 0..3 {
                let offset = Vec3::new(rng.unit(), rng.unit(), rng.unit()) * 0.3;
                mesh.vertices.push(Vertex {
                    position: (centre + offset).to_array(),
                    ..Vertex::default()
                });
            }
            mesh.indices.extend([0, 1, 2].map(|i| (3 * t + i) as u32));
        }
        mesh
    }

    /// Every point's nearest triangle by brute force: what the grid and the early break must give.
    fn brute_force(from: &Mesh, to: &Mesh) -> f32 {
        let triangles: Vec<[Vec3; 3]> = to
            .indices
            .chunks_exact(3)
            .map(|t| [0, 1, 2].map(|k| Vec3::from_array(to.vertices[t[k] as usize].position)))
            .collect();
        from.vertices
            .iter()
            .map(|v| {
                let p = Vec3::from_array(v.position);
                triangles
                    .iter()
                    .map(|t| point_triangle_distance_sq(p, t))
                    .fold(f32::INFINITY, f32::min)
                    .sqrt()
            })
            .fold(0.0, f32::max)
    }

    #[test]
    fn the_early_break_gives_the_exact_largest_distance() {
        for seed in 0..6 {
            let a = cloud(seed, 400, 4.0);
            let b = cloud(seed + 100, 150, 5.0);
            for (from, to) in [(&a, &b), (&b, &a)] {
                let exact = brute_force(from, to);
                assert!(exact > 0.0);
                assert_eq!(one_sided(from, to), exact, "seed {seed}");
            }
        }
        assert_eq!(one_sided(&cloud(1, 50, 2.0), &Mesh::default()), 0.0);
    }

    fn mesh_of(triangles: &[[Vec3; 3]]) -> Mesh {
        let mut mesh = Mesh::default();
        for (t, tri) in triangles.iter().enumerate() {
            for p in tri {
                mesh.vertices.push(Vertex {
                    position: p.to_array(),
                    ..Vertex::default()
                });
            }
            mesh.indices.extend([0, 1, 2].map(|i| (3 * t + i) as u32));
        }
        mesh
    }

    #[test]
    fn the_surface_distance_sees_a_triangle_spanning_a_gap_that_vertices_miss() {
        // Three slivers at the corners of a 10 m triangle, in its plane, and the big triangle
        // over them: every vertex of either lies on the other, yet the big triangle's middle is
        // metres from any sliver.
        let corners = [
            Vec3::ZERO,
            Vec3::new(10.0, 0.0, 0.0),
            Vec3::new(0.0, 0.0, 10.0),
        ];
        let centre = (corners[0] + corners[1] + corners[2]) / 3.0;
        let slivers: Vec<[Vec3; 3]> = corners
            .iter()
            .map(|&c| {
                let inward = (centre - c).normalize() * 0.5;
                let side = Vec3::new(-inward.z, 0.0, inward.x) * 0.1;
                [c, c + inward + side, c + inward - side]
            })
            .collect();
        let (detail, spanning) = (mesh_of(&slivers), mesh_of(&[corners]));
        assert!(two_sided_distance(&detail, &spanning) < 1e-5);
        let surface = two_sided_surface_distance(&detail, &spanning);
        // The centroid is about 4.2 m from the nearest sliver tip.
        assert!(surface > 2.5, "{surface}");
    }
}
