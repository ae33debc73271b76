//! A full-f64 all-pairs energy + gradient kernel: the structure of the f32 `cpu` kernel
//! (tiles of `BLOCK` × `BLOCK` points, each unordered pair once, rayon over tiles,
//! per-thread gradients) with every pair term in f64 to about an ulp, so that it matches the
//! f64 reference to ~1e-15 rather than ~1e-7.
//!
//! Lanes: AVX-512 (8 × f64), AVX2+FMA (4 × f64) or portable ([f64; 4]), chosen by the
//! caller ([`Isa::detect`] at run time, never the build machine's flags).
//!
//! * 1/r: `rsqrt14` (AVX-512) or the f32 `rsqrt` (AVX2) and one high-order correction to
//!   full f64 accuracy (see `refine_rsqrt`). Measured against `sqrt` + `div` (V3 α = 7,
//!   N = 16384, 2 Sapphire-Rapids-class cores): AVX-512 2.1e9 vs 1.2e9 pairs/s; AVX2 1.32e9
//!   vs 1.26e9, a tie here, kept because it needs no divider throughput.
//! * Integer α ≤ 12: r^−α by unrolled square-and-multiply of 1/r, V = c·r^−α (in f64 the
//!   range is no issue for r ≥ 1e-10 and α ≤ 30, and skipping the `unit` saves a multiply),
//!   times e^(−βr) = 2^(−βr·log2 e) by exp2 for V2/V4.
//! * Other α: (unit/r)^α·e^(−βr) = 2^(α·log2 q − βr·log2 e) with q = unit/r, one exp2 and one
//!   log2 of f64 accuracy. The exp2 argument's rounding error is ≈ |argument|·ulp, so the
//!   scaled form of [`Scaled`](crate::potential::Scaled) (q ≈ 1 for the near neighbours, whose terms dominate) keeps
//!   it smallest where the weight is.

#![allow(clippy::missing_safety_doc, clippy::needless_range_loop)]

use super::lanes64::{self, F64Lanes};
use super::{by_int_alpha, multiversion, pow_int, Isa, MAX_INT_ALPHA};
use crate::potential::Potential;
use crate::sum::NeumaierSum;

/// Points per tile side: a tile's columns and their gradients (3 × 256 f64 each, 12 KiB)
/// stay in L1. 256 beats 512 by ~30 % at N = 2562–16384 on 2 cores (more tiles balance the
/// threads; `unisphere bench`), 128 is slower.
const BLOCK: usize = 256;
/// A row of the tile's column-gradient buffer: a cache line more than `BLOCK`, so that the
/// three rows do not lie 4 KiB apart (a store to one would stall the loads of the next).
const ROW: usize = BLOCK + 8;
/// Padding point p sits at PAD·(1 + p) on every axis: ≥ 10³ from every point and ≥ √3·10³
/// from every other padding point, beyond any cutoff a backend accepts
/// ([`MAX_RC`](crate::backend::cutoff::MAX_RC)), so the switch gives them exactly 0.
const PAD: f64 = 1e3;

/// A cache line of f64: the point arrays are 64-byte aligned so that AVX-512 loads never
/// split a line.
#[derive(Clone, Copy)]
#[repr(C, align(64))]
pub(super) struct Line([f64; 8]);

/// Structure-of-arrays copy of the points, padded to whole blocks with a far point.
pub(super) struct Soa {
    n: usize,
    x: [Vec<Line>; 3],
}

impl Soa {
    fn new(x: &[f64]) -> Soa {
        let n = x.len() / 3;
        Soa::gather(x, n.div_ceil(BLOCK) * BLOCK, |p| p)
    }

    /// Position p holds point `index(p)`, or padding where that is ≥ N (`padded` positions,
    /// a multiple of 8).
    pub(super) fn gather(x: &[f64], padded: usize, index: impl Fn(usize) -> usize + Sync) -> Soa {
        let n = x.len() / 3;
        // Padding points far away and apart (a cluster kernel pairs padding with padding).
        let coord = |c: usize, p: usize| match index(p) {
            i if i < n => x[3 * i + c],
            _ => PAD * (1.0 + p as f64),
        };
        Soa {
            n,
            x: std::array::from_fn(|c| {
                (0..padded / 8)
                    .map(|l| Line(std::array::from_fn(|k| coord(c, 8 * l + k))))
                    .collect()
            }),
        }
    }

    /// Positions, padding included.
    pub(super) fn padded(&self) -> usize {
        8 * self.x[0].len()
    }

    #[inline(always)]
    pub(super) fn ptr(&self, c: usize) -> *const f64 {
        self.x[c].as_ptr() as *const f64
    }

