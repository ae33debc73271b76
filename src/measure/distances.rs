//! Pair distances: the exact k smallest (the spatial index's pairs within a radius, no N²
//! memory), the first peak of g(r) and the separation ratio R, and all-pairs histograms.

use crate::grid::CellGrid;
use crate::sum::NeumaierSum;
use glam::DVec3;
use rayon::prelude::*;

/// The `m` smallest unordered pair distances, sorted, with their pairs (i < j). Exact: all
/// pairs within a radius ρ are collected from the cell grid of side ≥ ρ, and ρ grows until
/// at least `m` pairs fall within it.
pub fn smallest_pairs(pts: &[DVec3], m: usize) -> Vec<(f64, u32, u32)> {
    let n = pts.len();
    let total = n * n.saturating_sub(1) / 2;
    let m = m.min(total);
    if m == 0 {
        return Vec::new();
    }
    // Uniform points: #pairs within ρ ≈ N²ρ²/8; aim 30 % above m.
    let mut rho = ((8.0 * 1.3 * m as f64).sqrt() / n as f64).min(2.0);
    loop {
        // Past chord 2 the grid would still miss antipodal pairs (|x − y| = 2 rounds either
        // way): take every pair.
        let mut pairs = if rho >= 2.0 {
            all_pairs(pts)
        } else {
            pairs_within(pts, rho)
        };
        if pairs.len() >= m || rho >= 2.0 {
            pairs.par_sort_unstable_by(|a, b| {
                a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2))
            });
            pairs.truncate(m);
            return pairs;
        }
        rho = (rho * 1.6).min(2.0);
    }
}

/// Every unordered pair.
fn all_pairs(pts: &[DVec3]) -> Vec<(f64, u32, u32)> {
    (0..pts.len())
        .flat_map(|i| (i + 1..pts.len()).map(move |j| (i, j)))
        .map(|(i, j)| (pts[i].distance(pts[j]), i as u32, j as u32))
        .collect()
}

