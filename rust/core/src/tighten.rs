//! Tightening a loop against the continuous offset field (§III-B Def. 2).
//!
//! Voxel paths are staircases and fast marching lengths are a few percent
//! long, so every traced loop is shortened: alternate a Laplacian step (move
//! each vertex half way to the midpoint of its neighbours, which shortens the
//! polyline) with a projection back into the grasping space — Newton steps
//! along ∇f onto {f ≥ r}, then onto each violated half-space of the grown
//! hull. The fixed point is a polyline that is locally shortest in G_r,
//! i.e. a caging loop candidate of Definition 2, including at its base point.
//! A loop that encloses nothing shrinks towards a point; once it is shorter
//! than `min_length` it is reported as collapsed, which is how noise loops
//! are rejected. Coarse-to-fine (…, 4, 2, 1 × the spacing) for speed; only
//! the hull planes near the loop are tested.

use crate::field::GridField;
use crate::geom::{add, closed_length, dot, resample_closed, scale, sub, V3};
use rayon::prelude::*;

/// The grasping space as continuous constraints.
pub struct Constraints<'a> {
    /// offset function f sampled on the grid
    pub field: GridField<'a>,
    /// the offset r: points must satisfy f ≥ level
    pub level: f64,
    /// and f ≤ level_max (+∞ in the embedding space; finite for the
    /// surface-shell baseline)
    pub level_max: f64,
    /// half-spaces [nx, ny, nz, d] with unit n: inside when n·x ≤ d
    pub hull: &'a [[f64; 4]],
}

#[derive(Clone, Copy, Debug)]
pub struct TightenParams {
    /// final vertex spacing
    pub spacing: f64,
    /// resolution levels, coarsest first: spacing·2^(levels−1), …, spacing
    pub levels: u32,
    /// Laplacian steps per resolution level at most
    pub max_iterations: usize,
    /// stop a level when the length changes by less than this fraction over 5 steps
    pub tolerance: f64,
    /// shorter than this: collapsed (encloses nothing)
    pub min_length: f64,
    /// compare a level's first convergence check with the loop as resampled
    /// and projected for that level (true), not with the length the
    /// previous level ended at (false, the default so far). Those two can
    /// agree by chance while the loop is still far from still: Fertility's
    /// 0.31 m loop (seed 3) was called converged at 0.3165 m, jagged, and
    /// tightened again came back 3.5% shorter. Not the default yet: measured
    /// on the noise benchmark it trades one near-threshold cell for another
    /// (docs/results/noise.md, "Tightening's convergence check")
    pub check_from_resampled: bool,
}

#[derive(Clone, Debug)]
pub struct Tightened {
    pub points: Vec<V3>,
    pub length: f64,
    pub collapsed: bool,
    pub converged: bool,
    pub iterations: usize,
    /// largest miss of a vertex (Constraints::violation, metres) after the last projection
    pub violation: f64,
    /// the loop grew past GROWTH_LIMIT times its starting length and was
    /// given up: it is no caging loop (`points` are where it stopped)
    pub diverged: bool,
}

/// A loop being tightened only gets shorter, apart from the small changes
/// of resampling; one that grows past this many times the length it was given is
/// being pushed about by a field it cannot satisfy
/// (vertices where f < r by more than the Newton steps can mend, each moved
/// its own way) and would grow without end: every resampling adds vertices
/// in proportion to the length. Measured: a noisy cloud of a lamp (σ = 10 mm)
/// had loops 11 mm short of r whose length doubled every 10–20 steps; the
/// plan ran out of memory (18 GB) before this limit.
pub const GROWTH_LIMIT: f64 = 3.0;

