//! Nearest surface samples of a point: a k-d tree over the object's samples.
//!
//! The grasp stage (§V-B) closes every finger link in small angle steps and
//! asks at each step how near the link's axis comes to the object's
//! samples; a tree built once per plan answers each query in O(log n).
//! Distances are `sqrt((dx² + dy²) + dz²)` of the smallest squared distance,
//! the same arithmetic as scipy's `cKDTree.query`, so both give the same
//! numbers bit for bit.

use crate::geom::V3;

/// Samples at most this many per leaf.
const LEAF_SIZE: usize = 8;

#[derive(Clone, Copy, Debug)]
struct Node {
    lo: V3,
    hi: V3,
    /// A leaf holds `count` > 0 samples, `points[start..start + count]`; an
    /// inner node has `count` 0 and children `left` and `right`.
    start: usize,
    count: usize,
    left: usize,
    right: usize,
}

impl Node {
    /// Squared distance from `p` to the node's box (0 inside): a lower bound
    /// of every sample's squared distance below it.
    #[inline]
    fn distance2(&self, p: V3) -> f64 {
        let mut s = 0.0;
        for a in 0..3 {
            let d = (self.lo[a] - p[a]).max(0.0).max(p[a] - self.hi[a]);
            s += d * d;
        }
        s
    }
}

/// The squared distance of cKDTree: `(dx² + dy²) + dz²`.
#[inline]
fn squared(p: V3, q: V3) -> f64 {
    let (dx, dy, dz) = (p[0] - q[0], p[1] - q[1], p[2] - q[2]);
    dx * dx + dy * dy + dz * dz
}

/// A static k-d tree of points (the object's surface samples).
pub struct PointTree {
    /// the samples in tree order
    points: Vec<V3>,
    /// `index[i]`: position of `points[i]` in the caller's array
    index: Vec<usize>,
    nodes: Vec<Node>,
}

