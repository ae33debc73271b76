//! Minimum or saddle: the lowest eigenvalues of the Riemannian Hessian of
//! E(x) = Σ_{i<j} V(|x_i − x_j|) on the product of N unit spheres.
//!
//! Tangent vectors are flat 3N arrays with v_i ⊥ x_i; the tangent space has dimension 2N,
//! and the metric is the Euclidean one of R^{3N}, so
//!
//!   Hess E[v]_i = P_i (∇²E v)_i − (x_i · ∇_i E) v_i,   P_i = I − x_i x_iᵀ,
//!
//! with ∇²E the Euclidean Hessian, applied analytically in f64 ([`Hessian::apply`]).
//! [`lowest_eigenvalues`] runs Lanczos with full reorthogonalization on that operator with
//! the three rotational modes ω × x_i projected out.
//!
//! Two things about the spectrum shape the algorithm:
//!
//! - Symmetric sets (the icosahedral LP sets, the tetrahedron) have exactly degenerate
//!   eigenvalues. A single Krylov space holds one vector per distinct eigenvalue, so
//!   Lanczos alone would report each multiplet once. Converged Ritz pairs are therefore
//!   locked and Lanczos restarts from a fresh random vector orthogonal to them; the
//!   `k` lowest are accepted once a restart's lowest Ritz value shows that nothing
//!   below them is missing.
//! - The lowest eigenvalues of a near-uniform set are small and clustered (long-wavelength
//!   soft modes): at V3 α = 7 minima λ_min/‖A‖ ≈ 1/N. Shifting the operator does not help
//!   Lanczos (the Krylov spaces of A and A − σI are the same); what is needed is steps.
//!   Measured for k = 1 (tol 1e-6 / 1e-8): LP(10,0) N = 1002: 145 / 179 steps;
//!   LP(10,10) N = 3002: 227 / 280; LP(20,0) N = 4002: 272 / 346. Each step costs one
//!   all-pairs product, so the time is about steps × product. A multiplet of k copies
//!   costs k runs (the lowest mode of these sets is 4-fold: k = 4 at N = 1002 took 756
//!   steps in 3–4 runs).

use crate::potential::Potential;
use glam::DVec3;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

pub use crate::error::HessianError;

/// d²V/dr² from V at 1/r: with V' = −V (α/r + β), V'' = V ((α/r + β)² + α/r²). The
/// constant c enters only through V.
#[inline]
fn second_derivative(v: f64, inv_r: f64, alpha: f64, beta: f64) -> f64 {
    let a = alpha * inv_r + beta;
    v * (a * a + alpha * inv_r * inv_r)
}

/// The Riemannian Hessian of the pair energy at one point set.
#[derive(Clone, Debug)]
pub struct Hessian {
    points: Vec<DVec3>,
    pot: Potential,
    beta: f64,
    /// x_i · ∇_i E: the connection term's coefficient, fixed for the point set.
    radial: Vec<f64>,
}