impl<'a> Constraints<'a> {
    /// The same constraints with only the hull planes that come within
    /// `margin` of some point of `pts` (the others cannot bind while no
    /// point moves further than `margin`).
    pub fn near(&self, pts: &[V3], margin: f64, store: &'a mut Vec<[f64; 4]>) -> Constraints<'a>
    where
        Self: Sized,
    {
        store.clear();
        store.extend(
            self.hull
                .iter()
                .copied()
                .filter(|p| pts.iter().any(|x| p[0] * x[0] + p[1] * x[1] + p[2] * x[2] - p[3] > -margin)),
        );
        Constraints {
            field: GridField { values: self.field.values, ..self.field },
            level: self.level,
            level_max: self.level_max,
            hull: store,
        }
    }

    /// Move `x` into G_r: Newton onto f = level where f < level, then onto
    /// the violated hull planes; three rounds. A point already inside
    /// returns after one look-up of the field, and each round's closing
    /// look-up serves as the next round's first (the point has not moved
    /// in between); the gradient is computed only for a Newton step.
    pub fn project(&self, mut x: V3) -> V3 {
        let h = self.field.h;
        let mut v = self.field.value(x);
        for _ in 0..3 {
            let goal = if v < self.level {
                self.level
            } else if v > self.level_max {
                self.level_max
            } else {
                v
            };
            let off_level = goal != v;
            if off_level {
                let g = self.field.sample(x).1;
                let gg = dot(g, g);
                if gg > 1e-18 {
                    let mut step = (goal - v) / gg;
                    let move_len = step * gg.sqrt();
                    if move_len > h {
                        step *= h / move_len;
                    }
                    x = add(x, scale(g, step));
                }
            }
            let mut outside = false;
            for p in self.hull {
                let s = p[0] * x[0] + p[1] * x[1] + p[2] * x[2] - p[3];
                if s > 0.0 {
                    x = sub(x, scale([p[0], p[1], p[2]], s));
                    outside = true;
                }
            }
            if !off_level && !outside {
                // x has not moved and level ≤ v ≤ level_max: inside
                break;
            }
            v = self.field.value(x);
            if !outside && v >= self.level - 1e-9 * h && v <= self.level_max + 1e-9 * h {
                break;
            }
        }
        x
    }

    /// [`Constraints::project`] of every point, the same points: the points
    /// already inside are recognised [`PROJECT_LANES`] at a time (vector
    /// instructions where the CPU has them), the others are projected one
    /// by one.
    pub fn project_all(&self, pts: Vec<V3>) -> Vec<V3> {
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx512f") {
                // SAFETY: the CPU has AVX-512F (checked just above)
                return unsafe { self.project_all_avx512(pts) };
            }
            if std::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU has AVX2 (checked just above)
                return unsafe { self.project_all_avx2(pts) };
            }
        }
        self.project_all_inline(pts)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn project_all_avx512(&self, pts: Vec<V3>) -> Vec<V3> {
        self.project_all_inline(pts)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn project_all_avx2(&self, pts: Vec<V3>) -> Vec<V3> {
        self.project_all_inline(pts)
    }

    #[inline(always)]
    fn project_all_inline(&self, mut pts: Vec<V3>) -> Vec<V3> {
        for block in pts.chunks_mut(PROJECT_LANES) {
            self.project_lanes(block);
        }
        pts
    }

    /// [`Constraints::project`] of up to [`PROJECT_LANES`] points in place,
    /// lane by lane the same operations: a lane stops where `project` would
    /// break out of its rounds, and a round is skipped once every lane has
    /// stopped.
    #[inline(always)]
    fn project_lanes(&self, block: &mut [V3]) {
        const L: usize = PROJECT_LANES;
        let h = self.field.h;
        let mut x = [[0.0; L]; 3];
        let mut active = [false; L];
        for l in 0..L {
            // lanes past the block's points repeat its first, inactive
            let p = block.get(l).copied().unwrap_or(block[0]);
            active[l] = l < block.len();
            for a in 0..3 {
                x[a][l] = p[a];
            }
        }
        let mut v = self.field.values(&x);
        for _ in 0..3 {
            let mut goal = [0.0; L];
            let mut off = [false; L];
            for l in 0..L {
                goal[l] = if v[l] < self.level {
                    self.level
                } else if v[l] > self.level_max {
                    self.level_max
                } else {
                    v[l]
                };
                off[l] = goal[l] != v[l];
            }
            if (0..L).any(|l| active[l] && off[l]) {
                let g = self.field.gradients(&x);
                for l in 0..L {
                    if !(active[l] && off[l]) {
                        continue;
                    }
                    let gl = [g[0][l], g[1][l], g[2][l]];
                    let gg = dot(gl, gl);
                    if gg > 1e-18 {
                        let mut step = (goal[l] - v[l]) / gg;
                        let move_len = step * gg.sqrt();
                        if move_len > h {
                            step *= h / move_len;
                        }
                        for a in 0..3 {
                            x[a][l] += gl[a] * step;
                        }
                    }
                }
            }
            let mut outside = [false; L];
            for p in self.hull {
                for l in 0..L {
                    let s = p[0] * x[0][l] + p[1] * x[1][l] + p[2] * x[2][l] - p[3];
                    if active[l] && s > 0.0 {
                        for a in 0..3 {
                            x[a][l] -= p[a] * s;
                        }
                        outside[l] = true;
                    }
                }
            }
            for l in 0..L {
                // x has not moved and level ≤ v ≤ level_max: inside
                active[l] &= off[l] || outside[l];
            }
            if !active.iter().any(|&a| a) {
                break;
            }
            v = self.field.values(&x);
            for l in 0..L {
                let fits = v[l] >= self.level - 1e-9 * h && v[l] <= self.level_max + 1e-9 * h;
                active[l] &= outside[l] || !fits;
            }
            if !active.iter().any(|&a| a) {
                break;
            }
        }
        for (l, q) in block.iter_mut().enumerate() {
            *q = [x[0][l], x[1][l], x[2][l]];
        }
    }

    /// How much `x` misses the constraints, metres (0 inside): the offset
    /// deficit r − f (f is a distance, so this is the clearance it lacks;
    /// not divided by |∇f|, which is near 0 on the ridge of a narrow
    /// passage and would inflate a 0.3 mm deficit to millimetres) or the
    /// distance outside the hull, whichever is larger.
    pub fn violation(&self, x: V3) -> f64 {
        let v = self.field.value(x);
        let field_gap = if v < self.level { self.level - v } else { (v - self.level_max).max(0.0) };
        let hull_gap = self.hull.iter().map(|p| p[0] * x[0] + p[1] * x[1] + p[2] * x[2] - p[3]).fold(0.0, f64::max);
        field_gap.max(hull_gap)
    }
}