impl PointTree {
    pub fn new(points: &[V3]) -> PointTree {
        let mut index: Vec<usize> = (0..points.len()).collect();
        let mut nodes = Vec::with_capacity(2 * points.len() / LEAF_SIZE + 1);
        if !points.is_empty() {
            build(points, &mut index, 0, points.len(), &mut nodes);
        }
        let ordered = index.iter().map(|&i| points[i]).collect();
        PointTree { points: ordered, index, nodes }
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// (distance, caller's index) of the sample nearest `p`; (∞, usize::MAX)
    /// for an empty tree.
    pub fn nearest(&self, p: V3) -> (f64, usize) {
        let mut best = (f64::INFINITY, usize::MAX);
        if self.nodes.is_empty() {
            return best;
        }
        let mut stack = Vec::with_capacity(64);
        stack.push(0usize);
        while let Some(i) = stack.pop() {
            let node = &self.nodes[i];
            if node.distance2(p) > best.0 {
                continue;
            }
            if node.count > 0 {
                for j in node.start..node.start + node.count {
                    let d2 = squared(p, self.points[j]);
                    if d2 < best.0 || (d2 == best.0 && self.index[j] < best.1) {
                        best = (d2, self.index[j]);
                    }
                }
            } else {
                self.push_children(node, p, &mut stack);
            }
        }
        (best.0.sqrt(), best.1)
    }

    /// The `k` nearest samples of `p` as (distance, caller's index), nearest
    /// first (fewer when the tree holds fewer).
    pub fn k_nearest(&self, p: V3, k: usize) -> Vec<(f64, usize)> {
        // (squared distance, index), sorted ascending, at most k
        let mut best: Vec<(f64, usize)> = Vec::with_capacity(k + 1);
        if self.nodes.is_empty() || k == 0 {
            return best;
        }
        let worst = |best: &Vec<(f64, usize)>| if best.len() < k { f64::INFINITY } else { best[best.len() - 1].0 };
        let mut stack = Vec::with_capacity(64);
        stack.push(0usize);
        while let Some(i) = stack.pop() {
            let node = &self.nodes[i];
            if node.distance2(p) > worst(&best) {
                continue;
            }
            if node.count > 0 {
                for j in node.start..node.start + node.count {
                    let d2 = squared(p, self.points[j]);
                    if d2 > worst(&best) {
                        continue;
                    }
                    let key = (d2, self.index[j]);
                    let at = best.partition_point(|e| e.0 < key.0 || (e.0 == key.0 && e.1 < key.1));
                    best.insert(at, key);
                    best.truncate(k);
                }
            } else {
                self.push_children(node, p, &mut stack);
            }
        }
        best.into_iter().map(|(d2, i)| (d2.sqrt(), i)).collect()
    }

    /// Whether some sample's distance d to `p` has `hit(d)`, for a `hit`
    /// that holds for small distances and fails beyond `reach` (metres):
    /// the search visits only the samples within about `reach` and stops
    /// at the first hit.
    pub fn any_within(&self, p: V3, reach: f64, hit: impl Fn(f64) -> bool) -> bool {
        if self.nodes.is_empty() || !(reach >= 0.0) {
            return false;
        }
        // a little beyond reach², so that no rounding of the box bound
        // skips a sample the exact test would take
        let bound = reach * reach * (1.0 + 1e-9) + 1e-300;
        let mut stack = Vec::with_capacity(64);
        stack.push(0usize);
        while let Some(i) = stack.pop() {
            let node = &self.nodes[i];
            if node.distance2(p) > bound {
                continue;
            }
            if node.count > 0 {
                for j in node.start..node.start + node.count {
                    let d2 = squared(p, self.points[j]);
                    if d2 <= bound && hit(d2.sqrt()) {
                        return true;
                    }
                }
            } else {
                self.push_children(node, p, &mut stack);
            }
        }
        false
    }

    /// Call `visit` with every sample that may lie within `reach` of `p`
    /// (all those that do, and some a little farther: the caller tests the
    /// distance itself), in no particular order.
    pub fn visit_near(&self, p: V3, reach: f64, mut visit: impl FnMut(V3)) {
        if self.nodes.is_empty() || !(reach >= 0.0) {
            return;
        }
        let bound = reach * reach * (1.0 + 1e-9) + 1e-300;
        let mut stack = Vec::with_capacity(64);
        stack.push(0usize);
        while let Some(i) = stack.pop() {
            let node = &self.nodes[i];
            if node.distance2(p) > bound {
                continue;
            }
            if node.count > 0 {
                for &q in &self.points[node.start..node.start + node.count] {
                    visit(q);
                }
            } else {
                stack.push(node.left);
                stack.push(node.right);
            }
        }
    }

    #[inline]
    fn push_children(&self, node: &Node, p: V3, stack: &mut Vec<usize>) {
        // nearer child last, so it is searched first
        let (l, r) = (node.left, node.right);
        if self.nodes[l].distance2(p) < self.nodes[r].distance2(p) {
            stack.push(r);
            stack.push(l);
        } else {
            stack.push(l);
            stack.push(r);
        }
    }
}

fn build(points: &[V3], index: &mut [usize], start: usize, end: usize, nodes: &mut Vec<Node>) -> usize {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for &i in &index[start..end] {
        for a in 0..3 {
            lo[a] = lo[a].min(points[i][a]);
            hi[a] = hi[a].max(points[i][a]);
        }
    }
    let me = nodes.len();
    nodes.push(Node { lo, hi, start, count: end - start, left: 0, right: 0 });
    if end - start <= LEAF_SIZE {
        return me;
    }
    let axis = (0..3).max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b]))).unwrap_or(0);
    let mid = start + (end - start) / 2;
    index[start..end]
        .select_nth_unstable_by(mid - start, |&a, &b| points[a][axis].total_cmp(&points[b][axis]).then(a.cmp(&b)));
    let left = build(points, index, start, mid, nodes);
    let right = build(points, index, mid, end, nodes);
    nodes[me].count = 0;
    nodes[me].left = left;
    nodes[me].right = right;
    me
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cloud(n: usize, seed: u64) -> Vec<V3> {
        let mut state = seed;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        (0..n).map(|_| [next() - 0.5, next() - 0.5, 0.2 * next()]).collect()
    }

    #[test]
    fn nearest_and_k_nearest_agree_with_brute_force() {
        let pts = cloud(3000, 7);
        let tree = PointTree::new(&pts);
        for q in cloud(200, 99) {
            let mut all: Vec<(f64, usize)> = pts.iter().enumerate().map(|(i, &p)| (squared(q, p), i)).collect();
            all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            let (d, i) = tree.nearest(q);
            assert_eq!((d, i), (all[0].0.sqrt(), all[0].1));
            let k = tree.k_nearest(q, 8);
            let want: Vec<(f64, usize)> = all[..8].iter().map(|&(d2, i)| (d2.sqrt(), i)).collect();
            assert_eq!(k, want);
            let r = all[5].0.sqrt();
            assert!(tree.any_within(q, r, |d| d <= r));
            assert!(!tree.any_within(q, 0.999 * all[0].0.sqrt(), |d| d < 0.999 * all[0].0.sqrt()));
        }
    }

    #[test]
    fn an_empty_tree_finds_nothing() {
        let tree = PointTree::new(&[]);
        assert_eq!(tree.nearest([0.0; 3]).0, f64::INFINITY);
        assert!(tree.k_nearest([0.0; 3], 3).is_empty());
        assert!(!tree.any_within([0.0; 3], 1.0, |_| true));
    }
}
