//! The hand of stage 10 (§V-B): finger kinematics, the points the
//! interference check measures, and closing each finger along its loop
//! branch until it meets the object.
//!
//! Conventions are those of `cageloop.gripper` (degrees for joint angles,
//! metres for lengths). Hand frame: x = Dir1 (away from the object), y =
//! Dir2, z = n; the palm face lies in x = 0 and each finger starts at
//! (0, base y, base z). Proximal flexion 0 points the finger along ±y away
//! from the palm centre, 90 along −x; the distal angle is relative to the
//! proximal link. A spreading finger's flexion plane is turned about x by
//! half the spread, in the sense of the sign of its base z.
//!
//! The arithmetic follows the numpy code it replaces operation for
//! operation (the world transform is the fused multiply-add chain of
//! OpenBLAS's small matrix products, the sample spacing numpy's `linspace`),
//! so that the plans come out the same bit for bit.

use crate::geom::V3;
use crate::kdtree::PointTree;

/// One finger: its base (y, z) on the palm face, metres, and whether its
/// flexion plane turns with the spread.
#[derive(Clone, Copy, Debug)]
pub struct Finger {
    pub base: [f64; 2],
    pub spreads: bool,
}

/// A multi-finger hand (`cageloop.gripper.Gripper`).
#[derive(Clone, Debug)]
pub struct Hand {
    /// link lengths of every finger, metres, base first
    pub links: Vec<f64>,
    /// capsule radius of the finger links, metres
    pub finger_radius: f64,
    pub fingers: Vec<Finger>,
    /// joint limits, degrees: the proximal link's, then every other link's
    pub proximal_limits: [f64; 2],
    pub distal_limits: [f64; 2],
}

/// A rigid frame: rotation rows `r` (columns Dir1, Dir2, n) and translation `t`.
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    pub r: [[f64; 3]; 3],
    pub t: V3,
}

impl Frame {
    /// `p` (hand frame) in the world: `p @ R.T + t` as numpy computes it
    /// for two or more points (OpenBLAS: fma(p2, r2, fma(p1, r1, p0 r0))).
    #[inline]
    pub fn apply(&self, p: V3) -> V3 {
        let mut out = [0.0; 3];
        for (j, o) in out.iter_mut().enumerate() {
            let row = self.r[j];
            *o = p[2].mul_add(row[2], p[1].mul_add(row[1], p[0] * row[0])) + self.t[j];
        }
        out
    }

    /// The frame's x axis, Dir1.
    pub fn x_axis(&self) -> V3 {
        [self.r[0][0], self.r[1][0], self.r[2][0]]
    }
}

/// Degrees to radians as Python's `math.radians`.
#[inline]
fn radians(deg: f64) -> f64 {
    deg * (std::f64::consts::PI / 180.0)
}

/// Radians to degrees as Python's `math.degrees`.
#[inline]
fn degrees(rad: f64) -> f64 {
    rad * (180.0 / std::f64::consts::PI)
}

/// `x ** 2` as Python computes it: the C library's pow(x, 2), which is not
/// always x·x rounded (the compiler would turn a visible pow(x, 2.0) into
/// x·x, hence the opaque exponent).
#[inline]
fn python_square(x: f64) -> f64 {
    x.powf(std::hint::black_box(2.0))
}

#[inline]
fn norm_plain(a: V3) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

/// Points along the segment a → b at most `spacing` apart, both ends
/// included (at least 2): `a + linspace(0, 1, n)[:, None] * (b − a)`.
pub fn segment_samples(a: V3, b: V3, spacing: f64, out: &mut Vec<V3>) {
    let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let n = ((norm_plain(d) / spacing).ceil() as usize + 1).max(2);
    let step = 1.0 / (n - 1) as f64;
    for i in 0..n {
        let t = if i == n - 1 { 1.0 } else { i as f64 * step };
        out.push([a[0] + t * d[0], a[1] + t * d[1], a[2] + t * d[2]]);
    }
}

impl Hand {
    /// Number of links per finger.
    pub fn link_count(&self) -> usize {
        self.links.len()
    }

    fn limits(&self, link: usize) -> [f64; 2] {
        if link == 0 {
            self.proximal_limits
        } else {
            self.distal_limits
        }
    }

