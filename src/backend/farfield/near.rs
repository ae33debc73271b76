//! The near field: one-sided pair sums of target points against source ranges, on the f64
//! SIMD pair terms of [`allpairs_f64`] (the same 1/r, powers and exp2/log2 as `cpu-f64-simd`).

#![allow(clippy::missing_safety_doc)]

use crate::backend::kernel::allpairs_f64::{self, diff, splat3, Consts, IOTA};
use crate::backend::kernel::lanes64::{self, F64Lanes};
use crate::backend::kernel::{multiversion, Isa};
use crate::potential::Potential;

/// Lanes past the last point: vector loads near the end read these (masked off).
const TAIL: usize = 8;

/// Coordinates in tree order, structure of arrays, with `TAIL` far points after the last.
pub struct Coords {
    pub n: usize,
    pub c: [Vec<f64>; 3],
}

impl Coords {
    /// Point `order[p]` of `x` (flat 3N) at position p.
    pub fn gather(x: &[f64], order: &[u32]) -> Coords {
        let n = order.len();
        Coords {
            n,
            c: std::array::from_fn(|c| {
                let mut v: Vec<f64> = order.iter().map(|&i| x[3 * i as usize + c]).collect();
                v.extend((0..TAIL).map(|k| 1e3 * (2.0 + k as f64)));
                v
            }),
        }
    }
}

/// The kernel constants for a β = 0 potential: (constants, integer α with its own kernel or
/// 0, the factor that turns the kernel's w into V).
#[derive(Clone, Copy)]
pub struct NearConsts {
    k: Consts,
    /// α's own kernel: α itself for α = 1, 2, 3; with `half`, α = int_alpha + ½; else 0 (the
    /// general path).
    int_alpha: u32,
    half: bool,
    /// V = scale·w
    pub scale: f64,
    /// ∇_i V = grad_scale · s · (x_i − x_j)
    pub grad_scale: f64,
}

impl NearConsts {
    pub fn new(pot: &Potential) -> NearConsts {
        let kern = allpairs_f64::kernel(pot);
        let k = kern.k;
        // Own kernels for α = 1, 2, 3 (the long-range integers) and α = ½, 1½, 2½ (Riesz
        // s = 0.5 and 1.5 among them); any other α through the general path, whose w is
        // (unit/r)^α and carries the kernel constants' shift (0 but at very large α).
        let sc = pot.scaled_with(k.shift);
        let (int_alpha, scale) = if kern.half || (1..=3).contains(&kern.a) {
            (kern.a, kern.scale)
        } else {
            (0, sc.scale)
        };
        NearConsts {
            k,
            int_alpha,
            half: kern.half,
            scale,
            grad_scale: -scale * sc.alpha,
        }
    }
}

/// Targets `t0..t1` (positions) against the source ranges `src` (positions, half-open,
/// ascending), every pair with j ≠ i: adds Σ w to `phi[i − t0]` and Σ s·(x_i − x_j) to
/// `g[i − t0]` (unscaled: see [`NearConsts`]).
#[inline(always)]
unsafe fn rows<L: F64Lanes, const A: u32, const HALF: bool>(
    xs: &Coords,
    k: Consts,
    (t0, t1): (usize, usize),
    src: &[(u32, u32)],
    phi: &mut [f64],
    g: &mut [[f64; 3]],
) {
    let ptr = [0, 1, 2].map(|c| xs.c[c].as_ptr());
    for i in t0..t1 {
        let xi = splat3::<L>(&ptr, i);
        let fi = i as f64;
        let (mut acc_e, mut acc_g) = (L::splat(0.0), [L::splat(0.0); 3]);
        for &(s0, s1) in src {
            let (s0, s1) = (s0 as usize, s1 as usize);
            let mut j = s0;
            while j < s1 {
                let d = diff(&ptr, &xi, j);
                let r2 = L::fma(d[0], d[0], L::fma(d[1], d[1], L::mul(d[2], d[2])));
                let (_, mut w, mut s) = allpairs_f64::terms::<L, false, A, HALF>(k, r2);
                // i inside this vector and this range (else the range's end masks).
                let has_i = j <= i && i < (j + L::N).min(s1);
                if has_i || j + L::N > s1 {
                    let idx = L::add(L::splat(j as f64), L::load(IOTA.as_ptr()));
                    let (lo, hi) = (L::splat(j as f64 - 0.5), L::splat(s1 as f64 - 0.5));
                    if has_i {
                        let mid = L::splat(fi);
                        w = L::add(
                            L::keep_between(idx, lo, mid, w),
                            L::keep_between(idx, mid, hi, w),
                        );
                        s = L::add(
                            L::keep_between(idx, lo, mid, s),
                            L::keep_between(idx, mid, hi, s),
                        );
                    } else {
                        w = L::keep_between(idx, lo, hi, w);
                        s = L::keep_between(idx, lo, hi, s);
                    }
                }
                acc_e = L::add(acc_e, w);
                for c in 0..3 {
                    acc_g[c] = L::fma(s, d[c], acc_g[c]);
                }
                j += L::N;
            }
        }
        phi[i - t0] += L::sum(acc_e);
        for c in 0..3 {
            g[i - t0][c] += L::sum(acc_g[c]);
        }
    }
}

