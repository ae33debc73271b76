//! The CPU pair kernels, gathered: one instruction-set choice ([`Isa`], detected at run
//! time, never from the build machine's flags), one lane trait over the scalar type
//! ([`lanes::Lanes`], with the f32 and f64 math on top), one dispatch ([`multiversion!`]),
//! and one file per kernel.
//!
//! | kernel | file | backend |
//! | --- | --- | --- |
//! | all pairs, f32 pair terms (double-f32 coordinates), f64 sums | [`allpairs_f32`] | `cpu` ([`CpuF32`](super::cpu_f32::CpuF32)) |
//! | all pairs, f64 | [`allpairs_f64`] | `cpu-f64-simd` ([`CpuF64Simd`](super::cpu_f64_simd::CpuF64Simd)), the far field's near field |
//! | cluster pairs within a cutoff, f64 | [`clusters_f64`] | `cpu-f64-cutoff` ([`CutoffBackend`](super::cutoff::CutoffBackend)) |
//!
//! The math differs between the precisions (double-f32 coordinates and flushed partial
//! sums in f32; ulp-accurate exp2/log2/rsqrt in f64), the structure does not: each kernel is
//! a generic function over [`lanes::Lanes`] monomorphized per integer exponent
//! ([`by_int_alpha!`]) and compiled once per ISA.

#![allow(clippy::missing_safety_doc, clippy::needless_range_loop)]

pub mod allpairs_f32;
pub mod allpairs_f64;
pub mod clusters_f64;
pub mod lanes;
pub mod lanes32;
pub mod lanes64;

/// The SIMD instruction set a kernel is compiled for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isa {
    Avx512,
    Avx2,
    Portable,
}

impl Isa {
    /// Every kernel variant, widest first (tests compare them).
    pub const ALL: [Isa; 3] = [Isa::Avx512, Isa::Avx2, Isa::Portable];

    /// The widest kernel this CPU runs.
    pub fn detect() -> Isa {
        Isa::ALL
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

/// Defines a safe `fn $name(isa: Isa, args…)` whose `$body` is compiled once per ISA, with
/// that ISA's target features (so the `#[inline(always)]` lane code inside becomes its
/// instructions), and chosen by `isa` at run time. With `lanes $L in $module`, `$L` names
/// the ISA's lane type in `$module` ([`lanes32`] or [`lanes64`]) inside the body.
/// Panics where `isa` is not available on this CPU.
macro_rules! multiversion {
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)?
        $(, lanes $L:ident in $module:ident)?
        $body:block
    ) => {
        $(#[$meta])*
        #[allow(clippy::too_many_arguments)]
        $vis fn $name(isa: $crate::backend::kernel::Isa, $($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx512f")]
            #[allow(clippy::too_many_arguments)]
            unsafe fn avx512($($arg: $ty),*) $(-> $ret)? {
                $(#[allow(dead_code)] type $L = $module::Avx512;)?
                $body
            }
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2,fma")]
            #[allow(clippy::too_many_arguments)]
            unsafe fn avx2($($arg: $ty),*) $(-> $ret)? {
                $(#[allow(dead_code)] type $L = $module::Avx2;)?
                $body
            }
            #[allow(clippy::too_many_arguments)]
            unsafe fn portable($($arg: $ty),*) $(-> $ret)? {
                $(#[allow(dead_code)] type $L = $module::Portable;)?
                $body
            }
            assert!(isa.available(), "{} is not available on this CPU", isa.name());
            // SAFETY: the CPU has the features of the variant called (asserted above).
            unsafe {
                match isa {
                    #[cfg(target_arch = "x86_64")]
                    $crate::backend::kernel::Isa::Avx512 => avx512($($arg),*),
                    #[cfg(target_arch = "x86_64")]
                    $crate::backend::kernel::Isa::Avx2 => avx2($($arg),*),
                    _ => portable($($arg),*),
                }
            }
        }
    };
}
pub(crate) use multiversion;

/// The integer exponents with a kernel of their own (the power unrolls to a few
/// multiplies); others go through exp2/log2.
pub const MAX_INT_ALPHA: u32 = 12;

/// `$go!(A)` with A the literal of `$a` when 1 ≤ `$a` ≤ [`MAX_INT_ALPHA`], else `$go!(0)`:
/// one monomorphized kernel per integer exponent.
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
pub(crate) use by_int_alpha;

/// y^A (A ≥ 1) from y and y² by square-and-multiply, unrolled at compile time.
#[inline(always)]
pub(crate) unsafe fn pow_int<L: lanes::Lanes, const A: u32>(y: L, y2: L) -> L {
    let mut p = y;
    let (mut base, mut e) = (y2, A >> 1);
    // While p is still the identity (even A), the first factor replaces it: no multiply by 1.
    let mut first = A & 1 == 0;
    while e > 0 {
        if e & 1 == 1 {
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
