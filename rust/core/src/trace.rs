//! p-based loops (§IV-A, Algorithm 2): from each saddle or maximum q of D_p,
//! descend through two different lower components back to p and join the two
//! halves into a closed polyline through p and q.
//!
//! Discretisation noise makes saddles whose two halves run side by side and
//! enclose nothing (the paper's Fig. 3f kind, with a cusp at p). Such a loop
//! is recognised by its *separation*: the largest distance from a point of
//! one half to the other half. A loop that encloses any part of the object
//! keeps both halves at least r from it, so its separation is at least about
//! 2r; a noise loop's is a voxel or two.

use crate::critical::{find_critical, Critical, Kind};
use crate::distance::Marcher;
use crate::geom::{dist, V3};
use crate::space::{offset_lengths, Space};
use rayon::prelude::*;

/// Tracing parameters (world units).
#[derive(Clone, Copy, Debug)]
pub struct TraceParams {
    /// sweep radius of D_p (the paper's 2h)
    pub radius: f64,
    /// ignore critical points with D_p below this (no cage is that short)
    pub min_value: f64,
    /// minimum separation of the two halves
    pub min_separation: f64,
    /// a critical cell this close to a loop already kept for the same base
    /// point yields the same loop and is skipped
    pub suppress_radius: f64,
    /// at most this many loops per base point, lowest saddles first
    pub max_per_base: usize,
}

/// A traced p-based loop.
#[derive(Clone, Debug)]
pub struct RawLoop {
    /// closed polyline q → … → p → … → q (first point not repeated)
    pub points: Vec<V3>,
    pub base: usize,
    pub critical: V3,
    pub kind: Kind,
    /// D_p at the critical point (half the raw loop length)
    pub value: f64,
    pub separation: f64,
}

/// Counts from one run, for reporting.
#[derive(Clone, Copy, Debug, Default)]
pub struct TraceStats {
    pub bases_used: usize,
    pub saddles: usize,
    pub maxima: usize,
    pub traced: usize,
    pub kept: usize,
}

/// Steepest descent (largest drop per unit length) from `start` until no
/// neighbour is lower, i.e. the cell nearest the base point.
pub fn descend(space: &Space, m: &Marcher, start: usize) -> Vec<usize> {
    let lens = offset_lengths();
    let mut path = vec![start];
    let mut c = start;
    loop {
        let mut best = None;
        let mut best_slope = 0.0;
        for (n, &x) in space.nbr[c].iter().enumerate() {
            if x < 0 || !m.known(x as usize) {
                continue;
            }
            let drop = m.dist[c] - m.dist[x as usize];
            if drop > 0.0 && drop / lens[n] > best_slope {
                best_slope = drop / lens[n];
                best = Some(x as usize);
            }
        }
        match best {
            Some(x) => {
                path.push(x);
                c = x;
            }
            None => return path,
        }
    }
}

/// max over a ∈ `a` of the distance from a to the polyline vertices of `b`.
pub fn separation(a: &[V3], b: &[V3]) -> f64 {
    a.iter().map(|&p| b.iter().map(|&q| dist(p, q)).fold(f64::INFINITY, f64::min)).fold(0.0, f64::max)
}

fn trace_one(space: &Space, m: &Marcher, crit: &Critical, base: V3) -> (Vec<V3>, f64) {
    let half = |s: usize| -> Vec<V3> { descend(space, m, s).into_iter().map(|c| space.position(c)).collect() };
    let a = half(crit.starts[0]);
    let b = half(crit.starts[1]);
    let sep = separation(&a, &b).max(separation(&b, &a));
    let mut pts = Vec::with_capacity(a.len() + b.len() + 2);
    pts.push(space.position(crit.cell));
    pts.extend(a.iter().copied());
    pts.push(base);
    pts.extend(b.iter().rev().copied());
    (pts, sep)
}

