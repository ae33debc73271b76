//! A full-f64 all-pairs energy + gradient kernel: the structure of the f32 `cpu` kernel
//! (tiles of `BLOCK` × `BLOCK` points, each unordered pair once, rayon over tiles,
//! per-thread gradients) with every pair term in f64 to about an ulp, so that it matches the
//! f64 reference to ~1e-15 rather than ~1e-7.
//!
//! Lanes: AVX-512 (8 × f64), AVX2+FMA (4 × f64) or portable ([f64; 4]), chosen by the
//! caller ([`Isa64::detect`] at run time, never the build machine's flags).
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

use super::clusters::{ClusterList, CLUSTER, PADDING};
use crate::potential::{Cutoff, Potential};
use crate::sum::NeumaierSum;
use rayon::prelude::*;

/// Points per tile side: a tile's columns and their gradients (3 × 256 f64 each, 12 KiB)
/// stay in L1. 256 beats 512 by ~30 % at N = 2562–16384 on 2 cores (more tiles balance the
/// threads; `unisphere bench`), 128 is slower.
const BLOCK: usize = 256;
/// Padding point p sits at PAD·(1 + p) on every axis: ≥ 10³ from every point and ≥ √3·10³
/// from every other padding point, beyond any cutoff a backend accepts
/// ([`MAX_RC`](crate::backend::cutoff::MAX_RC)), so the switch gives them exactly 0.
const PAD: f64 = 1e3;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isa64 {
    Avx512,
    Avx2,
    Portable,
}

impl Isa64 {
    /// The widest kernel this CPU runs.
    pub fn detect() -> Isa64 {
        if Isa64::Avx512.available() {
            Isa64::Avx512
        } else if Isa64::Avx2.available() {
            Isa64::Avx2
        } else {
            Isa64::Portable
        }
    }

    /// Whether this CPU runs the kernel for `self`.
    pub fn available(self) -> bool {
        match self {
            #[cfg(target_arch = "x86_64")]
            Isa64::Avx512 => is_x86_feature_detected!("avx512f"),
            #[cfg(target_arch = "x86_64")]
            Isa64::Avx2 => is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma"),
            Isa64::Portable => true,
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Isa64::Avx512 => "avx512",
            Isa64::Avx2 => "avx2",
            Isa64::Portable => "portable",
        }
    }
}

/// f64 lanes. Every method is `unsafe` because the x86 ones need their CPU feature: call
/// them only inside a function compiled with `#[target_feature]` for that feature.
pub(super) trait Lanes64: Copy {
    const N: usize;
    unsafe fn splat(x: f64) -> Self;
    unsafe fn load(p: *const f64) -> Self;
    unsafe fn store(self, p: *mut f64);
    unsafe fn add(a: Self, b: Self) -> Self;
    unsafe fn sub(a: Self, b: Self) -> Self;
    unsafe fn mul(a: Self, b: Self) -> Self;
    unsafe fn div(a: Self, b: Self) -> Self;
    /// a·b + c, fused where the ISA has it.
    unsafe fn fma(a: Self, b: Self, c: Self) -> Self;
    /// c − a·b
    unsafe fn fnma(a: Self, b: Self, c: Self) -> Self;
    unsafe fn min(a: Self, b: Self) -> Self;
    unsafe fn max(a: Self, b: Self) -> Self;
    /// 1/√a to about 1 ulp.
    unsafe fn rsqrt(a: Self) -> Self;
    /// `v` where `a > t`, else 0 (a select, so NaN or ∞ in `v` does not leak).
    unsafe fn keep_gt(a: Self, t: Self, v: Self) -> Self;
    /// `v` where `lo < a < hi`, else 0.
    unsafe fn keep_between(a: Self, lo: Self, hi: Self, v: Self) -> Self;
    unsafe fn sum(a: Self) -> f64;
    /// (k, 2^k) with k = round(x), for x ≤ 1024; garbage for k < −1022 (and |x| ≥ 2^51).
    unsafe fn round_pow2(x: Self) -> (Self, Self);
    /// (e, m) with a = m · 2^e and m in [√½, √2), for finite normal a > 0.
    unsafe fn split(a: Self) -> (Self, Self);

    /// 2^x to ~1 ulp; 0 below 2^−1022 (no subnormals), ∞ from 2^1024.
    #[inline(always)]
    unsafe fn exp2(x: Self) -> Self {
        // Only the top needs a clamp: whatever garbage far below −1022 gives is masked.
        let x = Self::min(x, Self::splat(1024.0));
        let (k, p2k) = Self::round_pow2(x);
        let f = Self::sub(x, k);
        let mut p = Self::splat(EXP2[0]);
        for c in &EXP2[1..] {
            p = Self::fma(p, f, Self::splat(*c));
        }
        Self::keep_gt(x, Self::splat(-1022.0), Self::mul(p, p2k))
    }

    /// log2(a) for finite normal a > 0, to ~1 ulp of the result (absolute ~1e-16 near a = 1).
    #[inline(always)]
    unsafe fn log2(a: Self) -> Self {
        let (e, m) = Self::split(a);
        // ln m = 2 atanh t, t = (m−1)/(m+1) in ±0.1716 (m − 1 is exact).
        let t = Self::div(
            Self::sub(m, Self::splat(1.0)),
            Self::add(m, Self::splat(1.0)),
        );
        let t2 = Self::mul(t, t);
        let mut p = Self::splat(LOG2[0]);
        for c in &LOG2[1..] {
            p = Self::fma(p, t2, Self::splat(*c));
        }
        Self::fma(t, p, e)
    }
}

/// 2^f on [−½, ½], highest degree first: near-minimax (Chebyshev fit in 50-digit mpmath) of
/// degree 11, truncation error 3e-18 relative (Taylor needs degree 13 for the same).
const EXP2: [f64; 12] = [
    4.4558179083360645e-10,
    7.074194297288521e-09,
    1.0178057087733941e-07,
    1.3215432535912375e-06,
    1.5252733841556773e-05,
    0.00015403530463724353,
    0.001333355814640647,
    0.009618129107587256,
    0.055504108664821625,
    0.24022650695910158,
    std::f64::consts::LN_2,
    1.0,
];

/// log2(m) = t · Q(t²), t = (m−1)/(m+1), |t| ≤ 3 − 2√2: Q(u) = 2·log2(e)·atanh(√u)/√u,
/// near-minimax of degree 7 in u (error 1.2e-18 relative; the atanh series needs t^21).
const LOG2: [f64; 8] = [
    0.2136589569431927,
    0.2209130842311768,
    0.262334352504183,
    0.32059853491395984,
    0.4121985858409005,
    0.5770780163455203,
    0.9617966939259898,
    2.8853900817779268,
];

