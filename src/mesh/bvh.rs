//! A bounding-volume hierarchy over triangles for CPU ray casts (the AO reference's mesh occluders).
//! Built once by median splits along the longest axis; queried for the first hit or any hit.
//! Positions are `f32` relative to an origin the caller chooses near the rays, so precision holds far
//! from the world origin.

use glam::Vec3;

/// Triangles per leaf at most.
const LEAF_SIZE: usize = 4;
/// Levels split by the surface area heuristic; deeper ones by the median (which halves them), so
/// the depth stays below `SAH_DEPTH` + 32 and `traverse`'s stack of `STACK` nodes cannot overflow.
const SAH_DEPTH: u32 = 48;
const STACK: usize = 96;
/// Centroid bins of the surface area heuristic.
const BINS: usize = 16;

fn centroid(t: &[Vec3; 3]) -> Vec3 {
    (t[0] + t[1] + t[2]) / 3.0
}

fn bin(c: f32, lo: f32, extent: f32) -> usize {
    (((c - lo) / extent * BINS as f32) as usize).min(BINS - 1)
}

fn half_area(min: Vec3, max: Vec3) -> f32 {
    let e = (max - min).max(Vec3::ZERO);
    e.x * e.y + e.y * e.z + e.z * e.x
}

/// The bin boundary (triangles in bins below it go left) with the least surface-area cost, if any
/// beats leaving the node's triangles in one box.
fn sah_split(tris: &[[Vec3; 3]], axis: usize, lo: f32, extent: f32) -> Option<usize> {
    let empty = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN), 0usize);
    let mut bins = [empty; BINS];
    for t in tris {
        let b = &mut bins[bin(centroid(t)[axis], lo, extent)];
        for v in t {
            b.0 = b.0.min(*v);
            b.1 = b.1.max(*v);
        }
        b.2 += 1;
    }
    // Cost of the left side of each boundary, swept from the left; then the right, from the right.
    let mut left_cost = [0.0f32; BINS];
    let mut acc = empty;
    for k in 1..BINS {
        let b = bins[k - 1];
        acc = (acc.0.min(b.0), acc.1.max(b.1), acc.2 + b.2);
        left_cost[k] = if acc.2 == 0 {
            0.0
        } else {
            half_area(acc.0, acc.1) * acc.2 as f32
        };
    }
    let mut best: Option<(f32, usize)> = None;
    let mut acc = empty;
    for k in (1..BINS).rev() {
        let b = bins[k];
        acc = (acc.0.min(b.0), acc.1.max(b.1), acc.2 + b.2);
        let right = if acc.2 == 0 {
            0.0
        } else {
            half_area(acc.0, acc.1) * acc.2 as f32
        };
        let (l, r) = (tris.len() - acc.2, acc.2);
        if l > 0 && r > 0 && best.is_none_or(|(c, _)| left_cost[k] + right < c) {
            best = Some((left_cost[k] + right, k));
        }
    }
    best.map(|(_, k)| k)
}