/// Raw loops from one base point.
pub fn loops_from_base(
    space: &Space,
    m: &mut Marcher,
    base: V3,
    index: usize,
    p: &TraceParams,
) -> (Vec<RawLoop>, TraceStats) {
    let mut stats = TraceStats::default();
    if m.march(space, base, p.radius) == 0 {
        return (Vec::new(), stats);
    }
    stats.bases_used = 1;
    let crit = find_critical(space, m, p.min_value);
    let mut kept: Vec<RawLoop> = Vec::new();
    for c in &crit {
        match c.kind {
            Kind::Saddle => stats.saddles += 1,
            Kind::Maximum => stats.maxima += 1,
        }
        if kept.len() >= p.max_per_base {
            continue;
        }
        let q = space.position(c.cell);
        let near_kept = kept.iter().any(|l| l.points.iter().any(|&x| dist(x, q) < p.suppress_radius));
        if near_kept {
            continue;
        }
        stats.traced += 1;
        let (points, sep) = trace_one(space, m, c, base);
        if sep < p.min_separation {
            continue;
        }
        kept.push(RawLoop { points, base: index, critical: q, kind: c.kind, value: c.value, separation: sep });
    }
    stats.kept = kept.len();
    (kept, stats)
}

/// Raw loops from every base point, in parallel (one marcher per thread).
/// The output order is by base point, then by critical value: deterministic
/// whatever the thread count.
pub fn loops_from_bases(space: &Space, bases: &[V3], p: &TraceParams) -> (Vec<RawLoop>, TraceStats) {
    let per_base: Vec<(Vec<RawLoop>, TraceStats)> = bases
        .par_iter()
        .enumerate()
        .map_init(|| Marcher::new(space), |m, (i, &b)| loops_from_base(space, m, b, i, p))
        .collect();
    let mut all = Vec::new();
    let mut total = TraceStats::default();
    for (loops, s) in per_base {
        all.extend(loops);
        total.bases_used += s.bases_used;
        total.saddles += s.saddles;
        total.maxima += s.maxima;
        total.traced += s.traced;
        total.kept += s.kept;
    }
    (all, total)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A solid ring (square cross-section) removed from a box: the free space
    /// around it has a handle, and D_p from a point beside the ring must have
    /// a saddle whose loop threads the ring's hole.
    fn box_with_ring(n: usize) -> Space {
        let c = (n as f64 - 1.0) / 2.0;
        let mut mask = vec![true; n * n * n];
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    let (x, y, z) = (i as f64 - c, j as f64 - c, k as f64 - c);
                    let rad = (x * x + y * y).sqrt();
                    if (rad - 7.0).abs() <= 2.5 && z.abs() <= 2.5 {
                        mask[(i * n + j) * n + k] = false;
                    }
                }
            }
        }
        Space::from_mask(&mask, [n, n, n], [0.0; 3], 1.0)
    }

    #[test]
    fn a_ring_gives_a_loop_through_its_hole() {
        let n = 31;
        let s = box_with_ring(n);
        let c = (n as f64 - 1.0) / 2.0;
        let base = [c + 10.0, c, c]; // outside the ring, level with it
        let params =
            TraceParams { radius: 1e9, min_value: 3.0, min_separation: 4.0, suppress_radius: 2.0, max_per_base: 10 };
        let mut m = Marcher::new(&s);
        let (loops, stats) = loops_from_base(&s, &mut m, base, 0, &params);
        assert!(stats.saddles > 0);
        // some loop passes through the hole (radius < 4.5 around the axis, |z| small)
        let threads = loops.iter().any(|l| {
            l.points.iter().any(|p| ((p[0] - c).powi(2) + (p[1] - c).powi(2)).sqrt() < 4.5 && (p[2] - c).abs() < 1.5)
        });
        assert!(threads, "{} loops, none through the hole", loops.len());
    }

    #[test]
    fn descent_ends_at_the_base_point() {
        let s = crate::space::tests::full_box(12, 1.0);
        let mut m = Marcher::new(&s);
        m.march(&s, [2.0, 2.0, 2.0], 1e9);
        let start = s.compact[s.flat_at([10, 9, 8]).unwrap()] as usize;
        let path = descend(&s, &m, start);
        let end = s.position(*path.last().unwrap());
        assert!(dist(end, [2.0, 2.0, 2.0]) < 1e-9);
    }
}
