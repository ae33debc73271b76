//! `cpu-f64-simd`: the fast f64 backend, every pair term in f64 on SIMD lanes (kernel in
//! [`kernel::allpairs_f64`](super::kernel::allpairs_f64)). It matches the scalar `reference` to ~1e-15 at ~10× its speed, and
//! is what mixed-precision runs finish in once the f32 kernels stop resolving progress.

use super::kernel::{allpairs_f64, Isa};
use super::{Backend, Precision};
use crate::error::{Error, Result};
use crate::potential::Potential;

pub struct CpuF64Simd {
    pot: Potential,
    isa: Isa,
    stop: crate::stop::StopFlag,
}

impl CpuF64Simd {
    pub fn new(pot: Potential) -> CpuF64Simd {
        CpuF64Simd {
            pot,
            isa: Isa::detect(),
            stop: Default::default(),
        }
    }

    /// A specific kernel (tests compare them); an error where this CPU cannot run it.
    pub fn with_isa(pot: Potential, isa: Isa) -> Result<CpuF64Simd> {
        if !isa.available() {
            return Err(Error::IsaUnavailable(isa.name()));
        }
        Ok(CpuF64Simd {
            pot,
            isa,
            stop: Default::default(),
        })
    }

    pub fn isa(&self) -> Isa {
        self.isa
    }
}

impl Backend for CpuF64Simd {
    fn name(&self) -> String {
        format!("cpu-f64-simd ({})", self.isa.name())
    }

    fn energy_grad(&mut self, x: &[f64], grad: &mut [f64]) -> Result<f64> {
        allpairs_f64::energy_grad_stoppable(&self.pot, self.isa, x, grad, &self.stop)
            .ok_or(Error::Interrupted)
    }

    fn set_stop(&mut self, stop: crate::stop::StopFlag) {
        self.stop = stop;
    }

    fn stop_flag(&self) -> crate::stop::StopFlag {
        self.stop.clone()
    }

    fn precision(&self) -> f64 {
        // Pair terms to a few ulp, compensated sums (tests/kernel_f64.rs: ≤ 1e-13 vs the reference).
        1e-14
    }

    fn potential(&self) -> Potential {
        self.pot
    }

    fn pair_precision(&self) -> Precision {
        Precision::F64
    }
}
