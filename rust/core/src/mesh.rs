//! Exact distance from points to a triangle mesh, through a bounding-volume
//! hierarchy of its triangles.
//!
//! The grasp check (stage 10) asks for the exact distance of thousands of
//! hand points to the object mesh for every hand frame it tries; a BVH built
//! once per plan answers each in O(log F) triangle tests.

use crate::geom::{add, dot, scale, sub, V3};
use rayon::prelude::*;

/// Triangles at most this many per leaf.
const LEAF_SIZE: usize = 4;

#[derive(Clone, Copy, Debug)]
struct Aabb {
    lo: V3,
    hi: V3,
}

impl Aabb {
    fn empty() -> Self {
        Aabb { lo: [f64::INFINITY; 3], hi: [f64::NEG_INFINITY; 3] }
    }
    fn grow(&mut self, p: V3) {
        for ((lo, hi), x) in self.lo.iter_mut().zip(self.hi.iter_mut()).zip(p) {
            *lo = lo.min(x);
            *hi = hi.max(x);
        }
    }
    /// Squared distance from `p` to the box (0 inside).
    fn distance2(&self, p: V3) -> f64 {
        (0..3)
            .map(|a| (self.lo[a] - p[a]).max(0.0).max(p[a] - self.hi[a]))
            .map(|d| d * d)
            .sum()
    }
}

#[derive(Clone, Copy, Debug)]
struct Node {
    bounds: Aabb,
    /// A leaf holds `count` > 0 triangles, `order[start..start + count]`;
    /// an inner node has `count` 0 and children `left` and `right`.
    start: usize,
    count: usize,
    left: usize,
    right: usize,
}

/// A triangle mesh ready for closest-point queries.
pub struct TriangleBvh {
    triangles: Vec<[V3; 3]>,
    order: Vec<usize>,
    nodes: Vec<Node>,
}

/// Closest point of a query: the point on the mesh, its distance and the
/// index of its triangle in the faces given to [`TriangleBvh::new`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Closest {
    pub point: V3,
    pub distance: f64,
    pub face: usize,
}

impl TriangleBvh {
    /// The hierarchy of `faces` (indices into `vertices`). Panics on an
    /// index out of range (the caller checks).
    pub fn new(vertices: &[V3], faces: &[[usize; 3]]) -> Self {
        let triangles: Vec<[V3; 3]> =
            faces.iter().map(|f| [vertices[f[0]], vertices[f[1]], vertices[f[2]]]).collect();
        let centroids: Vec<V3> =
            triangles.iter().map(|t| scale(add(add(t[0], t[1]), t[2]), 1.0 / 3.0)).collect();
        let mut order: Vec<usize> = (0..triangles.len()).collect();
        let mut nodes = Vec::with_capacity(2 * triangles.len() / LEAF_SIZE + 1);
        if !triangles.is_empty() {
            build(&triangles, &centroids, &mut order, 0, triangles.len(), &mut nodes);
        }
        TriangleBvh { triangles, order, nodes }
    }

    pub fn is_empty(&self) -> bool {
        self.triangles.is_empty()
    }

    /// The closest point of the mesh to `p` (None for a mesh without faces).
    pub fn closest(&self, p: V3) -> Option<Closest> {
        if self.nodes.is_empty() {
            return None;
        }
        let mut best = Closest { point: p, distance: f64::INFINITY, face: usize::MAX };
        let mut best2 = f64::INFINITY;
        let mut stack = vec![0usize];
        while let Some(i) = stack.pop() {
            let node = &self.nodes[i];
            if node.bounds.distance2(p) >= best2 {
                continue;
            }
            if node.count > 0 {
                for &t in &self.order[node.start..node.start + node.count] {
                    let q = closest_on_triangle(p, &self.triangles[t]);
                    let d = sub(p, q);
                    let d2 = dot(d, d);
                    if d2 < best2 || (d2 == best2 && t < best.face) {
                        best2 = d2;
                        best = Closest { point: q, distance: d2.sqrt(), face: t };
                    }
                }
            } else {
                // nearer child last, so it is searched first
                let (l, r) = (node.left, node.right);
                let (dl, dr) = (self.nodes[l].bounds.distance2(p), self.nodes[r].bounds.distance2(p));
                if dl < dr {
                    stack.push(r);
                    stack.push(l);
                } else {
                    stack.push(l);
                    stack.push(r);
                }
            }
        }
        Some(best)
    }

    /// [`Self::closest`] for many points, in parallel.
    pub fn closest_many(&self, points: &[V3]) -> Vec<Option<Closest>> {
        points.par_iter().map(|&p| self.closest(p)).collect()
    }
}

/// Node over order[start..end], split at the median centroid of the box's
/// longest axis; returns its index.
fn build(triangles: &[[V3; 3]], centroids: &[V3], order: &mut [usize], start: usize, end: usize,
         nodes: &mut Vec<Node>) -> usize {
    let mut bounds = Aabb::empty();
    let mut centre_box = Aabb::empty();
    for &t in &order[start..end] {
        for v in &triangles[t] {
            bounds.grow(*v);
        }
        centre_box.grow(centroids[t]);
    }
    let index = nodes.len();
    nodes.push(Node { bounds, start, count: end - start, left: 0, right: 0 });
    if end - start <= LEAF_SIZE {
        return index;
    }
    let extent = sub(centre_box.hi, centre_box.lo);
    let axis = (0..3).fold(0, |best, a| if extent[a] > extent[best] { a } else { best });
    let mid = start + (end - start) / 2;
    order[start..end].select_nth_unstable_by(mid - start, |&a, &b| {
        centroids[a][axis].total_cmp(&centroids[b][axis]).then(a.cmp(&b))
    });
    let left = build(triangles, centroids, order, start, mid, nodes);
    let right = build(triangles, centroids, order, mid, end, nodes);
    nodes[index].count = 0;
    nodes[index].left = left;
    nodes[index].right = right;
    index
}

