//! Morse critical points of a distance field D_p on G_r (§IV-A, Theorem 1).
//!
//! The paper's literal 6-neighbour sign pattern finds no saddle on a torus at
//! 50³ (measured, see the design notes), so the test used here is the lower
//! link: the neighbours of a cell (26-neighbourhood, restricted to G_r) whose
//! value is lower — ties broken by cell index, so the field is treated as if
//! it were injective — are split into 26-connected components within the
//! 3×3×3 cube. Two or more components make a saddle (the two shortest paths of
//! the theorem leave through different components); no higher neighbour makes
//! a maximum. Only cells whose whole neighbourhood was reached by the sweep
//! are classified, so the sweep front is not mistaken for maxima. Discrete
//! noise creates many spurious saddles; they are sorted out by the tracer
//! ([`crate::trace`]) and by tightening ([`crate::tighten`]).

use crate::distance::Marcher;
use crate::space::{neighbour_adjacency, offset_lengths, Space, OFFSETS};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Saddle,
    Maximum,
}

/// A critical cell and the two neighbours to descend from.
#[derive(Clone, Debug)]
pub struct Critical {
    pub cell: usize,
    pub kind: Kind,
    pub value: f64,
    pub starts: [usize; 2],
}

#[inline]
fn lower(m: &Marcher, a: usize, b: usize) -> bool {
    // is a below b (ties by index)
    let (da, db) = (m.dist[a], m.dist[b]);
    da < db || (da == db && a < b)
}

/// All saddles and maxima of the field in `m` with value ≥ `min_value`,
/// sorted by value (lowest first).
pub fn find_critical(space: &Space, m: &Marcher, min_value: f64) -> Vec<Critical> {
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F (checked just above)
            return unsafe { find_critical_avx512(space, m, min_value) };
        }
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above)
            return unsafe { find_critical_avx2(space, m, min_value) };
        }
    }
    find_critical_inline(space, m, min_value)
}

/// [`find_critical`] compiled for AVX-512: the 26 neighbour look-ups of a
/// cell become vector gathers and compares (the same comparisons, so the
/// same result).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn find_critical_avx512(space: &Space, m: &Marcher, min_value: f64) -> Vec<Critical> {
    find_critical_inline(space, m, min_value)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn find_critical_avx2(space: &Space, m: &Marcher, min_value: f64) -> Vec<Critical> {
    find_critical_inline(space, m, min_value)
}

#[inline(always)]
fn find_critical_inline(space: &Space, m: &Marcher, min_value: f64) -> Vec<Critical> {
    let adj = neighbour_adjacency();
    let lens = offset_lengths();
    let mut out = Vec::new();
    for c in 0..space.len() {
        // after a march, cells not reached hold +∞: finiteness is knownness
        let dc = m.dist[c];
        if !dc.is_finite() || dc < min_value {
            continue;
        }
        let (lower_mask, any_upper, complete) = classify_neighbours(space, m, c, dc);
        if !complete || lower_mask == 0 {
            continue;
        }
        if !any_upper {
            if let Some(starts) = opposite_descents(space, m, c, lower_mask, &lens) {
                out.push(Critical { cell: c, kind: Kind::Maximum, value: m.dist[c], starts });
            }
            continue;
        }
        if star_connected(lower_mask, &adj) {
            continue; // regular: the common case, decided without a flood fill
        }
        let comps = components(lower_mask, &adj);
        if comps.len() >= 2 {
            // the two components that reach lowest
            let mut lows: Vec<(f64, usize)> = comps
                .iter()
                .map(|&mask| {
                    let best = lowest_in(space, m, c, mask);
                    (m.dist[best], best)
                })
                .collect();
            lows.sort_by(|a, b| a.0.total_cmp(&b.0));
            out.push(Critical { cell: c, kind: Kind::Saddle, value: m.dist[c], starts: [lows[0].1, lows[1].1] });
        }
    }
    out.sort_by(|a, b| a.value.total_cmp(&b.value).then(a.cell.cmp(&b.cell)));
    out
}