/// Points [`Constraints::project_all`] projects together (4 measured faster
/// than 2, 8 or 16 on the plans' tightening).
pub const PROJECT_LANES: usize = 4;

fn laplacian_step(pts: &[V3], lambda: f64) -> Vec<V3> {
    let n = pts.len();
    (0..n)
        .map(|i| {
            let a = pts[(i + n - 1) % n];
            let b = pts[(i + 1) % n];
            let mid = scale(add(a, b), 0.5);
            add(pts[i], scale(sub(mid, pts[i]), lambda))
        })
        .collect()
}

/// Insert projected midpoints into segments longer than `max_segment`
/// (a few passes).
fn refine(c: &Constraints, mut pts: Vec<V3>, max_segment: f64) -> Vec<V3> {
    for _ in 0..4 {
        let n = pts.len();
        let mut out = Vec::with_capacity(n + 8);
        let mut split = false;
        for i in 0..n {
            let (a, b) = (pts[i], pts[(i + 1) % n]);
            out.push(a);
            if crate::geom::dist(a, b) > max_segment {
                out.push(c.project(scale(add(a, b), 0.5)));
                split = true;
            }
        }
        pts = out;
        if !split {
            break;
        }
    }
    pts
}

fn vertex_count(length: f64, spacing: f64) -> usize {
    ((length / spacing).round() as usize).max(8)
}