/// w, s and x_i − x_j of one target against the sources j..j + N, lanes past s1 masked
/// (in the vector `last`, the one holding s1 − 1).
#[inline(always)]
unsafe fn pair<L: F64Lanes, const A: u32, const HALF: bool>(
    ptr: [*const f64; 3],
    k: Consts,
    xi: &[L; 3],
    j: usize,
    (last, s1): (usize, usize),
) -> (L, L, [L; 3]) {
    let d = diff(&ptr, xi, j);
    let r2 = L::fma(d[0], d[0], L::fma(d[1], d[1], L::mul(d[2], d[2])));
    let (_, mut w, mut s) = allpairs_f64::terms::<L, false, A, HALF>(k, r2);
    if j == last {
        let idx = L::add(L::splat(j as f64), L::load(IOTA.as_ptr()));
        let (lo, hi) = (L::splat(j as f64 - 0.5), L::splat(s1 as f64 - 0.5));
        w = L::keep_between(idx, lo, hi, w);
        s = L::keep_between(idx, lo, hi, s);
    }
    (w, s, d)
}

/// Targets `t0..t1` against the sources `s0..s1` (positions, disjoint from the targets),
/// each pair once: the targets' Σ w and Σ s·(x_i − x_j) are added to `phi`, `g` (one entry
/// per target), the sources' Σ w and Σ s·(x_j − x_i) to `bs` (structure of arrays: w at
/// `[0..m]`, then x, y, z at `[m..2m]`, …; m ≥ s1 − s0 rounded up to 8), unscaled.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
unsafe fn block<L: F64Lanes, const A: u32, const HALF: bool>(
    xs: &Coords,
    k: Consts,
    (t0, t1): (usize, usize),
    (s0, s1): (usize, usize),
    phi: &mut [f64],
    g: &mut [[f64; 3]],
    bs: &mut [f64],
    m: usize,
) {
    let ptr = [0, 1, 2].map(|c| xs.c[c].as_ptr());
    let bp = bs.as_mut_ptr();
    // The vector holding s1 − 1: its lanes past s1 are masked.
    let last = s0 + (s1 - s0 - 1) / L::N * L::N;
    // One target at a time, two source vectors a step: two independent chains of pair
    // terms in flight (two targets sharing the sources' loads kept 14 accumulators and
    // coordinates live, more than the 16 registers, and spilled: 8 % slower).
    for i in t0..t1 {
        let xi = splat3::<L>(&ptr, i);
        let (mut acc_e, mut acc_g) = (L::splat(0.0), [L::splat(0.0); 3]);
        let mut j = s0;
        while j + L::N <= last {
            let (wa, sa, da) = pair::<L, A, HALF>(ptr, k, &xi, j, (last, s1));
            let (wb, sb, db) = pair::<L, A, HALF>(ptr, k, &xi, j + L::N, (last, s1));
            acc_e = L::add(acc_e, L::add(wa, wb));
            let o = j - s0;
            let (q0, q1) = (bp.add(o), bp.add(o + L::N));
            L::add(L::load(q0), wa).store(q0);
            L::add(L::load(q1), wb).store(q1);
            for c in 0..3 {
                acc_g[c] = L::fma(sb, db[c], L::fma(sa, da[c], acc_g[c]));
                let (q0, q1) = (bp.add((c + 1) * m + o), bp.add((c + 1) * m + o + L::N));
                L::fnma(sa, da[c], L::load(q0)).store(q0);
                L::fnma(sb, db[c], L::load(q1)).store(q1);
            }
            j += 2 * L::N;
        }
        while j < s1 {
            let (w, s, d) = pair::<L, A, HALF>(ptr, k, &xi, j, (last, s1));
            acc_e = L::add(acc_e, w);
            let o = j - s0;
            let q = bp.add(o);
            L::add(L::load(q), w).store(q);
            for c in 0..3 {
                acc_g[c] = L::fma(s, d[c], acc_g[c]);
                let q = bp.add((c + 1) * m + o);
                L::fnma(s, d[c], L::load(q)).store(q);
            }
            j += L::N;
        }
        phi[i - t0] += L::sum(acc_e);
        for c in 0..3 {
            g[i - t0][c] += L::sum(acc_g[c]);
        }
    }
}