impl Hessian {
    /// Fails for N < 3, points off the unit sphere, or coincident points.
    pub fn new(points: &[DVec3], pot: &Potential) -> Result<Hessian, HessianError> {
        if points.len() < 3 {
            return Err(HessianError::TooFewPoints(points.len()));
        }
        if let Some(i) = points
            .iter()
            .position(|p| !(p.is_finite() && (p.length() - 1.0).abs() <= 1e-8))
        {
            return Err(HessianError::NotOnSphere(i));
        }
        let pair = pot.pair();
        let radial: Vec<f64> = (0..points.len())
            .into_par_iter()
            .map(|i| {
                let xi = points[i];
                let mut g = DVec3::ZERO;
                for (j, &xj) in points.iter().enumerate() {
                    if j != i {
                        let d = xi - xj;
                        let r = d.length();
                        g += (pair.value_slope(r).1 / r) * d;
                    }
                }
                xi.dot(g)
            })
            .collect();
        if let Some(i) = radial.iter().position(|c| !c.is_finite()) {
            return Err(HessianError::NotFinite(i));
        }
        Ok(Hessian {
            points: points.to_vec(),
            pot: *pot,
            beta: pot.beta(),
            radial,
        })
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    pub fn points(&self) -> &[DVec3] {
        &self.points
    }

    /// out = Hess E[v]. `v` is first projected onto the tangent space (the Hessian is
    /// defined there); `out` is tangent.
    pub fn apply(&self, v: &[f64], out: &mut [f64]) -> Result<(), HessianError> {
        let n3 = 3 * self.points.len();
        for len in [v.len(), out.len()] {
            if len != n3 {
                return Err(HessianError::BadLength {
                    got: len,
                    expected: n3,
                });
            }
        }
        self.apply_unchecked(v, out);
        Ok(())
    }

    fn apply_unchecked(&self, v: &[f64], out: &mut [f64]) {
        let pts = &self.points;
        let tangent = |i: usize| {
            let (x, w) = (pts[i], DVec3::from_slice(&v[3 * i..3 * i + 3]));
            w - w.dot(x) * x
        };
        let vt: Vec<DVec3> = (0..pts.len()).map(tangent).collect();
        let (pair, alpha, beta) = (self.pot.pair(), self.pot.alpha, self.beta);
        out.par_chunks_mut(3).enumerate().for_each(|(i, o)| {
            let (xi, vi) = (pts[i], vt[i]);
            let mut h = DVec3::ZERO;
            for (j, &xj) in pts.iter().enumerate() {
                if j == i {
                    continue;
                }
                let d = xi - xj;
                let r = d.length();
                let inv = 1.0 / r;
                let (val, dv) = pair.value_slope(r);
                let ddv = second_derivative(val, inv, alpha, beta);
                // H w = V'' u(u·w) + (V'/r)(w − u(u·w)), w = v_i − v_j, u = d/r; in d
                // itself, to spare divisions: (V'' − V'/r)/r² (d·w) d + (V'/r) w.
                let w = vi - vt[j];
                let slope = dv * inv;
                h += ((ddv - slope) * inv * inv * d.dot(w)) * d + slope * w;
            }
            let hv = h - h.dot(xi) * xi - self.radial[i] * vi;
            o.copy_from_slice(&hv.to_array());
        });
    }
}

/// The rotational modes ω × x_i for ω = e_x, e_y, e_z, Gram–Schmidt-orthonormalized
/// (a generator that is dependent on the others is dropped; never for N ≥ 3 distinct
/// points).
pub fn rotation_modes(points: &[DVec3]) -> Vec<Vec<f64>> {
    let mut basis: Vec<Vec<f64>> = Vec::with_capacity(3);
    for w in [DVec3::X, DVec3::Y, DVec3::Z] {
        let mut v: Vec<f64> = points.iter().flat_map(|&x| w.cross(x).to_array()).collect();
        let n0 = norm(&v);
        for _ in 0..2 {
            deflate(&mut v, &basis);
        }
        let n = norm(&v);
        if n > 1e-8 * n0 {
            scale(&mut v, 1.0 / n);
            basis.push(v);
        }
    }
    basis
}

#[derive(Clone, Debug)]
pub struct LanczosOptions {
    /// A Ritz pair is converged when its residual ‖A y − θ y‖ ≤ tol · ‖A‖ (‖A‖: the
    /// largest |Ritz value| seen). The eigenvalue is then within that bound.
    pub tol: f64,
    /// An eigenvalue counts as negative when below −zero_tol · ‖A‖.
    pub zero_tol: f64,
    /// Lanczos steps (Hessian-vector products) in all, over restarts; each run also stops
    /// at the dimension it works in (≤ 2N − 3). Memory: one 3N vector per step of a run.
    pub max_iter: usize,
    pub seed: u64,
    /// Polled at every Lanczos step (one Hessian-vector product): once set, the search ends
    /// with [`HessianError::Interrupted`].
    pub stop: crate::stop::StopFlag,
}

impl Default for LanczosOptions {
    fn default() -> Self {
        LanczosOptions {
            tol: 1e-8,
            zero_tol: 1e-6,
            max_iter: 2000,
            seed: 0,
            stop: Default::default(),
        }
    }
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct HessianReport {
    /// The lowest eigenvalues (with multiplicity), ascending, rotations excluded. Fewer
    /// than k only when the iterations ran out first.
    pub eigenvalues: Vec<f64>,
    /// ‖A y − θ y‖ of each, A the Hessian with rotations projected out.
    pub residuals: Vec<f64>,
    /// Unit eigenvector of the lowest eigenvalue: a flat 3N tangent field, orthogonal to
    /// the rotations. Along it the energy falls where that eigenvalue is negative.
    #[serde(skip)]
    pub lowest_vector: Vec<f64>,
    /// Hessian-vector products of the Lanczos steps (not counting the residual checks).
    pub iterations: usize,
    /// Lanczos runs (1 + restarts).
    pub runs: usize,
    /// The k lowest were found and confirmed to tolerance.
    pub converged: bool,
    /// Converged and the lowest eigenvalue ≥ −zero_tol · norm.
    pub is_minimum: bool,
    /// How many of `eigenvalues` are below −zero_tol · norm (Ritz values bound the
    /// spectrum from above, so unconverged negatives are negative directions all the same).
    pub negative: usize,
    /// Estimate of ‖A‖ (largest |Ritz value|): the scale of the tolerances.
    pub norm: f64,
    /// How many rotational modes were projected out (3).
    pub rotations: usize,
}

impl HessianReport {
    /// "a minimum", "a saddle: K negative direction(s)", or undecided when not converged.
    pub fn verdict(&self) -> String {
        if self.negative > 0 {
            format!("a saddle: {} negative direction(s)", self.negative)
        } else if self.is_minimum {
            "a minimum".to_string()
        } else {
            "undecided: the eigenvalues did not converge".to_string()
        }
    }

