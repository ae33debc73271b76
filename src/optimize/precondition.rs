//! A preconditioner for L-BFGS at large N. Near a uniform minimum the Hessian acts on long
//! waves like an elastic operator, ∝ k², so its condition number grows as N and plain
//! L-BFGS needs ever more steps (LP(58,58) under V3 α = 7: over 1100). The graph Laplacian L
//! of the nearest-neighbour graph has the same k² behaviour at a tiny fraction of an
//! evaluation's cost, so H₀ = γ·p(L + cI), with p a fixed Chebyshev polynomial ≈ (L + cI)⁻¹,
//! takes most of that growth away (after Packwood et al., J. Chem. Phys. 144, 164109, 2016,
//! who use an exact solve; a fixed polynomial is a linear, symmetric, positive operator, as
//! a quasi-Newton H₀ must be, and needs no factorization).

use crate::grid::CellGrid;
use rayon::prelude::*;

/// From this N on L-BFGS is preconditioned. Measured (LP(m,m), V3 α = 7, steps with/without):
/// N = 1472: 25/37, 3002: 34/63, 5882: 36/87, 12 002: 40/155, 100 922: 58/stalled past 1100.
/// Below it (the paper's sizes) the time hardly differs and results stay as they were.
pub const MIN_N: usize = 5_000;
/// Neighbours closer than this many spacings (r0) are joined: the first shell of a
/// near-hexagonal set (at ~1 r0; the second is at √3 r0).
const REACH: f64 = 1.4;
/// The Chebyshev polynomial's degree D inverts L + cI to ~30 % over a condition number of
/// ~D², so waves down to ~1/D of the longest-to-shortest range are preconditioned; what is
/// left grows as N/D² in condition number. D ∝ N^¼ balances steps against the cost of a
/// step (measured, LP(58,58): D = 12, 16, 24, 40, 56 → 80, 69, 58, 55, 58 steps, 24 fastest).
/// Long range (α ≤ 1: Coulomb, Riesz s ≤ 1) wants half that degree: its long waves are
/// softer than the Laplacian's k² (∝ k for Coulomb), so a larger shift c = top/D² fits
/// them better. Measured, Thomson from LP(58,58) at `--fmm-tol 1e-7`: D = 6, 8, 12, 16, 24,
/// 40, 64 → 120, 112, 92, 95, 120, 142, 182 steps (50 s at 12 against 69.5 s at 24). At 10⁶
/// (LP(183,183), gtol 1e-5) D = 43 took 162 steps and D = 21 (V3's N^¼ growth from 12) 180,
/// so for long range D grows as N^0.55, through 12 at 10⁵ and 43 at 10⁶.
fn degree(n: usize, alpha: f64) -> usize {
    let (base, growth) = if alpha <= 1.0 {
        (12.0, 0.55)
    } else {
        (24.0, 0.25)
    };
    ((base * (n as f64 / 1e5).powf(growth)).round() as usize).clamp(12, 64)
}
/// Points per parallel task of a pass.
const CHUNK: usize = 2048;

/// p(L + cI), the Chebyshev approximation of (L + cI)⁻¹, applied per coordinate.
pub struct Laplacian {
    offsets: Vec<usize>,
    nbrs: Vec<u32>,
    /// The spectrum of L + cI lies in [lo, hi].
    lo: f64,
    hi: f64,
    degree: usize,
}

impl Laplacian {
    /// The graph of the points `x` (flat, 3N, unit vectors) joined within REACH·`spacing`,
    /// for a potential of exponent `alpha` (see [`degree`]).
    pub fn new(x: &[f64], spacing: f64, alpha: f64) -> Laplacian {
        let n = x.len() / 3;
        let reach = REACH * spacing;
        let grid = CellGrid::new(x, reach);
        let rows: Vec<Vec<u32>> = (0..n)
            .into_par_iter()
            .map(|i| {
                let mut v = Vec::with_capacity(8);
                grid.for_each_near(grid.rank()[i] as usize, |q, d2| {
                    if d2 < reach * reach {
                        v.push(grid.order()[q]);
                    }
                });
                v.sort_unstable();
                v
            })
            .collect();
        let mut offsets = Vec::with_capacity(n + 1);
        offsets.push(0);
        let mut nbrs = Vec::new();
        let mut max_degree = 0;
        for r in rows {
            max_degree = max_degree.max(r.len());
            nbrs.extend_from_slice(&r);
            offsets.push(nbrs.len());
        }
        // Gershgorin: λ(L) ≤ 2·max degree. c makes the condition number the polynomial's.
        let top = 2.0 * max_degree.max(1) as f64;
        let deg = degree(n, alpha);
        let c = top / (deg * deg) as f64;
        Laplacian {
            offsets,
            nbrs,
            lo: c,
            hi: top + c,
            degree: deg,
        }
    }

