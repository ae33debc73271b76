//! `cpu`: the fast backend. Pair terms in f32 SIMD lanes, coordinates as double-f32
//! (hi + lo) so that differences of nearby points keep f64-like accuracy, row sums flushed
//! to f64 every block, rows spread over all cores with rayon. The kernel for AVX-512,
//! AVX2+FMA or portable lanes is picked at run time.

use super::simd::{Lanes, Portable};
use super::{Backend, KahanSum};
use crate::potential::{Potential, Scaled};
use rayon::prelude::*;

/// j-points per f32 partial sum before it is added into f64.
const BLOCK: usize = 512;
/// Rows per rayon task.
const ROWS_PER_TASK: usize = 32;
/// Coordinate of the padding points.
const PAD: f32 = 1e3;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isa {
    Avx512,
    Avx2,
    Portable,
}

impl Isa {
    pub fn detect() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            if std::env::var_os("UNISPHERE_NO_AVX512").is_none()
                && is_x86_feature_detected!("avx512f")
            {
                return Isa::Avx512;
            }
            if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
                return Isa::Avx2;
            }
        }
        Isa::Portable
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
                let v = x[3 * i + k];
                let h = v as f32;
                hi[k][i] = h;
                lo[k][i] = (v - h as f64) as f32;
            }
        }
        Soa { n, hi, lo }
    }
}