/// `$f::<L, A, HALF>(args)` for the kernel of the [`NearConsts`] `$nc`, inside a
/// `multiversion!` body (where `L` is the ISA's lanes).
macro_rules! by_kernel {
    ($nc:expr, $f:ident($($arg:expr),*)) => {
        match ($nc.int_alpha, $nc.half) {
            (0, true) => $f::<L, 0, true>($($arg),*),
            (1, true) => $f::<L, 1, true>($($arg),*),
            (2, true) => $f::<L, 2, true>($($arg),*),
            (1, _) => $f::<L, 1, false>($($arg),*),
            (2, _) => $f::<L, 2, false>($($arg),*),
            (3, _) => $f::<L, 3, false>($($arg),*),
            _ => $f::<L, 0, false>($($arg),*),
        }
    };
}

multiversion! {
    /// [`block`] on `isa`'s lanes, by the kernel for the exponent.
    #[allow(clippy::too_many_arguments)]
    fn block_on(
        xs: &Coords,
        nc: &NearConsts,
        t: (usize, usize),
        s: (usize, usize),
        phi: &mut [f64],
        g: &mut [[f64; 3]],
        bs: &mut [f64],
        m: usize,
    ), lanes L in lanes64 {
        by_kernel!(nc, block(xs, nc.k, t, s, phi, g, bs, m))
    }
}

/// The padded length of a source range's buffer for [`near_block`].
pub fn block_len(s: (usize, usize)) -> usize {
    (s.1 - s.0).div_ceil(8) * 8
}

/// Targets `t` against the sources `s` (positions, half-open, disjoint, both inside 0..N),
/// each pair once: adds the targets' unscaled Σ w and Σ s·(x_i − x_j) to `phi` and `g`,
/// and the sources' (Σ w, Σ s·(x_j − x_i)) to `bs` (4·[`block_len`] f64s, see [`block`]).
#[allow(clippy::too_many_arguments)]
pub fn near_block(
    isa: Isa,
    xs: &Coords,
    nc: &NearConsts,
    t: (usize, usize),
    s: (usize, usize),
    phi: &mut [f64],
    g: &mut [[f64; 3]],
    bs: &mut [f64],
) {
    assert!(isa.available(), "{} is not available", isa.name());
    assert!(t.1 <= xs.n && phi.len() >= t.1 - t.0 && g.len() >= t.1 - t.0);
    assert!(s.0 < s.1 && s.1 <= xs.n && (s.0 >= t.1 || s.1 <= t.0));
    let m = block_len(s);
    assert!(bs.len() >= 4 * m);
    // Loads stay within the points and their TAIL, stores within the buffer (asserted).
    block_on(isa, xs, nc, t, s, phi, g, bs, m)
}

multiversion! {
    /// [`rows`] on `isa`'s lanes, by the kernel for the exponent.
    fn rows_on(
        xs: &Coords,
        nc: &NearConsts,
        t: (usize, usize),
        src: &[(u32, u32)],
        phi: &mut [f64],
        g: &mut [[f64; 3]],
    ), lanes L in lanes64 {
        by_kernel!(nc, rows(xs, nc.k, t, src, phi, g))
    }
}

/// Targets `t` (positions, half-open) against the source ranges `src` (ascending, inside
/// 0..N), pairs j ≠ i: adds the unscaled Σ w and Σ s·(x_i − x_j) to `phi` and `g` (one entry
/// per target). `isa` must be available.
pub fn near(
    isa: Isa,
    xs: &Coords,
    nc: &NearConsts,
    t: (usize, usize),
    src: &[(u32, u32)],
    phi: &mut [f64],
    g: &mut [[f64; 3]],
) {
    assert!(isa.available(), "{} is not available", isa.name());
    assert!(t.1 <= xs.n && phi.len() >= t.1 - t.0 && g.len() >= t.1 - t.0);
    assert!(src.iter().all(|&(a, b)| a <= b && b as usize <= xs.n));
    // Loads stay within the points and their TAIL (asserted above).
    rows_on(isa, xs, nc, t, src, phi, g)
}