/// Moves the triangles `goes_left` accepts to the front; returns how many there are.
fn partition(tris: &mut [[Vec3; 3]], goes_left: impl Fn(&[Vec3; 3]) -> bool) -> usize {
    let mut split = 0;
    for i in 0..tris.len() {
        if goes_left(&tris[i]) {
            tris.swap(i, split);
            split += 1;
        }
    }
    split
}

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
    /// The ray met the triangle's back (its winding's normal points along the ray): from inside a
    /// closed, outward-wound solid.
    pub back_face: bool,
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
            bvh.build(0, n, 0);
        }
        bvh
    }

    pub fn len(&self) -> usize {
        self.triangles.len()
    }

    pub fn is_empty(&self) -> bool {
        self.triangles.is_empty()
    }

    /// Builds the subtree over `triangles[first..first + count]` at `depth`; returns its node index.
    /// Splits by the surface area heuristic over binned centroids (rays through a house's rooms
    /// visit about a third of the nodes a median split makes them visit); below `SAH_DEPTH` levels,
    /// or where the centroids coincide, by the median, which bounds the tree's depth.
    fn build(&mut self, first: usize, count: usize, depth: u32) -> u32 {
        let (mut min, mut max) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
        let (mut cmin, mut cmax) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
        for t in &self.triangles[first..first + count] {
            for v in t {
                min = min.min(*v);
                max = max.max(*v);
            }
            let c = centroid(t);
            cmin = cmin.min(c);
            cmax = cmax.max(c);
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
        let extent = cmax - cmin;
        let axis = if extent.x >= extent.y && extent.x >= extent.z {
            0
        } else if extent.y >= extent.z {
            1
        } else {
            2
        };
        let tris = &mut self.triangles[first..first + count];
        let sah = (depth < SAH_DEPTH && extent[axis] > 0.0)
            .then(|| sah_split(tris, axis, cmin[axis], extent[axis]))
            .flatten();
        let half = match sah {
            Some(split) => {
                let bin_of = |t: &[Vec3; 3]| bin(centroid(t)[axis], cmin[axis], extent[axis]);
                partition(tris, |t| bin_of(t) < split)
            }
            None => {
                let half = count / 2;
                tris.select_nth_unstable_by(half, |a, b| {
                    centroid(a)[axis].total_cmp(&centroid(b)[axis])
                });
                half
            }
        };
        let left = self.build(first, half, depth + 1);
        let right = self.build(first + half, count - half, depth + 1);
        let node = &mut self.nodes[index as usize];
        node.count = 0;
        node.first = left;
        node.right = right;
        index
    }

    /// The nearest triangle the ray `origin + t·dir` (unit `dir`) meets with `0 < t < max_t`.
    pub fn first_hit(&self, origin: Vec3, dir: Vec3, max_t: f32) -> Option<Hit> {
        let mut best: Option<usize> = None;
        let mut reach = max_t;
        self.traverse(origin, dir, &mut reach, &mut |i| {
            best = Some(i);
            false
        });
        best.map(|i| {
            let [a, b, c] = self.triangles[i];
            let wound = (b - a).cross(c - a).normalize_or_zero();
            let back_face = wound.dot(dir) > 0.0;
            let normal = if back_face { -wound } else { wound };
            Hit {
                t: reach,
                normal,
                back_face,
            }
        })
    }

    /// Whether the ray meets any triangle with `0 < t < max_t`.
    pub fn any_hit(&self, origin: Vec3, dir: Vec3, max_t: f32) -> bool {
        let mut hit = false;
        let mut reach = max_t;
        self.traverse(origin, dir, &mut reach, &mut |_| {
            hit = true;
            true
        });
        hit
    }

    /// Visits, nearer subtrees first, the triangles the ray meets closer than `reach`, shortening
    /// `reach` to each one's distance (so farther subtrees are skipped); stops when `visit` returns
    /// true.
    fn traverse(
        &self,
        origin: Vec3,
        dir: Vec3,
        reach: &mut f32,
        visit: &mut dyn FnMut(usize) -> bool,
    ) {
        if self.nodes.is_empty() {
            return;
        }
        let inv = dir.recip();
        // The stack holds at most the tree's depth + 1 nodes (see `SAH_DEPTH`).
        let mut stack = [0u32; STACK];
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let n = stack[top];
            let node = self.nodes[n as usize];
            if slab_near(node.min, node.max, origin, inv, *reach).is_none() {
                continue;
            }
            if node.count == 0 {
                let near = |c: u32| {
                    let c = self.nodes[c as usize];
                    slab_near(c.min, c.max, origin, inv, *reach)
                };
                match (near(node.first), near(node.right)) {
                    (Some(a), Some(b)) => {
                        // The nearer child on top, visited first.
                        let (far, near) = if b < a {
                            (node.first, node.right)
                        } else {
                            (node.right, node.first)
                        };
                        stack[top] = far;
                        stack[top + 1] = near;
                        top += 2;
                    }
                    (Some(_), None) => {
                        stack[top] = node.first;
                        top += 1;
                    }
                    (None, Some(_)) => {
                        stack[top] = node.right;
                        top += 1;
                    }
                    (None, None) => {}
                }
                continue;
            }
            for i in node.first as usize..(node.first + node.count) as usize {
                if let Some(t) = intersect(&self.triangles[i], origin, dir) {
                    if t > 0.0 && t < *reach {
                        *reach = t;
                        if visit(i) {
                            return;
                        }
                    }
                }
            }
        }
    }
}

/// Where the ray enters an axis-aligned box (slab test) within `0 ≤ t ≤ max_t`, if it does.
fn slab_near(min: Vec3, max: Vec3, origin: Vec3, inv: Vec3, max_t: f32) -> Option<f32> {
    let t0 = (min - origin) * inv;
    let t1 = (max - origin) * inv;
    let near = t0.min(t1).max_element().max(0.0);
    let far = t0.max(t1).min_element().min(max_t);
    (near <= far).then_some(near)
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
