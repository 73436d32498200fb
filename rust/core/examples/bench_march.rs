//! Time fast marching and critical-point detection on a spherical shell
//! (about 20k voxels at 50³), without Python:
//! `cargo run --release -p cageloop-core --example bench_march`.

use cageloop_core::critical::find_critical;
use cageloop_core::distance::Marcher;
use cageloop_core::space::Space;
use std::time::Instant;

fn main() {
    let n = 50;
    let c = (n as f64 - 1.0) / 2.0;
    let mask: Vec<bool> = (0..n * n * n)
        .map(|f| {
            let (i, j, k) = (f / (n * n), (f / n) % n, f % n);
            let r = ((i as f64 - c).powi(2) + (j as f64 - c).powi(2) + (k as f64 - c).powi(2)).sqrt();
            (18.0..=21.0).contains(&r)
        })
        .collect();
    let space = Space::from_mask(&mask, [n, n, n], [0.0; 3], 1.0);
    let mut m = Marcher::new(&space);
    let source = [c + 19.5, c, c];
    let reps = 200;
    let t = Instant::now();
    for _ in 0..reps {
        m.march(&space, source, 1e9);
    }
    let march = t.elapsed().as_secs_f64() / reps as f64;
    let t = Instant::now();
    let mut found = 0;
    for _ in 0..reps {
        found = find_critical(&space, &m, 3.0).len();
    }
    let crit = t.elapsed().as_secs_f64() / reps as f64;
    println!(
        "{} voxels: march {:.3} ms ({:.0} ns/voxel), critical {:.3} ms ({:.0} ns/voxel), {} critical cells",
        space.len(),
        march * 1e3,
        march * 1e9 / space.len() as f64,
        crit * 1e3,
        crit * 1e9 / space.len() as f64,
        found
    );
}