    /// The verdict and the lowest eigenvalues, for tables.
    pub fn describe(&self) -> String {
        let ev: Vec<String> = self
            .eigenvalues
            .iter()
            .map(|e| format!("{e:.6e}"))
            .collect();
        format!("{}; lowest eigenvalues {}", self.verdict(), ev.join(", "))
    }
}

/// The k lowest eigenvalues of the Riemannian Hessian at `points`, rotations excluded.
pub fn lowest_eigenvalues(
    points: &[DVec3],
    pot: &Potential,
    k: usize,
    opts: &LanczosOptions,
) -> Result<HessianReport, HessianError> {
    let hess = Hessian::new(points, pot)?;
    lowest_eigenvalues_of(&hess, k, opts)
}

/// [`lowest_eigenvalues`] for a Hessian already built.
pub fn lowest_eigenvalues_of(
    hess: &Hessian,
    k: usize,
    opts: &LanczosOptions,
) -> Result<HessianReport, HessianError> {
    if k == 0 {
        return Err(HessianError::ZeroK);
    }
    if !(opts.tol > 0.0 && opts.tol < 1.0) {
        return Err(HessianError::BadOptions("tol must be in (0, 1)"));
    }
    if !(opts.zero_tol >= 0.0 && opts.zero_tol.is_finite()) {
        return Err(HessianError::BadOptions("zero_tol must be finite and ≥ 0"));
    }
    if opts.max_iter == 0 {
        return Err(HessianError::BadOptions("max_iter must be ≥ 1"));
    }
    let n3 = 3 * hess.len();
    let rot = rotation_modes(&hess.points);
    let dim = 2 * hess.len() - rot.len();
    if k > dim {
        return Err(HessianError::TooManyEigenvalues { k, dim });
    }

    // Rotations, then locked eigenvectors: everything Lanczos must stay orthogonal to.
    let mut deflation = rot.clone();
    let mut locked: Vec<RitzPair> = Vec::new();
    let mut tentative: Vec<RitzPair> = Vec::new();
    let (mut iterations, mut runs, mut norm) = (0usize, 0usize, 0.0f64);
    let mut converged = false;
    let mut need = k;
    while locked.len() < dim && iterations < opts.max_iter {
        let Some(start) = start_vector(hess, &deflation, opts.seed.wrapping_add(runs as u64))
        else {
            break;
        };
        runs += 1;
        let room = dim - locked.len();
        let budget = (opts.max_iter - iterations).min(room);
        let run = lanczos_run(hess, &deflation, start, need, budget, opts, &mut norm)?;
        iterations += run.steps;
        let mut ritz = run.ritz;
        let bound = opts.tol * norm;
        // Lock the converged ones from the bottom up.
        let ok = ritz.iter().take_while(|p| p.residual <= bound).count();
        let run_len = ritz.len();
        let lowest = ritz.first().map(|p| p.value);
        let lowest_ok = ok > 0;
        tentative = ritz.split_off(ok);
        for p in ritz {
            deflation.push(p.vector.clone());
            locked.push(p);
        }
        if !lowest_ok {
            break;
        }
        let lowest = lowest.expect("a converged Ritz pair exists");
        // Everything not locked is ≥ this run's lowest Ritz value (to tolerance), so the
        // locked values up to it are the lowest eigenvalues with their multiplicities.
        let slack = 10.0 * bound;
        let confirmed = locked.iter().filter(|p| p.value <= lowest + slack).count();
        // A Krylov space as large as the space it lives in holds every eigenvector: the
        // spectrum left is simple and complete.
        let exhausted = run.steps == room && ok == run_len;
        if confirmed >= k || locked.len() == dim || exhausted {
            converged = true;
            tentative.clear();
            break;
        }
        if !tentative.is_empty() {
            break; // The run stopped at max_iter.
        }
        need = k - confirmed;
    }
    if !converged && locked.len() == dim {
        converged = true;
    }

    let mut all: Vec<RitzPair> = locked.into_iter().chain(tentative).collect();
    all.sort_by(|a, b| a.value.total_cmp(&b.value));
    all.truncate(k);
    let threshold = opts.zero_tol * norm;
    let eigenvalues: Vec<f64> = all.iter().map(|p| p.value).collect();
    let negative = eigenvalues.iter().filter(|&&l| l < -threshold).count();
    let is_minimum = converged && eigenvalues.first().is_some_and(|&l| l >= -threshold);
    Ok(HessianReport {
        residuals: all.iter().map(|p| p.residual).collect(),
        lowest_vector: all
            .first()
            .map(|p| p.vector.clone())
            .unwrap_or_else(|| vec![0.0; n3]),
        eigenvalues,
        iterations,
        runs,
        converged,
        is_minimum,
        negative,
        norm,
        rotations: rot.len(),
    })
}

struct RitzPair {
    value: f64,
    vector: Vec<f64>,
    residual: f64,
}

struct LanczosRun {
    steps: usize,
    /// The lowest Ritz pairs (up to `need`), ascending, with true residuals.
    ritz: Vec<RitzPair>,
}

/// A seeded random unit tangent vector orthogonal to `deflation`; None when nothing is
/// left (the deflated space is empty).
fn start_vector(hess: &Hessian, deflation: &[Vec<f64>], seed: u64) -> Option<Vec<f64>> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut v: Vec<f64> = (0..3 * hess.len())
        .map(|_| StandardNormal.sample(&mut rng))
        .collect();
    tangent(&hess.points, &mut v);
    let n0 = norm(&v);
    for _ in 0..2 {
        deflate(&mut v, deflation);
    }
    let n = norm(&v);
    (n > 1e-8 * n0).then(|| {
        scale(&mut v, 1.0 / n);
        v
    })
}

/// One Lanczos run with full reorthogonalization, until the lowest `need` Ritz values
/// converge, every Ritz value has (an invariant subspace was found), or `budget` steps.
fn lanczos_run(
    hess: &Hessian,
    deflation: &[Vec<f64>],
    start: Vec<f64>,
    need: usize,
    budget: usize,
    opts: &LanczosOptions,
    norm_est: &mut f64,
) -> Result<LanczosRun, HessianError> {
    let tol = opts.tol;
    let n3 = start.len();
    let op = |v: &[f64], w: &mut [f64]| {
        hess.apply_unchecked(v, w);
        tangent(&hess.points, w);
        deflate(w, deflation);
    };
    let mut basis = vec![start];
    let (mut alphas, mut betas): (Vec<f64>, Vec<f64>) = (Vec::new(), Vec::new());
    let mut w = vec![0.0; n3];
    loop {
        if opts.stop.is_set() {
            return Err(HessianError::Interrupted);
        }
        let j = basis.len() - 1;
        op(&basis[j], &mut w);
        let a = dot(&w, &basis[j]);
        axpy(&mut w, -a, &basis[j]);
        if j > 0 {
            axpy(&mut w, -betas[j - 1], &basis[j - 1]);
        }
        // Twice is enough (Kahan–Parlett). The normal directions and the deflated ones are
        // zero modes of the operator, below the whole tangent spectrum: rounding that
        // leaks into them would grow into spurious zero eigenvalues, so every pass
        // removes them again.
        for _ in 0..2 {
            tangent(&hess.points, &mut w);
            deflate(&mut w, deflation);
            deflate(&mut w, &basis);
        }
        let b = norm(&w);
        alphas.push(a);
        let m = alphas.len();
        // Eigenvalues of T_m and the last components of its eigenvectors.
        let mut d = alphas.clone();
        let mut e: Vec<f64> = betas.iter().copied().chain([0.0]).collect();
        let mut last = vec![vec![0.0; m]];
        last[0][m - 1] = 1.0;
        tql(&mut d, &mut e, &mut last);
        let mut order: Vec<usize> = (0..m).collect();
        order.sort_by(|&p, &q| d[p].total_cmp(&d[q]));
        let spread = d.iter().fold(0.0f64, |s, x| s.max(x.abs()));
        *norm_est = norm_est.max(spread);
        let bound = tol * *norm_est;
        let res = |i: usize| b * last[0][i].abs();
        let all_done = order.iter().all(|&i| res(i) <= bound);
        let low_done = m >= need && order[..need].iter().all(|&i| res(i) <= bound);
        if all_done || low_done || m >= budget {
            break;
        }
        betas.push(b);
        scale(&mut w, 1.0 / b);
        basis.push(std::mem::replace(&mut w, vec![0.0; n3]));
    }

    // Ritz vectors of the lowest `need` from the full eigenvectors of T_m.
    let m = alphas.len();
    let mut d = alphas;
    let mut e: Vec<f64> = betas.iter().copied().chain([0.0]).collect();
    let mut z: Vec<Vec<f64>> = (0..m)
        .map(|r| (0..m).map(|c| f64::from(u8::from(r == c))).collect())
        .collect();
    tql(&mut d, &mut e, &mut z);
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&p, &q| d[p].total_cmp(&d[q]));
    let mut ritz: Vec<RitzPair> = Vec::new();
    for &c in order.iter().take(need) {
        let mut y = vec![0.0; n3];
        for (r, q) in basis.iter().enumerate() {
            axpy(&mut y, z[r][c], q);
        }
        // Clean up against the deflation set and the pairs already taken.
        for _ in 0..2 {
            tangent(&hess.points, &mut y);
            deflate(&mut y, deflation);
            for p in &ritz {
                let s = dot(&y, &p.vector);
                axpy(&mut y, -s, &p.vector);
            }
        }
        let ny = norm(&y);
        scale(&mut y, 1.0 / ny);
        let theta = d[c];
        let mut ay = vec![0.0; n3];
        op(&y, &mut ay);
        axpy(&mut ay, -theta, &y);
        ritz.push(RitzPair {
            value: theta,
            residual: norm(&ay),
            vector: y,
        });
    }
    Ok(LanczosRun { steps: m, ritz })
}