/// Every unordered pair closer than `rho` (a chord length), as (distance, i, j) with
/// i < j, ordered by (i, j); from the spatial index ([`crate::grid::CellGrid`]) of cells of
/// side ≥ `rho`.
pub fn pairs_within(pts: &[DVec3], rho: f64) -> Vec<(f64, u32, u32)> {
    let mut pairs = CellGrid::of_points(pts, rho).pairs_within(rho);
    pairs.par_iter_mut().for_each(|p| p.0 = p.0.sqrt());
    pairs
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct FirstPeak {
    /// n* = 6(N − 2) ordered pairs.
    pub count: usize,
    pub mean: f64,
    pub min: f64,
    pub max: f64,
    pub mean_minus_min: f64,
    /// Population standard deviation (divided by the count).
    pub std: f64,
    pub std_over_mean: f64,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct Separation {
    pub nu: usize,
    /// R = Σ_{i=n*−ν}^{n*−1} (r_{n*} − r_i) / Σ_{i=n*+1}^{n*+ν} (r_i − r_{n*}), 1-based.
    #[serde(rename = "R")]
    pub r: Option<f64>,
    /// (r_{n*+ν} − r_{n*}) / (r_{n*} − r_{n*−ν}); null when the denominator is 0.
    pub alt: Option<f64>,
}

/// Ordered distance r_k (1-based): each unordered distance appears twice.
fn ordered(sorted: &[(f64, u32, u32)], k: usize) -> f64 {
    sorted[(k - 1) / 2].0
}

/// First-peak statistics from the sorted smallest unordered distances (at least 3(N−2)).
pub fn first_peak(sorted: &[(f64, u32, u32)], n: usize) -> FirstPeak {
    let k = 3 * (n - 2);
    let peak = &sorted[..k];
    // Compensated: the mean must be exact enough for mean − min ≈ 1e-16 on LP sets.
    let mean = peak.iter().map(|p| p.0).sum::<NeumaierSum>().value() / k as f64;
    let var = peak
        .iter()
        .map(|&(d, _, _)| (d - mean) * (d - mean))
        .sum::<f64>()
        / k as f64;
    let (min, max) = (peak[0].0, peak[k - 1].0);
    FirstPeak {
        count: 2 * k,
        mean,
        min,
        max,
        mean_minus_min: mean - min,
        std: var.sqrt(),
        std_over_mean: var.sqrt() / mean,
    }
}

/// The separation ratio R and its alternative, from sorted unordered distances covering
/// ordered indices up to n* + ν.
pub fn separation(sorted: &[(f64, u32, u32)], n: usize, nu: usize) -> Separation {
    let ns = 6 * (n - 2);
    let total = n * (n - 1);
    if nu == 0 || ns <= nu || ns + nu > total || sorted.len() * 2 < ns + nu {
        return Separation {
            nu,
            r: None,
            alt: None,
        };
    }
    let rn = ordered(sorted, ns);
    let num: f64 = (ns - nu..ns).map(|i| rn - ordered(sorted, i)).sum();
    let den: f64 = (ns + 1..=ns + nu).map(|i| ordered(sorted, i) - rn).sum();
    let r = if den > 0.0 { Some(num / den) } else { None };
    let alt_den = rn - ordered(sorted, ns - nu);
    let alt = if alt_den > 0.0 {
        Some((ordered(sorted, ns + nu) - rn) / alt_den)
    } else {
        None
    };
    Separation { nu, r, alt }
}

/// Unordered distances needed for the first peak and R with smoothing ν.
pub fn pairs_needed(n: usize, nu: usize) -> usize {
    (6 * (n - 2) + nu).div_ceil(2) + 1
}

/// All-pairs histograms of distance r ∈ [0,2], scalar product u ∈ [−1,1] and angle θ ∈ [0,π],
/// as densities over ordered pairs (g(r) = (1/(N(N−1))) Σ_{i≠j} δ(r − r_ij)).
#[derive(Clone, Debug)]
pub struct Histograms {
    pub bins: usize,
    pub r: Vec<f64>,
    pub u: Vec<f64>,
    pub theta: Vec<f64>,
}

pub fn histograms(pts: &[DVec3], bins: usize) -> Histograms {
    let n = pts.len();
    // θ-bin edges as chords, ascending: θ in bin k ⇔ edge[k] ≤ r < edge[k+1], r = 2 sin(θ/2).
    // A table over a 16× finer r grid gives the bin at most a step or two early.
    let edge: Vec<f64> = (0..=bins)
        .map(|k| 2.0 * (std::f64::consts::PI * k as f64 / bins as f64 / 2.0).sin())
        .collect();
    let fine = 16 * bins;
    let lut: Vec<usize> = (0..=fine)
        .map(|f| {
            edge[1..]
                .partition_point(|&e| e <= 2.0 * f as f64 / fine as f64)
                .min(bins - 1)
        })
        .collect();
    let counts = (0..n)
        .into_par_iter()
        .fold(
            || vec![0u64; 3 * bins],
            |mut h, i| {
                for j in i + 1..n {
                    let d2 = pts[i].distance_squared(pts[j]);
                    let r = d2.sqrt();
                    let u = 1.0 - 0.5 * d2;
                    let kr = ((r / 2.0 * bins as f64) as usize).min(bins - 1);
                    let ku = (((u + 1.0) / 2.0 * bins as f64) as usize).min(bins - 1);
                    let mut kt = lut[((r / 2.0 * fine as f64) as usize).min(fine)];
                    while kt + 1 < bins && r >= edge[kt + 1] {
                        kt += 1;
                    }
                    h[kr] += 1;
                    h[bins + ku] += 1;
                    h[2 * bins + kt] += 1;
                }
                h
            },
        )
        .reduce(
            || vec![0u64; 3 * bins],
            |a, b| a.iter().zip(&b).map(|(x, y)| x + y).collect(),
        );
    // Each unordered pair stands for two ordered ones; density = count / (pairs · width).
    let pairs = (n * (n - 1) / 2) as f64;
    let dens = |c: &[u64], width: f64| {
        c.iter()
            .map(|&v| v as f64 / (pairs * width))
            .collect::<Vec<_>>()
    };
    Histograms {
        bins,
        r: dens(&counts[..bins], 2.0 / bins as f64),
        u: dens(&counts[bins..2 * bins], 2.0 / bins as f64),
        theta: dens(&counts[2 * bins..], std::f64::consts::PI / bins as f64),
    }
}

impl Histograms {
    /// CSV: bin centres and densities of r, u, θ next to the random-points densities
    /// r/2, 1/2 and sin θ / 2.
    pub fn write_csv(&self, w: &mut dyn std::io::Write) -> std::io::Result<()> {
        writeln!(
            w,
            "r,g,g_random,u,p_u,p_u_random,theta,p_theta,p_theta_random"
        )?;
        let b = self.bins as f64;
        for k in 0..self.bins {
            let r = 2.0 * (k as f64 + 0.5) / b;
            let u = -1.0 + 2.0 * (k as f64 + 0.5) / b;
            let t = std::f64::consts::PI * (k as f64 + 0.5) / b;
            writeln!(
                w,
                "{r},{},{},{u},{},0.5,{t},{},{}",
                self.r[k],
                r / 2.0,
                self.u[k],
                self.theta[k],
                t.sin() / 2.0
            )?;
        }
        Ok(())
    }
}
