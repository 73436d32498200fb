//! A scalar field sampled on the voxel grid, evaluated between grid points by
//! trilinear interpolation. Loop tightening evaluates the offset function f
//! thousands of times per loop; interpolating the grid samples costs a few
//! nanoseconds where the RBF itself costs one pass over all its centres.
//! Outside the grid the nearest border value is used.

use crate::geom::V3;

pub struct GridField<'a> {
    pub shape: [usize; 3],
    pub origin: V3,
    pub h: f64,
    /// values at grid points, C order, length nx·ny·nz
    pub values: &'a [f64],
}

impl GridField<'_> {
    #[inline]
    fn at(&self, i: usize, j: usize, k: usize) -> f64 {
        self.values[(i * self.shape[1] + j) * self.shape[2] + k]
    }

    /// Cell index and fractional position along each axis, clamped to the grid.
    #[inline]
    fn locate(&self, x: V3) -> ([usize; 3], V3) {
        let mut idx = [0usize; 3];
        let mut t = [0.0; 3];
        for a in 0..3 {
            let n = self.shape[a];
            let u = ((x[a] - self.origin[a]) / self.h).clamp(0.0, (n - 1) as f64);
            // u ≥ 0 (or NaN, which casts to 0 as its floor would): the
            // truncating cast is the floor, without a call into libm
            let i = (u as usize).min(n.saturating_sub(2));
            idx[a] = i;
            t[a] = u - i as f64;
        }
        (idx, t)
    }

    /// The value at `x`: the first of [`GridField::sample`], the same
    /// number, without the gradient's work.
    #[inline]
    pub fn value(&self, x: V3) -> f64 {
        let ([i, j, k], [tx, ty, tz]) = self.locate(x);
        let c = |a, b, d| self.at(i + a, j + b, k + d);
        let lerp = |a: f64, b: f64, t: f64| a + (b - a) * t;
        let c00 = lerp(c(0, 0, 0), c(1, 0, 0), tx);
        let c10 = lerp(c(0, 1, 0), c(1, 1, 0), tx);
        let c01 = lerp(c(0, 0, 1), c(1, 0, 1), tx);
        let c11 = lerp(c(0, 1, 1), c(1, 1, 1), tx);
        lerp(lerp(c00, c10, ty), lerp(c01, c11, ty), tz)
    }

    /// Cell indices and fractions of `L` points, as [`GridField::locate`].
    #[inline(always)]
    fn locate_lanes<const L: usize>(&self, x: &[[f64; L]; 3]) -> ([usize; L], [[f64; L]; 3]) {
        let [nx, ny, nz] = self.shape;
        let mut idx = [[0usize; L]; 3];
        let mut t = [[0.0; L]; 3];
        for (a, n) in [nx, ny, nz].into_iter().enumerate() {
            for l in 0..L {
                let u = ((x[a][l] - self.origin[a]) / self.h).clamp(0.0, (n - 1) as f64);
                let i = (u as usize).min(n.saturating_sub(2));
                idx[a][l] = i;
                t[a][l] = u - i as f64;
            }
        }
        let mut base = [0usize; L];
        for l in 0..L {
            base[l] = (idx[0][l] * ny + idx[1][l]) * nz + idx[2][l];
        }
        (base, t)
    }

    /// The eight corner values of the cell at flat index `base`, in the
    /// order c000, c100, c010, c110, c001, c101, c011, c111.
    #[inline(always)]
    fn corners(&self, base: usize) -> [f64; 8] {
        let [_, ny, nz] = self.shape;
        debug_assert!(base + (ny + 1) * nz + 1 < self.values.len());
        // SAFETY: the clamping of locate keeps i ≤ n − 2 on every axis, so
        // the cell's eight corners lie inside the nx·ny·nz values
        let c = |a: usize, b: usize, d: usize| unsafe { *self.values.get_unchecked(base + (a * ny + b) * nz + d) };
        [c(0, 0, 0), c(1, 0, 0), c(0, 1, 0), c(1, 1, 0), c(0, 0, 1), c(1, 0, 1), c(0, 1, 1), c(1, 1, 1)]
    }

    /// [`GridField::value`] at `L` points at once (x, y, z per lane): every
    /// lane performs exactly the operations of `value`, so the numbers are
    /// the same; the lanes are independent, which lets the compiler use
    /// vector gathers and arithmetic across points.
    #[inline(always)]
    pub fn values<const L: usize>(&self, x: &[[f64; L]; 3]) -> [f64; L] {
        let (base, t) = self.locate_lanes(x);
        let mut out = [0.0; L];
        let lerp = |a: f64, b: f64, t: f64| a + (b - a) * t;
        for l in 0..L {
            let [c000, c100, c010, c110, c001, c101, c011, c111] = self.corners(base[l]);
            let c00 = lerp(c000, c100, t[0][l]);
            let c10 = lerp(c010, c110, t[0][l]);
            let c01 = lerp(c001, c101, t[0][l]);
            let c11 = lerp(c011, c111, t[0][l]);
            out[l] = lerp(lerp(c00, c10, t[1][l]), lerp(c01, c11, t[1][l]), t[2][l]);
        }
        out
    }

    /// The gradient of [`GridField::sample`] at `L` points at once, the same
    /// numbers lane by lane (x, y, z components).
    #[inline(always)]
    pub fn gradients<const L: usize>(&self, x: &[[f64; L]; 3]) -> [[f64; L]; 3] {
        let (base, t) = self.locate_lanes(x);
        let mut out = [[0.0; L]; 3];
        let lerp = |a: f64, b: f64, t: f64| a + (b - a) * t;
        for l in 0..L {
            let [c000, c100, c010, c110, c001, c101, c011, c111] = self.corners(base[l]);
            let (tx, ty, tz) = (t[0][l], t[1][l], t[2][l]);
            let c00 = lerp(c000, c100, tx);
            let c10 = lerp(c010, c110, tx);
            let c01 = lerp(c001, c101, tx);
            let c11 = lerp(c011, c111, tx);
            let c0 = lerp(c00, c10, ty);
            let c1 = lerp(c01, c11, ty);
            out[2][l] = (c1 - c0) / self.h;
            out[1][l] = (lerp(c10, c11, tz) - lerp(c00, c01, tz)) / self.h;
            let x0 = lerp(lerp(c000, c010, ty), lerp(c001, c011, ty), tz);
            let x1 = lerp(lerp(c100, c110, ty), lerp(c101, c111, ty), tz);
            out[0][l] = (x1 - x0) / self.h;
        }
        out
    }

    /// (value, gradient) at `x`.
    #[inline]
    pub fn sample(&self, x: V3) -> (f64, V3) {
        let ([i, j, k], [tx, ty, tz]) = self.locate(x);
        let c = |a, b, d| self.at(i + a, j + b, k + d);
        let (c000, c100, c010, c110) = (c(0, 0, 0), c(1, 0, 0), c(0, 1, 0), c(1, 1, 0));
        let (c001, c101, c011, c111) = (c(0, 0, 1), c(1, 0, 1), c(0, 1, 1), c(1, 1, 1));
        let lerp = |a: f64, b: f64, t: f64| a + (b - a) * t;
        let c00 = lerp(c000, c100, tx);
        let c10 = lerp(c010, c110, tx);
        let c01 = lerp(c001, c101, tx);
        let c11 = lerp(c011, c111, tx);
        let c0 = lerp(c00, c10, ty);
        let c1 = lerp(c01, c11, ty);
        let value = lerp(c0, c1, tz);
        let dz = (c1 - c0) / self.h;
        let dy = (lerp(c10, c11, tz) - lerp(c00, c01, tz)) / self.h;
        let x0 = lerp(lerp(c000, c010, ty), lerp(c001, c011, ty), tz);
        let x1 = lerp(lerp(c100, c110, ty), lerp(c101, c111, ty), tz);
        let dx = (x1 - x0) / self.h;
        (value, [dx, dy, dz])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linear_fields_are_reproduced_exactly() {
        let shape = [5, 6, 7];
        let h = 0.1;
        let origin = [-0.2, 0.1, 0.3];
        let lin = |p: V3| 1.0 + 2.0 * p[0] - 3.0 * p[1] + 0.5 * p[2];
        let mut v = Vec::new();
        for i in 0..5 {
            for j in 0..6 {
                for k in 0..7 {
                    v.push(lin([origin[0] + h * i as f64, origin[1] + h * j as f64, origin[2] + h * k as f64]));
                }
            }
        }
        let f = GridField { shape, origin, h, values: &v };
        let x = [0.013, 0.377, 0.61];
        let (val, g) = f.sample(x);
        assert_eq!(f.value(x).to_bits(), val.to_bits());
        let lanes = [[x[0], -1.0, 0.4], [x[1], 0.2, 0.31], [x[2], 0.35, 9.0]];
        let many = f.values(&lanes);
        let grads = f.gradients(&lanes);
        for l in 0..3 {
            let (v, g) = f.sample([lanes[0][l], lanes[1][l], lanes[2][l]]);
            assert_eq!(many[l].to_bits(), v.to_bits());
            for a in 0..3 {
                assert_eq!(grads[a][l].to_bits(), g[a].to_bits());
            }
        }
        assert!((val - lin(x)).abs() < 1e-12);
        assert!((g[0] - 2.0).abs() < 1e-9 && (g[1] + 3.0).abs() < 1e-9 && (g[2] - 0.5).abs() < 1e-9);
    }
}
