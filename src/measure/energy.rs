//! Energies of a point set (sums over unordered pairs i < j, in f64 with compensated sums):
//! Coulomb Σ 1/r, logarithmic Σ log(1/r), harmonic Σ r², Riesz Σ r^−s and any V1–V4.
//! Every optimizer result is verified with [`energy_and_min_distance`], whichever backend
//! produced it.

use crate::potential::Potential;
use crate::sum::NeumaierSum;
use glam::DVec3;
use rayon::prelude::*;

#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Energies {
    pub coulomb: Option<f64>,
    pub log: Option<f64>,
    /// Σ_{i<j} |x_i − x_j|² = N² − |Σ x_i|² for unit vectors (exact, O(N)).
    pub harmonic: f64,
    pub riesz: Option<f64>,
    pub riesz_s: Option<f64>,
    pub potential: Option<f64>,
    pub potential_name: Option<String>,
    pub min_distance: f64,
    /// The Tammes angle: the smallest angular separation, in degrees.
    pub min_angle_deg: f64,
}

pub fn harmonic(pts: &[DVec3]) -> f64 {
    let n = pts.len() as f64;
    let s: DVec3 = pts.iter().copied().sum();
    n * n - s.length_squared()
}

/// K sums Σ_{i<j} f(r_ij)[k] (compensated, rows in parallel) and the smallest distance.
fn all_pairs<const K: usize>(pts: &[DVec3], f: impl Fn(f64) -> [f64; K] + Sync) -> ([f64; K], f64) {
    let rows: Vec<([f64; K], f64)> = (0..pts.len())
        .into_par_iter()
        .map(|i| {
            let mut k = [NeumaierSum::default(); K];
            let mut dmin = f64::INFINITY;
            for &xj in &pts[i + 1..] {
                let r = pts[i].distance(xj);
                dmin = dmin.min(r);
                for (s, v) in k.iter_mut().zip(f(r)) {
                    s.add(v);
                }
            }
            (k.map(|v| v.value()), dmin)
        })
        .collect();
    let dmin = rows.iter().map(|r| r.1).fold(f64::INFINITY, f64::min);
    let totals = std::array::from_fn(|c| rows.iter().map(|r| r.0[c]).sum::<NeumaierSum>().value());
    (totals, dmin)
}

/// Σ_{i<j} V(r_ij) of `pot` and the smallest distance.
pub fn energy_and_min_distance(pot: &Potential, pts: &[DVec3]) -> (f64, f64) {
    let pair = pot.pair();
    let ([e], dmin) = all_pairs(pts, |r| [pair.value(r)]);
    (e, dmin)
}

/// Coulomb, log, Riesz-s and `pot` energies in one all-pairs pass.
pub fn pair_energies(
    pts: &[DVec3],
    riesz: Option<f64>,
    pot: Option<&Potential>,
) -> (f64, f64, Option<f64>, Option<f64>) {
    let pair = pot.map(Potential::pair);
    let ([c, l, r, p], _) = all_pairs(pts, |r| {
        [
            1.0 / r,
            -r.ln(),
            riesz.map_or(0.0, |s| r.powf(-s)),
            pair.as_ref().map_or(0.0, |p| p.value(r)),
        ]
    });
    (c, l, riesz.map(|_| r), pot.map(|_| p))
}
