//! The voxel grasping space G_r (§IV-B Theorem 2, §VI): the grid cells whose
//! centre has f ≥ r and lies inside the (grown) convex hull of S_r. The mask
//! itself is computed in Python; here it is turned into a compact index with
//! a 26-neighbour table, which every later stage walks.
//!
//! Grid conventions: cell (i, j, k) has centre `origin + h·(i, j, k)` and flat
//! index `(i·ny + j)·nz + k` (C order, as numpy arrays of shape (nx, ny, nz)).

use crate::geom::V3;

/// Offsets of the 26 neighbours. The first six are the face neighbours in
/// the order −x, +x, −y, +y, −z, +z (fast marching relies on this), then the
/// 12 edge and the 8 corner neighbours.
pub const OFFSETS: [[i32; 3]; 26] = {
    let mut out = [[0i32; 3]; 26];
    out[0] = [-1, 0, 0];
    out[1] = [1, 0, 0];
    out[2] = [0, -1, 0];
    out[3] = [0, 1, 0];
    out[4] = [0, 0, -1];
    out[5] = [0, 0, 1];
    let mut n = 6;
    let mut order = 2; // number of non-zero coordinates: edges, then corners
    while order <= 3 {
        let mut i = -1;
        while i <= 1 {
            let mut j = -1;
            while j <= 1 {
                let mut k = -1;
                while k <= 1 {
                    let nz = (i != 0) as i32 + (j != 0) as i32 + (k != 0) as i32;
                    if nz == order {
                        out[n] = [i, j, k];
                        n += 1;
                    }
                    k += 1;
                }
                j += 1;
            }
            i += 1;
        }
        order += 1;
    }
    out
};

/// Euclidean length of each offset, in cells.
pub fn offset_lengths() -> [f64; 26] {
    let mut l = [0.0; 26];
    for (n, o) in OFFSETS.iter().enumerate() {
        l[n] = ((o[0] * o[0] + o[1] * o[1] + o[2] * o[2]) as f64).sqrt();
    }
    l
}

/// `ADJACENT[a]` has bit b set when neighbours a and b of the same centre are
/// themselves 26-adjacent (their offsets differ by at most one per axis).
pub fn neighbour_adjacency() -> [u32; 26] {
    let mut adj = [0u32; 26];
    for a in 0..26 {
        for b in 0..26 {
            if a == b {
                continue;
            }
            let d = (0..3).map(|c| (OFFSETS[a][c] - OFFSETS[b][c]).abs()).max().unwrap();
            if d <= 1 {
                adj[a] |= 1 << b;
            }
        }
    }
    adj
}

/// G_r as a compact set of cells.
pub struct Space {
    pub shape: [usize; 3],
    pub origin: V3,
    pub h: f64,
    /// compact index → flat grid index
    pub cells: Vec<u32>,
    /// flat grid index → compact index, or −1 outside G_r
    pub compact: Vec<i32>,
    /// compact neighbours in [`OFFSETS`] order, −1 outside G_r or the grid
    pub nbr: Vec<[i32; 26]>,
    /// the first six of `nbr` (face neighbours), packed for fast marching
    pub faces: Vec<[i32; 6]>,
}

impl Space {
    /// Build from a boolean mask of shape `shape` (C order).
    pub fn from_mask(mask: &[bool], shape: [usize; 3], origin: V3, h: f64) -> Space {
        assert_eq!(mask.len(), shape[0] * shape[1] * shape[2], "mask size does not match shape");
        let mut compact = vec![-1i32; mask.len()];
        let mut cells = Vec::new();
        for (flat, &m) in mask.iter().enumerate() {
            if m {
                compact[flat] = cells.len() as i32;
                cells.push(flat as u32);
            }
        }
        let mut space = Space { shape, origin, h, cells, compact, nbr: Vec::new(), faces: Vec::new() };
        space.nbr = (0..space.cells.len()).map(|c| space.neighbours_of(space.cells[c] as usize)).collect();
        space.faces = space.nbr.iter().map(|n| [n[0], n[1], n[2], n[3], n[4], n[5]]).collect();
        space
    }