    /// The three coordinate arrays' starts.
    #[inline(always)]
    fn ptrs(&self) -> [*const f64; 3] {
        [self.ptr(0), self.ptr(1), self.ptr(2)]
    }
}

/// Kernel constants. The kernel sums w = (unit/r)^α·e^(−βr) (or r^−α·e^(−βr) for an integer
/// α) and s = w·(α/r² + β/r) (w/r² without β); `scale` and the sign are applied afterwards.
#[derive(Clone, Copy)]
pub(crate) struct Consts {
    unit: f64,
    pub(super) alpha: f64,
    pub(super) beta: f64,
    /// −β·log2(e), for e^(−βr) = 2^(r·this)
    beta_log2e: f64,
    /// The general path's w carries 2^(−shift) ([`Potential::f64_shift`]; 0 on the integer
    /// kernels).
    pub(crate) shift: f64,
}

/// The kernel constants of `pot`: (constants, the integer α with its own kernel or 0, the
/// factor that turns the kernel's w into V).
pub(crate) fn consts(pot: &Potential) -> (Consts, u32, f64) {
    let int_alpha = pot
        .scaled()
        .int_alpha
        .filter(|&a| a <= MAX_INT_ALPHA)
        .unwrap_or(0);
    let sc = if int_alpha > 0 {
        pot.scaled()
    } else {
        pot.scaled_with(pot.f64_shift())
    };
    // The integer kernels leave out `unit`: their factor is scale·unit^α = c, exactly (unit
    // is a power of two).
    let scale = if int_alpha > 0 {
        sc.scale * sc.unit.powi(int_alpha as i32)
    } else {
        sc.scale
    };
    let k = Consts {
        unit: sc.unit,
        alpha: sc.alpha,
        beta: sc.beta,
        beta_log2e: -sc.beta * std::f64::consts::LOG2_E,
        shift: sc.shift,
    };
    (k, int_alpha, scale)
}

/// The pair kernel for `pot` ([`consts`], plus the half-integer kernels).
#[derive(Clone, Copy)]
pub(crate) struct Kernel {
    pub k: Consts,
    /// The exponent A of [`terms`]: the integer α with its own kernel, ⌊α⌋ with `half`, or
    /// 0 (the general path).
    pub a: u32,
    /// α = A + ½ without an exponential (Riesz s = 0.5 and 1.5, V1 α = 2.5), which the
    /// general path would take: r^−α = y^A·rsqrt(r), with no log2 or exp2.
    pub half: bool,
    /// The factor that turns the kernel's w into V.
    pub scale: f64,
}

pub(crate) fn kernel(pot: &Potential) -> Kernel {
    let (k, a, scale) = consts(pot);
    let sc = pot.scaled_with(k.shift);
    if a == 0 && k.shift == 0.0 && sc.beta == 0.0 && [0.5, 1.5, 2.5].contains(&sc.alpha) {
        Kernel {
            k,
            a: sc.alpha.floor() as u32,
            half: true,
            scale: sc.scale * sc.unit.powf(sc.alpha),
        }
    } else {
        Kernel {
            k,
            a,
            half: false,
            scale,
        }
    }
}

/// Lane indices 0, 1, 2, … (for masks by index).
pub(crate) static IOTA: [f64; 8] = [0., 1., 2., 3., 4., 5., 6., 7.];

/// The pair terms at r² on lanes: (y = 1/r, w, s) with w = (unit/r)^α·e^(−βr) (r^−α·e^(−βr)
/// for an integer α; with HALF, r^−α for α = A + ½ and no exponential, see [`Kernel`])
/// and s = w·(α/r² + β/r) (w/r² without β: α is applied afterwards).
#[inline(always)]
pub(crate) unsafe fn terms<L: F64Lanes, const EXP: bool, const A: u32, const HALF: bool>(
    k: Consts,
    r2: L,
) -> (L, L, L) {
    let y = L::rsqrt(r2);
    let y2 = L::mul(y, y);
    let w = if HALF {
        // r^−(A+½) = y^A·rsqrt(r), r = r²·y.
        let h = L::rsqrt(L::mul(r2, y));
        if A == 0 {
            h
        } else {
            L::mul(pow_int::<L, A>(y, y2), h)
        }
    } else if A > 0 {
        let p = pow_int::<L, A>(y, y2);
        if EXP {
            let r = L::mul(r2, y);
            L::mul(p, L::exp2(L::mul(r, L::splat(k.beta_log2e))))
        } else {
            p
        }
    } else {
        // (unit/r)^α·e^(−βr) = 2^(α·log2 q − βr·log2 e): one exp2 for both factors.
        let q = L::mul(L::splat(k.unit), y);
        // α·log2 q − shift, rounded once (the shift is 0 but at very large α).
        let mut x = L::fma(L::splat(k.alpha), L::log2(q), L::splat(-k.shift));
        if EXP {
            x = L::fma(L::mul(r2, y), L::splat(k.beta_log2e), x);
        }
        L::exp2(x)
    };
    let s = if EXP {
        // w·(α/r² + β/r) = w·y·(α·y + β)
        L::mul(w, L::mul(y, L::fma(L::splat(k.alpha), y, L::splat(k.beta))))
    } else {
        L::mul(w, y2)
    };
    (y, w, s)
}

