//! Neighbours on the unit sphere for the backends: the staleness test of Verlet lists with a
//! skin ([`moved_past`]) and the closest pair that the f32 kernels' shift is chosen from
//! ([`min_distance`]). The cell grid they and the cluster pair lists ([`super::clusters`])
//! search is the crate's one spatial index, [`crate::grid::CellGrid`].

use crate::grid::CellGrid;
use rayon::prelude::*;

/// Whether some point of `x` (flat, 3N) is more than skin/2 from where `built_at` had it,
/// or N changed: the test that a Verlet list built at `built_at` has gone stale.
pub fn moved_past(built_at: &[f64], x: &[f64], skin: f64) -> bool {
    if built_at.len() != x.len() {
        return true;
    }
    let lim = 0.25 * skin * skin;
    x.par_chunks(3 * 1024)
        .zip(built_at.par_chunks(3 * 1024))
        .any(|(a, b)| {
            a.chunks_exact(3).zip(b.chunks_exact(3)).any(|(p, q)| {
                let d = [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
                d[0] * d[0] + d[1] * d[1] + d[2] * d[2] > lim
            })
        })
}

/// The smallest distance between two of the unit vectors `x` (flat, 3N; ∞ below two
/// points): what the f32 kernels' shift is chosen from at large α. A cell grid of reach
/// 2·r0 (N points on the sphere always have a pair closer than ≈ 1.05·r0, Tammes' bound), so
/// O(N); all pairs where the grid finds none.
pub fn min_distance(x: &[f64]) -> f64 {
    let n = x.len() / 3;
    let brute = || {
        (0..n)
            .into_par_iter()
            .map(|i| {
                let p = &x[3 * i..3 * i + 3];
                (i + 1..n)
                    .map(|j| {
                        let q = &x[3 * j..3 * j + 3];
                        let d = [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
                        d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
                    })
                    .fold(f64::INFINITY, f64::min)
            })
            .reduce(|| f64::INFINITY, f64::min)
            .sqrt()
    };
    if n <= 512 {
        return brute();
    }
    let reach = (2.0 * crate::potential::default_r0(n)).min(2.0);
    let grid = CellGrid::new(x, reach);
    let d2 = (0..n)
        .into_par_iter()
        .map(|p| {
            let mut m = f64::INFINITY;
            grid.for_each_near(p, |_, d2| m = m.min(d2));
            m
        })
        .reduce(|| f64::INFINITY, f64::min);
    if d2 < reach * reach {
        d2.sqrt()
    } else {
        brute()
    }
}