    /// Unit vector along which the open finger points (hand frame).
    pub fn closing_direction(&self, finger: usize, spread: f64) -> V3 {
        let f = self.fingers[finger];
        let side = if f.base[0] >= 0.0 { 1.0 } else { -1.0 };
        if !f.spreads {
            return [0.0, side, 0.0];
        }
        let sense = if f.base[1] >= 0.0 { 1.0 } else { -1.0 };
        let a = radians(spread) * 0.5 * sense;
        [0.0, a.cos() * side, a.sin() * side]
    }

    /// Joint positions (links + 1) of one finger in the hand frame, base
    /// first, for relative flexion `angles` (degrees; missing links 0).
    pub fn finger_points(&self, finger: usize, spread: f64, angles: &[f64]) -> Vec<V3> {
        let f = self.fingers[finger];
        let outward = self.closing_direction(finger, spread);
        let inward = [-1.0, 0.0, 0.0];
        let mut out = Vec::with_capacity(self.links.len() + 1);
        out.push([0.0, f.base[0], f.base[1]]);
        let mut total = 0.0;
        for (k, &length) in self.links.iter().enumerate() {
            total += radians(angles.get(k).copied().unwrap_or(0.0));
            let (c, s) = (total.cos(), total.sin());
            let last = out[k];
            let mut next = [0.0; 3];
            for a in 0..3 {
                next[a] = last[a] + length * (c * outward[a] + s * inward[a]);
            }
            out.push(next);
        }
        out
    }

    /// Points on the axes of the finger links of the posture (`spread`,
    /// `angles[finger][link]`) placed by `frame`, at most `spacing` apart
    /// along each link, fingers and links in order.
    pub fn axis_samples(&self, spread: f64, angles: &[Vec<f64>], frame: &Frame, spacing: f64) -> Vec<V3> {
        let mut out = Vec::new();
        for (finger, a) in angles.iter().enumerate() {
            let pts: Vec<V3> = self.finger_points(finger, spread, a).into_iter().map(|p| frame.apply(p)).collect();
            for k in 0..pts.len() - 1 {
                segment_samples(pts[k], pts[k + 1], spacing, &mut out);
            }
        }
        out
    }
}

/// How the closing search measures the object: the nearest surface
/// samples, each grown by its uncertainty when there is one
/// (`cageloop.grasp.ObjectDistance.approximate` with `grown=True`).
pub struct SampleDistance {
    pub tree: PointTree,
    /// per sample in the caller's order, metres; empty: none
    pub uncertainty: Vec<f64>,
}

/// Samples searched for the nearest grown ball.
pub const GROWN_NEIGHBOURS: usize = 8;

impl SampleDistance {
    pub fn new(samples: &[V3], uncertainty: Vec<f64>) -> SampleDistance {
        assert!(uncertainty.is_empty() || uncertainty.len() == samples.len(), "one uncertainty per sample");
        SampleDistance { tree: PointTree::new(samples), uncertainty }
    }

    pub fn has_uncertainty(&self) -> bool {
        !self.uncertainty.is_empty()
    }

    /// Distance from `p` to the nearest sample, or with `grown` (and
    /// uncertainties) to the nearest of the 8 nearest samples' balls.
    pub fn distance(&self, p: V3, grown: bool) -> f64 {
        if grown && self.has_uncertainty() {
            let k = GROWN_NEIGHBOURS.min(self.tree.len());
            return self
                .tree
                .k_nearest(p, k)
                .into_iter()
                .map(|(d, i)| d - self.uncertainty[i])
                .fold(f64::INFINITY, f64::min);
        }
        self.tree.nearest(p).0
    }

    /// Whether the capsule axis points `pts` of radius `radius` reach into
    /// the object by more than `threshold` metres: max(0, max(radius − d))
    /// > threshold, d the grown distance of each point.
    pub fn penetrates(&self, pts: &[V3], radius: f64, threshold: f64) -> bool {
        if pts.is_empty() {
            return false;
        }
        if !(threshold >= 0.0) {
            return true; // max(0, ·) exceeds any negative threshold
        }
        if self.has_uncertainty() {
            return pts.iter().any(|&p| radius - self.distance(p, true) > threshold);
        }
        let reach = radius - threshold;
        pts.iter().any(|&p| self.tree.any_within(p, reach, |d| radius - d > threshold))
    }
}

