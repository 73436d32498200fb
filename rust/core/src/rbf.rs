//! Evaluation of the paper's offset RBF (§V-A):
//!
//! f(x) = Σ_i w_i φ(‖x − c_i‖) + c0 + c1·x + c2·y + c3·z,   φ(t) = t.
//!
//! The linear system is solved in Python (scipy); this module only evaluates
//! f, ∇f and the Hessian at many points, in parallel over points.

use crate::geom::V3;
use rayon::prelude::*;

/// A fitted RBF: `centres` (n), `weights` (n) and the linear polynomial
/// `poly = [c0, c1, c2, c3]`.
pub struct Rbf<'a> {
    pub centres: &'a [V3],
    pub weights: &'a [f64],
    pub poly: [f64; 4],
}

impl Rbf<'_> {
    /// f(x).
    pub fn value(&self, x: V3) -> f64 {
        let mut s = self.poly[0] + self.poly[1] * x[0] + self.poly[2] * x[1] + self.poly[3] * x[2];
        for (c, w) in self.centres.iter().zip(self.weights) {
            let dx = x[0] - c[0];
            let dy = x[1] - c[1];
            let dz = x[2] - c[2];
            s += w * (dx * dx + dy * dy + dz * dz).sqrt();
        }
        s
    }

    /// (f, ∇f, Hessian as row-major 3×3). ∇‖x−c‖ = u, H = (I − u uᵀ)/t with
    /// u = (x−c)/t; a centre closer than 1e-12 contributes nothing (its
    /// derivative is undefined there and the term is zero).
    pub fn derivatives(&self, x: V3) -> (f64, V3, [f64; 9]) {
        let mut f = self.poly[0] + self.poly[1] * x[0] + self.poly[2] * x[1] + self.poly[3] * x[2];
        let mut g = [self.poly[1], self.poly[2], self.poly[3]];
        let mut h = [0.0; 9];
        for (c, w) in self.centres.iter().zip(self.weights) {
            let d = [x[0] - c[0], x[1] - c[1], x[2] - c[2]];
            let t = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            f += w * t;
            if t < 1e-12 {
                continue;
            }
            let u = [d[0] / t, d[1] / t, d[2] / t];
            for a in 0..3 {
                g[a] += w * u[a];
                for b in 0..3 {
                    let delta = if a == b { 1.0 } else { 0.0 };
                    h[3 * a + b] += w * (delta - u[a] * u[b]) / t;
                }
            }
        }
        (f, g, h)
    }
}

/// Points evaluated together by [`Rbf::values`].
const LANES: usize = 8;

impl Rbf<'_> {
    /// f at `LANES` points at once (structure of arrays: x, y, z). Each
    /// lane performs exactly the operations of [`Rbf::value`] in the same
    /// order, so the results are the same bit for bit; the lanes are
    /// independent, which lets the compiler keep several square roots and
    /// sums in flight (vector instructions across points).
    #[inline(always)]
    fn values_inline(&self, x: &[[f64; LANES]; 3]) -> [f64; LANES] {
        let mut s = [0.0; LANES];
        for l in 0..LANES {
            s[l] = self.poly[0] + self.poly[1] * x[0][l] + self.poly[2] * x[1][l] + self.poly[3] * x[2][l];
        }
        for (c, &w) in self.centres.iter().zip(self.weights) {
            for l in 0..LANES {
                let dx = x[0][l] - c[0];
                let dy = x[1][l] - c[1];
                let dz = x[2][l] - c[2];
                s[l] += w * (dx * dx + dy * dy + dz * dz).sqrt();
            }
        }
        s
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn values_avx2(&self, x: &[[f64; LANES]; 3]) -> [f64; LANES] {
        self.values_inline(x)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn values_avx512(&self, x: &[[f64; LANES]; 3]) -> [f64; LANES] {
        self.values_inline(x)
    }

    /// f at up to `LANES` points (the rest of `out` untouched).
    fn values(&self, points: &[V3], out: &mut [f64]) {
        debug_assert!(points.len() <= LANES && out.len() >= points.len());
        let mut x = [[0.0; LANES]; 3];
        for (l, p) in points.iter().enumerate() {
            for a in 0..3 {
                x[a][l] = p[a];
            }
        }
        // lanes past the points repeat the first point (their values are dropped)
        for l in points.len()..LANES {
            for a in 0..3 {
                x[a][l] = points[0][a];
            }
        }
        #[cfg(target_arch = "x86_64")]
        let s = if std::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F (checked just above)
            unsafe { self.values_avx512(&x) }
        } else if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above)
            unsafe { self.values_avx2(&x) }
        } else {
            self.values_inline(&x)
        };
        #[cfg(not(target_arch = "x86_64"))]
        let s = self.values_inline(&x);
        out[..points.len()].copy_from_slice(&s[..points.len()]);
    }
}

