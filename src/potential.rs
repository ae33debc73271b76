//! The pair potentials of the paper, defined once.
//!
//! Every potential is V(r) = c · r^(−α) · e^(−β r) with r the Euclidean chord:
//!
//! | kind | c | β | paper |
//! | --- | --- | --- | --- |
//! | V1 | 1 | 0 | r^−α (Coulomb: α = 1; Riesz s-energy: α = s) |
//! | Riesz, −2 < s < 0 | −1 | 0 | −r^|s| (maximising Σ r^|s| is minimising this) |
//! | V2 | 1 | 1/r0 | e^(−r/r0) r^−α |
//! | V3 | r0^α | 0 | (r0/r)^α |
//! | V4 | r0^α | 1/r0 | (r0/r)^α e^(−r/r0) |
//!
//! with r0 = √(16η/N), η = π/√12 (the hexagonal nearest-neighbour distance) unless given.
//! dV/dr = −V (α/r + β). The f64 reference evaluates [`Potential::value_slope`]; the fast
//! CPU and WGSL kernels evaluate the same V in the scaled form of [`Scaled`], and a test
//! holds the forms equal.

use crate::error::PotentialError;
use std::fmt;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum Kind {
    /// r^−α
    V1,
    /// e^(−r/r0) r^−α
    V2,
    /// (r0/r)^α
    V3,
    /// (r0/r)^α e^(−r/r0)
    V4,
    /// 1/r: V1 with α = 1
    Coulomb,
    /// r^−s: V1 with α = s (the exponent s is the potential's α)
    Riesz,
}

impl fmt::Display for Kind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = match self {
            Kind::V1 => "v1",
            Kind::V2 => "v2",
            Kind::V3 => "v3",
            Kind::V4 => "v4",
            Kind::Coulomb => "coulomb",
            Kind::Riesz => "riesz",
        };
        f.write_str(s)
    }
}

/// α when none is given for V1–V4: the paper's best (LP + GD with V3, α = 7).
pub const DEFAULT_ALPHA: f64 = 7.0;

/// η = π/√12, the packing density of the hexagonal lattice.
pub const ETA: f64 = 0.906_899_682_117_108_9;

/// r0 = √(16η/N): the nearest-neighbour distance of a hexagonal packing of N points.
pub fn default_r0(n: usize) -> f64 {
    (16.0 * ETA / n as f64).sqrt()
}

#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Potential {
    pub kind: Kind,
    pub alpha: f64,
    pub r0: f64,
}

/// V = scale · (unit/r)^α · e^(−β r): the form the f32 kernels use. `unit` is the power of
/// two nearest r0, so (unit/r)^α stays near 1 for any N and α (f32 keeps its range) and
/// multiplying by it is exact (no rounding amplified by α); `scale` = c·unit^(−α) is applied
/// in f64.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scaled {
    pub scale: f64,
    pub unit: f64,
    pub alpha: f64,
    pub beta: f64,
    /// α as an integer when it is one (≤ 64): kernels then multiply instead of calling pow.
    pub int_alpha: Option<u32>,
    /// The kernels' w carries a factor 2^(−shift) (an integer, 0 unless chosen by
    /// [`Potential::scaled_with`]) and `scale` the 2^shift: at large α the terms
    /// (unit/r)^α leave f32's (or, far enough, f64's) range where V itself does not.
    pub shift: f64,
}

impl Potential {
    /// `alpha` (default 7 for V1–V4, the paper's best; required for Riesz) must be finite
    /// and > 0; `r0` (default √(16η/N)) finite and > 0. Coulomb fixes α = 1 and rejects any
    /// other `alpha`.
    pub fn new(
        kind: Kind,
        alpha: Option<f64>,
        r0: Option<f64>,
        n: usize,
    ) -> Result<Potential, PotentialError> {
        let alpha = match (kind, alpha) {
            (Kind::Coulomb, None) => 1.0,
            (Kind::Coulomb, Some(1.0)) => 1.0,
            (Kind::Coulomb, Some(a)) => return Err(PotentialError::CoulombAlpha(a)),
            (_, Some(a)) => a,
            (Kind::Riesz, None) => return Err(PotentialError::RieszNeedsAlpha),
            // The paper's best exponent.
            (_, None) => DEFAULT_ALPHA,
        };
        // Riesz s < 0: V = −r^|s|, so every evaluator minimises −Σ r^|s|. Below s = −2 the
        // maximisers degenerate (s = −2: any set with centroid 0; s < −2: two antipodal
        // clusters), and s = 0 (the log energy) is not of the form c·r^−α.
        let riesz_negative = kind == Kind::Riesz && alpha > -2.0 && alpha < 0.0;
        if !(alpha.is_finite() && alpha > 0.0 || riesz_negative) {
            return Err(if kind == Kind::Riesz {
                PotentialError::RieszS(alpha)
            } else {
                PotentialError::Alpha(alpha)
            });
        }
        let r0 = match r0 {
            Some(r) if !(r.is_finite() && r > 0.0) => return Err(PotentialError::R0(r)),
            Some(r) => r,
            None if n == 0 => return Err(PotentialError::NoPoints),
            None => default_r0(n),
        };
        Ok(Potential { kind, alpha, r0 })
    }