impl SampleDistance {
    /// The cosine of the narrowest angle between `axis` (unit) and the
    /// direction from `p` to a sample within `reach` metres, −1 when none is
    /// that near: cos θ_p of the widest free cone at a loop point
    /// (`cageloop.grasp.cone_openings`), computed as numpy's einsum did it,
    /// ((q − p)·axis) / max(‖q − p‖, 1e-300) with the dot product summed
    /// (x + z) + y, the samples with ‖q − p‖ ≤ reach.
    pub fn largest_cosine(&self, p: V3, axis: V3, reach: f64) -> f64 {
        let mut best = -1.0f64;
        self.tree.visit_near(p, reach, |q| {
            let d = [q[0] - p[0], q[1] - p[1], q[2] - p[2]];
            let dist = norm_plain(d);
            if dist <= reach {
                let cos = (d[0] * axis[0] + d[2] * axis[2] + d[1] * axis[1]) / dist.max(1e-300);
                if cos > best {
                    best = cos;
                }
            }
        });
        best
    }
}

/// The loop in the hand frame as seen by one side's fingers: its branch
/// leaving o, (x, y) per vertex, from o to half way round.
pub type Branch = [Vec<[f64; 2]>; 2];

/// First point on the branch polyline at or after vertex `from`, at
/// distance `length` from `start`: (point, vertex index), or None when the
/// branch never gets that far (`cageloop.grasp.place_link`).
pub fn place_link(start: [f64; 2], length: f64, branch: &[[f64; 2]], from: usize) -> Option<([f64; 2], usize)> {
    let d: Vec<f64> = branch
        .iter()
        .map(|b| {
            let (x, y) = (b[0] - start[0], b[1] - start[1]);
            (x * x + y * y).sqrt()
        })
        .collect();
    if branch.len() < 2 {
        return None;
    }
    for i in from..branch.len() - 1 {
        if (d[i] <= length && length <= d[i + 1]) || (d[i] >= length && length >= d[i + 1]) {
            let (a, b) = (branch[i], branch[i + 1]);
            let ab = [b[0] - a[0], b[1] - a[1]];
            let as_ = [a[0] - start[0], a[1] - start[1]];
            let qa = ab[0] * ab[0] + ab[1] * ab[1];
            let qb = (2.0 * ab[0]) * as_[0] + (2.0 * ab[1]) * as_[1];
            let qc = (as_[0] * as_[0] + as_[1] * as_[1]) - python_square(length);
            let disc = (qb * qb - 4.0 * qa * qc).max(0.0);
            let roots: Vec<f64> = if qa > 0.0 {
                [1.0, -1.0].iter().map(|s| (-qb + s * disc.sqrt()) / (2.0 * qa)).collect()
            } else {
                vec![0.0]
            };
            let t = roots.into_iter().filter(|&t| (-1e-9..=1.0 + 1e-9).contains(&t)).fold(f64::NAN, |m, t| {
                if m.is_nan() || t < m {
                    t
                } else {
                    m
                }
            });
            let t = if t.is_nan() { 0.0 } else { t };
            return Some(([a[0] + t * ab[0], a[1] + t * ab[1]], i));
        }
    }
    None
}

/// The angle in [lo, target] (degrees) nearest `target` at which the link
/// does not penetrate: scan back from target in `step` degrees, then bisect
/// `refine` times towards the penetrating side; lo when every angle
/// penetrates (`cageloop.grasp.close_until_contact`).
pub fn close_until_contact(
    penetrates: &mut impl FnMut(f64) -> bool,
    lo: f64,
    target: f64,
    step: f64,
    refine: usize,
) -> f64 {
    if !penetrates(target) {
        return target;
    }
    let mut bad = target;
    let steps = ((target - lo).abs() / step).ceil() as usize;
    for k in 1..=steps {
        // Python's max(lo, x) and min(lo, x): lo unless x is strictly beyond it
        let x = if target >= lo { target - k as f64 * step } else { target + k as f64 * step };
        let angle = if (target >= lo && x > lo) || (target < lo && x < lo) { x } else { lo };
        if !penetrates(angle) {
            let mut good = angle;
            for _ in 0..refine {
                let mid = 0.5 * (good + bad);
                if !penetrates(mid) {
                    good = mid;
                } else {
                    bad = mid;
                }
            }
            return good;
        }
        bad = angle;
    }
    lo
}