    /// out = (L + cI) z, z per coordinate (flat, 3N): what `solve` inverts (tests).
    #[cfg(test)]
    fn apply(&self, z: &[f64], out: &mut [f64]) {
        let c = self.lo;
        out.par_chunks_exact_mut(3).enumerate().for_each(|(i, o)| {
            let js = &self.nbrs[self.offsets[i]..self.offsets[i + 1]];
            for k in 0..3 {
                let zi = z[3 * i + k];
                let mut s = c * zi;
                for &j in js {
                    s += zi - z[3 * j as usize + k];
                }
                o[k] = s;
            }
        });
    }

    /// z = p(L + cI)·g: `degree` steps of the Chebyshev iteration for (L + cI) z = g from 0
    /// (Saad, Iterative Methods, Alg. 12.1), a fixed polynomial in L + cI. Each step is one
    /// pass over the points (the product and the three updates fused: the pass is memory
    /// bound).
    pub fn solve(&self, g: &[f64], z: &mut [f64]) {
        let (theta, delta) = (0.5 * (self.hi + self.lo), 0.5 * (self.hi - self.lo));
        let sigma = theta / delta;
        let mut rho = 1.0 / sigma;
        let mut r = g.to_vec();
        let mut d: Vec<f64> = r.iter().map(|v| v / theta).collect();
        let mut next = vec![0.0; g.len()];
        let c = self.lo;
        z.fill(0.0);
        for _ in 0..self.degree {
            let rho_new = 1.0 / (2.0 * sigma - rho);
            let (a, b) = (rho_new * rho, 2.0 * rho_new / delta);
            let d_ref = &d;
            r.par_chunks_mut(3 * CHUNK)
                .zip(z.par_chunks_mut(3 * CHUNK))
                .zip(next.par_chunks_mut(3 * CHUNK))
                .enumerate()
                .for_each(|(t, ((r, z), next))| {
                    for (k, ((r, z), next)) in r
                        .chunks_exact_mut(3)
                        .zip(z.chunks_exact_mut(3))
                        .zip(next.chunks_exact_mut(3))
                        .enumerate()
                    {
                        let i = t * CHUNK + k;
                        let js = &self.nbrs[self.offsets[i]..self.offsets[i + 1]];
                        let di: [f64; 3] = d_ref[3 * i..3 * i + 3].try_into().unwrap();
                        let mut pd = di.map(|v| c * v);
                        // Each neighbour's three coordinates in one load (per coordinate
                        // the same sum, in the same order, as one coordinate at a time).
                        for &j in js {
                            let dj = &d_ref[3 * j as usize..3 * j as usize + 3];
                            for c3 in 0..3 {
                                pd[c3] += di[c3] - dj[c3];
                            }
                        }
                        for c3 in 0..3 {
                            z[c3] += di[c3];
                            r[c3] -= pd[c3];
                            next[c3] = a * di[c3] + b * r[c3];
                        }
                    }
                });
            std::mem::swap(&mut d, &mut next);
            rho = rho_new;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On an LP set p(L + cI) is symmetric and positive, and inverts L + cI to ~30 % on
    /// long waves (a smooth field) and on short ones (noise).
    #[test]
    fn chebyshev_inverts_the_laplacian_and_is_symmetric_positive() {
        let set = crate::generate::lp(12, 12).unwrap();
        let x = set.to_flat();
        let n = set.len();
        let l = Laplacian::new(&x, crate::potential::default_r0(n), 7.0);
        let mut s = 7u64;
        let mut noise = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let a: Vec<f64> = (0..3 * n).map(|_| noise()).collect();
        let b: Vec<f64> = (0..3 * n).map(|_| noise()).collect();
        let smooth: Vec<f64> = x.iter().map(|v| (3.0 * v).sin()).collect();
        let (mut pa, mut pb) = (vec![0.0; 3 * n], vec![0.0; 3 * n]);
        l.solve(&a, &mut pa);
        l.solve(&b, &mut pb);
        let dot = |u: &[f64], v: &[f64]| u.iter().zip(v).map(|(p, q)| p * q).sum::<f64>();
        let (ab, ba) = (dot(&a, &pb), dot(&b, &pa));
        assert!((ab - ba).abs() <= 1e-10 * ab.abs().max(1.0), "{ab} vs {ba}");
        assert!(dot(&a, &pa) > 0.0);
        for f in [&a, &smooth] {
            let mut z = vec![0.0; 3 * n];
            l.solve(f, &mut z);
            let mut back = vec![0.0; 3 * n];
            l.apply(&z, &mut back);
            let err = dot(
                &back
                    .iter()
                    .zip(f.iter())
                    .map(|(p, q)| p - q)
                    .collect::<Vec<_>>(),
                &back
                    .iter()
                    .zip(f.iter())
                    .map(|(p, q)| p - q)
                    .collect::<Vec<_>>(),
            )
            .sqrt()
                / dot(f, f).sqrt();
            assert!(err < 0.3, "residual {err}");
        }
    }
}