    pub fn coulomb() -> Potential {
        Potential {
            kind: Kind::Coulomb,
            alpha: 1.0,
            r0: 1.0,
        }
    }

    /// β of V = c · r^(−α) · e^(−β r): 1/r0 for V2 and V4, else 0.
    pub fn beta(&self) -> f64 {
        self.c_beta().1
    }

    /// (c, β) of V = c · r^(−α) · e^(−β r).
    fn c_beta(&self) -> (f64, f64) {
        match self.kind {
            Kind::Riesz if self.alpha < 0.0 => (-1.0, 0.0),
            Kind::V1 | Kind::Coulomb | Kind::Riesz => (1.0, 0.0),
            Kind::V2 => (1.0, 1.0 / self.r0),
            Kind::V3 => (self.r0.powf(self.alpha), 0.0),
            Kind::V4 => (self.r0.powf(self.alpha), 1.0 / self.r0),
        }
    }

    fn int_alpha(&self) -> Option<u32> {
        (self.alpha.fract() == 0.0 && self.alpha > 0.0 && self.alpha <= 64.0)
            .then_some(self.alpha as u32)
    }

    /// The constants of V = c · r^(−α) · e^(−β r), worked out once: what per-pair loops use.
    pub fn pair(&self) -> Pair {
        let (_, beta) = self.c_beta();
        Pair {
            sign: self.c_sign(),
            unit: self.c_unit(),
            beta,
            alpha: self.alpha,
            int_alpha: self.int_alpha().map(|k| k as i32),
        }
    }

    /// The sign of c: −1 for Riesz s < 0 (−Σ r^|s| is minimised), else +1.
    fn c_sign(&self) -> f64 {
        self.c_beta().0.signum()
    }

    /// u with |c| = u^α: r0 for V3 and V4, 1 otherwise. V = ±(u/r)^α·e^(−βr) is evaluated in
    /// that form: c = r0^α alone underflows to 0 for large α (0.1^400 < 1e-308) while
    /// r^−α overflows, and their product, a finite number, came out NaN.
    fn c_unit(&self) -> f64 {
        match self.kind {
            Kind::V3 | Kind::V4 => self.r0,
            _ => 1.0,
        }
    }

    /// The shift for the f64 kernels' general-α path: 0 while c·unit^(−α) lies within
    /// 2^±64 (every α ≤ 128: their bits stay as they were), else its −log2 rounded, so that
    /// the kernel's w is V itself (up to a factor in [2^−½, 2^½]) and its sums overflow only
    /// where V's do. Without it (unit/r)^α is V·unit^α/c: V3 with α = 1000 and
    /// r0/unit = 0.71 put 1.4^1000 ≈ 1e150 into every term, and energies above ~1e158
    /// overflowed.
    pub fn f64_shift(&self) -> f64 {
        let unit = self.r0.log2().round().exp2();
        let l = self.alpha * (self.c_unit() / unit).log2();
        if l.abs() <= 64.0 {
            0.0
        } else {
            -l.round()
        }
    }

    /// V(r) and dV/dr in f64 (for one-off values; loops take [`Potential::pair`] once).
    pub fn value_slope(&self, r: f64) -> (f64, f64) {
        self.pair().value_slope(r)
    }

    pub fn value(&self, r: f64) -> f64 {
        self.value_slope(r).0
    }

    pub fn scaled(&self) -> Scaled {
        self.scaled_with(0.0)
    }

    /// The scaled form with w = (unit/r)^α·2^(−shift)·e^(−βr) and scale = c·unit^(−α)·2^shift
    /// (`shift` an integer; see [`Scaled::f32_shift`] and [`Scaled::f64_shift`]).
    pub fn scaled_with(&self, shift: f64) -> Scaled {
        debug_assert!(shift.fract() == 0.0, "the shift is an integer");
        let (_, beta) = self.c_beta();
        let unit = self.r0.log2().round().exp2();
        // c·unit^(−α) = (u/unit)^α with c = u^α: one power of a number near 1 (or of a
        // power of two), which neither underflows nor overflows where the product does.
        let ratio = self.c_unit() / unit;
        let mut scale = ratio.powf(self.alpha);
        if shift != 0.0 {
            let s = scale * shift.exp2();
            // Where the power alone leaves f64's range, one exp2 of the summed logarithms.
            scale = if s.is_finite() && s > 0.0 {
                s
            } else {
                (self.alpha * ratio.log2() + shift).exp2()
            };
        }
        Scaled {
            scale: self.c_sign() * scale,
            unit,
            alpha: self.alpha,
            beta,
            int_alpha: self.int_alpha(),
            shift,
        }
    }
}

