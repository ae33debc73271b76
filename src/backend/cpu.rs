//! `cpu`: the fast backend. Each unordered pair is evaluated once (Newton's third law), in
//! tiles of 512 × 512 points spread over all cores with rayon. Pair terms are f32 SIMD
//! lanes, coordinates double-f32 (hi + lo) so that differences of nearby points keep
//! f64-like accuracy, partial sums flushed to f64 every few dozen terms. The kernel for
//! AVX-512, AVX2+FMA or portable lanes is picked at run time.

use super::simd::{Lanes, Portable};
use super::{Backend, Precision};
use crate::error::{Error, Result};
use crate::potential::{F32Params, Potential, Scaled};
use crate::sphere::split_f32;

/// Points per tile side: a tile's columns (6 × 512 f32) and their gradients stay in L1.
const BLOCK: usize = 512;
/// Coordinate of the padding points.
const PAD: f32 = 1e3;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isa {
    Avx512,
    Avx2,
    Portable,
}

impl Isa {
    /// The widest kernel this CPU runs.
    pub fn detect() -> Isa {
        [Isa::Avx512, Isa::Avx2]
            .into_iter()
            .find(|i| i.available())
            .unwrap_or(Isa::Portable)
    }

    /// Whether this CPU has the features the kernel needs.
    pub fn available(self) -> bool {
        match self {
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => is_x86_feature_detected!("avx512f"),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma"),
            Isa::Portable => true,
            #[allow(unreachable_patterns)]
            _ => false,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Isa::Avx512 => "avx512",
            Isa::Avx2 => "avx2",
            Isa::Portable => "portable",
        }
    }
}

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

/// Integer exponents with a kernel of their own (the power unrolls to a few multiplies);
/// 0 stands for a general α through exp2/log2.
const INT_ALPHAS: [u32; 12] = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12];

/// q^A from q and q² by square-and-multiply, unrolled at compile time.
#[inline(always)]
unsafe fn pow_int<L: Lanes, const A: u32>(y: L, y2: L) -> L {
    let mut p = if A & 1 == 1 { y } else { L::splat(1.0) };
    let (mut base, mut e) = (y2, A >> 1);
    while e > 0 {
        if e & 1 == 1 {
            p = L::mul(p, base);
        }
        e >>= 1;
        if e > 0 {
            base = L::mul(base, base);
        }
    }
    p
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
unsafe fn pairs<L: Lanes, const EXP: bool, const A: u32, const MASKED: bool>(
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
        let p = gj.add(c * BLOCK);
        L::fnma(s, dc, L::load(p)).store(p);
    }
}

/// Rows of j-points' gradients are flushed from f32 to f64 this often (in rows i).
const FLUSH_ROWS: usize = 64;