impl Rbf<'_> {
    /// (f, ∇f) at `LANES` points at once: lane by lane the operations of
    /// [`Rbf::derivatives`] for f and ∇f in the same order (the Hessian's
    /// are left out), so the numbers are the same bit for bit.
    #[inline(always)]
    fn gradients_inline(&self, x: &[[f64; LANES]; 3]) -> ([f64; LANES], [[f64; LANES]; 3]) {
        let mut f = [0.0; LANES];
        let mut g = [[self.poly[1]; LANES], [self.poly[2]; LANES], [self.poly[3]; LANES]];
        for l in 0..LANES {
            f[l] = self.poly[0] + self.poly[1] * x[0][l] + self.poly[2] * x[1][l] + self.poly[3] * x[2][l];
        }
        for (c, &w) in self.centres.iter().zip(self.weights) {
            for l in 0..LANES {
                let d = [x[0][l] - c[0], x[1][l] - c[1], x[2][l] - c[2]];
                let t = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                f[l] += w * t;
                // a centre closer than 1e-12 adds nothing to the gradient
                let near = t < 1e-12;
                for a in 0..3 {
                    let term = w * (d[a] / t);
                    g[a][l] = if near { g[a][l] } else { g[a][l] + term };
                }
            }
        }
        (f, g)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn gradients_avx2(&self, x: &[[f64; LANES]; 3]) -> ([f64; LANES], [[f64; LANES]; 3]) {
        self.gradients_inline(x)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn gradients_avx512(&self, x: &[[f64; LANES]; 3]) -> ([f64; LANES], [[f64; LANES]; 3]) {
        self.gradients_inline(x)
    }

    /// (f, ∇f) at up to `LANES` points.
    fn gradients(&self, points: &[V3], f_out: &mut [f64], g_out: &mut [V3]) {
        let mut x = [[0.0; LANES]; 3];
        for l in 0..LANES {
            let p = points.get(l).copied().unwrap_or(points[0]);
            for a in 0..3 {
                x[a][l] = p[a];
            }
        }
        #[cfg(target_arch = "x86_64")]
        let (f, g) = if std::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F (checked just above)
            unsafe { self.gradients_avx512(&x) }
        } else if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above)
            unsafe { self.gradients_avx2(&x) }
        } else {
            self.gradients_inline(&x)
        };
        #[cfg(not(target_arch = "x86_64"))]
        let (f, g) = self.gradients_inline(&x);
        for l in 0..points.len() {
            f_out[l] = f[l];
            g_out[l] = [g[0][l], g[1][l], g[2][l]];
        }
    }
}

/// f and ∇f (n×3) at every point, in parallel (blocks of [`LANES`] points):
/// the first two of [`evaluate_derivatives`], the same numbers.
pub fn evaluate_gradients(rbf: &Rbf, points: &[V3]) -> (Vec<f64>, Vec<V3>) {
    let mut f = vec![0.0; points.len()];
    let mut g = vec![[0.0; 3]; points.len()];
    f.par_chunks_mut(LANES)
        .zip(g.par_chunks_mut(LANES))
        .zip(points.par_chunks(LANES))
        .for_each(|((fo, go), p)| rbf.gradients(p, fo, go));
    (f, g)
}

/// f at every point, in parallel (blocks of [`LANES`] points).
pub fn evaluate(rbf: &Rbf, points: &[V3]) -> Vec<f64> {
    let mut out = vec![0.0; points.len()];
    out.par_chunks_mut(LANES).zip(points.par_chunks(LANES)).with_min_len(8).for_each(|(o, p)| rbf.values(p, o));
    out
}