/// V = c · r^(−α) · e^(−β r) with its constants precomputed: the reference definition,
/// evaluated as (u/r)^α·e^(−βr) with c = u^α (see `Potential::c_unit`), so that every term an
/// f64 can hold is computed, whatever α.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pair {
    /// The sign of c (−1 for Riesz s < 0).
    sign: f64,
    unit: f64,
    beta: f64,
    alpha: f64,
    int_alpha: Option<i32>,
}

impl Pair {
    /// V(r) and dV/dr = −V (α/r + β), in f64.
    #[inline]
    pub fn value_slope(&self, r: f64) -> (f64, f64) {
        let q = self.unit / r;
        let p = match self.int_alpha {
            Some(k) if self.unit == 1.0 => r.recip().powi(k),
            Some(k) => q.powi(k),
            None => q.powf(self.alpha),
        };
        let v = if self.beta == 0.0 {
            p
        } else {
            let e = (-self.beta * r).exp();
            if !(p.is_infinite() || (e == 0.0 && p > 1.0)) {
                p * e
            } else {
                // (u/r)^α overflowed or e^(−βr) underflowed where their product need not:
                // one exponential of the summed logarithms.
                (self.alpha * q.ln() - self.beta * r).exp()
            }
        };
        let v = self.sign * v;
        (v, -v * (self.alpha / r + self.beta))
    }

    #[inline]
    pub fn value(&self, r: f64) -> f64 {
        self.value_slope(r).0
    }
}

/// Where a smooth truncation starts, as a fraction of rc: V·S with S falling from 1 at
/// rs = this·rc to 0 at rc. A wide, smooth switch lets the truncated sums of a near-uniform
/// set cancel far better than a hard cut (whose ragged edge of pairs gives a
/// random-walk-like error); pairs below rs are exact.
pub const SWITCH_START: f64 = 0.7;

/// A smooth truncation of a potential: V_c(r) = V(r)·S(r), with S = 1 up to `rs`, 0 from
/// `rc`, and a C³ polynomial step between. Energy and gradient of V_c are those of one
/// function (what L-BFGS's line search and GD's acceptance need); a hard cut would make the
/// energy jump as pairs cross rc.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Cutoff {
    /// The cutoff chord: pairs at r ≥ rc contribute nothing.
    pub rc: f64,
    /// Where the switch starts.
    pub rs: f64,
}

impl Cutoff {
    /// The switch over [SWITCH_START·rc, rc] (rc a finite chord > 0, checked by the caller).
    pub fn new(rc: f64) -> Cutoff {
        Cutoff {
            rc,
            rs: SWITCH_START * rc,
        }
    }

    /// S(r) and dS/dr: S = 1 − t⁴(35 − 84t + 70t² − 20t³), t = (r − rs)/(rc − rs), so
    /// dS/dr = −140 t³(1 − t)³/(rc − rs): its first three derivatives vanish at both ends.
    #[inline]
    pub fn switch(&self, r: f64) -> (f64, f64) {
        if r <= self.rs {
            return (1.0, 0.0);
        }
        if r >= self.rc {
            return (0.0, 0.0);
        }
        let w = self.rc - self.rs;
        let t = (r - self.rs) / w;
        let t3 = t * t * t;
        let u = 1.0 - t;
        let s = 1.0 - t3 * t * (35.0 + t * (-84.0 + t * (70.0 - 20.0 * t)));
        (s, -140.0 * t3 * u * u * u / w)
    }

    /// V_c(r) and dV_c/dr.
    #[inline]
    pub fn value_slope(&self, pair: &Pair, r: f64) -> (f64, f64) {
        let (v, dv) = pair.value_slope(r);
        let (s, ds) = self.switch(r);
        (v * s, dv * s + v * ds)
    }