/// Tile (block bi of rows) × (block bj ≥ bi of columns), pairs i < j only. Adds to the
/// thread's f64 gradient `g` (unscaled) and returns the tile's Σ w.
#[inline(always)]
unsafe fn tile<L: Lanes, const EXP: bool, const A: u32>(
    soa: &Soa,
    k: F32Params,
    (bi, bj): (usize, usize),
    g: &mut [f64],
) -> f64 {
    let (j0, j1) = (bj * BLOCK, (bj + 1) * BLOCK);
    let last = (soa.n - 1) / L::N * L::N; // the vector holding the last real point
    let mut gj = [0.0f32; 3 * BLOCK];
    let mut energy = 0.0f64;
    let rows = bi * BLOCK..((bi + 1) * BLOCK).min(soa.n);
    let flush = |gj: &mut [f32; 3 * BLOCK], g: &mut [f64]| {
        for jl in 0..BLOCK.min(soa.n.saturating_sub(j0)) {
            for c in 0..3 {
                g[3 * (j0 + jl) + c] += gj[c * BLOCK + jl] as f64;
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

macro_rules! entry {
    ($name:ident, $lanes:ty, $($feature:literal)?) => {
        $(#[target_feature(enable = $feature)])?
        unsafe fn $name(soa: &Soa, k: F32Params, exp: bool, int_alpha: u32, tile_ij: (usize, usize), g: &mut [f64]) -> f64 {
            macro_rules! go {
                ($a:literal) => {
                    if exp {
                        tile::<$lanes, true, $a>(soa, k, tile_ij, g)
                    } else {
                        tile::<$lanes, false, $a>(soa, k, tile_ij, g)
                    }
                };
            }
            match int_alpha {
                1 => go!(1), 2 => go!(2), 3 => go!(3), 4 => go!(4), 5 => go!(5), 6 => go!(6),
                7 => go!(7), 8 => go!(8), 9 => go!(9), 10 => go!(10), 11 => go!(11), 12 => go!(12),
                _ => go!(0),
            }
        }
    };
}

#[cfg(target_arch = "x86_64")]
entry!(tile_avx512, super::simd::Avx512, "avx512f");
#[cfg(target_arch = "x86_64")]
entry!(tile_avx2, super::simd::Avx2, "avx2,fma");
entry!(tile_portable, Portable,);

pub struct Fast {
    pub pot: Potential,
    isa: Isa,
    warned: bool,
    /// Evaluations handed to the f64 reference because f32's range was exceeded.
    fallbacks: usize,
    stop: crate::stop::StopFlag,
}

impl Fast {
    pub fn new(pot: Potential) -> Fast {
        Fast::with_isa(pot, Isa::detect()).expect("the detected kernel is available")
    }

    /// A specific kernel (tests compare them); an error where this CPU cannot run it.
    pub fn with_isa(pot: Potential, isa: Isa) -> Result<Fast> {
        if !isa.available() {
            return Err(Error::IsaUnavailable(isa.name()));
        }
        Ok(Fast {
            pot,
            isa,
            warned: false,
            fallbacks: 0,
            stop: Default::default(),
        })
    }

    pub fn isa(&self) -> Isa {
        self.isa
    }

    /// Evaluations so far that left f32's range and were done by the f64 reference instead
    /// (points closer than about unit/4 on the integer-α kernels; large α is shifted into
    /// range, see [`Scaled::f32_shift`]).
    pub fn f64_fallbacks(&self) -> usize {
        self.fallbacks
    }
}

/// The scaled form for the f32 kernels at `x`: shifted so that the largest term fits f32
/// (α > 12; the closest pair is found on a cell grid, O(N)), unshifted where α's kernels
/// cannot overflow before points nearly coincide (α ≤ 12). A shifted integer α leaves the
/// integer path (its powers would overflow before the shift applies) for exp2/log2.
pub(crate) fn scaled_at(pot: &Potential, x: &[f64]) -> Scaled {
    let sc = pot.scaled();
    if sc.alpha <= 12.0 {
        return sc;
    }
    let shift = sc.f32_shift(super::neighbours::min_distance(x));
    if shift == 0.0 {
        sc
    } else {
        Scaled {
            int_alpha: None,
            ..pot.scaled_with(shift)
        }
    }
}

impl Backend for Fast {
    fn name(&self) -> String {
        format!("cpu ({})", self.isa.name())
    }

    fn energy_grad(&mut self, x: &[f64], grad: &mut [f64]) -> Result<f64> {
        let soa = Soa::new(x);
        let sc = scaled_at(&self.pot, x);
        let k = sc.f32_params();
        let int_alpha = Some(k.int_alpha)
            .filter(|a| INT_ALPHAS.contains(a))
            .unwrap_or(0);
        let exp = k.use_exp == 1;
        let isa = self.isa;
        let tiles = super::tiles::tiles(soa.n, BLOCK);
        let stop = self.stop.clone();
        let (g_sum, e_sum) =
            super::tiles::sum_tiles_stoppable(&tiles, 3 * soa.n, &stop, |t, g, e| {
                // SAFETY: each entry point runs only when `Isa::detect` found its feature.
                let te = unsafe {
                    match isa {
                        #[cfg(target_arch = "x86_64")]
                        Isa::Avx512 => tile_avx512(&soa, k, exp, int_alpha, t, g),
                        #[cfg(target_arch = "x86_64")]
                        Isa::Avx2 => tile_avx2(&soa, k, exp, int_alpha, t, g),
                        _ => tile_portable(&soa, k, exp, int_alpha, t, g),
                    }
                };
                e.add(te);
            })
            .ok_or(crate::error::Error::Interrupted)?;
        let gf = sc.grad_factor();
        for (g, s) in grad.iter_mut().zip(&g_sum) {
            *g = gf * s;
        }
        let e = sc.scale * e_sum.value();
        if e.is_finite() && grad.iter().all(|g| g.is_finite()) {
            return Ok(e);
        }
        // Pairs so close that (r0/r)^α leaves f32's range: this evaluation needs f64.
        if !self.warned {
            log::warn!(
                "f32 range exceeded (points very close for α = {}); evaluating in f64",
                sc.alpha
            );
            self.warned = true;
        }
        self.fallbacks += 1;
        super::reference::Reference::new(self.pot).energy_grad(x, grad)
    }

    fn set_stop(&mut self, stop: crate::stop::StopFlag) {
        self.stop = stop;
    }

    fn stop_flag(&self) -> crate::stop::StopFlag {
        self.stop.clone()
    }

    fn precision(&self) -> f64 {
        // Pair terms carry ~1e-7·α relative rounding; sums over many pairs average it down.
        1e-7
    }

    fn potential(&self) -> Potential {
        self.pot
    }

    fn pair_precision(&self) -> Precision {
        Precision::F32
    }
}
