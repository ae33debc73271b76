//! Optimizers: move points on the sphere downhill in the energy of a [`Backend`].
//!
//! - `gd`: the paper's projected gradient descent with an adaptive step.
//! - `lbfgs`: limited-memory BFGS on E(y/|y|), y ∈ R^{3N} unconstrained.
//!
//! Both stop when the largest tangential gradient, relative to the mean gradient norm (the
//! "pressure" that pushes every point outward at equilibrium), falls below `gtol`; after
//! `max_steps`; or when the energy stops decreasing within the backend's precision.

mod gd;
mod lbfgs;

use crate::backend::{engine::checked_eval, Backend};
use crate::error::{Error, Result, Setting};
use crate::points::PointSet;
use std::time::Instant;

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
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
    /// Best of this many runs: the given start, then `restarts − 1` uniformly random starts
    /// with seeds `seed`, `seed + 1`, …
    pub restarts: usize,
    pub seed: u64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            method: Method::Lbfgs,
            max_steps: 10_000,
            gtol: DEFAULT_GTOL,
            restarts: 1,
            seed: 1,
        }
    }
}

/// Sees every step of a run as it happens (the CLI draws a progress bar from it).
pub trait Observer {
    /// After the start evaluation (step 0) and after every accepted step.
    fn on_step(&mut self, _row: &TraceRow) {}
}

/// Observes nothing.
impl Observer for () {}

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
    /// Seconds of the whole call, restarts included.
    pub seconds: f64,
    /// The trace of the run that gave `points`.
    pub trace: Vec<TraceRow>,
}

/// What one optimization evaluates with: a backend and the bookkeeping of the run.
pub(crate) struct Evaluator<'a> {
    pub backend: &'a mut dyn Backend,
    pub tracker: Tracker<'a>,
}

impl Evaluator<'_> {
    pub fn eval(&mut self, x: &[f64], g: &mut [f64]) -> Result<f64> {
        self.tracker.evaluations += 1;
        checked_eval(self.backend, x, g)
    }
}

/// Evaluation counting and tracing, shared by both methods; every row goes to the observer.
pub(crate) struct Tracker<'a> {
    pub evaluations: usize,
    pub trace: Vec<TraceRow>,
    start: Instant,
    observer: &'a mut dyn Observer,
}

impl<'a> Tracker<'a> {
    fn new(observer: &'a mut dyn Observer) -> Tracker<'a> {
        Tracker {
            evaluations: 0,
            trace: Vec::new(),
            start: Instant::now(),
            observer,
        }
    }

    pub fn record(&mut self, step: usize, energy: f64, grad: f64, step_size: f64) {
        let row = TraceRow {
            step,
            energy,
            grad,
            step_size,
            evaluations: self.evaluations,
            seconds: self.start.elapsed().as_secs_f64(),
        };
        self.trace.push(row);
        self.observer.on_step(&row);
    }

    fn finish(
        self,
        points: Vec<f64>,
        energy: f64,
        grad: f64,
        steps: usize,
        reason: StopReason,
    ) -> Outcome {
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

/// Minimizes the backend's energy starting from `start` (best of `opts.restarts` runs).
pub fn optimize(start: &PointSet, backend: &mut dyn Backend, opts: &Options) -> Result<Outcome> {
    optimize_observed(start, backend, opts, &mut ())
}

/// As [`optimize`], with every step shown to `observer`.
pub fn optimize_observed(
    start: &PointSet,
    backend: &mut dyn Backend,
    opts: &Options,
    observer: &mut dyn Observer,
) -> Result<Outcome> {
    if start.len() < 2 {
        return Err(Error::TooFewPoints {
            what: "optimization",
            min: 2,
            got: start.len(),
        });
    }
    if !(opts.gtol >= 0.0 && opts.gtol.is_finite()) {
        return Err(Error::Setting {
            name: Setting::Gtol,
            rule: "must be a finite number ≥ 0",
            value: opts.gtol.to_string(),
        });
    }
    if opts.restarts < 1 {
        return Err(Error::Setting {
            name: Setting::Restarts,
            rule: "must be ≥ 1",
            value: opts.restarts.to_string(),
        });
    }
    let clock = Instant::now();
    let mut best: Option<Outcome> = None;
    for k in 0..opts.restarts {
        let random;
        let s = if k == 0 {
            start
        } else {
            random = crate::generate::random(start.len(), opts.seed + k as u64 - 1)?;
            &random
        };
        let run = Evaluator {
            backend: &mut *backend,
            tracker: Tracker::new(&mut *observer),
        };
        let out = match opts.method {
            Method::Gd => gd::minimize(s, run, opts)?,
            Method::Lbfgs => lbfgs::minimize(s, run, opts)?,
        };
        if best.as_ref().is_none_or(|b| out.energy < b.energy) {
            best = Some(out);
        }
    }
    let mut best = best.expect("at least one run");
    best.seconds = clock.elapsed().as_secs_f64();
    Ok(best)
}

/// Writes `--trace` rows as CSV (atomically).
pub fn write_trace(path: &std::path::Path, rows: &[TraceRow]) -> Result<()> {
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
    .map_err(|source| Error::Write {
        path: path.to_path_buf(),
        source,
    })
}