/// x_i − x_j for the j's of one vector, coordinates at `ptr` (structure of arrays). No
/// closures: the hot loops (here and the far field's near field) must inline whole, and
/// `[_; 3].map` closures were left out of line once the kernels multiplied.
#[inline(always)]
pub(crate) unsafe fn diff<L: F64Lanes>(ptr: &[*const f64; 3], xi: &[L; 3], j: usize) -> [L; 3] {
    [
        L::sub(xi[0], L::load(ptr[0].add(j))),
        L::sub(xi[1], L::load(ptr[1].add(j))),
        L::sub(xi[2], L::load(ptr[2].add(j))),
    ]
}

/// Point i's coordinates (at `ptr`) on every lane.
#[inline(always)]
pub(crate) unsafe fn splat3<L: F64Lanes>(ptr: &[*const f64; 3], i: usize) -> [L; 3] {
    [
        L::splat(*ptr[0].add(i)),
        L::splat(*ptr[1].add(i)),
        L::splat(*ptr[2].add(i)),
    ]
}

/// w, s and x_i − x_j of point i against one vector of j's; `MASKED` keeps only lanes with
/// i < j < n (the diagonal tile's vector that holds i, and the one holding the last point,
/// padding after it).
#[inline(always)]
unsafe fn pair<L: F64Lanes, const EXP: bool, const A: u32, const HALF: bool, const MASKED: bool>(
    soa: &Soa,
    k: Consts,
    xi: &[L; 3],
    (i, j): (usize, usize),
) -> (L, L, [L; 3]) {
    let d = diff(&soa.ptrs(), xi, j);
    let r2 = L::fma(d[0], d[0], L::fma(d[1], d[1], L::mul(d[2], d[2])));
    let (_, mut w, mut s) = terms::<L, EXP, A, HALF>(k, r2);
    if MASKED {
        let idx = L::add(L::splat(j as f64), L::load(IOTA.as_ptr()));
        let (lo, hi) = (L::splat(i as f64), L::splat(soa.n as f64 - 0.5));
        w = L::keep_between(idx, lo, hi, w);
        s = L::keep_between(idx, lo, hi, s);
    }
    (w, s, d)
}

/// Adds one vector's pair terms: s·(x_i − x_j) to i's gradient (in registers), minus it to
/// the j's (in the tile buffer at `gj`, rows of `ROW`).
#[inline(always)]
unsafe fn scatter<L: F64Lanes>(s: L, d: &[L; 3], gj: *mut f64, acc_g: &mut [L; 3]) {
    for c in 0..3 {
        acc_g[c] = L::fma(s, d[c], acc_g[c]);
        let p = gj.add(c * ROW);
        L::fnma(s, d[c], L::load(p)).store(p);
    }
}

