//! The `cpu` kernel: all pairs, each unordered pair once (Newton's third law), in tiles of
//! 512 × 512 points spread over all cores with rayon. Pair terms are f32 SIMD lanes,
//! coordinates double-f32 (hi + lo) so that differences of nearby points keep f64-like
//! accuracy, partial sums flushed to f64 every few dozen rows.

#![allow(clippy::missing_safety_doc)]

use super::lanes32::{self, F32Lanes};
use super::{by_int_alpha, multiversion, pow_int, Isa};
use crate::potential::F32Params;
use crate::sphere::split_f32;
use crate::stop::StopFlag;

/// Points per tile side: a tile's columns (6 × 512 f32) and their gradients stay in L1.
const BLOCK: usize = 512;
/// A row of the tile's column-gradient buffer: a cache line more than `BLOCK`, so that the
/// three rows do not lie 4 KiB apart (a store to one would stall the loads of the next).
const ROW: usize = BLOCK + 16;
/// Coordinate of the padding points.
const PAD: f32 = 1e3;

/// Structure-of-arrays copy of the points, padded to a whole number of blocks with a far
/// point (r² ≫ 4, masked out like the self pair r² = 0).
struct Soa {
    n: usize,
    hi: [Vec<f32>; 3],
    lo: [Vec<f32>; 3],
}

impl Soa {
    fn new(x: &[f64]) -> Soa {
        let n = x.len() / 3;
        let padded = n.div_ceil(BLOCK) * BLOCK;
        let mut hi: [Vec<f32>; 3] = std::array::from_fn(|_| vec![PAD; padded]);
        let mut lo: [Vec<f32>; 3] = std::array::from_fn(|_| vec![0.0; padded]);
        for i in 0..n {
            for k in 0..3 {
                (hi[k][i], lo[k][i]) = split_f32(x[3 * i + k]);
            }
        }
        Soa { n, hi, lo }
    }
}

/// Lane indices 0, 1, 2, … (for masks by index).
static IOTA: [f32; 16] = [
    0., 1., 2., 3., 4., 5., 6., 7., 8., 9., 10., 11., 12., 13., 14., 15.,
];

/// One vector of j's against point i, each unordered pair once: the pair's w is added to
/// the energy, s·(x_i − x_j) to i's gradient (in registers) and subtracted from j's (in the
/// tile buffer `gj`). `MASKED` keeps only lanes with i < j < n: the diagonal tile's vector
/// that holds i, and the padding at the end.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
unsafe fn pairs<L: F32Lanes, const EXP: bool, const A: u32, const MASKED: bool>(
    soa: &Soa,
    k: F32Params,
    xi: &[(L, L); 3],
    (i, j): (usize, usize),
    gj: *mut f32,
    acc_e: &mut L,
    acc_g: &mut [L; 3],
) {
    let d = |c: usize| {
        let h = L::sub(xi[c].0, L::load(soa.hi[c].as_ptr().add(j)));
        L::add(h, L::sub(xi[c].1, L::load(soa.lo[c].as_ptr().add(j))))
    };
    let (dx, dy, dz) = (d(0), d(1), d(2));
    let r2 = L::fma(dx, dx, L::fma(dy, dy, L::mul(dz, dz)));
    let y = L::rsqrt(r2);
    let y2 = L::mul(y, y);
    let q = L::mul(L::splat(k.unit), y);
    let mut w = if A > 0 {
        pow_int::<L, A>(q, L::mul(q, q))
    } else {
        // (unit/r)^α·2^(−shift) = 2^(α·log2 q − shift), the difference rounded once
        L::exp2(L::fma(L::splat(k.alpha), L::log2(q), L::splat(-k.shift)))
    };
    let mut s = if EXP {
        let r = L::mul(r2, y);
        w = L::mul(w, L::exp2(L::mul(r, L::splat(k.beta_log2e))));
        L::mul(
            w,
            L::fma(L::splat(k.alpha), y2, L::mul(L::splat(k.beta), y)),
        )
    } else {
        L::mul(w, y2)
    };
    if MASKED {
        let idx = L::add(L::splat(j as f32), L::load(IOTA.as_ptr()));
        let (lo, hi) = (L::splat(i as f32), L::splat(soa.n as f32 - 0.5));
        w = L::keep_between(idx, lo, hi, w);
        s = L::keep_between(idx, lo, hi, s);
    }
    *acc_e = L::add(*acc_e, w);
    for (c, dc) in [dx, dy, dz].into_iter().enumerate() {
        acc_g[c] = L::fma(s, dc, acc_g[c]);
        let p = gj.add(c * ROW);
        L::fnma(s, dc, L::load(p)).store(p);
    }
}

