//! `cpu`: mixed precision on the CPU, the f32 all-pairs kernel
//! ([`allpairs_f32`]: f32 pair terms on double-f32 coordinates, f64 sums) on the widest ISA
//! this CPU has, all cores. Where f32's range is exceeded the evaluation is done in f64.

use super::kernel::{allpairs_f32, Isa};
use super::{Backend, Precision};
use crate::error::{Error, Result};
use crate::potential::{Potential, Scaled};

pub struct CpuF32 {
    pub pot: Potential,
    isa: Isa,
    warned: bool,
    /// Evaluations handed to the f64 reference because f32's range was exceeded.
    fallbacks: usize,
    stop: crate::stop::StopFlag,
}

impl CpuF32 {
    pub fn new(pot: Potential) -> CpuF32 {
        CpuF32::with_isa(pot, Isa::detect()).expect("the detected kernel is available")
    }

    /// A specific kernel (tests compare them); an error where this CPU cannot run it.
    pub fn with_isa(pot: Potential, isa: Isa) -> Result<CpuF32> {
        if !isa.available() {
            return Err(Error::IsaUnavailable(isa.name()));
        }
        Ok(CpuF32 {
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

impl Backend for CpuF32 {
    fn name(&self) -> String {
        format!("cpu ({})", self.isa.name())
    }

    fn energy_grad(&mut self, x: &[f64], grad: &mut [f64]) -> Result<f64> {
        let sc = scaled_at(&self.pot, x);
        let (g_sum, e_sum) = allpairs_f32::sums(self.isa, sc.f32_params(), x, &self.stop)
            .ok_or(crate::error::Error::Interrupted)?;
        let gf = sc.grad_factor();
        for (g, s) in grad.iter_mut().zip(&g_sum) {
            *g = gf * s;
        }
        let e = sc.scale * e_sum;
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
        super::reference::CpuF64Scalar::new(self.pot).energy_grad(x, grad)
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
