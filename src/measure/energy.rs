//! Energies of a point set (sums over unordered pairs i < j, in f64 with compensated sums):
//! Coulomb Σ 1/r, logarithmic Σ log(1/r), harmonic Σ r², Riesz Σ r^−s and any V1–V4.

use crate::backend::KahanSum;
use crate::potential::Potential;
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

/// Coulomb, log, Riesz-s and `pot` energies in one all-pairs pass.
pub fn pair_energies(
    pts: &[DVec3],
    riesz: Option<f64>,
    pot: Option<&Potential>,
) -> (f64, f64, Option<f64>, Option<f64>) {
    let n = pts.len();
    let pair = pot.map(Potential::pair);
    let sums = (0..n)
        .into_par_iter()
        .map(|i| {
            let mut k = [KahanSum::default(); 4];
            for &xj in &pts[i + 1..] {
                let r = pts[i].distance(xj);
                k[0].add(1.0 / r);
                k[1].add(-r.ln());
                if let Some(s) = riesz {
                    k[2].add(r.powf(-s));
                }
                if let Some(p) = &pair {
                    k[3].add(p.value(r));
                }
            }
            k.map(|v| v.value())
        })
        .collect::<Vec<_>>();
    let total = |c: usize| sums.iter().map(|s| s[c]).sum::<KahanSum>().value();
    (
        total(0),
        total(1),
        riesz.map(|_| total(2)),
        pot.map(|_| total(3)),
    )
}