/// Parameters of the closing search.
#[derive(Clone, Copy, Debug)]
pub struct Closing {
    /// a link posture penetrates when it reaches deeper than this, metres
    pub threshold: f64,
    /// spacing of the points along each link's axis, metres
    pub spacing: f64,
    /// degrees per step of the scan back from the target angle
    pub step: f64,
    /// bisections after the scan
    pub refine: usize,
}

impl Default for Closing {
    fn default() -> Self {
        Closing { threshold: 0.0, spacing: 0.005, step: 5.0, refine: 3 }
    }
}

impl Hand {
    /// Deepest reach (metres, 0 when clear) into the object of one finger's
    /// links up to `angles.len()` posed by `frame` (spread 0), as the
    /// closing search measures it (`cageloop.grasp.finger_penetration`).
    pub fn finger_penetration(
        &self,
        finger: usize,
        angles: &[f64],
        frame: &Frame,
        object: &SampleDistance,
        spacing: f64,
    ) -> f64 {
        let pts = self.link_axis(finger, angles, frame, spacing);
        pts.iter().map(|&p| self.finger_radius - object.distance(p, true)).fold(0.0, f64::max)
    }

    fn link_axis(&self, finger: usize, angles: &[f64], frame: &Frame, spacing: f64) -> Vec<V3> {
        let pts = self.finger_points(finger, 0.0, angles);
        let placed: Vec<V3> = pts[..(angles.len() + 1).min(pts.len())].iter().map(|&p| frame.apply(p)).collect();
        let mut axis = Vec::new();
        for k in 0..placed.len().saturating_sub(1) {
            segment_samples(placed[k], placed[k + 1], spacing, &mut axis);
        }
        axis
    }

    /// Close every finger along its loop branch (`branches[0]` for the
    /// fingers based at y ≥ 0, `branches[1]` for the others): each link
    /// turns towards the angle that puts its far joint on the branch, within
    /// its limits, but no further than contact with `object`
    /// (`cageloop.grasp.wrap_pose`). Returns the relative angles (degrees)
    /// per finger and link.
    pub fn wrap(&self, branches: &Branch, frame: &Frame, object: &SampleDistance, closing: &Closing) -> Vec<Vec<f64>> {
        let mut fingers = Vec::with_capacity(self.fingers.len());
        for (fi, finger) in self.fingers.iter().enumerate() {
            let plus = finger.base[0] >= 0.0;
            let branch = &branches[if plus { 0 } else { 1 }];
            let side = if plus { 1.0 } else { -1.0 };
            let mut joint = [0.0, finger.base[0]];
            let mut at = 0usize;
            let mut absolute = 0.0;
            let mut angles: Vec<f64> = Vec::with_capacity(self.links.len());
            let mut beyond = false;
            for (k, &length) in self.links.iter().enumerate() {
                let [lo, hi] = self.limits(k);
                let curl = if k > 0 { hi } else { 90.0 };
                let (mut want, hit) = match place_link(joint, length, branch, at) {
                    None => (absolute + curl, None),
                    Some((target, reached)) => {
                        let step = [target[0] - joint[0], target[1] - joint[1]];
                        (degrees((-step[0]).atan2(side * step[1])), Some(reached))
                    }
                };
                match hit {
                    Some(reached) if !(beyond || want - absolute < lo) => at = reached,
                    _ => {
                        want = absolute + curl;
                        beyond = true;
                    }
                }
                let target = (want - absolute).max(lo).min(hi);
                let mut penetrates = |a: f64| {
                    let mut trial = angles.clone();
                    trial.push(a);
                    let axis = self.link_axis(fi, &trial, frame, closing.spacing);
                    object.penetrates(&axis, self.finger_radius, closing.threshold)
                };
                let rel = close_until_contact(&mut penetrates, lo, target, closing.step, closing.refine);
                angles.push(rel);
                absolute += rel;
                let a = radians(absolute);
                joint = [joint[0] + length * -a.sin(), joint[1] + length * (side * a.cos())];
            }
            fingers.push(angles);
        }
        fingers
    }
}

