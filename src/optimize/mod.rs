//! Optimizers: move points on the sphere downhill in the energy of a [`Backend`].
//!
//! - `gd`: the paper's projected gradient descent with an adaptive step.
//! - `lbfgs`: limited-memory BFGS on E(y/|y|), y ∈ R^{3N} unconstrained.
//!
//! Both stop when the largest tangential gradient, relative to the mean gradient norm (the
//! "pressure" that pushes every point outward at equilibrium), falls below `gtol`; after
//! `max_steps`; or when the energy stops decreasing within the backend's precision.

pub mod gd;
mod lbfgs;

use crate::backend::Backend;
use crate::points::PointSet;
use glam::DVec3;
use std::time::{Duration, Instant};

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Limited-memory BFGS: the same minima in far fewer evaluations (default).
    Lbfgs,
    /// The paper's projected gradient descent: step along −∇E in the tangent plane,
    /// renormalize; the step grows ×1.2 after an accepted step and halves after a rejected
    /// one, and a step that raises the energy is never accepted.
    Gd,
}

/// Default `gtol`. At 1e-6 the Thomson test set's energies agree with the published minima
/// to 1e-13. The f32 backends resolve the relative gradient to about 1e-7 for Coulomb at
/// small N but only ~2e-5 for V3 α = 7 at N = 4002; where gtol is below their resolution
/// they stop with `NoProgress`, their energy at the minimum to ~1e-13 all the same.
pub const DEFAULT_GTOL: f64 = 1e-6;

#[derive(Clone, Debug)]
pub struct Options {
    pub method: Method,
    pub max_steps: usize,
    /// Stop when max_i |∇_t E_i| / mean_i |∇E_i| ≤ gtol.
    pub gtol: f64,
    /// Show a progress bar on stderr once a run takes longer than a second.
    pub progress: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            method: Method::Lbfgs,
            max_steps: 10_000,
            gtol: DEFAULT_GTOL,
            progress: false,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopReason {
    /// The relative tangential gradient reached gtol.
    Converged,
    /// max_steps were taken.
    MaxSteps,
    /// No step lowered the energy: the minimum is reached to the backend's precision.
    NoProgress,
}

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            StopReason::Converged => "converged (gradient below gtol)",
            StopReason::MaxSteps => "reached --max-steps",
            StopReason::NoProgress => {
                "no further progress (minimum reached to the backend's precision)"
            }
        })
    }
}

/// One row of `--trace`.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct TraceRow {
    pub step: usize,
    pub energy: f64,
    pub grad: f64,
    pub step_size: f64,
    pub evaluations: usize,
    pub seconds: f64,
}

#[derive(Clone, Debug)]
pub struct Outcome {
    pub points: PointSet,
    /// The backend's energy at `points`.
    pub energy: f64,
    pub grad: f64,
    pub steps: usize,
    pub evaluations: usize,
    pub reason: StopReason,
    pub seconds: f64,
    pub trace: Vec<TraceRow>,
}

/// Tangential part of the gradient at unit points `x`, in place; returns the relative
/// gradient max_i |g_t,i| / mean_i |g_i|.
pub fn project_tangent(x: &[f64], g: &mut [f64]) -> f64 {
    let (mut max_t, mut sum) = (0.0f64, 0.0f64);
    for (xi, gi) in x.chunks_exact(3).zip(g.chunks_exact_mut(3)) {
        let (p, v) = (DVec3::from_slice(xi), DVec3::from_slice(gi));
        sum += v.length();
        let t = v - v.dot(p) * p;
        max_t = max_t.max(t.length());
        gi.copy_from_slice(&t.to_array());
    }
    let mean = sum / (x.len() / 3).max(1) as f64;
    if mean > 0.0 {
        max_t / mean
    } else {
        0.0
    }
}

/// Normalizes every point of a flat array in place.
pub fn normalize(x: &mut [f64]) {
    for p in x.chunks_exact_mut(3) {
        let v = DVec3::from_slice(p).normalize();
        p.copy_from_slice(&v.to_array());
    }
}

