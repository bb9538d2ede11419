//! A bounding-volume hierarchy over triangles for CPU ray casts (the AO reference's mesh occluders).
//! Built once by median splits along the longest axis; queried for the first hit or any hit.
//! Positions are `f32` relative to an origin the caller chooses near the rays, so precision holds far
//! from the world origin.

use glam::Vec3;

/// Triangles per leaf at most.
const LEAF_SIZE: usize = 4;

#[derive(Clone, Copy, Debug)]
struct Node {
    min: Vec3,
    max: Vec3,
    /// Leaf: first triangle and count; inner: index of the left child (the right follows its subtree)
    /// and count 0.
    first: u32,
    count: u32,
    right: u32,
}

/// Triangles and their hierarchy.
#[derive(Clone, Debug, Default)]
pub struct TriangleBvh {
    triangles: Vec<[Vec3; 3]>,
    nodes: Vec<Node>,
}

/// The nearest hit of a ray.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    pub t: f32,
    /// Unit geometric normal of the triangle hit, facing against the ray.
    pub normal: Vec3,
}

impl TriangleBvh {
    pub fn new(mut triangles: Vec<[Vec3; 3]>) -> Self {
        triangles.retain(|t| t.iter().all(|v| v.is_finite()));
        let mut bvh = Self {
            nodes: Vec::with_capacity(2 * triangles.len() / LEAF_SIZE + 1),
            triangles,
        };
        if !bvh.triangles.is_empty() {
            let n = bvh.triangles.len();
            bvh.build(0, n);
        }
        bvh
    }

    pub fn len(&self) -> usize {
        self.triangles.len()
    }

    pub fn is_empty(&self) -> bool {
        self.triangles.is_empty()
    }

    /// Builds the subtree over `triangles[first..first + count]`; returns its node index.
    fn build(&mut self, first: usize, count: usize) -> u32 {
        let (mut min, mut max) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
        for t in &self.triangles[first..first + count] {
            for v in t {
                min = min.min(*v);
                max = max.max(*v);
            }
        }
        let index = self.nodes.len() as u32;
        self.nodes.push(Node {
            min,
            max,
            first: first as u32,
            count: count as u32,
            right: 0,
        });
        if count <= LEAF_SIZE {
            return index;
        }
        let extent = max - min;
        let axis = if extent.x >= extent.y && extent.x >= extent.z {
            0
        } else if extent.y >= extent.z {
            1
        } else {
            2
        };
        let centroid = |t: &[Vec3; 3]| (t[0][axis] + t[1][axis] + t[2][axis]) / 3.0;
        let half = count / 2;
        self.triangles[first..first + count]
            .select_nth_unstable_by(half, |a, b| centroid(a).total_cmp(&centroid(b)));
        let left = self.build(first, half);
        let right = self.build(first + half, count - half);
        let node = &mut self.nodes[index as usize];
        node.count = 0;
        node.first = left;
        node.right = right;
        index
    }

    /// The nearest triangle the ray `origin + t·dir` (unit `dir`) meets with `0 < t < max_t`.
    pub fn first_hit(&self, origin: Vec3, dir: Vec3, max_t: f32) -> Option<Hit> {
        let mut best: Option<(f32, usize)> = None;
        self.traverse(origin, dir, max_t, &mut |i, t| {
            if best.is_none_or(|(b, _)| t < b) {
                best = Some((t, i));
            }
            false
        });
        best.map(|(t, i)| {
            let [a, b, c] = self.triangles[i];
            let mut normal = (b - a).cross(c - a).normalize_or_zero();
            if normal.dot(dir) > 0.0 {
                normal = -normal;
            }
            Hit { t, normal }
        })
    }

    /// Whether the ray meets any triangle with `0 < t < max_t`.
    pub fn any_hit(&self, origin: Vec3, dir: Vec3, max_t: f32) -> bool {
        let mut hit = false;
        self.traverse(origin, dir, max_t, &mut |_, _| {
            hit = true;
            true
        });
        hit
    }

    /// Visits the triangles the ray meets (closer than the best so far is the visitor's business);
    /// stops when `visit` returns true.
    fn traverse(
        &self,
        origin: Vec3,
        dir: Vec3,
        max_t: f32,
        visit: &mut dyn FnMut(usize, f32) -> bool,
    ) {
        if self.nodes.is_empty() {
            return;
        }
        let inv = dir.recip();
        let mut stack = vec![0u32];
        while let Some(n) = stack.pop() {
            let node = self.nodes[n as usize];
            if !slab_hit(node.min, node.max, origin, inv, max_t) {
                continue;
            }
            if node.count == 0 {
                stack.push(node.right);
                stack.push(node.first);
                continue;
            }
            for i in node.first as usize..(node.first + node.count) as usize {
                if let Some(t) = intersect(&self.triangles[i], origin, dir) {
                    if t > 0.0 && t < max_t && visit(i, t) {
                        return;
                    }
                }
            }
        }
    }
}

