//! Merging copies of one loop found from different base points (§IV-B:
//! the many copies of one loop are merged).
//!
//! Two closed polylines are the same loop when their symmetric mean
//! closest-point distance (both resampled to the same number of points) is
//! below a tolerance and, for tightened loops, their lengths agree within a
//! ratio: a loop that shares half its path with a shorter one and leaves it
//! by a few centimetres on the other half can be within the distance
//! tolerance and is still another locally shortest loop (measured on
//! Tucano: a 0.247 m loop round the body was absorbed by a 0.178 m loop
//! round the feet, 16 mm apart on average, and never reported). Greedy in
//! the caller's order: each loop either joins the first kept loop it
//! matches or is kept itself.

use crate::geom::{closed_length, dist, resample_closed, V3};

fn mean_closest(a: &[V3], b: &[V3]) -> f64 {
    a.iter().map(|&p| b.iter().map(|&q| dist(p, q)).fold(f64::INFINITY, f64::min)).sum::<f64>() / a.len() as f64
}

/// Symmetric mean closest-point distance of two point sequences.
pub fn loop_distance(a: &[V3], b: &[V3]) -> f64 {
    0.5 * (mean_closest(a, b) + mean_closest(b, a))
}

fn centroid(a: &[V3]) -> V3 {
    let n = a.len() as f64;
    let s = a.iter().fold([0.0; 3], |s, p| [s[0] + p[0], s[1] + p[1], s[2] + p[2]]);
    [s[0] / n, s[1] / n, s[2] / n]
}

/// For each loop (in the order given), the index of the earlier kept loop it
/// duplicates, or its own index when it is kept. Loops whose closed lengths
/// differ by more than `max_length_ratio` of the shorter never merge
/// (`f64::INFINITY`: distance alone decides).
pub fn merge(loops: &[Vec<V3>], tolerance: f64, samples: usize, max_length_ratio: f64) -> Vec<usize> {
    let rings: Vec<Vec<V3>> = loops.iter().map(|l| resample_closed(l, samples)).collect();
    let centres: Vec<V3> = rings.iter().map(|r| centroid(r)).collect();
    let lengths: Vec<f64> = loops.iter().map(|l| closed_length(l)).collect();
    let similar = |a: usize, b: usize| (lengths[a] - lengths[b]).abs() <= max_length_ratio * lengths[a].min(lengths[b]);
    let mut kept: Vec<usize> = Vec::new();
    let mut owner = Vec::with_capacity(loops.len());
    for i in 0..loops.len() {
        // loops within `tolerance` of each other have nearby centroids
        let twin = kept
            .iter()
            .copied()
            .filter(|&k| dist(centres[k], centres[i]) < 3.0 * tolerance && similar(k, i))
            .find(|&k| loop_distance(&rings[i], &rings[k]) < tolerance);
        match twin {
            Some(k) => owner.push(k),
            None => {
                kept.push(i);
                owner.push(i);
            }
        }
    }
    owner
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ring(centre: V3, radius: f64, n: usize, phase: f64) -> Vec<V3> {
        (0..n)
            .map(|i| {
                let t = phase + i as f64 / n as f64 * std::f64::consts::TAU;
                [centre[0] + radius * t.cos(), centre[1] + radius * t.sin(), centre[2]]
            })
            .collect()
    }

    #[test]
    fn copies_merge_and_distinct_loops_do_not() {
        let a = ring([0.0; 3], 1.0, 50, 0.0);
        let a_shifted_start = ring([0.0, 0.0, 0.01], 1.0, 73, 1.3); // same loop, other vertices
        let b = ring([0.5, 0.0, 0.0], 1.0, 50, 0.0);
        let owner = merge(&[a, a_shifted_start, b], 0.05, 64, f64::INFINITY);
        assert_eq!(owner, vec![0, 0, 2]);
    }

    /// A circle and a stadium sharing the circle's left half are 0.18 apart
    /// on average (within a 0.25 tolerance) but 19% apart in length.
    #[test]
    fn loops_of_different_lengths_stay_apart_under_a_length_ratio() {
        let circle = ring([0.0; 3], 1.0, 200, 0.0);
        let stadium: Vec<V3> = circle.iter().map(|&p| if p[0] > 0.0 { [p[0] + 0.6, p[1], p[2]] } else { p }).collect();
        let (lc, ls) = (closed_length(&circle), closed_length(&stadium));
        assert!((ls / lc - 1.0 - 1.2 / std::f64::consts::TAU).abs() < 0.01);
        assert!(loop_distance(&resample_closed(&circle, 64), &resample_closed(&stadium, 64)) < 0.25);
        assert_eq!(merge(&[circle.clone(), stadium.clone()], 0.25, 64, f64::INFINITY), vec![0, 0]);
        assert_eq!(merge(&[circle, stadium], 0.25, 64, 0.05), vec![0, 1]);
    }

    #[test]
    fn distance_of_concentric_circles_is_their_gap() {
        let a = ring([0.0; 3], 1.0, 400, 0.0);
        let b = ring([0.0; 3], 1.2, 400, 0.0);
        assert!((loop_distance(&a, &b) - 0.2).abs() < 1e-3);
    }
}