/// Points filling the palm cylinder of a frame: the disc of rings given by
/// `disc` ((radius, cos t, sin t) per point, in the order numpy builds
/// them) in the plane through the frame's origin normal to Dir1, repeated
/// in `layers` layers through the palm's `thickness` along Dir1
/// (`cageloop.gripper._cylinder_points`).
pub fn palm_points(frame: &Frame, disc: &[[f64; 3]], thickness: f64, layers: usize) -> Vec<V3> {
    let centre = frame.t;
    let axis = frame.x_axis();
    let mut helper = [0.0; 3];
    let mut k = 0;
    for a in 1..3 {
        if axis[a].abs() < axis[k].abs() {
            k = a;
        }
    }
    helper[k] = 1.0;
    let cross =
        |a: V3, b: V3| -> V3 { [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]] };
    let mut u = cross(axis, helper);
    let n = norm_plain(u);
    u = [u[0] / n, u[1] / n, u[2] / n];
    let v = cross(axis, u);
    let ring: Vec<V3> = disc
        .iter()
        .map(|&[rad, c, s]| [rad * (c * u[0] + s * v[0]), rad * (c * u[1] + s * v[1]), rad * (c * u[2] + s * v[2])])
        .collect();
    let layers = layers.max(2);
    let step = thickness / (layers - 1) as f64;
    let mut out = Vec::with_capacity(layers * ring.len());
    for i in 0..layers {
        let s = if i == layers - 1 { thickness } else { i as f64 * step };
        let shift = [s * axis[0], s * axis[1], s * axis[2]];
        for p in &ring {
            out.push([(centre[0] + p[0]) + shift[0], (centre[1] + p[1]) + shift[1], (centre[2] + p[2]) + shift[2]]);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn barrett() -> Hand {
        Hand {
            links: vec![0.070, 0.058],
            finger_radius: 0.0125,
            fingers: vec![
                Finger { base: [0.025, 0.025], spreads: true },
                Finger { base: [0.025, -0.025], spreads: true },
                Finger { base: [-0.025, 0.0], spreads: false },
            ],
            proximal_limits: [0.0, 220.0],
            distal_limits: [0.0, 100.0],
        }
    }

    const IDENTITY: Frame = Frame { r: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], t: [0.0; 3] };

    /// Samples of the plane x = x0 on a fine square grid round the hand.
    fn wall(x0: f64) -> Vec<V3> {
        let mut out = Vec::new();
        for i in -60..=60 {
            for j in -60..=60 {
                out.push([x0, 0.0025 * i as f64, 0.0025 * j as f64]);
            }
        }
        out
    }

    #[test]
    fn a_straight_finger_reaches_into_a_wall_by_its_depth() {
        let hand = barrett();
        // F3 straight out of the palm (90°) towards −x: its tip at x = −0.128;
        // a wall at x = −0.12 is crossed by the link's axis, which comes 0
        // from a sample there: the capsule reaches its whole radius in
        let object = SampleDistance::new(&wall(-0.12), vec![]);
        let depth = hand.finger_penetration(2, &[90.0, 0.0], &IDENTITY, &object, 0.001);
        assert!((depth - 0.0125).abs() < 1e-9, "{depth}");
        // open (0°) it lies in the palm plane, 0.12 m from the wall: clear
        assert_eq!(hand.finger_penetration(2, &[0.0, 0.0], &IDENTITY, &object, 0.001), 0.0);
        // a wall 5 mm beyond the straight finger's tip: 12.5 − 5 mm deep
        let object = SampleDistance::new(&wall(-0.133), vec![]);
        let depth = hand.finger_penetration(2, &[90.0, 0.0], &IDENTITY, &object, 0.001);
        assert!((depth - 0.0075).abs() < 1e-9, "{depth}");
    }

    #[test]
    fn a_finger_closes_until_its_capsule_meets_a_wall() {
        let hand = barrett();
        // F3's proximal link (0.07 m) swings from the palm plane towards −x;
        // a wall at x = −0.05 stops it where 0.07·sin(a) + (r − threshold)
        // reaches 0.05 (the threshold is how deep it may go)
        let object = SampleDistance::new(&wall(-0.05), vec![]);
        let closing = Closing { threshold: 0.003, spacing: 0.001, step: 5.0, refine: 12 };
        let mut penetrates = |a: f64| {
            let axis = hand.link_axis(2, &[a], &IDENTITY, closing.spacing);
            object.penetrates(&axis, hand.finger_radius, closing.threshold)
        };
        let got = close_until_contact(&mut penetrates, 0.0, 90.0, closing.step, closing.refine);
        let want = ((0.05 - (0.0125 - 0.003)) / 0.07f64).asin().to_degrees();
        // the wall's samples lie 2.5 mm apart: the nearest is up to a
        // millimetre or so aside of the link's end, which closes a little further
        assert!((got - want).abs() < 0.2, "{got} vs {want}");
    }

    #[test]
    fn penetration_tests_agree_with_the_depth() {
        let hand = barrett();
        let object = SampleDistance::new(&wall(-0.12), vec![0.0; 121 * 121]);
        let plain = SampleDistance::new(&wall(-0.12), vec![]);
        for a in [60.0, 70.0, 80.0, 90.0] {
            let axis = hand.link_axis(2, &[a, 0.0], &IDENTITY, 0.002);
            let depth = hand.finger_penetration(2, &[a, 0.0], &IDENTITY, &plain, 0.002);
            for thr in [0.0, 0.002, 0.006, 0.02] {
                assert_eq!(plain.penetrates(&axis, hand.finger_radius, thr), depth > thr, "{a} {thr}");
                assert_eq!(object.penetrates(&axis, hand.finger_radius, thr), depth > thr, "{a} {thr}");
            }
        }
    }

    #[test]
    fn grown_distance_counts_each_sample_as_a_ball() {
        let samples = vec![[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]];
        let d = SampleDistance::new(&samples, vec![0.0, 0.004]);
        assert!((d.distance([0.09, 0.0, 0.0], true) - 0.006).abs() < 1e-15);
        assert!((d.distance([0.09, 0.0, 0.0], false) - 0.01).abs() < 1e-15);
    }

    #[test]
    fn the_widest_free_cone_is_bounded_by_the_nearest_direction_to_a_sample() {
        // samples at 45° and 90° off the axis +z, 0.1 m away, and one straight
        // ahead but beyond the reach
        let s = 0.1 / 2f64.sqrt();
        let samples = vec![[s, 0.0, s], [0.0, 0.1, 0.0], [0.0, 0.0, 0.5]];
        let d = SampleDistance::new(&samples, vec![]);
        let cos = d.largest_cosine([0.0; 3], [0.0, 0.0, 1.0], 0.2);
        assert!((cos - 0.5f64.sqrt()).abs() < 1e-12, "{cos}");
        assert!((d.largest_cosine([0.0; 3], [0.0, 0.0, 1.0], 0.6) - 1.0).abs() < 1e-12);
        assert_eq!(d.largest_cosine([0.0; 3], [0.0, 0.0, 1.0], 0.05), -1.0);
    }

    #[test]
    fn a_link_is_placed_where_the_branch_is_its_length_away() {
        let branch: Vec<[f64; 2]> = (0..20).map(|i| [-(i as f64) * 0.01, 0.05]).collect();
        let (p, i) = place_link([0.0, 0.0], 0.125, &branch, 0).unwrap();
        assert!(((p[0] * p[0] + p[1] * p[1]).sqrt() - 0.125).abs() < 1e-12);
        assert_eq!(i, 11);
        assert!(place_link([0.0, 0.0], 1.0, &branch, 0).is_none());
    }

    #[test]
    fn palm_points_fill_the_cylinder_behind_the_face() {
        let disc = vec![[0.0, 1.0, 0.0], [0.01, 1.0, 0.0], [0.01, 0.0, 1.0], [0.01, -1.0, 0.0]];
        let frame = Frame { r: IDENTITY.r, t: [0.1, 0.2, 0.3] };
        let pts = palm_points(&frame, &disc, 0.08, 3);
        assert_eq!(pts.len(), 12);
        for p in &pts {
            let across = ((p[1] - 0.2).powi(2) + (p[2] - 0.3).powi(2)).sqrt();
            assert!(across <= 0.01 + 1e-15 && p[0] >= 0.1 && p[0] <= 0.18 + 1e-15);
        }
        assert_eq!(pts[11][0], 0.1 + 0.08);
    }
}