/// Implicit QL with Wilkinson shifts on the symmetric tridiagonal matrix with diagonal `d`
/// and off-diagonal `e` (e[i] couples i and i+1; e[n−1] is scratch). On return `d` holds
/// the eigenvalues (unsorted) and each row of `z` has been multiplied by the eigenvector
/// matrix: start `z` as the identity for eigenvectors (columns), or as e_{n−1}ᵀ alone for
/// their last components. (Numerical Recipes' tqli, 0-based.)
fn tql(d: &mut [f64], e: &mut [f64], z: &mut [Vec<f64>]) {
    let n = d.len();
    for l in 0..n {
        let mut iter = 0;
        loop {
            let mut m = l;
            while m + 1 < n {
                let dd = d[m].abs() + d[m + 1].abs();
                if e[m].abs() <= f64::EPSILON * dd {
                    break;
                }
                m += 1;
            }
            if m == l {
                break;
            }
            iter += 1;
            // QL converges cubically; this only guards against a NaN loop.
            if iter > 100 {
                break;
            }
            let mut g = (d[l + 1] - d[l]) / (2.0 * e[l]);
            let mut r = g.hypot(1.0);
            g = d[m] - d[l] + e[l] / (g + r.copysign(g));
            let (mut s, mut c, mut p) = (1.0, 1.0, 0.0);
            let mut i = m;
            let mut underflow = false;
            while i > l {
                i -= 1;
                let f = s * e[i];
                let b = c * e[i];
                r = f.hypot(g);
                e[i + 1] = r;
                if r == 0.0 {
                    d[i + 1] -= p;
                    e[m] = 0.0;
                    underflow = true;
                    break;
                }
                s = f / r;
                c = g / r;
                g = d[i + 1] - p;
                r = (d[i] - g) * s + 2.0 * c * b;
                p = s * r;
                d[i + 1] = g + p;
                g = c * r - b;
                for row in z.iter_mut() {
                    let f = row[i + 1];
                    row[i + 1] = s * row[i] + c * f;
                    row[i] = c * row[i] - s * f;
                }
            }
            if underflow {
                continue;
            }
            d[l] -= p;
            e[l] = g;
            e[m] = 0.0;
        }
    }
}