/// Tighten one closed polyline.
pub fn tighten(c: &Constraints, loop_points: &[V3], p: &TightenParams) -> Tightened {
    let start_length = closed_length(loop_points).max(p.min_length);
    let mut pts: Vec<V3> = c.project_all(loop_points.to_vec());
    let mut total_iterations = 0;
    let mut converged = false;
    let mut planes = Vec::new();
    let mut diverged = false;
    'levels: for level in (0..p.levels.max(1)).rev() {
        let spacing = p.spacing * f64::from(1u32 << level);
        let mut length = closed_length(&pts);
        if level > 0 && length / spacing < 12.0 {
            continue; // too few vertices at this level to mean anything
        }
        pts = resample_closed(&pts, vertex_count(length, spacing));
        converged = false;
        // between plane refreshes (every 5 steps) a vertex moves less than this
        let margin = 5.0 * c.field.h + 2.0 * spacing;
        let mut local = c.near(&pts, margin, &mut planes);
        if p.check_from_resampled {
            pts = local.project_all(pts);
            length = closed_length(&pts);
        }
        let mut since_check = 0;
        for _ in 0..p.max_iterations {
            pts = local.project_all(laplacian_step(&pts, 0.5));
            total_iterations += 1;
            since_check += 1;
            if since_check < 5 {
                continue;
            }
            since_check = 0;
            let new_length = closed_length(&pts);
            if new_length < p.min_length {
                converged = false;
                break;
            }
            if !(new_length <= GROWTH_LIMIT * start_length) {
                converged = false;
                diverged = true;
                break 'levels;
            }
            pts = resample_closed(&pts, vertex_count(new_length, spacing));
            pts = local.project_all(pts);
            if (length - new_length).abs() < p.tolerance * new_length {
                converged = true;
                break;
            }
            length = new_length;
            drop(local);
            local = c.near(&pts, margin, &mut planes);
        }
        if closed_length(&pts) < p.min_length {
            break;
        }
    }
    if !diverged {
        // even spacing for the caller: resample once more and project; where
        // the projection spread points apart (round a sharp ridge of S_r), fill in
        let count = vertex_count(closed_length(&pts), p.spacing);
        pts = c.project_all(resample_closed(&pts, count));
        pts = refine(c, pts, 1.5 * p.spacing);
    }
    let length = closed_length(&pts);
    Tightened {
        violation: pts.iter().map(|&x| c.violation(x)).fold(0.0, f64::max),
        collapsed: !diverged && length < p.min_length,
        points: pts,
        length,
        converged,
        iterations: total_iterations,
        diverged,
    }
}

