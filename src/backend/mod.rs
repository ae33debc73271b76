//! Backends compute the energy E = Σ_{i<j} V(r_ij) of a point set and its gradient.
//!
//! | backend | module | pair terms | sum |
//! | --- | --- | --- | --- |
//! | `reference` (alias `cpu-f64`) | [`reference`] ([`CpuF64Scalar`](reference::CpuF64Scalar)) | f64, scalar | all pairs, compensated: the reference |
//! | `cpu-f64-simd` | [`cpu_f64_simd`] on [`kernel::allpairs_f64`] | f64, SIMD lanes | all pairs |
//! | `cpu` | [`cpu_f32`] on [`kernel::allpairs_f32`] | f32 (double-f32 coordinates) | all pairs, finished in f64 |
//! | `gpu` | [`gpu`] (`forces.wgsl`) | f32 | all pairs, finished in f64 |
//! | `cpu-f64-cutoff` | [`cutoff`] on [`clusters`] and [`kernel::clusters_f64`] | f64, SIMD lanes | pairs within rc + tail |
//! | `gpu-cutoff` | [`gpu::cutoff`] (`cells.wgsl`) | f32 | pairs within rc + tail, finished on `cpu-f64-cutoff` |
//! | `cpu-f64-fmm` | [`farfield`] | f64 (near field on SIMD lanes) | fast multipole sum at a tolerance, long range |
//!
//! [`kernel`] gathers the CPU kernels (one ISA choice, one lane trait, one dispatch).
//! [`neighbours`] holds the Verlet lists' staleness test and the closest pair (the cutoff
//! paths sort points into the crate's spatial index, [`crate::grid::CellGrid`]); [`engine`]
//! the gradient-descent engine trait a backend may keep its points on the device with.

pub mod clusters;
pub mod cpu_f32;
pub mod cpu_f64_simd;
pub mod cutoff;
pub mod engine;
pub mod farfield;
#[cfg(feature = "gpu")]
pub mod gpu;
#[cfg(not(feature = "gpu"))]
#[path = "gpu_absent.rs"]
pub mod gpu;
pub mod kernel;
pub mod neighbours;
pub mod reference;
mod tiles;

pub use engine::{Difference, GdEngine, GdState, HostEngine};

use crate::error::Result;
use crate::potential::Potential;

/// Energy and gradient of a point set: what every optimizer needs.
pub trait Backend {
    /// What runs: "reference", "cpu (avx512)", "gpu (NVIDIA H100)".
    fn name(&self) -> String;
    /// E = Σ_{i<j} V(|x_i − x_j|) at the unit vectors `x` (flat, 3N) and its Euclidean
    /// gradient, written to `grad` (3N).
    fn energy_grad(&mut self, x: &[f64], grad: &mut [f64]) -> Result<f64>;
    /// Relative rounding level of the energies and gradients this backend returns: energy
    /// differences smaller than this times |E| are not resolved.
    fn precision(&self) -> f64;
    /// The potential it evaluates.
    fn potential(&self) -> Potential;
    /// What the pair terms are computed in.
    fn pair_precision(&self) -> Precision;
    /// Seconds of one energy+gradient kernel on `x` by device timestamps, where the backend
    /// has them (GPU adapters with timestamp queries); None means: time it by the wall clock.
    fn kernel_seconds(&mut self, _x: &[f64]) -> Result<Option<f64>> {
        Ok(None)
    }
    /// A gradient-descent engine that keeps the points on the device, starting from `start`
    /// (GPU backends); None where GD runs on the host ([`HostEngine`]).
    fn gd_engine(&mut self, _start: &[f64]) -> Option<Result<Box<dyn GdEngine>>> {
        None
    }
    /// The f64 backend that finishes this one's runs where its pair terms are f32: the same
    /// energy function in f64 (all pairs here; a cutoff backend's twin keeps its rc).
    fn f64_twin(&self) -> Result<Box<dyn Backend>> {
        Ok(Box::new(cpu_f64_simd::CpuF64Simd::new(self.potential())))
    }
    /// Hands the backend a stop flag to poll inside long evaluations (between blocks of
    /// pair terms); an evaluation cut short returns [`Error::Interrupted`](crate::Error).
    /// Backends whose evaluations are short ignore it.
    fn set_stop(&mut self, _stop: crate::stop::StopFlag) {}
    /// The flag given to [`Backend::set_stop`] (the optimizer hands it on to the f64 twin).
    fn stop_flag(&self) -> crate::stop::StopFlag {
        crate::stop::StopFlag::never()
    }
}

