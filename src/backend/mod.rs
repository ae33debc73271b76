//! Backends compute the energy E = Σ_{i<j} V(r_ij) of a point set and its gradient.
//! `cpu-f64` is the reference; `cpu` is the fast vectorized path; `gpu` runs WGSL on wgpu.

pub mod cpu;
pub mod gpu;
pub mod reference;
pub mod simd;

use crate::potential::Potential;

/// Energy and gradient of a point set: what every optimizer needs.
pub trait Backend {
    /// What runs: "cpu-f64", "cpu (avx512)", "gpu (NVIDIA H100)".
    fn name(&self) -> String;
    /// E = Σ_{i<j} V(|x_i − x_j|) at the unit vectors `x` (flat, 3N) and its Euclidean
    /// gradient, written to `grad` (3N).
    fn energy_grad(&mut self, x: &[f64], grad: &mut [f64]) -> anyhow::Result<f64>;
    /// Relative rounding level of the energies and gradients this backend returns.
    fn precision(&self) -> f64;
    /// Seconds of one energy+gradient kernel on `x` by device timestamps, where the backend
    /// has them (GPU adapters with timestamp queries); None means: time it by the wall clock.
    fn kernel_seconds(&mut self, _x: &[f64]) -> anyhow::Result<Option<f64>> {
        Ok(None)
    }
    /// Whether [`Backend::gd_engine`] runs GD with the points kept on the device.
    fn has_gd_engine(&self) -> bool {
        false
    }
    /// A gradient-descent engine that keeps the points on the device (GPU backends).
    fn gd_engine(
        &mut self,
        _start: &[f64],
    ) -> anyhow::Result<Box<dyn crate::optimize::gd::GdEngine + '_>> {
        anyhow::bail!("{} has no device GD engine", self.name())
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum BackendKind {
    /// A hardware GPU when one is present, else `cpu`.
    Auto,
    /// Fast mixed precision: f32 pair terms (double-f32 coordinate differences), f64 sums,
    /// AVX-512 / AVX2 / portable SIMD chosen at run time, all cores.
    Cpu,
    /// The f64 reference, with compensated sums.
    CpuF64,
    /// WGSL compute shaders through wgpu (any adapter, lavapipe included).
    Gpu,
}

/// Builds the backend for `kind` and potential `pot`.
pub fn make(kind: BackendKind, pot: Potential) -> anyhow::Result<Box<dyn Backend>> {
    make_on(kind, pot, None)
}

/// As [`make`], with the GPU adapter chosen by name (`--adapter`).
pub fn make_on(
    kind: BackendKind,
    pot: Potential,
    adapter: Option<&str>,
) -> anyhow::Result<Box<dyn Backend>> {
    Ok(match kind {
        BackendKind::Auto if adapter.is_some() => Box::new(gpu::GpuBackend::new(pot, adapter)?),
        // A hardware GPU if one is found (adapters are enumerated once), else the fast CPU path.
        BackendKind::Auto => match gpu::pick_adapter(None, true) {
            Ok(a) => Box::new(gpu::GpuBackend::on(pot, &a)?),
            Err(_) => Box::new(cpu::Fast::new(pot)),
        },
        BackendKind::Cpu => Box::new(cpu::Fast::new(pot)),
        BackendKind::CpuF64 => Box::new(reference::Reference::new(pot)),
        BackendKind::Gpu => Box::new(gpu::GpuBackend::new(pot, adapter)?),
    })
}

/// Neumaier's compensated sum.
#[derive(Clone, Copy, Default, Debug)]
pub struct KahanSum {
    sum: f64,
    c: f64,
}

impl KahanSum {
    #[inline]
    pub fn add(&mut self, x: f64) {
        let t = self.sum + x;
        if self.sum.abs() >= x.abs() {
            self.c += (self.sum - t) + x;
        } else {
            self.c += (x - t) + self.sum;
        }
        self.sum = t;
    }
    pub fn value(&self) -> f64 {
        self.sum + self.c
    }
}

impl std::iter::Sum<f64> for KahanSum {
    fn sum<I: Iterator<Item = f64>>(iter: I) -> Self {
        let mut k = KahanSum::default();
        iter.for_each(|x| k.add(x));
        k
    }
}