/// Tighten many loops in parallel; output order follows the input.
pub fn tighten_many(c: &Constraints, loops: &[Vec<V3>], p: &TightenParams) -> Vec<Tightened> {
    loops.par_iter().map(|l| tighten(c, l, p)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `count` points of the circle of `radius` round `centre` in the plane z = centre[2].
    fn horizontal_ring(centre: V3, radius: f64, count: usize) -> Vec<V3> {
        (0..count)
            .map(|i| {
                let t = i as f64 / count as f64 * std::f64::consts::TAU;
                [centre[0] + radius * t.cos(), centre[1] + radius * t.sin(), centre[2]]
            })
            .collect()
    }

    /// f = distance from the z axis, sampled on a grid: the offset surface
    /// f = r is a cylinder of radius r; a loose wobbly loop around the axis
    /// must tighten to the circle of length 2πr.
    #[test]
    fn a_loop_round_a_cylinder_tightens_to_the_circle() {
        let n = 41;
        let h = 0.005;
        let origin = [-0.1, -0.1, -0.1];
        let mut v = Vec::with_capacity(n * n * n);
        for i in 0..n {
            for j in 0..n {
                for _k in 0..n {
                    let x = origin[0] + h * i as f64;
                    let y = origin[1] + h * j as f64;
                    v.push((x * x + y * y).sqrt());
                }
            }
        }
        let field = GridField { shape: [n, n, n], origin, h, values: &v };
        let r = 0.03;
        let c = Constraints { field, level: r, level_max: f64::INFINITY, hull: &[] };
        let wobbly: Vec<V3> = (0..60)
            .map(|i| {
                let t = i as f64 / 60.0 * std::f64::consts::TAU;
                let rad = 0.06 + 0.01 * (5.0 * t).sin();
                [rad * t.cos(), rad * t.sin(), 0.01 * (3.0 * t).cos()]
            })
            .collect();
        for check_from_resampled in [false, true] {
            let p = TightenParams {
                spacing: h / 2.0,
                levels: 3,
                max_iterations: 3000,
                tolerance: 1e-6,
                min_length: 0.01,
                check_from_resampled,
            };
            let t = tighten(&c, &wobbly, &p);
            let exact = std::f64::consts::TAU * r;
            assert!(!t.collapsed && !t.diverged);
            assert!((t.length - exact).abs() / exact < 0.01, "{} vs {}", t.length, exact);
            assert!(t.violation < 1e-6);
        }
    }

    /// A field everywhere below the level, rough from node to node (as a wild
    /// fit of a very noisy cloud can be): every vertex is pushed its own way
    /// and the loop grows; it must be given up, not grown without end.
    #[test]
    fn a_loop_the_field_cannot_hold_is_given_up() {
        let n = 31;
        let h = 0.01;
        let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
        let v: Vec<f64> = (0..n * n * n)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                0.5 * h * (state >> 11) as f64 / (1u64 << 53) as f64 // 0 to 5 mm, level 12.5 mm
            })
            .collect();
        let field = GridField { shape: [n, n, n], origin: [0.0; 3], h, values: &v };
        let c = Constraints { field, level: 0.0125, level_max: f64::INFINITY, hull: &[] };
        let ring = horizontal_ring([0.15; 3], 0.05, 40);
        let start = closed_length(&ring);
        let p = TightenParams {
            spacing: 0.0025,
            levels: 2,
            max_iterations: 300,
            tolerance: 2e-4,
            min_length: 0.05,
            check_from_resampled: false,
        };
        let t = tighten(&c, &ring, &p);
        assert!(t.diverged && !t.collapsed && !t.converged);
        assert!(t.length > GROWTH_LIMIT * start, "{} from {}", t.length, start);
        // vertices were last resampled while the length was within the limit
        assert!(t.points.len() as f64 <= GROWTH_LIMIT * start / p.spacing + 1.0, "{}", t.points.len());
    }

    #[test]
    fn a_loop_round_nothing_collapses() {
        let n = 21;
        let v = vec![1.0; n * n * n]; // f = 1 ≥ level everywhere: free space
        let field = GridField { shape: [n, n, n], origin: [0.0; 3], h: 0.01, values: &v };
        let c = Constraints { field, level: 0.5, level_max: f64::INFINITY, hull: &[] };
        let ring = horizontal_ring([0.1; 3], 0.05, 40);
        let p = TightenParams {
            spacing: 0.005,
            levels: 3,
            max_iterations: 5000,
            tolerance: 1e-7,
            min_length: 0.05,
            check_from_resampled: false,
        };
        assert!(tighten(&c, &ring, &p).collapsed);
    }

    #[test]
    fn hull_planes_are_respected() {
        let n = 11;
        let v = vec![1.0; n * n * n];
        let field = GridField { shape: [n, n, n], origin: [0.0; 3], h: 0.1, values: &v };
        let hull = [[0.0, 0.0, 1.0, 0.5]]; // z ≤ 0.5
        let c = Constraints { field, level: 0.0, level_max: f64::INFINITY, hull: &hull };
        let x = c.project([0.2, 0.3, 0.9]);
        assert!((x[2] - 0.5).abs() < 1e-12 && c.violation(x) < 1e-12);
    }

    /// On the flat ridge of a narrow passage |∇f| is near 0; the violation is
    /// the offset deficit r − f there, not the deficit over the gradient.
    #[test]
    fn violation_is_the_offset_deficit_even_where_the_field_is_flat() {
        let n = 11;
        let h = 0.01;
        let mut v = Vec::with_capacity(n * n * n);
        for i in 0..n {
            for _j in 0..n {
                for _k in 0..n {
                    v.push(0.02 + 0.05 * h * i as f64); // slope 0.05 along x
                }
            }
        }
        let field = GridField { shape: [n, n, n], origin: [0.0; 3], h, values: &v };
        let hull = [[0.0, 0.0, 1.0, 0.05]]; // z ≤ 0.05
        let c = Constraints { field, level: 0.0225, level_max: f64::INFINITY, hull: &hull };
        let x = [0.03, 0.05, 0.04]; // f = 0.0215: 1 mm short of r, inside the hull
        assert!((c.violation(x) - 0.001).abs() < 1e-9, "{}", c.violation(x));
        assert!((c.violation([0.08, 0.05, 0.07]) - 0.02).abs() < 1e-9); // f ≥ r, 2 cm outside the hull
    }
}
