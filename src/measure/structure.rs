//! The spherical structure factor S(ℓ) = (1/N) Σ_{i,j} P_ℓ(cos γ_ij) and the spherical cap
//! variance σ²(θ) (Božič & Čopar 2019).

use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;
use rayon::prelude::*;
use std::f64::consts::PI;

/// P_0..P_lmax at x by the three-term recurrence.
pub fn legendre(x: f64, lmax: usize, out: &mut Vec<f64>) {
    out.clear();
    out.push(1.0);
    if lmax >= 1 {
        out.push(x);
    }
    for l in 2..=lmax {
        let v = ((2 * l - 1) as f64 * x * out[l - 1] - (l - 1) as f64 * out[l - 2]) / l as f64;
        out.push(v);
    }
}

/// S(ℓ) by the double sum (O(N² ℓmax)); the reference for [`structure_factor`].
pub fn structure_factor_direct(pts: &[DVec3], lmax: usize) -> Vec<f64> {
    let n = pts.len();
    let sums = (0..n)
        .into_par_iter()
        .fold(
            || (vec![0.0; lmax + 1], Vec::new()),
            |(mut s, mut p), i| {
                for j in 0..n {
                    legendre(pts[i].dot(pts[j]).clamp(-1.0, 1.0), lmax, &mut p);
                    s.iter_mut().zip(&p).for_each(|(a, b)| *a += b);
                }
                (s, p)
            },
        )
        .map(|(s, _)| s)
        .reduce(
            || vec![0.0; lmax + 1],
            |a, b| a.iter().zip(&b).map(|(x, y)| x + y).collect(),
        );
    sums.into_iter().map(|s| s / n as f64).collect()
}