    /// The continuum tails of a uniform density, u = V − V_c: (∫ u·r dr, ∫ u'·(r/2)·r dr)
    /// over [rs, 2], by Simpson's rule in ln r on [rs, rc] and [rc, 2] apart (the switch
    /// ends at rc). N uniform points have N(N−1)/4 · r dr unordered pairs at chord r, so the
    /// energy tail is N(N−1)/4 times the first; a point's radial gradient tail (the outward
    /// component of (x_i − x_j)/r is r/2) is (N−1)/2 times the second.
    pub fn tail_integrals(&self, pot: &Potential) -> (f64, f64) {
        let pair = pot.pair();
        let f = |r: f64| {
            let (v, dv) = pair.value_slope(r);
            let (s, ds) = self.switch(r);
            let (u, du) = (v * (1.0 - s), dv * (1.0 - s) - v * ds);
            // dr = r d(ln r)
            (u * r * r, du * 0.5 * r * r * r)
        };
        let simpson = |a: f64, b: f64| -> (f64, f64) {
            if b <= a {
                return (0.0, 0.0);
            }
            const K: usize = 4096;
            let (la, lb) = (a.ln(), b.ln());
            let h = (lb - la) / K as f64;
            let (mut e, mut g) = (0.0, 0.0);
            for k in 0..=K {
                let w = if k == 0 || k == K {
                    1.0
                } else if k % 2 == 1 {
                    4.0
                } else {
                    2.0
                };
                let (fe, fg) = f((la + k as f64 * h).exp());
                e += w * fe;
                g += w * fg;
            }
            (e * h / 3.0, g * h / 3.0)
        };
        let (a, b) = (self.rs.min(2.0), self.rc.min(2.0));
        let (e1, g1) = simpson(a, b);
        let (e2, g2) = simpson(b, 2.0);
        (e1 + e2, g1 + g2)
    }
}

/// The potential's constants as the f32 kernels take them, packed once for the CPU SIMD
/// kernel and the WGSL `PotParams` (a test holds the two layouts equal). Both kernels sum
/// w = (unit/r)^α·e^(−βr) and s = w·(α/r² + β/r) when β ≠ 0, or s = w/r² when β = 0 (the
/// constant α is then applied once, by [`Scaled::grad_factor`], instead of once per pair).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct F32Params {
    pub unit: f32,
    pub alpha: f32,
    pub beta: f32,
    /// −β·log2(e), for e^(−βr) = 2^(r·this)
    pub beta_log2e: f32,
    /// α when it is an integer (1..=64), else 0: integer powers multiply instead of exp2/log2.
    pub int_alpha: u32,
    /// 1 when β ≠ 0.
    pub use_exp: u32,
    /// w carries 2^(−shift) (0 on the integer-α path, see [`Scaled::f32_shift`]).
    pub shift: f32,
    pub _pad: u32,
}

impl Scaled {
    pub fn f32_params(&self) -> F32Params {
        F32Params {
            unit: self.unit as f32,
            alpha: self.alpha as f32,
            beta: self.beta as f32,
            beta_log2e: (-self.beta * std::f64::consts::LOG2_E) as f32,
            int_alpha: self.int_alpha.unwrap_or(0),
            use_exp: (self.beta != 0.0) as u32,
            shift: self.shift as f32,
            _pad: 0,
        }
    }

    /// The shift for the f32 kernels at a point set whose closest pair is `r_min` apart:
    /// the largest w, (unit/r_min)^α·e^(−β·r_min), is brought to [1, 2) when it lies outside
    /// 2^±40 (f32 holds 2^±126; the sums of N² terms and the 1/r² of the gradient need the
    /// rest), else 0, so that moderate α keeps its bits. Terms 2^126 below the largest
    /// underflow to 0, which is below f32's resolution of their sum. (A shifted integer α
    /// runs on the exp2 path: the integer path has no shift.)
    pub fn f32_shift(&self, r_min: f64) -> f64 {
        if self.alpha <= 0.0 || !(r_min > 0.0 && r_min.is_finite()) {
            return 0.0;
        }
        let top =
            self.alpha * (self.unit / r_min).log2() - self.beta * r_min * std::f64::consts::LOG2_E;
        if top.abs() > 40.0 {
            top.floor()
        } else {
            0.0
        }
    }

    /// ∇_i E = grad_factor · Σ_j s_ij (x_i − x_j) for the kernels' s (see [`F32Params`]).
    pub fn grad_factor(&self) -> f64 {
        if self.beta != 0.0 {
            -self.scale
        } else {
            -self.scale * self.alpha
        }
    }

    /// V and dV/dr/r from the scaled form, in f64 (what the f32 kernels approximate).
    pub fn value_slope_over_r(&self, r: f64) -> (f64, f64) {
        let p = if self.shift == 0.0 {
            (self.unit / r).powf(self.alpha)
        } else {
            (self.alpha * (self.unit / r).log2() - self.shift).exp2()
        };
        let w = p * (-self.beta * r).exp();
        let v = self.scale * w;
        (v, -v * (self.alpha / (r * r) + self.beta / r))
    }
}

impl fmt::Display for Potential {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.kind {
            Kind::Coulomb => write!(f, "coulomb"),
            Kind::V1 | Kind::Riesz => write!(f, "{} α={}", self.kind, self.alpha),
            _ => write!(f, "{} α={} r0={:.6}", self.kind, self.alpha, self.r0),
        }
    }
}