/// What a backend's pair terms are computed in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    F32,
    F64,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum BackendKind {
    /// A hardware GPU when one is present (f32, finished in f64), else `cpu-f64-simd`.
    Auto,
    /// Fast mixed precision: f32 pair terms (double-f32 coordinate differences), f64 sums,
    /// AVX-512 / AVX2 / portable SIMD chosen at run time, all cores.
    Cpu,
    /// The f64 reference: scalar, compensated sums (also accepted as `cpu-f64`, its old name).
    #[cfg_attr(feature = "cli", value(alias = "cpu-f64"))]
    #[serde(alias = "cpu-f64")]
    Reference,
    /// f64 pair terms on SIMD lanes (AVX-512 / AVX2 / portable), all cores: what `cpu` and
    /// `gpu` runs finish in.
    CpuF64Simd,
    /// WGSL compute shaders through wgpu (any adapter, lavapipe included).
    Gpu,
}

impl BackendKind {
    /// The name the command line and JSON use.
    pub fn name(self) -> &'static str {
        match self {
            BackendKind::Auto => "auto",
            BackendKind::Cpu => "cpu",
            BackendKind::Reference => "reference",
            BackendKind::CpuF64Simd => "cpu-f64-simd",
            BackendKind::Gpu => "gpu",
        }
    }
}

/// Builds the backend for `kind` and potential `pot`, with default GPU options.
pub fn make(kind: BackendKind, pot: Potential) -> Result<Box<dyn Backend>> {
    make_with(kind, pot, &gpu::GpuOptions::default())
}

/// As [`make`], with the GPU adapter and device options given.
pub fn make_with(
    kind: BackendKind,
    pot: Potential,
    gpu_opts: &gpu::GpuOptions,
) -> Result<Box<dyn Backend>> {
    Ok(match kind {
        #[cfg(feature = "gpu")]
        BackendKind::Auto if gpu_opts.adapter.is_some() => {
            Box::new(gpu::GpuBackend::new(pot, gpu_opts)?)
        }
        // A hardware GPU if one is found (adapters are enumerated once), else f64 SIMD on the
        // CPU: it reaches converged minima as fast as the mixed-precision `cpu` path (one f64
        // evaluation costs ~2 f32 ones, and the f32 phase's last steps are wasted at its
        // floor), and f32 rounding breaks the symmetry of symmetric starts (LP: R ≈ 1e-7
        // instead of 1e-11) or tips GD into another basin (PCS). BENCHMARKS.md has numbers.
        #[cfg(feature = "gpu")]
        BackendKind::Auto => match gpu::pick_adapter(gpu_opts, true) {
            Ok(a) => Box::new(gpu::GpuBackend::on(pot, &a, gpu_opts)?),
            Err(_) => Box::new(cpu_f64_simd::CpuF64Simd::new(pot)),
        },
        // Without the GPU backends: an adapter asked for by name is an error, else f64 SIMD.
        #[cfg(not(feature = "gpu"))]
        BackendKind::Auto if gpu_opts.adapter.is_some() => return Err(gpu::not_built()),
        #[cfg(not(feature = "gpu"))]
        BackendKind::Auto => Box::new(cpu_f64_simd::CpuF64Simd::new(pot)),
        BackendKind::Cpu => Box::new(cpu_f32::CpuF32::new(pot)),
        BackendKind::Reference => Box::new(reference::CpuF64Scalar::new(pot)),
        BackendKind::CpuF64Simd => Box::new(cpu_f64_simd::CpuF64Simd::new(pot)),
        #[cfg(feature = "gpu")]
        BackendKind::Gpu => Box::new(gpu::GpuBackend::new(pot, gpu_opts)?),
        #[cfg(not(feature = "gpu"))]
        BackendKind::Gpu => return Err(gpu::not_built()),
    })
}