/// Tile (block bi of rows) × (block bj ≥ bi of columns), pairs i < j only. Adds to the
/// thread's gradient `g` (unscaled) and its energy sum `e` (one compensated add per row).
/// The unmasked vectors go two a step: two independent chains of pair terms in flight.
#[inline(always)]
unsafe fn tile<L: F64Lanes, const EXP: bool, const A: u32, const HALF: bool>(
    soa: &Soa,
    k: Consts,
    (bi, bj): (usize, usize),
    g: &mut [f64],
    e: &mut NeumaierSum,
) {
    let n = soa.n;
    let (j0, j1) = (bj * BLOCK, (bj + 1) * BLOCK);
    let last = (n - 1) / L::N * L::N; // the vector holding the last real point
    let end = j1.min(last + L::N);
    let mut gbuf = [Line([0.0; 8]); 3 * ROW / 8];
    let gj = gbuf.as_mut_ptr() as *mut f64;
    for i in bi * BLOCK..((bi + 1) * BLOCK).min(n) {
        let xi = splat3::<L>(&soa.ptrs(), i);
        let (mut acc_e, mut acc_g) = (L::splat(0.0), [L::splat(0.0); 3]);
        // On the diagonal tile start at the vector holding i (j > i), masked; elsewhere at j0.
        let mut j = j0;
        if bi == bj {
            j = i / L::N * L::N;
            let (w, s, d) = pair::<L, EXP, A, HALF, true>(soa, k, &xi, (i, j));
            acc_e = L::add(acc_e, w);
            scatter(s, &d, gj.add(j - j0), &mut acc_g);
            j += L::N;
        }
        while j + L::N < end && j + L::N < last {
            let (wa, sa, da) = pair::<L, EXP, A, HALF, false>(soa, k, &xi, (i, j));
            let (wb, sb, db) = pair::<L, EXP, A, HALF, false>(soa, k, &xi, (i, j + L::N));
            acc_e = L::add(acc_e, L::add(wa, wb));
            scatter(sa, &da, gj.add(j - j0), &mut acc_g);
            scatter(sb, &db, gj.add(j + L::N - j0), &mut acc_g);
            j += 2 * L::N;
        }
        while j < end {
            let (w, s, d) = if j == last {
                pair::<L, EXP, A, HALF, true>(soa, k, &xi, (i, j))
            } else {
                pair::<L, EXP, A, HALF, false>(soa, k, &xi, (i, j))
            };
            acc_e = L::add(acc_e, w);
            scatter(s, &d, gj.add(j - j0), &mut acc_g);
            j += L::N;
        }
        e.add(L::sum(acc_e));
        for c in 0..3 {
            g[3 * i + c] += L::sum(acc_g[c]);
        }
    }
    for jl in 0..BLOCK.min(n - j0) {
        for c in 0..3 {
            g[3 * (j0 + jl) + c] += *gj.add(c * ROW + jl);
        }
    }
}

multiversion! {
    /// One tile's pairs on `isa`'s lanes, by the kernel for `pot`'s exponent.
    fn tile_on(
        soa: &Soa,
        k: Consts,
        exp: bool,
        int_alpha: u32,
        half: bool,
        t: (usize, usize),
        g: &mut [f64],
        e: &mut NeumaierSum,
    ), lanes L in lanes64 {
        macro_rules! go {
            ($a:literal) => {
                if exp {
                    tile::<L, true, $a, false>(soa, k, t, g, e)
                } else {
                    tile::<L, false, $a, false>(soa, k, t, g, e)
                }
            };
        }
        match (half, int_alpha) {
            (true, 0) => tile::<L, false, 0, true>(soa, k, t, g, e),
            (true, 1) => tile::<L, false, 1, true>(soa, k, t, g, e),
            (true, _) => tile::<L, false, 2, true>(soa, k, t, g, e),
            _ => by_int_alpha!(int_alpha, go),
        }
    }
}

/// E = Σ_{i<j} V(r_ij) and its Euclidean gradient (3N, written to `grad`) at unit vectors `x`
/// (flat 3N), all in f64.
/// Panics (or debug_asserts) only on programmer error; `isa` must be available.
pub fn energy_grad(pot: &Potential, isa: Isa, x: &[f64], grad: &mut [f64]) -> f64 {
    energy_grad_stoppable(pot, isa, x, grad, &crate::stop::StopFlag::never())
        .expect("never stopped")
}

/// As [`energy_grad`], polling `stop` between tiles: None (and `grad` incomplete) once it
/// is set.
pub fn energy_grad_stoppable(
    pot: &Potential,
    isa: Isa,
    x: &[f64],
    grad: &mut [f64],
    stop: &crate::stop::StopFlag,
) -> Option<f64> {
    assert!(
        isa.available(),
        "{} is not available on this CPU",
        isa.name()
    );
    assert!(
        x.len().is_multiple_of(3) && grad.len() == x.len(),
        "x and grad must be 3N long"
    );
    grad.fill(0.0);
    let n = x.len() / 3;
    if n < 2 {
        return Some(0.0);
    }
    let soa = Soa::new(x);
    let Kernel { k, a, half, scale } = kernel(pot);
    let sc = pot.scaled();
    let exp = sc.beta != 0.0;
    let (g_sum, e_sum) = crate::backend::tiles::sum_tiles_stoppable(
        &crate::backend::tiles::tiles(n, BLOCK),
        3 * n,
        stop,
        |t, g, e| tile_on(isa, &soa, k, exp, a, half, t, g, e),
    )?;
    // dV/dr / r = −scale·s (the non-exponential kernels left out α).
    let gscale = if exp { -scale } else { -scale * sc.alpha };
    for (g, s) in grad.iter_mut().zip(&g_sum) {
        *g = s * gscale;
    }
    Some(scale * e_sum.value())
}
