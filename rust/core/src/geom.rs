//! Small vector helpers on `[f64; 3]`.

pub type V3 = [f64; 3];

#[inline]
pub fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
#[inline]
pub fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
#[inline]
pub fn scale(a: V3, s: f64) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}
#[inline]
pub fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
#[inline]
pub fn norm(a: V3) -> f64 {
    dot(a, a).sqrt()
}
#[inline]
pub fn dist(a: V3, b: V3) -> f64 {
    norm(sub(a, b))
}

/// Length of a closed polyline (the last point joins the first).
pub fn closed_length(points: &[V3]) -> f64 {
    let n = points.len();
    if n < 2 {
        return 0.0;
    }
    (0..n).map(|i| dist(points[i], points[(i + 1) % n])).sum()
}

/// Resample a closed polyline to `count` points evenly spaced by arc length.
pub fn resample_closed(points: &[V3], count: usize) -> Vec<V3> {
    let n = points.len();
    let total = closed_length(points);
    if n < 2 || total <= 0.0 || count == 0 {
        return points.to_vec();
    }
    let step = total / count as f64;
    let mut out = Vec::with_capacity(count);
    let mut seg = 0usize;
    let mut seg_start = 0.0;
    let mut seg_len = dist(points[0], points[1 % n]);
    for k in 0..count {
        let target = k as f64 * step;
        while seg_start + seg_len < target && seg < n - 1 {
            seg_start += seg_len;
            seg += 1;
            seg_len = dist(points[seg], points[(seg + 1) % n]);
        }
        let t = if seg_len > 0.0 { ((target - seg_start) / seg_len).clamp(0.0, 1.0) } else { 0.0 };
        let a = points[seg];
        let b = points[(seg + 1) % n];
        out.push(add(a, scale(sub(b, a), t)));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circle(n: usize, radius: f64) -> Vec<V3> {
        (0..n)
            .map(|i| {
                let t = i as f64 / n as f64 * std::f64::consts::TAU;
                [radius * t.cos(), radius * t.sin(), 0.0]
            })
            .collect()
    }

    #[test]
    fn length_of_square_is_perimeter() {
        let sq = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]];
        assert!((closed_length(&sq) - 4.0).abs() < 1e-12);
    }

    #[test]
    fn resampling_keeps_length_and_spacing() {
        let c = circle(400, 2.0);
        let r = resample_closed(&c, 37);
        assert_eq!(r.len(), 37);
        let l = closed_length(&r);
        // a 37-gon inscribed in a circle of radius 2: 2*37*2*sin(pi/37)
        let expect = 2.0 * 37.0 * 2.0 * (std::f64::consts::PI / 37.0).sin();
        assert!((l - expect).abs() / expect < 2e-3, "{l} vs {expect}");
        let spacings: Vec<f64> = (0..37).map(|i| dist(r[i], r[(i + 1) % 37])).collect();
        let (lo, hi) = spacings.iter().fold((f64::MAX, 0.0f64), |(a, b), &s| (a.min(s), b.max(s)));
        assert!(hi - lo < 1e-2 * hi);
    }
}

/// Greedy farthest-point order: `count` indices of `points`, starting at
/// `first`, each the point farthest from those already chosen.
pub fn farthest_points(points: &[V3], count: usize, first: usize) -> Vec<usize> {
    let n = points.len();
    if n == 0 || count == 0 {
        return Vec::new();
    }
    let count = count.min(n);
    let mut chosen = Vec::with_capacity(count);
    let mut nearest = vec![f64::INFINITY; n];
    let mut next = first.min(n - 1);
    for _ in 0..count {
        chosen.push(next);
        let p = points[next];
        let mut best = (0.0, next);
        for (i, q) in points.iter().enumerate() {
            let d = dot(sub(*q, p), sub(*q, p));
            if d < nearest[i] {
                nearest[i] = d;
            }
            if nearest[i] > best.0 {
                best = (nearest[i], i);
            }
        }
        next = best.1;
    }
    chosen
}

#[cfg(test)]
mod fps_tests {
    use super::*;

    #[test]
    fn farthest_points_spread_over_a_line() {
        let pts: Vec<V3> = (0..101).map(|i| [i as f64, 0.0, 0.0]).collect();
        let idx = farthest_points(&pts, 3, 50);
        assert_eq!(idx[0], 50);
        assert!(idx[1] == 0 || idx[1] == 100);
        assert!(idx[2] == 0 || idx[2] == 100);
        assert_ne!(idx[1], idx[2]);
    }
}