/// One correction of an approximate y ≈ 1/√a: with e = 1 − a·y², 1/√a = y·(1 − e)^(−½) =
/// y·(1 + e·P(e)), P the binomial series (highest degree first). From ≥ 12 correct bits and
/// P to e⁴ (or ≥ 14 bits and P to e³) the truncation error is < 1e-19: one step replaces two
/// or three Newton steps. The rounding of y² in e costs ¼ ulp, the final fma ½.
#[inline(always)]
unsafe fn refine_rsqrt<L: Lanes64>(a: L, y: L, p: &[f64]) -> L {
    let e = L::fnma(a, L::mul(y, y), L::splat(1.0));
    let mut s = L::splat(p[0]);
    for c in &p[1..] {
        s = L::fma(s, e, L::splat(*c));
    }
    L::fma(L::mul(y, e), s, y)
}

/// (1 − e)^(−½) = 1 + e·(½ + ⅜e + 5/16 e² + 35/128 e³ + 63/256 e⁴ + …)
const RSQRT_P4: [f64; 5] = [63.0 / 256.0, 35.0 / 128.0, 5.0 / 16.0, 3.0 / 8.0, 0.5];

const MAGIC_ROUND: f64 = 6755399441055744.0; // 1.5·2^52: x + this rounds x to an integer
const EXP_ONE: u64 = 1023 << 52;
const MANT: u64 = (1 << 52) - 1;
const TWO52: u64 = 0x4330_0000_0000_0000; // bits of 2^52

/// Portable lanes: plain arrays the compiler vectorizes for the target's baseline (SSE2,
/// NEON). No fused multiply-add (it would be a libm call there).
#[derive(Clone, Copy)]
pub(super) struct Portable([f64; 4]);

impl Portable {
    #[inline(always)]
    fn map(a: Self, f: impl Fn(f64) -> f64) -> Self {
        Portable(a.0.map(f))
    }
    #[inline(always)]
    fn zip(a: Self, b: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        Portable(std::array::from_fn(|k| f(a.0[k], b.0[k])))
    }
}

impl Lanes64 for Portable {
    const N: usize = 4;
    #[inline(always)]
    unsafe fn splat(x: f64) -> Self {
        Portable([x; 4])
    }
    #[inline(always)]
    unsafe fn load(p: *const f64) -> Self {
        Portable(std::ptr::read_unaligned(p as *const [f64; 4]))
    }
    #[inline(always)]
    unsafe fn store(self, p: *mut f64) {
        std::ptr::write_unaligned(p as *mut [f64; 4], self.0)
    }
    #[inline(always)]
    unsafe fn add(a: Self, b: Self) -> Self {
        Self::zip(a, b, |x, y| x + y)
    }
    #[inline(always)]
    unsafe fn sub(a: Self, b: Self) -> Self {
        Self::zip(a, b, |x, y| x - y)
    }
    #[inline(always)]
    unsafe fn mul(a: Self, b: Self) -> Self {
        Self::zip(a, b, |x, y| x * y)
    }
    #[inline(always)]
    unsafe fn div(a: Self, b: Self) -> Self {
        Self::zip(a, b, |x, y| x / y)
    }
    #[inline(always)]
    unsafe fn fma(a: Self, b: Self, c: Self) -> Self {
        Self::add(Self::mul(a, b), c)
    }
    #[inline(always)]
    unsafe fn fnma(a: Self, b: Self, c: Self) -> Self {
        Self::sub(c, Self::mul(a, b))
    }
    #[inline(always)]
    unsafe fn min(a: Self, b: Self) -> Self {
        Self::zip(a, b, |x, y| if x < y { x } else { y })
    }
    #[inline(always)]
    unsafe fn max(a: Self, b: Self) -> Self {
        Self::zip(a, b, |x, y| if x > y { x } else { y })
    }
    #[inline(always)]
    unsafe fn rsqrt(a: Self) -> Self {
        // Correctly rounded sqrt and div: ≤ 1 ulp, no refinement needed.
        Self::map(a, |x| 1.0 / x.sqrt())
    }
    #[inline(always)]
    unsafe fn keep_gt(a: Self, t: Self, v: Self) -> Self {
        Portable(std::array::from_fn(|k| {
            if a.0[k] > t.0[k] {
                v.0[k]
            } else {
                0.0
            }
        }))
    }
    #[inline(always)]
    unsafe fn keep_between(a: Self, lo: Self, hi: Self, v: Self) -> Self {
        Portable(std::array::from_fn(|k| {
            if a.0[k] > lo.0[k] && a.0[k] < hi.0[k] {
                v.0[k]
            } else {
                0.0
            }
        }))
    }
    #[inline(always)]
    unsafe fn sum(a: Self) -> f64 {
        (a.0[0] + a.0[1]) + (a.0[2] + a.0[3])
    }
    #[inline(always)]
    unsafe fn round_pow2(x: Self) -> (Self, Self) {
        let t = Self::add(x, Self::splat(MAGIC_ROUND));
        let k = Self::sub(t, Self::splat(MAGIC_ROUND));
        let p = Self::map(t, |t| {
            f64::from_bits((t.to_bits() << 52).wrapping_add(EXP_ONE))
        });
        (k, p)
    }
    #[inline(always)]
    unsafe fn split(a: Self) -> (Self, Self) {
        let mut e = [0.0; 4];
        let mut m = [0.0; 4];
        for k in 0..4 {
            let bits = a.0[k].to_bits();
            let ek = ((bits >> 52) as i64 - 1023) as f64;
            let mk = f64::from_bits((bits & MANT) | EXP_ONE);
            (e[k], m[k]) = if mk > std::f64::consts::SQRT_2 {
                (ek + 1.0, mk * 0.5)
            } else {
                (ek, mk)
            };
        }
        (Portable(e), Portable(m))
    }
}