    fn neighbours_of(&self, flat: usize) -> [i32; 26] {
        let ijk = self.unflatten(flat);
        let mut out = [-1i32; 26];
        for (n, o) in OFFSETS.iter().enumerate() {
            if let Some(f) = self.flat_at([ijk[0] + o[0] as i64, ijk[1] + o[1] as i64, ijk[2] + o[2] as i64]) {
                out[n] = self.compact[f];
            }
        }
        out
    }

    pub fn len(&self) -> usize {
        self.cells.len()
    }

    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }

    pub fn unflatten(&self, flat: usize) -> [i64; 3] {
        let [_, ny, nz] = self.shape;
        [(flat / (ny * nz)) as i64, ((flat / nz) % ny) as i64, (flat % nz) as i64]
    }

    pub fn flat_at(&self, ijk: [i64; 3]) -> Option<usize> {
        let [nx, ny, nz] = self.shape;
        if ijk[0] < 0 || ijk[1] < 0 || ijk[2] < 0 || ijk[0] >= nx as i64 || ijk[1] >= ny as i64 || ijk[2] >= nz as i64 {
            return None;
        }
        Some((ijk[0] as usize * ny + ijk[1] as usize) * nz + ijk[2] as usize)
    }

    /// Centre of compact cell `c`, in world units.
    pub fn position(&self, c: usize) -> V3 {
        let ijk = self.unflatten(self.cells[c] as usize);
        [
            self.origin[0] + self.h * ijk[0] as f64,
            self.origin[1] + self.h * ijk[1] as f64,
            self.origin[2] + self.h * ijk[2] as f64,
        ]
    }

    /// Compact cells whose centre lies within `radius` of `x`.
    pub fn cells_near(&self, x: V3, radius: f64) -> Vec<usize> {
        let mut out = Vec::new();
        let reach = (radius / self.h).ceil() as i64;
        let centre: Vec<i64> = (0..3).map(|a| ((x[a] - self.origin[a]) / self.h).round() as i64).collect();
        for di in -reach..=reach {
            for dj in -reach..=reach {
                for dk in -reach..=reach {
                    if let Some(f) = self.flat_at([centre[0] + di, centre[1] + dj, centre[2] + dk]) {
                        let c = self.compact[f];
                        if c >= 0 && crate::geom::dist(self.position(c as usize), x) <= radius {
                            out.push(c as usize);
                        }
                    }
                }
            }
        }
        out
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A solid box of `n³` cells with spacing `h`.
    pub fn full_box(n: usize, h: f64) -> Space {
        Space::from_mask(&vec![true; n * n * n], [n, n, n], [0.0; 3], h)
    }

    #[test]
    fn offsets_are_the_26_distinct_neighbours_faces_first() {
        let mut seen = std::collections::HashSet::new();
        for o in OFFSETS {
            assert!(o != [0, 0, 0]);
            assert!(seen.insert(o));
        }
        for (n, o) in OFFSETS.iter().take(6).enumerate() {
            assert_eq!(o.iter().map(|v| v.abs()).sum::<i32>(), 1);
            assert_eq!(o[n / 2], if n % 2 == 0 { -1 } else { 1 });
        }
    }

    #[test]
    fn neighbour_table_is_symmetric_and_clipped_at_borders() {
        let s = full_box(4, 1.0);
        for c in 0..s.len() {
            for (n, &m) in s.nbr[c].iter().enumerate() {
                if m >= 0 {
                    let back = s.nbr[m as usize].iter().position(|&x| x == c as i32);
                    assert!(back.is_some(), "neighbour {n} of {c} does not point back");
                }
            }
        }
        // a corner cell has 7 neighbours, an inner cell 26
        assert_eq!(s.nbr[0].iter().filter(|&&m| m >= 0).count(), 7);
        let inner = s.compact[s.flat_at([1, 1, 1]).unwrap()] as usize;
        assert_eq!(s.nbr[inner].iter().filter(|&&m| m >= 0).count(), 26);
    }
}