/// Kernel constants in f32. The kernel sums w = (r0/r)^α·e^(−βr) and w·(α/r² + β/r)
/// (values near 1 for any N, so f32 keeps its range); the factor `scale` of V and the sign
/// are applied in f64 afterwards.
#[derive(Clone, Copy)]
struct Consts {
    r0: f32,
    alpha: f32,
    beta: f32,
    /// −β·log2(e), for e^(−βr) = 2^(r·this)
    beta_log2e: f32,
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

/// Accumulators of one row over one block, in f32 lanes.
struct Acc<L> {
    e: L,
    g: [L; 3],
}

/// One vector of j's against row i. `MASKED` drops lanes outside 0 < r² < 4.5 (the self
/// pair and the padding); only the vectors that hold them pay for it.
#[inline(always)]
unsafe fn pairs<L: Lanes, const EXP: bool, const A: u32, const MASKED: bool>(
    soa: &Soa,
    k: Consts,
    xi: &[(L, L); 3],
    j: usize,
    acc: &mut Acc<L>,
) {
    let d = |c: usize| {
        let h = L::sub(xi[c].0, L::load(soa.hi[c].as_ptr().add(j)));
        L::add(h, L::sub(xi[c].1, L::load(soa.lo[c].as_ptr().add(j))))
    };
    let (dx, dy, dz) = (d(0), d(1), d(2));
    let r2 = L::fma(dx, dx, L::fma(dy, dy, L::mul(dz, dz)));
    let y = L::rsqrt(if MASKED {
        L::keep_between(r2, L::splat(1e-30), L::splat(4.5), r2)
    } else {
        r2
    });
    let y2 = L::mul(y, y);
    let q = L::mul(L::splat(k.r0), y);
    let mut w = if A > 0 {
        pow_int::<L, A>(q, L::mul(q, q))
    } else {
        // (r0/r)^α = 2^(α·log2 q)
        L::exp2(L::mul(L::splat(k.alpha), L::log2(q)))
    };
    let s = if EXP {
        let r = L::mul(r2, y);
        w = L::mul(w, L::exp2(L::mul(r, L::splat(k.beta_log2e))));
        L::mul(
            w,
            L::fma(L::splat(k.alpha), y2, L::mul(L::splat(k.beta), y)),
        )
    } else {
        L::mul(w, y2)
    };
    let (w, s) = if MASKED {
        (
            L::keep_between(r2, L::splat(1e-30), L::splat(4.5), w),
            L::keep_between(r2, L::splat(1e-30), L::splat(4.5), s),
        )
    } else {
        (w, s)
    };
    acc.e = L::add(acc.e, w);
    acc.g[0] = L::fma(s, dx, acc.g[0]);
    acc.g[1] = L::fma(s, dy, acc.g[1]);
    acc.g[2] = L::fma(s, dz, acc.g[2]);
}

/// Rows `first..first + energy.len()` of the all-pairs sum: writes each row's Σ w and
/// Σ s·(x_i − x_j) (before the f64 factors). Blocks of j are the outer loop so that each
/// block is read from L1 by every row of the task, not from L2 once per row.
#[inline(always)]
unsafe fn rows<L: Lanes, const EXP: bool, const A: u32>(
    soa: &Soa,
    k: Consts,
    first: usize,
    grad: &mut [f64],
    energy: &mut [f64],
) {
    let padded = soa.hi[0].len();
    // The last vector holding a real point; vectors past it are all padding.
    let last = (soa.n - 1) / L::N * L::N;
    energy.fill(0.0);
    grad.fill(0.0);
    for block in (0..padded).step_by(BLOCK) {
        for (local, e_out) in energy.iter_mut().enumerate() {
            let i = first + local;
            let xi = [0, 1, 2].map(|c| (L::splat(soa.hi[c][i]), L::splat(soa.lo[c][i])));
            let own = i / L::N * L::N;
            let mut acc = Acc {
                e: L::splat(0.0),
                g: [L::splat(0.0); 3],
            };
            let mut j = block;
            while j < block + BLOCK {
                if j == own || j >= last {
                    if j <= last {
                        pairs::<L, EXP, A, true>(soa, k, &xi, j, &mut acc);
                    }
                } else {
                    pairs::<L, EXP, A, false>(soa, k, &xi, j, &mut acc);
                }
                j += L::N;
            }
            *e_out += L::sum(acc.e) as f64;
            for c in 0..3 {
                grad[3 * local + c] += L::sum(acc.g[c]) as f64;
            }
        }
    }
}

macro_rules! entry {
    ($name:ident, $lanes:ty, $($feature:literal)?) => {
        $(#[target_feature(enable = $feature)])?
        unsafe fn $name(soa: &Soa, k: Consts, exp: bool, int_alpha: u32, first: usize, grad: &mut [f64], energy: &mut [f64]) {
            macro_rules! go {
                ($a:literal) => {
                    if exp {
                        rows::<$lanes, true, $a>(soa, k, first, grad, energy)
                    } else {
                        rows::<$lanes, false, $a>(soa, k, first, grad, energy)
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
entry!(rows_avx512, super::simd::Avx512, "avx512f");
#[cfg(target_arch = "x86_64")]
entry!(rows_avx2, super::simd::Avx2, "avx2,fma");
entry!(rows_portable, Portable,);

pub struct Fast {
    pub pot: Potential,
    scaled: Scaled,
    isa: Isa,
    warned: bool,
}

impl Fast {
    pub fn new(pot: Potential) -> Fast {
        Fast::with_isa(pot, Isa::detect())
    }

    /// A specific kernel (tests compare them); falls back to portable if unsupported.
    pub fn with_isa(pot: Potential, isa: Isa) -> Fast {
        let isa = match isa {
            Isa::Avx512 | Isa::Avx2 if Isa::detect() == Isa::Portable => Isa::Portable,
            Isa::Avx512 if Isa::detect() == Isa::Avx2 => Isa::Avx2,
            other => other,
        };
        Fast {
            pot,
            scaled: pot.scaled(),
            isa,
            warned: false,
        }
    }

    pub fn isa(&self) -> Isa {
        self.isa
    }
}

impl Backend for Fast {
    fn name(&self) -> String {
        format!("cpu ({})", self.isa.name())
    }

    fn energy_grad(&mut self, x: &[f64], grad: &mut [f64]) -> anyhow::Result<f64> {
        let soa = Soa::new(x);
        let sc = self.scaled;
        let k = Consts {
            r0: sc.r0 as f32,
            alpha: sc.alpha as f32,
            beta: sc.beta as f32,
            beta_log2e: (-sc.beta * std::f64::consts::LOG2_E) as f32,
        };
        let c = sc.scale;
        let int_alpha = sc.int_alpha.filter(|a| INT_ALPHAS.contains(a)).unwrap_or(0);
        let exp = sc.beta != 0.0;
        let mut energy = vec![0.0f64; soa.n];
        let isa = self.isa;
        grad.par_chunks_mut(3 * ROWS_PER_TASK)
            .zip(energy.par_chunks_mut(ROWS_PER_TASK))
            .enumerate()
            .for_each(|(t, (g, e))| {
                let first = t * ROWS_PER_TASK;
                // SAFETY: each entry point runs only when `Isa::detect` found its feature.
                unsafe {
                    match isa {
                        #[cfg(target_arch = "x86_64")]
                        Isa::Avx512 => rows_avx512(&soa, k, exp, int_alpha, first, g, e),
                        #[cfg(target_arch = "x86_64")]
                        Isa::Avx2 => rows_avx2(&soa, k, exp, int_alpha, first, g, e),
                        _ => rows_portable(&soa, k, exp, int_alpha, first, g, e),
                    }
                }
            });
        // dV/dr / r = −c·w·(α/r² + β/r): the non-exponential kernel left out α.
        let gscale = if exp { -c } else { -c * sc.alpha };
        for g in grad.iter_mut() {
            *g *= gscale;
        }
        let e = 0.5 * c * energy.into_iter().sum::<KahanSum>().value();
        if e.is_finite() && grad.iter().all(|g| g.is_finite()) {
            return Ok(e);
        }
        // Pairs so close that (r0/r)^α leaves f32's range: this evaluation needs f64.
        if !self.warned {
            eprintln!(
                "warning: f32 range exceeded (points very close for α = {}); evaluating in f64",
                sc.alpha
            );
            self.warned = true;
        }
        super::reference::Reference::new(self.pot).energy_grad(x, grad)
    }

    fn precision(&self) -> f64 {
        // Pair terms carry ~1e-7·α relative rounding; sums over many pairs average it down.
        1e-7
    }
}