/// S(ℓ) = 4π/(N(2ℓ+1)) Σ_m |Σ_i Y_ℓm(x_i)|² in O(N ℓmax²), with fully normalized associated
/// Legendre functions from the standard stable recurrences.
pub fn structure_factor(pts: &[DVec3], lmax: usize) -> Vec<f64> {
    let n = pts.len();
    let idx = |l: usize, m: usize| l * (l + 1) / 2 + m;
    let size = idx(lmax, lmax) + 1;
    // a_ℓm = Σ_i P̃_ℓm(cos θ_i) e^{imφ_i}, kept as (re, im).
    // Fixed parts added in order: the same bits whatever the thread schedule.
    let chunk = n.div_ceil(64).max(1);
    let parts: Vec<(Vec<f64>, Vec<f64>)> = pts
        .par_chunks(chunk)
        .map(|part| {
            let zero = (vec![0.0; size], vec![0.0; size], vec![0.0; size]);
            let (re, im, _) = part.iter().fold(zero, |(mut re, mut im, mut plm), &p| {
                let (ct, st) = (p.z.clamp(-1.0, 1.0), (p.x * p.x + p.y * p.y).sqrt());
                let phi = p.y.atan2(p.x);
                // P̃_mm, then upwards in ℓ for each m.
                let mut pmm = (1.0 / (4.0 * PI)).sqrt();
                for m in 0..=lmax {
                    if m > 0 {
                        pmm *= -((2 * m + 1) as f64 / (2 * m) as f64).sqrt() * st;
                    }
                    plm[idx(m, m)] = pmm;
                    if m < lmax {
                        plm[idx(m + 1, m)] = ((2 * m + 3) as f64).sqrt() * ct * pmm;
                    }
                    for l in m + 2..=lmax {
                        let (lf, mf) = (l as f64, m as f64);
                        let a = ((4.0 * lf * lf - 1.0) / (lf * lf - mf * mf)).sqrt();
                        let b = (((lf - 1.0).powi(2) - mf * mf) / (4.0 * (lf - 1.0).powi(2) - 1.0))
                            .sqrt();
                        plm[idx(l, m)] = a * (ct * plm[idx(l - 1, m)] - b * plm[idx(l - 2, m)]);
                    }
                    let (s, c) = (m as f64 * phi).sin_cos();
                    for l in m..=lmax {
                        re[idx(l, m)] += plm[idx(l, m)] * c;
                        im[idx(l, m)] += plm[idx(l, m)] * s;
                    }
                }
                (re, im, plm)
            });
            (re, im)
        })
        .collect();
    let (re, im) = parts
        .into_iter()
        .fold((vec![0.0; size], vec![0.0; size]), |(a, b), (c, d)| {
            (
                a.iter().zip(&c).map(|(x, y)| x + y).collect(),
                b.iter().zip(&d).map(|(x, y)| x + y).collect(),
            )
        });
    (0..=lmax)
        .map(|l| {
            let mut s = re[idx(l, 0)].powi(2) + im[idx(l, 0)].powi(2);
            for m in 1..=l {
                s += 2.0 * (re[idx(l, m)].powi(2) + im[idx(l, m)].powi(2));
            }
            4.0 * PI * s / (n as f64 * (2 * l + 1) as f64)
        })
        .collect()
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct CapVariance {
    /// Cap opening angles θ (radians).
    pub theta: Vec<f64>,
    /// σ²(θ) by Monte Carlo over `centres` uniformly random cap centres.
    pub monte_carlo: Vec<f64>,
    /// Standard error of the Monte Carlo σ² estimate.
    pub monte_carlo_error: Vec<f64>,
    /// σ²(θ) / s(θ), s = 2π(1 − cos θ) the cap area.
    pub monte_carlo_over_area: Vec<f64>,
    /// σ²(θ) from the Legendre series with S(ℓ), ℓ ≤ lmax (null without S(ℓ)).
    pub legendre: Option<Vec<f64>>,
    pub centres: usize,
    pub seed: u64,
}

/// The default cap angles: 2°, 4°, …, 180°.
pub fn default_angles() -> Vec<f64> {
    (1..=90).map(|k| (2 * k) as f64 * PI / 180.0).collect()
}

/// σ²(θ) = ⟨N(θ, c)²⟩ − ⟨N(θ, c)⟩² over `centres` seeded uniform centres c.
pub fn cap_variance_mc(
    pts: &[DVec3],
    thetas: &[f64],
    centres: usize,
    seed: u64,
) -> (Vec<f64>, Vec<f64>) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let cs: Vec<DVec3> = (0..centres)
        .map(|_| loop {
            let v = DVec3::new(
                rng.sample(StandardNormal),
                rng.sample(StandardNormal),
                rng.sample(StandardNormal),
            );
            if v.length() > 1e-9 {
                break v.normalize();
            }
        })
        .collect();
    let cos_t: Vec<f64> = thetas.iter().map(|t| t.cos()).collect();
    let counts: Vec<Vec<f64>> = cs
        .par_iter()
        .map(|&c| {
            let mut dots: Vec<f64> = pts.iter().map(|p| p.dot(c)).collect();
            dots.sort_by(|a, b| b.total_cmp(a));
            // Points with x·c ≥ cos θ: a prefix of the sorted dots.
            cos_t
                .iter()
                .map(|&ct| dots.partition_point(|&d| d >= ct) as f64)
                .collect()
        })
        .collect();
    let k = centres as f64;
    let mut var = Vec::with_capacity(thetas.len());
    let mut err = Vec::with_capacity(thetas.len());
    for t in 0..thetas.len() {
        let mean = counts.iter().map(|c| c[t]).sum::<f64>() / k;
        let dev: Vec<f64> = counts.iter().map(|c| (c[t] - mean).powi(2)).collect();
        let v = dev.iter().sum::<f64>() / k;
        let v4 = dev.iter().map(|d| (d - v).powi(2)).sum::<f64>() / k;
        var.push(v);
        err.push((v4 / k).sqrt());
    }
    (var, err)
}

/// σ²(θ) = (N/4) Σ_{ℓ≥1} S(ℓ) [P_{ℓ+1}(cos θ) − P_{ℓ−1}(cos θ)]² / (2ℓ+1), truncated at the
/// last ℓ of `s` minus one.
pub fn cap_variance_legendre(s: &[f64], n: usize, thetas: &[f64]) -> Vec<f64> {
    let lmax = s.len() - 1;
    let mut p = Vec::new();
    thetas
        .iter()
        .map(|&t| {
            legendre(t.cos(), lmax, &mut p);
            let sum: f64 = (1..lmax)
                .map(|l| s[l] * (p[l + 1] - p[l - 1]).powi(2) / (2 * l + 1) as f64)
                .sum();
            n as f64 / 4.0 * sum
        })
        .collect()
}