/// f, ∇f (n×3) and Hessians (n×9) at every point, in parallel.
pub fn evaluate_derivatives(rbf: &Rbf, points: &[V3]) -> (Vec<f64>, Vec<V3>, Vec<[f64; 9]>) {
    let out: Vec<(f64, V3, [f64; 9])> = points.par_iter().with_min_len(16).map(|&p| rbf.derivatives(p)).collect();
    let mut f = Vec::with_capacity(out.len());
    let mut g = Vec::with_capacity(out.len());
    let mut h = Vec::with_capacity(out.len());
    for (a, b, c) in out {
        f.push(a);
        g.push(b);
        h.push(c);
    }
    (f, g, h)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_rbf() -> (Vec<V3>, Vec<f64>) {
        let c = vec![[0.0, 0.0, 0.0], [1.0, 0.2, -0.3], [-0.4, 0.9, 0.5]];
        let w = vec![0.7, -0.2, -0.5];
        (c, w)
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let (c, w) = sample_rbf();
        let rbf = Rbf { centres: &c, weights: &w, poly: [0.1, 0.2, -0.3, 0.4] };
        let x = [0.3, -0.2, 0.6];
        let (f, g, h) = rbf.derivatives(x);
        assert!((f - rbf.value(x)).abs() < 1e-14);
        let e = 1e-5;
        for a in 0..3 {
            let mut xp = x;
            let mut xm = x;
            xp[a] += e;
            xm[a] -= e;
            let fd = (rbf.value(xp) - rbf.value(xm)) / (2.0 * e);
            assert!((fd - g[a]).abs() < 1e-8, "grad {a}: {fd} vs {}", g[a]);
            let (_, gp, _) = rbf.derivatives(xp);
            let (_, gm, _) = rbf.derivatives(xm);
            for b in 0..3 {
                let hd = (gp[b] - gm[b]) / (2.0 * e);
                assert!((hd - h[3 * a + b]).abs() < 1e-6, "hess {a}{b}");
            }
        }
    }

    /// The blocked evaluation (several points at a time, vector
    /// instructions) gives exactly the numbers of the one-point sum.
    #[test]
    fn blocked_evaluation_is_the_one_point_sum_bit_for_bit() {
        let mut state = 0x2545_F491_4F6C_DD1Du64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let c: Vec<V3> = (0..300).map(|_| [next(), next(), next()]).collect();
        let w: Vec<f64> = (0..300).map(|_| next()).collect();
        let rbf = Rbf { centres: &c, weights: &w, poly: [0.1, 0.2, -0.3, 0.4] };
        let pts: Vec<V3> = (0..1003).map(|_| [next(), next(), next()]).collect();
        let f = evaluate(&rbf, &pts);
        for (p, v) in pts.iter().zip(&f) {
            assert_eq!(v.to_bits(), rbf.value(*p).to_bits());
        }
    }

    #[test]
    fn blocked_gradients_are_those_of_the_derivatives_bit_for_bit() {
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut c: Vec<V3> = (0..200).map(|_| [next(), next(), next()]).collect();
        let w: Vec<f64> = (0..200).map(|_| next()).collect();
        let mut pts: Vec<V3> = (0..101).map(|_| [next(), next(), next()]).collect();
        pts[7] = c[3]; // on a centre: its term adds nothing to the gradient
        c[5] = pts[50];
        let rbf = Rbf { centres: &c, weights: &w, poly: [0.1, 0.2, -0.3, 0.4] };
        let (f, g) = evaluate_gradients(&rbf, &pts);
        for (i, p) in pts.iter().enumerate() {
            let (f1, g1, _) = rbf.derivatives(*p);
            assert_eq!(f[i].to_bits(), f1.to_bits());
            for a in 0..3 {
                assert_eq!(g[i][a].to_bits(), g1[a].to_bits());
            }
        }
    }

    #[test]
    fn single_centre_is_the_distance_function() {
        let c = vec![[0.0, 0.0, 0.0]];
        let w = vec![1.0];
        let rbf = Rbf { centres: &c, weights: &w, poly: [0.0; 4] };
        let pts = vec![[3.0, 4.0, 0.0], [0.0, 0.0, 2.0]];
        let f = evaluate(&rbf, &pts);
        assert!((f[0] - 5.0).abs() < 1e-14 && (f[1] - 2.0).abs() < 1e-14);
    }
}