/// Ray against an axis-aligned box (slab test), for `0 ≤ t ≤ max_t`.
fn slab_hit(min: Vec3, max: Vec3, origin: Vec3, inv: Vec3, max_t: f32) -> bool {
    let t0 = (min - origin) * inv;
    let t1 = (max - origin) * inv;
    let near = t0.min(t1).max_element().max(0.0);
    let far = t0.max(t1).min_element().min(max_t);
    near <= far
}

/// Möller–Trumbore: distance along the ray to the triangle, if it meets it (either side).
fn intersect(t: &[Vec3; 3], origin: Vec3, dir: Vec3) -> Option<f32> {
    let e1 = t[1] - t[0];
    let e2 = t[2] - t[0];
    let p = dir.cross(e2);
    let det = e1.dot(p);
    if det.abs() < 1e-12 {
        return None;
    }
    let inv = 1.0 / det;
    let s = origin - t[0];
    let u = s.dot(p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = s.cross(e1);
    let v = dir.dot(q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    Some(e2.dot(q) * inv)
}

/// The 12 triangles of an axis-aligned cube of half-size `half` centred on `c` (tests).
#[cfg(test)]
pub(crate) fn cube(c: Vec3, half: f32) -> Vec<[Vec3; 3]> {
    let v = |x: f32, y: f32, z: f32| c + Vec3::new(x, y, z) * half;
    let faces = [
        [
            v(-1., -1., -1.),
            v(1., -1., -1.),
            v(1., 1., -1.),
            v(-1., 1., -1.),
        ],
        [
            v(-1., -1., 1.),
            v(1., -1., 1.),
            v(1., 1., 1.),
            v(-1., 1., 1.),
        ],
        [
            v(-1., -1., -1.),
            v(-1., 1., -1.),
            v(-1., 1., 1.),
            v(-1., -1., 1.),
        ],
        [
            v(1., -1., -1.),
            v(1., 1., -1.),
            v(1., 1., 1.),
            v(1., -1., 1.),
        ],
        [
            v(-1., -1., -1.),
            v(1., -1., -1.),
            v(1., -1., 1.),
            v(-1., -1., 1.),
        ],
        [
            v(-1., 1., -1.),
            v(1., 1., -1.),
            v(1., 1., 1.),
            v(-1., 1., 1.),
        ],
    ];
    faces
        .iter()
        .flat_map(|[a, b, c, d]| [[*a, *b, *c], [*a, *c, *d]])
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rays_find_the_nearest_of_many_cubes_and_brute_force_agrees() {
        let mut tris = Vec::new();
        for i in 0..50 {
            let centre = Vec3::new(i as f32 * 3.0, (i % 7) as f32, (i % 5) as f32 * 2.0);
            tris.extend(cube(centre, 0.5));
        }
        let bvh = TriangleBvh::new(tris.clone());
        assert_eq!(bvh.len(), 600);
        let mut rng = 0x1234_5678u64;
        let mut next = || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng >> 40) as f32 / (1u64 << 24) as f32
        };
        for _ in 0..500 {
            let origin = Vec3::new(next() * 150.0, next() * 10.0 - 2.0, next() * 12.0 - 2.0);
            let dir = Vec3::new(next() - 0.5, next() - 0.5, next() - 0.5).normalize();
            let brute = tris
                .iter()
                .filter_map(|t| intersect(t, origin, dir).filter(|&t| t > 0.0 && t < 40.0))
                .fold(None, |m: Option<f32>, t| Some(m.map_or(t, |m| m.min(t))));
            let hit = bvh.first_hit(origin, dir, 40.0).map(|h| h.t);
            assert_eq!(hit, brute, "from {origin} along {dir}");
            assert_eq!(bvh.any_hit(origin, dir, 40.0), brute.is_some());
        }
    }

    #[test]
    fn a_hit_normal_faces_the_ray_and_max_t_limits_the_search() {
        let bvh = TriangleBvh::new(cube(Vec3::ZERO, 0.5));
        let hit = bvh
            .first_hit(Vec3::new(0.0, 0.0, 5.0), Vec3::NEG_Z, 10.0)
            .expect("the cube is ahead");
        assert!((hit.t - 4.5).abs() < 1e-5);
        assert!((hit.normal - Vec3::Z).length() < 1e-5);
        assert!(!bvh.any_hit(Vec3::new(0.0, 0.0, 5.0), Vec3::NEG_Z, 4.0));
        assert!(TriangleBvh::new(Vec::new())
            .first_hit(Vec3::ZERO, Vec3::X, 1.0)
            .is_none());
    }
}