/// Projects each 3-block of `v` onto the tangent plane at its point.
fn tangent(points: &[DVec3], v: &mut [f64]) {
    for (x, c) in points.iter().zip(v.chunks_exact_mut(3)) {
        let w = DVec3::from_slice(c);
        c.copy_from_slice(&(w - w.dot(*x) * *x).to_array());
    }
}

/// v −= Σ (q·v) q over orthonormal `qs` (classical Gram–Schmidt: call twice).
fn deflate(v: &mut [f64], qs: &[Vec<f64>]) {
    if qs.is_empty() {
        return;
    }
    let coef: Vec<f64> = qs.par_iter().map(|q| dot(q, v)).collect();
    for (q, c) in qs.iter().zip(coef) {
        axpy(v, -c, q);
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

fn axpy(y: &mut [f64], a: f64, x: &[f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

fn scale(v: &mut [f64], a: f64) {
    for x in v.iter_mut() {
        *x *= a;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::potential::Kind;

    #[test]
    fn second_derivative_matches_finite_difference_of_slope() {
        let pots = [
            Potential::coulomb(),
            Potential::new(Kind::V1, Some(3.0), None, 100).unwrap(),
            Potential::new(Kind::Riesz, Some(2.5), None, 100).unwrap(),
            Potential::new(Kind::V2, Some(2.0), None, 100).unwrap(),
            Potential::new(Kind::V3, Some(7.0), None, 1002).unwrap(),
            Potential::new(Kind::V4, Some(5.5), None, 300).unwrap(),
        ];
        let mut worst = 0.0f64;
        for pot in pots {
            for r in [0.05, 0.2, 0.7, 1.3, 2.0] {
                let h = 1e-5 * r;
                let fd = (pot.value_slope(r + h).1 - pot.value_slope(r - h).1) / (2.0 * h);
                let (v, _) = pot.value_slope(r);
                let exact = second_derivative(v, 1.0 / r, pot.alpha, pot.beta());
                let err = ((fd - exact) / exact).abs();
                worst = worst.max(err);
                assert!(err < 1e-7, "{pot} r={r}: fd {fd} vs {exact} (rel {err:e})");
            }
        }
        eprintln!("V'' vs FD of V': worst relative error {worst:.1e}");
    }

    #[test]
    fn tql_finds_the_spectrum_of_the_discrete_laplacian() {
        // 2 on the diagonal, −1 beside it: λ_k = 2 − 2 cos(kπ/(n+1)).
        let n = 50;
        let mut d = vec![2.0; n];
        let mut e = vec![-1.0; n];
        e[n - 1] = 0.0;
        let mut z: Vec<Vec<f64>> = (0..n)
            .map(|r| (0..n).map(|c| f64::from(u8::from(r == c))).collect())
            .collect();
        tql(&mut d, &mut e, &mut z);
        let mut got = d.clone();
        got.sort_by(f64::total_cmp);
        for (k, l) in got.iter().enumerate() {
            let want = 2.0 - 2.0 * ((k + 1) as f64 * std::f64::consts::PI / (n + 1) as f64).cos();
            assert!((l - want).abs() < 1e-13, "λ_{k}: {l} vs {want}");
        }
        // Columns of z are eigenvectors: T z_c = d_c z_c.
        for c in 0..n {
            for r in 0..n {
                let mut tz = 2.0 * z[r][c];
                if r > 0 {
                    tz -= z[r - 1][c];
                }
                if r + 1 < n {
                    tz -= z[r + 1][c];
                }
                assert!((tz - d[c] * z[r][c]).abs() < 1e-12);
            }
        }
    }
}