#[cfg(target_arch = "x86_64")]
pub(super) use x86::{Avx2, Avx512};

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::*;
    use std::arch::x86_64::*;

    #[derive(Clone, Copy)]
    pub(crate) struct Avx512(__m512d);
    #[derive(Clone, Copy)]
    pub(crate) struct Avx2(__m256d);

    /// (1 − e)^(−½) to e³: enough from rsqrt14's 14 bits.
    const RSQRT_P3: [f64; 4] = [35.0 / 128.0, 5.0 / 16.0, 3.0 / 8.0, 0.5];

    impl Lanes64 for Avx512 {
        const N: usize = 8;
        #[inline(always)]
        unsafe fn splat(x: f64) -> Self {
            Avx512(_mm512_set1_pd(x))
        }
        #[inline(always)]
        unsafe fn load(p: *const f64) -> Self {
            Avx512(_mm512_loadu_pd(p))
        }
        #[inline(always)]
        unsafe fn store(self, p: *mut f64) {
            _mm512_storeu_pd(p, self.0)
        }
        #[inline(always)]
        unsafe fn add(a: Self, b: Self) -> Self {
            Avx512(_mm512_add_pd(a.0, b.0))
        }
        #[inline(always)]
        unsafe fn sub(a: Self, b: Self) -> Self {
            Avx512(_mm512_sub_pd(a.0, b.0))
        }
        #[inline(always)]
        unsafe fn mul(a: Self, b: Self) -> Self {
            Avx512(_mm512_mul_pd(a.0, b.0))
        }
        #[inline(always)]
        unsafe fn div(a: Self, b: Self) -> Self {
            Avx512(_mm512_div_pd(a.0, b.0))
        }
        #[inline(always)]
        unsafe fn fma(a: Self, b: Self, c: Self) -> Self {
            Avx512(_mm512_fmadd_pd(a.0, b.0, c.0))
        }
        #[inline(always)]
        unsafe fn fnma(a: Self, b: Self, c: Self) -> Self {
            Avx512(_mm512_fnmadd_pd(a.0, b.0, c.0))
        }
        #[inline(always)]
        unsafe fn min(a: Self, b: Self) -> Self {
            Avx512(_mm512_min_pd(a.0, b.0))
        }
        #[inline(always)]
        unsafe fn max(a: Self, b: Self) -> Self {
            Avx512(_mm512_max_pd(a.0, b.0))
        }
        #[inline(always)]
        unsafe fn rsqrt(a: Self) -> Self {
            refine_rsqrt(a, Avx512(_mm512_rsqrt14_pd(a.0)), &RSQRT_P3)
        }
        #[inline(always)]
        unsafe fn keep_gt(a: Self, t: Self, v: Self) -> Self {
            let m = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(a.0, t.0);
            Avx512(_mm512_maskz_mov_pd(m, v.0))
        }
        #[inline(always)]
        unsafe fn keep_between(a: Self, lo: Self, hi: Self, v: Self) -> Self {
            let m = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(a.0, lo.0);
            let m = _mm512_mask_cmp_pd_mask::<_CMP_LT_OQ>(m, a.0, hi.0);
            Avx512(_mm512_maskz_mov_pd(m, v.0))
        }
        #[inline(always)]
        unsafe fn sum(a: Self) -> f64 {
            _mm512_reduce_add_pd(a.0)
        }
        #[inline(always)]
        unsafe fn round_pow2(x: Self) -> (Self, Self) {
            let m = _mm512_set1_pd(MAGIC_ROUND);
            let t = _mm512_add_pd(x.0, m);
            // t's low bits hold round(x) in two's complement: shift them into the exponent.
            let p = _mm512_add_epi64(
                _mm512_slli_epi64::<52>(_mm512_castpd_si512(t)),
                _mm512_set1_epi64(EXP_ONE as i64),
            );
            (Avx512(_mm512_sub_pd(t, m)), Avx512(_mm512_castsi512_pd(p)))
        }
        #[inline(always)]
        unsafe fn split(a: Self) -> (Self, Self) {
            let bits = _mm512_castpd_si512(a.0);
            // Biased exponent as a float: OR it into 2^52's mantissa, subtract 2^52 + 1023.
            let eb = _mm512_or_si512(
                _mm512_srli_epi64::<52>(bits),
                _mm512_set1_epi64(TWO52 as i64),
            );
            let e = _mm512_sub_pd(
                _mm512_castsi512_pd(eb),
                _mm512_set1_pd(4503599627370496.0 + 1023.0),
            );
            let m = _mm512_castsi512_pd(_mm512_or_si512(
                _mm512_and_si512(bits, _mm512_set1_epi64(MANT as i64)),
                _mm512_set1_epi64(EXP_ONE as i64),
            ));
            let big = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(m, _mm512_set1_pd(std::f64::consts::SQRT_2));
            let m = _mm512_mask_mul_pd(m, big, m, _mm512_set1_pd(0.5));
            let e = _mm512_mask_add_pd(e, big, e, _mm512_set1_pd(1.0));
            (Avx512(e), Avx512(m))
        }
    }

    impl Lanes64 for Avx2 {
        const N: usize = 4;
        #[inline(always)]
        unsafe fn splat(x: f64) -> Self {
            Avx2(_mm256_set1_pd(x))
        }
        #[inline(always)]
        unsafe fn load(p: *const f64) -> Self {
            Avx2(_mm256_loadu_pd(p))
        }
        #[inline(always)]
        unsafe fn store(self, p: *mut f64) {
            _mm256_storeu_pd(p, self.0)
        }
        #[inline(always)]
        unsafe fn add(a: Self, b: Self) -> Self {
            Avx2(_mm256_add_pd(a.0, b.0))
        }
        #[inline(always)]
        unsafe fn sub(a: Self, b: Self) -> Self {
            Avx2(_mm256_sub_pd(a.0, b.0))
        }
        #[inline(always)]
        unsafe fn mul(a: Self, b: Self) -> Self {
            Avx2(_mm256_mul_pd(a.0, b.0))
        }
        #[inline(always)]
        unsafe fn div(a: Self, b: Self) -> Self {
            Avx2(_mm256_div_pd(a.0, b.0))
        }
        #[inline(always)]
        unsafe fn fma(a: Self, b: Self, c: Self) -> Self {
            Avx2(_mm256_fmadd_pd(a.0, b.0, c.0))
        }
        #[inline(always)]
        unsafe fn fnma(a: Self, b: Self, c: Self) -> Self {
            Avx2(_mm256_fnmadd_pd(a.0, b.0, c.0))
        }
        #[inline(always)]
        unsafe fn min(a: Self, b: Self) -> Self {
            Avx2(_mm256_min_pd(a.0, b.0))
        }
        #[inline(always)]
        unsafe fn max(a: Self, b: Self) -> Self {
            Avx2(_mm256_max_pd(a.0, b.0))
        }
        #[inline(always)]
        unsafe fn rsqrt(a: Self) -> Self {
            // The f32 estimate (12 bits; r² is far inside f32's range), refined in f64.
            let y = _mm256_cvtps_pd(_mm_rsqrt_ps(_mm256_cvtpd_ps(a.0)));
            refine_rsqrt(a, Avx2(y), &RSQRT_P4)
        }
        #[inline(always)]
        unsafe fn keep_gt(a: Self, t: Self, v: Self) -> Self {
            Avx2(_mm256_and_pd(_mm256_cmp_pd::<_CMP_GT_OQ>(a.0, t.0), v.0))
        }
        #[inline(always)]
        unsafe fn keep_between(a: Self, lo: Self, hi: Self, v: Self) -> Self {
            let m = _mm256_and_pd(
                _mm256_cmp_pd::<_CMP_GT_OQ>(a.0, lo.0),
                _mm256_cmp_pd::<_CMP_LT_OQ>(a.0, hi.0),
            );
            Avx2(_mm256_and_pd(m, v.0))
        }
        #[inline(always)]
        unsafe fn sum(a: Self) -> f64 {
            let s = _mm_add_pd(_mm256_castpd256_pd128(a.0), _mm256_extractf128_pd::<1>(a.0));
            _mm_cvtsd_f64(_mm_add_sd(s, _mm_unpackhi_pd(s, s)))
        }
        #[inline(always)]
        unsafe fn round_pow2(x: Self) -> (Self, Self) {
            let m = _mm256_set1_pd(MAGIC_ROUND);
            let t = _mm256_add_pd(x.0, m);
            let p = _mm256_add_epi64(
                _mm256_slli_epi64::<52>(_mm256_castpd_si256(t)),
                _mm256_set1_epi64x(EXP_ONE as i64),
            );
            (Avx2(_mm256_sub_pd(t, m)), Avx2(_mm256_castsi256_pd(p)))
        }
        #[inline(always)]
        unsafe fn split(a: Self) -> (Self, Self) {
            let bits = _mm256_castpd_si256(a.0);
            let eb = _mm256_or_si256(
                _mm256_srli_epi64::<52>(bits),
                _mm256_set1_epi64x(TWO52 as i64),
            );
            let e = _mm256_sub_pd(
                _mm256_castsi256_pd(eb),
                _mm256_set1_pd(4503599627370496.0 + 1023.0),
            );
            let m = _mm256_castsi256_pd(_mm256_or_si256(
                _mm256_and_si256(bits, _mm256_set1_epi64x(MANT as i64)),
                _mm256_set1_epi64x(EXP_ONE as i64),
            ));
            let big = _mm256_cmp_pd::<_CMP_GT_OQ>(m, _mm256_set1_pd(std::f64::consts::SQRT_2));
            let m = _mm256_blendv_pd(m, _mm256_mul_pd(m, _mm256_set1_pd(0.5)), big);
            let e = _mm256_add_pd(e, _mm256_and_pd(big, _mm256_set1_pd(1.0)));
            (Avx2(e), Avx2(m))
        }
    }
}