/// Rows of j-points' gradients are flushed from f32 to f64 this often (in rows i).
const FLUSH_ROWS: usize = 64;

/// Tile (block bi of rows) × (block bj ≥ bi of columns), pairs i < j only. Adds to the
/// thread's f64 gradient `g` (unscaled) and returns the tile's Σ w.
#[inline(always)]
unsafe fn tile<L: F32Lanes, const EXP: bool, const A: u32>(
    soa: &Soa,
    k: F32Params,
    (bi, bj): (usize, usize),
    g: &mut [f64],
) -> f64 {
    let (j0, j1) = (bj * BLOCK, (bj + 1) * BLOCK);
    let last = (soa.n - 1) / L::N * L::N; // the vector holding the last real point
    let mut gj = [0.0f32; 3 * ROW];
    let mut energy = 0.0f64;
    let rows = bi * BLOCK..((bi + 1) * BLOCK).min(soa.n);
    let flush = |gj: &mut [f32; 3 * ROW], g: &mut [f64]| {
        for jl in 0..BLOCK.min(soa.n.saturating_sub(j0)) {
            for c in 0..3 {
                g[3 * (j0 + jl) + c] += gj[c * ROW + jl] as f64;
            }
        }
        gj.fill(0.0);
    };
    for (count, i) in rows.enumerate() {
        let xi = [0, 1, 2].map(|c| (L::splat(soa.hi[c][i]), L::splat(soa.lo[c][i])));
        let (mut acc_e, mut acc_g) = (L::splat(0.0), [L::splat(0.0); 3]);
        // On the diagonal tile start at the vector holding i (j > i); elsewhere at j0.
        let own = i / L::N * L::N;
        let mut j = if bi == bj { own } else { j0 };
        while j < j1 && j <= last {
            let gp = gj.as_mut_ptr().add(j - j0);
            if j == own || j == last {
                pairs::<L, EXP, A, true>(soa, k, &xi, (i, j), gp, &mut acc_e, &mut acc_g);
            } else {
                pairs::<L, EXP, A, false>(soa, k, &xi, (i, j), gp, &mut acc_e, &mut acc_g);
            }
            j += L::N;
        }
        energy += L::sum(acc_e) as f64;
        for c in 0..3 {
            g[3 * i + c] += L::sum(acc_g[c]) as f64;
        }
        if (count + 1) % FLUSH_ROWS == 0 {
            flush(&mut gj, g);
        }
    }
    flush(&mut gj, g);
    energy
}

multiversion! {
    /// One tile's pairs on `isa`'s lanes, by the kernel for the exponent (`int_alpha`, 0 for
    /// exp2/log2); returns the tile's Σ w.
    fn tile_on(
        soa: &Soa,
        k: F32Params,
        exp: bool,
        int_alpha: u32,
        t: (usize, usize),
        g: &mut [f64],
    ) -> f64, lanes L in lanes32 {
        macro_rules! go {
            ($a:literal) => {
                if exp {
                    tile::<L, true, $a>(soa, k, t, g)
                } else {
                    tile::<L, false, $a>(soa, k, t, g)
                }
            };
        }
        by_int_alpha!(int_alpha, go)
    }
}

/// Σ_{i<j} w_ij and Σ_j s_ij·(x_i − x_j) per coordinate (3N) of the scaled form `k` at unit
/// vectors `x` (flat 3N), polling `stop` between tiles (None once it is set): the caller
/// applies the scale. `isa` must be available.
pub fn sums(isa: Isa, k: F32Params, x: &[f64], stop: &StopFlag) -> Option<(Vec<f64>, f64)> {
    let soa = Soa::new(x);
    let int_alpha = Some(k.int_alpha)
        .filter(|a| (1..=super::MAX_INT_ALPHA).contains(a))
        .unwrap_or(0);
    let exp = k.use_exp == 1;
    let tiles = crate::backend::tiles::tiles(soa.n, BLOCK);
    let (g, e) = crate::backend::tiles::sum_tiles_stoppable(&tiles, 3 * soa.n, stop, |t, g, e| {
        e.add(tile_on(isa, &soa, k, exp, int_alpha, t, g))
    })?;
    Some((g, e.value()))
}