/// The point of triangle `t` closest to `p` (Ericson, *Real-Time Collision
/// Detection*, 5.1.5: by the Voronoi region of `p`).
pub fn closest_on_triangle(p: V3, t: &[V3; 3]) -> V3 {
    let (a, b, c) = (t[0], t[1], t[2]);
    let ab = sub(b, a);
    let ac = sub(c, a);
    let ap = sub(p, a);
    let d1 = dot(ab, ap);
    let d2 = dot(ac, ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = sub(p, b);
    let d3 = dot(ab, bp);
    let d4 = dot(ac, bp);
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return add(a, scale(ab, d1 / (d1 - d3)));
    }
    let cp = sub(p, c);
    let d5 = dot(ab, cp);
    let d6 = dot(ac, cp);
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return add(a, scale(ac, d2 / (d2 - d6)));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return add(b, scale(sub(c, b), (d4 - d3) / ((d4 - d3) + (d5 - d6))));
    }
    let denom = 1.0 / (va + vb + vc);
    add(a, add(scale(ab, vb * denom), scale(ac, vc * denom)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::dist;

    fn unit_triangle() -> [V3; 3] {
        [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
    }

    #[test]
    fn closest_point_of_a_triangle_in_each_voronoi_region() {
        let t = unit_triangle();
        // above the face: straight down
        assert_eq!(closest_on_triangle([0.25, 0.25, 2.0], &t), [0.25, 0.25, 0.0]);
        // beyond a vertex
        assert_eq!(closest_on_triangle([-1.0, -1.0, 0.5], &t), [0.0, 0.0, 0.0]);
        assert_eq!(closest_on_triangle([3.0, -0.5, 0.0], &t), [1.0, 0.0, 0.0]);
        // beside the edge x = 0 and beside the hypotenuse
        assert_eq!(closest_on_triangle([-2.0, 0.5, 1.0], &t), [0.0, 0.5, 0.0]);
        let q = closest_on_triangle([1.0, 1.0, 0.0], &t);
        assert!(dist(q, [0.5, 0.5, 0.0]) < 1e-15);
    }

    /// An octahedron's faces against brute force over random points.
    #[test]
    fn bvh_agrees_with_brute_force() {
        let v: Vec<V3> = vec![[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, -1.0, 0.0],
                              [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]];
        let mut faces = Vec::new();
        for &x in &[0usize, 1] {
            for &y in &[2usize, 3] {
                for &z in &[4usize, 5] {
                    faces.push([x, y, z]);
                }
            }
        }
        // subdivide each face into many small triangles so the tree is deep
        let mut verts = v.clone();
        let mut fine = Vec::new();
        let n = 12;
        for f in &faces {
            let (a, b, c) = (v[f[0]], v[f[1]], v[f[2]]);
            let mut idx = vec![vec![0usize; n + 1]; n + 1];
            for i in 0..=n {
                for j in 0..=(n - i) {
                    let (s, t) = (i as f64 / n as f64, j as f64 / n as f64);
                    idx[i][j] = verts.len();
                    verts.push(add(a, add(scale(sub(b, a), s), scale(sub(c, a), t))));
                }
            }
            for i in 0..n {
                for j in 0..(n - i) {
                    fine.push([idx[i][j], idx[i + 1][j], idx[i][j + 1]]);
                    if j + 1 < n - i {
                        fine.push([idx[i + 1][j], idx[i + 1][j + 1], idx[i][j + 1]]);
                    }
                }
            }
        }
        let bvh = TriangleBvh::new(&verts, &fine);
        let mut state = 12345u64;
        let mut rand = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64) * 4.0 - 2.0
        };
        for _ in 0..500 {
            let p = [rand(), rand(), rand()];
            let got = bvh.closest(p).unwrap();
            let want = fine
                .iter()
                .map(|f| dist(p, closest_on_triangle(p, &[verts[f[0]], verts[f[1]], verts[f[2]]])))
                .fold(f64::INFINITY, f64::min);
            assert!((got.distance - want).abs() < 1e-12, "{p:?}: {} vs {want}", got.distance);
            assert!((dist(p, got.point) - got.distance).abs() < 1e-12);
        }
        // a point on the octahedron's face |x|+|y|+|z| = 1 has distance 1/√3 from the centre
        let c = bvh.closest([0.0, 0.0, 0.0]).unwrap();
        assert!((c.distance - 1.0 / 3f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn a_mesh_without_faces_has_no_closest_point() {
        let bvh = TriangleBvh::new(&[[0.0; 3]], &[]);
        assert!(bvh.is_empty() && bvh.closest([1.0, 2.0, 3.0]).is_none());
    }
}