/// A backend and the bookkeeping of one optimization.
pub(crate) struct Run<'a> {
    pub backend: &'a mut dyn Backend,
    pub tracker: Tracker,
}

impl Run<'_> {
    pub fn eval(&mut self, x: &[f64], g: &mut [f64]) -> anyhow::Result<f64> {
        self.tracker.evaluations += 1;
        checked_eval(self.backend, x, g)
    }
}

/// One evaluation, with a clear error when the energy is not finite.
pub(crate) fn checked_eval(
    backend: &mut dyn Backend,
    x: &[f64],
    g: &mut [f64],
) -> anyhow::Result<f64> {
    let e = backend.energy_grad(x, g)?;
    anyhow::ensure!(
        e.is_finite(),
        "the energy is not finite ({e}): two points coincide or the potential overflows"
    );
    Ok(e)
}

/// Evaluation counting, tracing and the progress bar, shared by both methods.
pub(crate) struct Tracker {
    pub evaluations: usize,
    pub trace: Vec<TraceRow>,
    start: Instant,
    bar: Option<indicatif::ProgressBar>,
    progress: bool,
    max_steps: usize,
}

impl Tracker {
    fn new(opts: &Options) -> Tracker {
        Tracker {
            evaluations: 0,
            trace: Vec::new(),
            start: Instant::now(),
            bar: None,
            progress: opts.progress,
            max_steps: opts.max_steps,
        }
    }

    pub fn record(&mut self, step: usize, energy: f64, grad: f64, step_size: f64) {
        let seconds = self.start.elapsed().as_secs_f64();
        self.trace.push(TraceRow {
            step,
            energy,
            grad,
            step_size,
            evaluations: self.evaluations,
            seconds,
        });
        if self.progress && self.bar.is_none() && self.start.elapsed() > Duration::from_secs(1) {
            let bar = indicatif::ProgressBar::with_draw_target(
                Some(self.max_steps as u64),
                indicatif::ProgressDrawTarget::stderr(),
            );
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{elapsed_precise} [{bar:30}] step {pos}/{len} {msg}",
                )
                .expect("valid template")
                .progress_chars("=> "),
            );
            self.bar = Some(bar);
        }
        if let Some(bar) = &self.bar {
            bar.set_position(step as u64);
            bar.set_message(format!("E = {energy:.12e}  |g|rel = {grad:.2e}"));
        }
    }

    fn finish(
        self,
        points: Vec<f64>,
        energy: f64,
        grad: f64,
        steps: usize,
        reason: StopReason,
    ) -> Outcome {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
        Outcome {
            points: PointSet::from_flat(&points),
            energy,
            grad,
            steps,
            evaluations: self.evaluations,
            reason,
            seconds: self.start.elapsed().as_secs_f64(),
            trace: self.trace,
        }
    }
}

/// Minimizes the backend's energy starting from `start`.
pub fn optimize(
    start: &PointSet,
    backend: &mut dyn Backend,
    opts: &Options,
) -> anyhow::Result<Outcome> {
    anyhow::ensure!(
        start.len() >= 2,
        "optimization needs at least 2 points, got {}",
        start.len()
    );
    anyhow::ensure!(
        opts.gtol >= 0.0 && opts.gtol.is_finite(),
        "--gtol must be a finite number ≥ 0"
    );
    let run = Run {
        backend,
        tracker: Tracker::new(opts),
    };
    match opts.method {
        Method::Gd => gd::run(start, run, opts),
        Method::Lbfgs => lbfgs::run(start, run, opts),
    }
}

/// Writes `--trace` rows as CSV (atomically).
pub fn write_trace(path: &std::path::Path, rows: &[TraceRow]) -> anyhow::Result<()> {
    crate::points::write_atomic(path, |w| {
        writeln!(w, "step,energy,grad,step_size,evaluations,seconds")?;
        for r in rows {
            writeln!(
                w,
                "{},{:.17e},{:.6e},{:.6e},{},{:.6}",
                r.step, r.energy, r.grad, r.step_size, r.evaluations, r.seconds
            )?;
        }
        Ok(())
    })
    .map_err(|e| anyhow::anyhow!("{}: cannot write the trace: {e}", path.display()))
}