/// A cache line of f64: the point arrays are 64-byte aligned so that AVX-512 loads never
/// split a line.
#[derive(Clone, Copy)]
#[repr(C, align(64))]
struct Line([f64; 8]);

/// Structure-of-arrays copy of the points, padded to whole blocks with a far point.
struct Soa {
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
    fn gather(x: &[f64], padded: usize, index: impl Fn(usize) -> usize + Sync) -> Soa {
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
    fn padded(&self) -> usize {
        8 * self.x[0].len()
    }

    #[inline(always)]
    fn ptr(&self, c: usize) -> *const f64 {
        self.x[c].as_ptr() as *const f64
    }
}

/// Kernel constants. The kernel sums w = (unit/r)^α·e^(−βr) (or r^−α·e^(−βr) for an integer
/// α) and s = w·(α/r² + β/r) (w/r² without β); `scale` and the sign are applied afterwards.
#[derive(Clone, Copy)]
pub(super) struct Consts {
    unit: f64,
    alpha: f64,
    beta: f64,
    /// −β·log2(e), for e^(−βr) = 2^(r·this)
    beta_log2e: f64,
    /// The general path's w carries 2^(−shift) ([`Potential::f64_shift`]; 0 on the integer
    /// kernels).
    pub(super) shift: f64,
}

/// The kernel constants of `pot`: (constants, the integer α with its own kernel or 0, the
/// factor that turns the kernel's w into V).
pub(super) fn consts(pot: &Potential) -> (Consts, u32, f64) {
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

/// Integer exponents with a kernel of their own; 0 stands for a general α through exp2/log2.
const MAX_INT_ALPHA: u32 = 12;

/// y^A from y and y² by square-and-multiply, unrolled at compile time.
#[inline(always)]
unsafe fn pow_int<L: Lanes64, const A: u32>(y: L, y2: L) -> L {
    let mut p = if A & 1 == 1 { y } else { L::splat(1.0) };
    let (mut base, mut e) = (y2, A >> 1);
    let mut first = A & 1 == 0;
    while e > 0 {
        if e & 1 == 1 {
            // Skip the multiply by 1 when p is still the identity.
            p = if first { base } else { L::mul(p, base) };
            first = false;
        }
        e >>= 1;
        if e > 0 {
            base = L::mul(base, base);
        }
    }
    p
}

/// Lane indices 0, 1, 2, … (for masks by index).
pub(super) static IOTA: [f64; 8] = [0., 1., 2., 3., 4., 5., 6., 7.];

/// The pair terms at r² on lanes: (y = 1/r, w, s) with w = (unit/r)^α·e^(−βr) (r^−α·e^(−βr)
/// for an integer α) and s = w·(α/r² + β/r) (w/r² without β: α is applied afterwards).
#[inline(always)]
pub(super) unsafe fn terms<L: Lanes64, const EXP: bool, const A: u32>(
    k: Consts,
    r2: L,
) -> (L, L, L) {
    let y = L::rsqrt(r2);
    let y2 = L::mul(y, y);
    let w = if A > 0 {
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

/// One vector of j's against point i, each unordered pair once: w is added to the energy,
/// s·(x_i − x_j) to i's gradient (in registers) and subtracted from j's (in the tile buffer
/// `gj`). `MASKED` keeps only lanes with i < j < n: the diagonal tile's vector that holds
/// i, and the one holding the last point (padding after it).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
unsafe fn pairs<L: Lanes64, const EXP: bool, const A: u32, const MASKED: bool>(
    soa: &Soa,
    k: Consts,
    xi: &[L; 3],
    (i, j): (usize, usize),
    gj: *mut f64,
    acc_e: &mut L,
    acc_g: &mut [L; 3],
) {
    let d = |c: usize| L::sub(xi[c], L::load(soa.ptr(c).add(j)));
    let (dx, dy, dz) = (d(0), d(1), d(2));
    let r2 = L::fma(dx, dx, L::fma(dy, dy, L::mul(dz, dz)));
    let (_, mut w, mut s) = terms::<L, EXP, A>(k, r2);
    if MASKED {
        let idx = L::add(L::splat(j as f64), L::load(IOTA.as_ptr()));
        let (lo, hi) = (L::splat(i as f64), L::splat(soa.n as f64 - 0.5));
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

/// Tile (block bi of rows) × (block bj ≥ bi of columns), pairs i < j only. Adds to the
/// thread's gradient `g` (unscaled) and its energy sum `e` (one compensated add per row).
#[inline(always)]
unsafe fn tile<L: Lanes64, const EXP: bool, const A: u32>(
    soa: &Soa,
    k: Consts,
    (bi, bj): (usize, usize),
    g: &mut [f64],
    e: &mut NeumaierSum,
) {
    let n = soa.n;
    let (j0, j1) = (bj * BLOCK, (bj + 1) * BLOCK);
    let last = (n - 1) / L::N * L::N; // the vector holding the last real point
    let mut gbuf = [Line([0.0; 8]); 3 * BLOCK / 8];
    let gj = gbuf.as_mut_ptr() as *mut f64;
    for i in bi * BLOCK..((bi + 1) * BLOCK).min(n) {
        let xi = [0, 1, 2].map(|c| L::splat(*soa.ptr(c).add(i)));
        let (mut acc_e, mut acc_g) = (L::splat(0.0), [L::splat(0.0); 3]);
        // On the diagonal tile start at the vector holding i (j > i); elsewhere at j0.
        let own = i / L::N * L::N;
        let mut j = if bi == bj { own } else { j0 };
        while j < j1 && j <= last {
            let gp = gj.add(j - j0);
            if j == own || j == last {
                pairs::<L, EXP, A, true>(soa, k, &xi, (i, j), gp, &mut acc_e, &mut acc_g);
            } else {
                pairs::<L, EXP, A, false>(soa, k, &xi, (i, j), gp, &mut acc_e, &mut acc_g);
            }
            j += L::N;
        }
        e.add(L::sum(acc_e));
        for c in 0..3 {
            g[3 * i + c] += L::sum(acc_g[c]);
        }
    }
    for jl in 0..BLOCK.min(n - j0) {
        for c in 0..3 {
            g[3 * (j0 + jl) + c] += *gj.add(c * BLOCK + jl);
        }
    }
}

/// `$go!(A)` with A the literal of `$a` when 1 ≤ `$a` ≤ MAX_INT_ALPHA, else `$go!(0)`: one
/// monomorphized kernel per integer exponent.
macro_rules! by_int_alpha {
    ($a:expr, $go:ident) => {
        match $a {
            1 => $go!(1),
            2 => $go!(2),
            3 => $go!(3),
            4 => $go!(4),
            5 => $go!(5),
            6 => $go!(6),
            7 => $go!(7),
            8 => $go!(8),
            9 => $go!(9),
            10 => $go!(10),
            11 => $go!(11),
            12 => $go!(12),
            _ => $go!(0),
        }
    };
}

macro_rules! entry {
    ($name:ident, $lanes:ty, $($feature:literal)?) => {
        $(#[target_feature(enable = $feature)])?
        unsafe fn $name(
            soa: &Soa,
            k: Consts,
            exp: bool,
            int_alpha: u32,
            t: (usize, usize),
            g: &mut [f64],
            e: &mut NeumaierSum,
        ) {
            macro_rules! go {
                ($a:literal) => {
                    if exp {
                        tile::<$lanes, true, $a>(soa, k, t, g, e)
                    } else {
                        tile::<$lanes, false, $a>(soa, k, t, g, e)
                    }
                };
            }
            by_int_alpha!(int_alpha, go)
        }
    };
}

#[cfg(target_arch = "x86_64")]
entry!(tile_avx512, Avx512, "avx512f");
#[cfg(target_arch = "x86_64")]
entry!(tile_avx2, Avx2, "avx2,fma");
entry!(tile_portable, Portable,);

/// E = Σ_{i<j} V(r_ij) and its Euclidean gradient (3N, written to `grad`) at unit vectors `x`
/// (flat 3N), all in f64.
/// Panics (or debug_asserts) only on programmer error; `isa` must be available.
pub fn energy_grad(pot: &Potential, isa: Isa64, x: &[f64], grad: &mut [f64]) -> f64 {
    energy_grad_stoppable(pot, isa, x, grad, &crate::stop::StopFlag::never())
        .expect("never stopped")
}

/// As [`energy_grad`], polling `stop` between tiles: None (and `grad` incomplete) once it
/// is set.
pub fn energy_grad_stoppable(
    pot: &Potential,
    isa: Isa64,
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
    let (k, int_alpha, scale) = consts(pot);
    let sc = pot.scaled();
    let exp = sc.beta != 0.0;
    let (g_sum, e_sum) = super::tiles::sum_tiles_stoppable(
        &super::tiles::tiles(n, BLOCK),
        3 * n,
        stop,
        |t, g, e| {
            // SAFETY: `isa.available()` was asserted above, so the CPU has the features each
            // entry point is compiled for.
            unsafe {
                match isa {
                    #[cfg(target_arch = "x86_64")]
                    Isa64::Avx512 => tile_avx512(&soa, k, exp, int_alpha, t, g, e),
                    #[cfg(target_arch = "x86_64")]
                    Isa64::Avx2 => tile_avx2(&soa, k, exp, int_alpha, t, g, e),
                    _ => tile_portable(&soa, k, exp, int_alpha, t, g, e),
                }
            }
        },
    )?;
    // dV/dr / r = −scale·s (the non-exponential kernels left out α).
    let gscale = if exp { -scale } else { -scale * sc.alpha };
    for (g, s) in grad.iter_mut().zip(&g_sum) {
        *g = s * gscale;
    }
    Some(scale * e_sum.value())
}

// ---------------------------------------------------------------------------------------
// Cutoff: cluster pairs (see `clusters.rs`), the same pair terms times the switch.

/// The switch S of [`Cutoff`] on lanes: S = 1 − t⁴(35 − 84t + 70t² − 20t³) with
/// t = (r − rs)/(rc − rs) clamped to [0, 1].
#[derive(Clone, Copy)]
struct Switch {
    rs: f64,
    inv_w: f64,
    /// What s is multiplied by to become w·(α/r² + β/r): α where the kernel left it out.
    s_factor: f64,
}

/// The cutoff pair terms of one vector of j's against point i, on cluster row `i0`: with
/// V_c = V·S, V_c'/r = (V'/r)·S + V·S'/r; adds w·S to `acc_e` and the s of V_c to i's
/// accumulator and (negated) j's. `DIAG` keeps only lanes j > i (the cluster against itself).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
unsafe fn cut_pairs<L: Lanes64, const EXP: bool, const A: u32, const DIAG: bool>(
    k: Consts,
    sw: Switch,
    xi: [L; 3],
    xj: &[L; 3],
    lane_gt: f64,
    acc_e: &mut L,
    acc_i: &mut [L; 3],
    gj: &mut [L; 3],
) {
    let d = [0, 1, 2].map(|c| L::sub(xi[c], xj[c]));
    let r2 = L::fma(d[0], d[0], L::fma(d[1], d[1], L::mul(d[2], d[2])));
    let (y, w, s) = terms::<L, EXP, A>(k, r2);
    let r = L::mul(r2, y);
    let (zero, one) = (L::splat(0.0), L::splat(1.0));
    let t = L::min(
        L::max(L::mul(L::sub(r, L::splat(sw.rs)), L::splat(sw.inv_w)), zero),
        one,
    );
    let t2 = L::mul(t, t);
    let t3 = L::mul(t2, t);
    let poly = L::fma(
        t,
        L::fma(
            t,
            L::fma(t, L::splat(-20.0), L::splat(70.0)),
            L::splat(-84.0),
        ),
        L::splat(35.0),
    );
    let sv = L::fnma(L::mul(t3, t), poly, one);
    let u = L::sub(one, t);
    // −S'(r) = 140 t³(1 − t)³/(rc − rs)
    let neg_ds = L::mul(
        L::mul(t3, L::mul(L::mul(u, u), u)),
        L::splat(140.0 * sw.inv_w),
    );
    // From rc on t = 1 and S = S' = 0 exactly, so far pairs and the (far) padding add 0
    // without a mask.
    let mut wc = L::mul(w, sv);
    let mut sc = L::fma(
        L::mul(w, y),
        neg_ds,
        L::mul(L::mul(s, L::splat(sw.s_factor)), sv),
    );
    if DIAG {
        // Lanes j > i only (j = i is r = 0). Coincident points elsewhere give ∞, as in
        // every other kernel, and the optimizer's check reports them.
        let idx = L::load(IOTA.as_ptr());
        let lo = L::splat(lane_gt);
        wc = L::keep_gt(idx, lo, wc);
        sc = L::keep_gt(idx, lo, sc);
    }
    *acc_e = L::add(*acc_e, wc);
    for c in 0..3 {
        acc_i[c] = L::fma(sc, d[c], acc_i[c]);
        gj[c] = L::fnma(sc, d[c], gj[c]);
    }
}

/// Cluster `ci` against its partners (ascending, the first is itself): adds the unscaled
/// gradient to the window `g` of positions base.. (per coordinate: g[c·stride + p − base],
/// stride = g.len()/3) and returns the energy of these pairs (unscaled).
#[inline(always)]
unsafe fn cluster_row<L: Lanes64, const EXP: bool, const A: u32>(
    soa: &Soa,
    (k, sw): (Consts, Switch),
    ci: usize,
    partners: &[u32],
    base: usize,
    g: &mut [f64],
) -> f64 {
    let stride = g.len() / 3;
    let i0 = ci * CLUSTER;
    let xi: [[f64; CLUSTER]; 3] =
        std::array::from_fn(|c| std::array::from_fn(|l| *soa.ptr(c).add(i0 + l)));
    let mut acc_i = [[L::splat(0.0); 3]; CLUSTER];
    let mut acc_e = L::splat(0.0);
    for &cj in partners {
        let cj = cj as usize;
        for h in (0..CLUSTER).step_by(L::N) {
            let j = cj * CLUSTER + h;
            let xj = [0, 1, 2].map(|c| L::load(soa.ptr(c).add(j)));
            let mut gj = [L::splat(0.0); 3];
            for (li, acc) in acc_i.iter_mut().enumerate() {
                let xv = [0, 1, 2].map(|c| L::splat(xi[c][li]));
                if cj != ci {
                    cut_pairs::<L, EXP, A, false>(k, sw, xv, &xj, 0.0, &mut acc_e, acc, &mut gj);
                } else if li < h + L::N - 1 {
                    // Lane m holds j = h + m: keep m > li − h.
                    let gt = li as f64 - h as f64;
                    cut_pairs::<L, EXP, A, true>(k, sw, xv, &xj, gt, &mut acc_e, acc, &mut gj);
                }
            }
            let gp = g.as_mut_ptr();
            for (c, v) in gj.iter().enumerate() {
                let p = gp.add(c * stride + j - base);
                L::add(L::load(p), *v).store(p);
            }
        }
    }
    for (li, acc) in acc_i.iter().enumerate() {
        for (c, v) in acc.iter().enumerate() {
            g[c * stride + i0 + li - base] += L::sum(*v);
        }
    }
    L::sum(acc_e)
}

macro_rules! cluster_entry {
    ($name:ident, $lanes:ty, $($feature:literal)?) => {
        /// The clusters `first..first + energies.len()`, each one's energy to `energies`.
        $(#[target_feature(enable = $feature)])?
        unsafe fn $name(
            soa: &Soa,
            ks: (Consts, Switch),
            (exp, int_alpha): (bool, u32),
            list: &ClusterList,
            (first, base): (usize, usize),
            g: &mut [f64],
            energies: &mut [f64],
        ) {
            macro_rules! go {
                ($a:literal) => {
                    for (k, e) in energies.iter_mut().enumerate() {
                        let ci = first + k;
                        let js = list.partners(ci);
                        *e = if exp {
                            cluster_row::<$lanes, true, $a>(soa, ks, ci, js, base, g)
                        } else {
                            cluster_row::<$lanes, false, $a>(soa, ks, ci, js, base, g)
                        };
                    }
                };
            }
            by_int_alpha!(int_alpha, go)
        }
    };
}

#[cfg(target_arch = "x86_64")]
cluster_entry!(clusters_avx512, Avx512, "avx512f");
#[cfg(target_arch = "x86_64")]
cluster_entry!(clusters_avx2, Avx2, "avx2,fma");
cluster_entry!(clusters_portable, Portable,);

/// Upper bound on the partial gradient buffers of the cutoff kernel (3 × padded N f64 each:
/// 384 MB at N = 10⁶); fewer for small N.
const CUT_PARTS: usize = 16;

/// E_c = Σ_{i<j} V(r_ij)·S(r_ij) over the cluster pairs of `list` (built for `x`, within its
/// skin) and its gradient (3N, written to `grad`), all in f64. The parts are fixed by N and
/// summed in order: the bits do not depend on the thread count.
pub fn cutoff_energy_grad(
    pot: &Potential,
    isa: Isa64,
    cut: Cutoff,
    list: &ClusterList,
    x: &[f64],
    grad: &mut [f64],
) -> f64 {
    cutoff_energy_grad_stoppable(
        pot,
        isa,
        cut,
        list,
        x,
        grad,
        &crate::stop::StopFlag::never(),
    )
    .expect("never stopped")
}

/// As [`cutoff_energy_grad`], polling `stop` every few dozen clusters: None (and `grad`
/// incomplete) once it is set.
pub fn cutoff_energy_grad_stoppable(
    pot: &Potential,
    isa: Isa64,
    cut: Cutoff,
    list: &ClusterList,
    x: &[f64],
    grad: &mut [f64],
    stop: &crate::stop::StopFlag,
) -> Option<f64> {
    let e = cutoff_cluster_energies_stoppable(pot, isa, cut, list, x, grad, stop)?;
    Some(e.iter().copied().sum::<NeumaierSum>().value())
}

/// Clusters evaluated between two polls of the stop flag (512 points against their
/// neighbours: well under a millisecond).
const POLL_CLUSTERS: usize = 64;

/// As [`cutoff_energy_grad`], returning the energy of each cluster's pairs (cluster I holds
/// the pairs of its points with the points of clusters J ≥ I; they sum to E_c).
pub fn cutoff_cluster_energies(
    pot: &Potential,
    isa: Isa64,
    cut: Cutoff,
    list: &ClusterList,
    x: &[f64],
    grad: &mut [f64],
) -> Vec<f64> {
    cutoff_cluster_energies_stoppable(
        pot,
        isa,
        cut,
        list,
        x,
        grad,
        &crate::stop::StopFlag::never(),
    )
    .expect("never stopped")
}

/// As [`cutoff_cluster_energies`], polling `stop` every [`POLL_CLUSTERS`] clusters (the
/// clusters of a part still run in order: the bits do not change).
pub(crate) fn cutoff_cluster_energies_stoppable(
    pot: &Potential,
    isa: Isa64,
    cut: Cutoff,
    list: &ClusterList,
    x: &[f64],
    grad: &mut [f64],
    stop: &crate::stop::StopFlag,
) -> Option<Vec<f64>> {
    assert!(
        isa.available(),
        "{} is not available on this CPU",
        isa.name()
    );
    assert!(
        x.len().is_multiple_of(3) && grad.len() == x.len() && list.len() == x.len() / 3,
        "x and grad must be 3N long, for the list's N"
    );
    let nc = list.clusters();
    if x.len() < 6 {
        grad.fill(0.0);
        return Some(vec![0.0; nc]);
    }
    let order = list.order();
    let soa = Soa::gather(x, nc * CLUSTER, |p| order[p] as usize);
    let padded = soa.padded();
    let (k, int_alpha, scale) = consts(pot);
    let exp = k.beta != 0.0;
    let sw = Switch {
        rs: cut.rs,
        inv_w: 1.0 / (cut.rc - cut.rs),
        s_factor: if exp { 1.0 } else { k.alpha },
    };
    // Contiguous runs of clusters with about equal cluster pairs.
    let parts = (nc / 256).clamp(1, CUT_PARTS);
    let total = list.cluster_pairs();
    let mut bounds = vec![0];
    let mut acc = 0;
    for ci in 0..nc {
        acc += list.partners(ci).len();
        if acc * parts >= bounds.len() * total && bounds.len() < parts {
            bounds.push(ci + 1);
        }
    }
    bounds.push(nc);
    bounds.dedup();
    type Entry = unsafe fn(
        &Soa,
        (Consts, Switch),
        (bool, u32),
        &ClusterList,
        (usize, usize),
        &mut [f64],
        &mut [f64],
    );
    let entry: Entry = match isa {
        #[cfg(target_arch = "x86_64")]
        Isa64::Avx512 => clusters_avx512,
        #[cfg(target_arch = "x86_64")]
        Isa64::Avx2 => clusters_avx2,
        _ => clusters_portable,
    };
    let mut energies = vec![0.0; nc];
    let mut runs: Vec<&mut [f64]> = Vec::new();
    let mut rest = energies.as_mut_slice();
    for w in bounds.windows(2) {
        let (run, tail) = rest.split_at_mut(w[1] - w[0]);
        runs.push(run);
        rest = tail;
    }
    // Each part writes the positions of its own clusters and their partners (≥ its first):
    // a window of the gradient, not all of it.
    let windows: Vec<(usize, Vec<f64>)> = bounds
        .par_windows(2)
        .zip(runs.into_par_iter())
        .map(|(w, es)| {
            let last = (w[0]..w[1])
                .filter_map(|ci| list.partners(ci).last())
                .max()
                .map_or(w[1], |&j| j as usize + 1);
            let base = w[0] * CLUSTER;
            let mut g = vec![0.0; 3 * (last * CLUSTER - base)];
            let mut s0 = 0;
            while s0 < es.len() && !stop.is_set() {
                let s1 = (s0 + POLL_CLUSTERS).min(es.len());
                // SAFETY: `isa.available()` was asserted above.
                unsafe {
                    entry(
                        &soa,
                        (k, sw),
                        (exp, int_alpha),
                        list,
                        (w[0] + s0, base),
                        &mut g,
                        &mut es[s0..s1],
                    )
                };
                s0 = s1;
            }
            (base, g)
        })
        .collect();
    if stop.is_set() {
        return None;
    }
    let mut g = vec![0.0; 3 * padded];
    for (base, gs) in &windows {
        let stride = gs.len() / 3;
        for c in 0..3 {
            g[c * padded + base..c * padded + base + stride]
                .par_iter_mut()
                .zip(&gs[c * stride..(c + 1) * stride])
                .for_each(|(a, b)| *a += b);
        }
    }
    // V_c'/r = −scale·s_c.
    for (p, &i) in order.iter().enumerate() {
        if i != PADDING {
            for c in 0..3 {
                grad[3 * i as usize + c] = -scale * g[c * padded + p];
            }
        }
    }
    energies.iter_mut().for_each(|e| *e *= scale);
    Some(energies)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Applies a lane function to many inputs on every available ISA.
    fn each_isa(xs: &[f64], f: fn(Isa64, &[f64]) -> Vec<f64>, check: impl Fn(Isa64, &[f64])) {
        for isa in [Isa64::Avx512, Isa64::Avx2, Isa64::Portable] {
            if !isa.available() {
                eprintln!("{} not available on this CPU: skipped", isa.name());
                continue;
            }
            check(isa, &f(isa, xs));
        }
    }

    macro_rules! lanewise {
        ($fname:ident, $method:ident) => {
            fn $fname(isa: Isa64, xs: &[f64]) -> Vec<f64> {
                unsafe fn run<L: Lanes64>(xs: &[f64]) -> Vec<f64> {
                    // Whole vectors: pad with 1.0, drop the padding's results.
                    let mut a = xs.to_vec();
                    a.resize(xs.len().div_ceil(L::N) * L::N, 1.0);
                    let mut out = vec![0.0; a.len()];
                    for (a, o) in a.chunks_exact(L::N).zip(out.chunks_exact_mut(L::N)) {
                        L::$method(L::load(a.as_ptr())).store(o.as_mut_ptr());
                    }
                    out.truncate(xs.len());
                    out
                }
                #[cfg(target_arch = "x86_64")]
                #[target_feature(enable = "avx512f")]
                unsafe fn avx512(xs: &[f64]) -> Vec<f64> {
                    run::<Avx512>(xs)
                }
                #[cfg(target_arch = "x86_64")]
                #[target_feature(enable = "avx2,fma")]
                unsafe fn avx2(xs: &[f64]) -> Vec<f64> {
                    run::<Avx2>(xs)
                }
                assert!(isa.available());
                // SAFETY: the ISA is available (asserted).
                unsafe {
                    match isa {
                        #[cfg(target_arch = "x86_64")]
                        Isa64::Avx512 => avx512(xs),
                        #[cfg(target_arch = "x86_64")]
                        Isa64::Avx2 => avx2(xs),
                        _ => run::<Portable>(xs),
                    }
                }
            }
        };
    }
    lanewise!(exp2_on, exp2);
    lanewise!(log2_on, log2);
    lanewise!(rsqrt_on, rsqrt);

    /// Deterministic inputs spread over [lo, hi] (a multiple of 8 of them).
    fn sweep(lo: f64, hi: f64, count: usize) -> Vec<f64> {
        let mut s = 0x9e37_79b9_7f4a_7c15u64;
        (0..count)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                lo + (hi - lo) * (s >> 11) as f64 / (1u64 << 53) as f64
            })
            .collect()
    }

    /// Relative error in units of f64::EPSILON (2^−52).
    fn ulps(a: f64, b: f64) -> f64 {
        ((a - b) / b).abs() / f64::EPSILON
    }

    #[test]
    fn simd64_exp2_to_an_ulp() {
        let xs = sweep(-60.0, 60.0, 1 << 16);
        each_isa(&xs, exp2_on, |isa, ys| {
            let worst = xs
                .iter()
                .zip(ys)
                .map(|(x, y)| ulps(*y, x.exp2()))
                .fold(0.0, f64::max);
            eprintln!("exp2 {}: {worst:.2} ulp", isa.name());
            assert!(worst < 2.0, "exp2 {}: {worst} ulp", isa.name());
        });
        // The edges: underflow to 0, overflow to ∞, exact powers of two.
        let xs = [-1e300, -1023.0, -1021.0, -0.5, 0.0, 0.5, 1023.0, 1025.0];
        each_isa(&xs, exp2_on, |isa, ys| {
            assert_eq!(ys[0], 0.0, "{}", isa.name());
            assert_eq!(ys[1], 0.0, "{}", isa.name());
            assert_eq!(ys[2], 2f64.powi(-1021), "{}", isa.name());
            assert_eq!(ys[4], 1.0, "{}", isa.name());
            assert_eq!(ys[6], 2f64.powi(1023), "{}", isa.name());
            assert_eq!(ys[7], f64::INFINITY, "{}", isa.name());
        });
        // Far below the range the lanes hold garbage until the final select zeroes them.
        let xs = [f64::NEG_INFINITY, -1e20, -3000.0, -1022.5];
        each_isa(&xs, exp2_on, |isa, ys| {
            assert_eq!(ys, &[0.0; 4], "{}", isa.name())
        });
    }

    #[test]
    fn simd64_log2_to_an_ulp() {
        for (lo, hi) in [(0.5, 2.0), (1e-3, 1e3), (0.99, 1.01)] {
            let xs = sweep(lo, hi, 1 << 16);
            each_isa(&xs, log2_on, |isa, ys| {
                // Relative to the result, also near x = 1 where log2 x → 0.
                let worst = xs
                    .iter()
                    .zip(ys)
                    .map(|(x, y)| ulps(*y, x.log2()))
                    .fold(0.0, f64::max);
                eprintln!("log2 {} on [{lo}, {hi}]: {worst:.2} ulp", isa.name());
                assert!(worst < 3.0, "log2 {}: {worst} ulp", isa.name());
            });
        }
        let xs = [1.0, 2.0, 0.25, 1024.0];
        each_isa(&xs, log2_on, |isa, ys| {
            assert_eq!(ys, &[0.0, 1.0, -2.0, 10.0], "{}", isa.name())
        });
    }

    #[test]
    fn simd64_rsqrt_to_an_ulp() {
        let mut xs = sweep(1e-8, 4.0, 1 << 16);
        xs.extend(sweep(1e-20, 1e-8, 1 << 12));
        each_isa(&xs, rsqrt_on, |isa, ys| {
            let worst = xs
                .iter()
                .zip(ys)
                .map(|(x, y)| ulps(*y, 1.0 / x.sqrt()))
                .fold(0.0, f64::max);
            eprintln!("rsqrt {}: {worst:.2} ulp", isa.name());
            assert!(worst < 1.5, "rsqrt {}: {worst} ulp", isa.name());
        });
    }
}