/// Bit mask of the lower neighbours of `c`, whether any neighbour is higher,
/// and whether every neighbour in G_r was reached. Branch-free: a missing
/// neighbour (−1) reads the marcher's NaN sentinel, which is neither lower
/// nor higher, and an unreached one reads +∞.
#[inline(always)]
fn classify_neighbours(space: &Space, m: &Marcher, c: usize, dc: f64) -> (u32, bool, bool) {
    let sentinel = space.len() as u32;
    debug_assert!(m.dist.len() > space.len() && m.dist[space.len()].is_nan());
    let mut lower_mask = 0u32;
    let mut any_upper = false;
    let mut incomplete = false;
    for (k, &x) in space.nbr[c].iter().enumerate() {
        let xi = (x as u32).min(sentinel) as usize;
        // SAFETY: xi ≤ space.len() < m.dist.len() (the sentinel slot)
        let dx = unsafe { *m.dist.get_unchecked(xi) };
        incomplete |= dx == f64::INFINITY;
        let lo = (dx < dc) | ((dx == dc) & (xi < c));
        let up = (dx > dc) | ((dx == dc) & (xi > c));
        lower_mask |= (lo as u32) << k;
        any_upper |= up;
    }
    (lower_mask, any_upper, !incomplete)
}

/// Cheap sufficient test of connectedness: some lower face neighbour is
/// adjacent to every other lower neighbour (the set is a star around it).
#[inline]
fn star_connected(mask: u32, adj: &[u32; 26]) -> bool {
    (0..6).any(|f| mask & (1 << f) != 0 && mask & !(adj[f] | (1 << f)) == 0)
}

/// 26-connected components of the neighbours in `mask`, as bit masks.
fn components(mask: u32, adj: &[u32; 26]) -> Vec<u32> {
    let mut rest = mask;
    let mut out = Vec::new();
    while rest != 0 {
        let mut comp = rest & rest.wrapping_neg(); // lowest set bit
        loop {
            let mut grown = comp;
            let mut bits = comp;
            while bits != 0 {
                let b = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                grown |= adj[b] & mask;
            }
            if grown == comp {
                break;
            }
            comp = grown;
        }
        out.push(comp);
        rest &= !comp;
    }
    out
}

fn lowest_in(space: &Space, m: &Marcher, c: usize, mask: u32) -> usize {
    let mut best = usize::MAX;
    let mut bits = mask;
    while bits != 0 {
        let n = bits.trailing_zeros() as usize;
        bits &= bits - 1;
        let x = space.nbr[c][n] as usize;
        if best == usize::MAX || lower(m, x, best) {
            best = x;
        }
    }
    best
}

/// For a maximum: the steepest descent neighbour, and the steepest one among
/// those pointing into the opposite half-space.
fn opposite_descents(space: &Space, m: &Marcher, c: usize, mask: u32, lens: &[f64; 26]) -> Option<[usize; 2]> {
    let slope = |n: usize| (m.dist[c] - m.dist[space.nbr[c][n] as usize]) / lens[n];
    let set: Vec<usize> = (0..26).filter(|n| mask & (1 << n) != 0).collect();
    let first = *set.iter().max_by(|&&a, &&b| slope(a).total_cmp(&slope(b)))?;
    let o1 = OFFSETS[first];
    let second = set
        .iter()
        .copied()
        .filter(|&n| {
            let o = OFFSETS[n];
            o[0] * o1[0] + o[1] * o1[1] + o[2] * o1[2] < 0
        })
        .max_by(|&a, &b| slope(a).total_cmp(&slope(b)))?;
    Some([space.nbr[c][first] as usize, space.nbr[c][second] as usize])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn star_test_agrees_with_the_flood_fill() {
        let adj = neighbour_adjacency();
        let mut state = 12345u64;
        for _ in 0..20000 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let mask = (state as u32) & ((1 << 26) - 1);
            if mask != 0 && star_connected(mask, &adj) {
                assert_eq!(components(mask, &adj).len(), 1, "{mask:b}");
            }
        }
    }

    #[test]
    fn components_split_opposite_faces() {
        let adj = neighbour_adjacency();
        // −z and +z faces only: two components
        assert_eq!(components((1 << 4) | (1 << 5), &adj).len(), 2);
        // −x and an edge touching it: one component
        let e = OFFSETS.iter().position(|&o| o == [-1, -1, 0]).unwrap();
        assert_eq!(components((1 << 0) | (1 << e), &adj).len(), 1);
        // everything: one component
        assert_eq!(components((1 << 26) - 1, &adj).len(), 1);
    }

    #[test]
    fn a_convex_open_box_has_no_saddle() {
        let s = crate::space::tests::full_box(15, 1.0);
        let mut m = Marcher::new(&s);
        m.march(&s, [7.0, 7.0, 7.0], 1e9);
        let crit = find_critical(&s, &m, 2.0);
        assert!(crit.iter().all(|c| c.kind != Kind::Saddle), "{} saddles", crit.len());
    }
}
