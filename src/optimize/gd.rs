//! Projected gradient descent, the paper's method. The step rule lives here once; where
//! the points and gradients live (host memory, or a GPU that keeps them on the device) is
//! a [`GdEngine`].

use super::{checked_eval, normalize, project_tangent, Options, Outcome, Run, StopReason, Tracker};
use crate::backend::Backend;
use crate::points::PointSet;
use crate::potential::default_r0;

/// Consecutive rejected steps after which the run has stalled.
const MAX_REJECTS: usize = 40;
/// Accepted steps over which the energy must fall by more than its rounding level.
const STALL_WINDOW: usize = 50;
/// Step growth after an accepted step, shrink after a rejected one.
const GROW: f64 = 1.2;
const SHRINK: f64 = 0.5;

/// The state GD moves: a current point set with its energy and gradient, and a trial.
pub trait GdEngine {
    /// Energy, relative tangential gradient and max |∇_t E_i| at the current points.
    fn current(&self) -> (f64, f64, f64);
    /// Evaluates the trial x' = normalize(x − η ∇_t E(x)) and returns its energy.
    fn trial(&mut self, eta: f64) -> anyhow::Result<f64>;
    /// Makes the last trial the current points.
    fn accept(&mut self);
    /// The current points (flat, 3N).
    fn points(&mut self) -> anyhow::Result<Vec<f64>>;
    /// Energy evaluations so far.
    fn evaluations(&self) -> usize;
}

/// GD on host arrays, with any backend.
struct HostEngine<'a> {
    backend: &'a mut dyn Backend,
    evaluations: usize,
    x: Vec<f64>,
    g: Vec<f64>,
    x_new: Vec<f64>,
    g_new: Vec<f64>,
    now: (f64, f64, f64),
    next: (f64, f64, f64),
}

impl<'a> HostEngine<'a> {
    fn new(backend: &'a mut dyn Backend, x: Vec<f64>) -> anyhow::Result<HostEngine<'a>> {
        let mut g = vec![0.0; x.len()];
        let e = checked_eval(backend, &x, &mut g)?;
        let rel = project_tangent(&x, &mut g);
        let now = (e, rel, max_norm(&g));
        let dim = x.len();
        Ok(HostEngine {
            backend,
            evaluations: 1,
            x,
            g,
            x_new: vec![0.0; dim],
            g_new: vec![0.0; dim],
            now,
            next: now,
        })
    }
}

impl GdEngine for HostEngine<'_> {
    fn current(&self) -> (f64, f64, f64) {
        self.now
    }
    fn trial(&mut self, eta: f64) -> anyhow::Result<f64> {
        for ((xn, xi), gi) in self.x_new.iter_mut().zip(&self.x).zip(&self.g) {
            *xn = xi - eta * gi;
        }
        normalize(&mut self.x_new);
        self.evaluations += 1;
        let e = checked_eval(self.backend, &self.x_new, &mut self.g_new)?;
        let rel = project_tangent(&self.x_new, &mut self.g_new);
        self.next = (e, rel, max_norm(&self.g_new));
        Ok(e)
    }
    fn accept(&mut self) {
        std::mem::swap(&mut self.x, &mut self.x_new);
        std::mem::swap(&mut self.g, &mut self.g_new);
        self.now = self.next;
    }
    fn points(&mut self) -> anyhow::Result<Vec<f64>> {
        Ok(self.x.clone())
    }
    fn evaluations(&self) -> usize {
        self.evaluations
    }
}

pub(super) fn run(start: &PointSet, run: Run, opts: &Options) -> anyhow::Result<Outcome> {
    let Run {
        backend,
        mut tracker,
    } = run;
    let precision = backend.precision();
    let x = start.to_flat();
    let mut engine: Box<dyn GdEngine + '_> = if backend.has_gd_engine() {
        backend.gd_engine(&x)?
    } else {
        Box::new(HostEngine::new(backend, x)?)
    };
    let (steps, reason) = step_rule(engine.as_mut(), &mut tracker, opts, start.len(), precision)?;
    let (energy, grad, _) = engine.current();
    let points = engine.points()?;
    tracker.evaluations = engine.evaluations();
    Ok(tracker.finish(points, energy, grad, steps, reason))
}

/// The step rule: accept a trial only if it does not raise the energy, then grow the step;
/// otherwise halve it. Stops on gtol, max_steps, repeated rejections, or an energy that no
/// longer falls by more than the backend's rounding level over STALL_WINDOW steps.
fn step_rule(
    engine: &mut dyn GdEngine,
    tracker: &mut Tracker,
    opts: &Options,
    n: usize,
    precision: f64,
) -> anyhow::Result<(usize, StopReason)> {
    let (mut energy, mut grad, gmax) = engine.current();
    // First step: move the fastest point a tenth of the typical spacing.
    let mut eta = if gmax > 0.0 {
        0.1 * default_r0(n) / gmax
    } else {
        0.0
    };
    let (mut steps, mut rejects) = (0, 0);
    let mut history = vec![energy];
    tracker.evaluations = engine.evaluations();
    tracker.record(0, energy, grad, eta);
    let reason = loop {
        if grad <= opts.gtol {
            break StopReason::Converged;
        }
        if steps >= opts.max_steps {
            break StopReason::MaxSteps;
        }
        if rejects >= MAX_REJECTS || eta == 0.0 {
            break StopReason::NoProgress;
        }
        let e_new = engine.trial(eta)?;
        if e_new <= energy {
            engine.accept();
            (energy, grad, _) = engine.current();
            steps += 1;
            rejects = 0;
            tracker.evaluations = engine.evaluations();
            tracker.record(steps, energy, grad, eta);
            eta *= GROW;
            history.push(energy);
            if steps >= STALL_WINDOW
                && history[steps - STALL_WINDOW] - energy <= precision * energy.abs()
            {
                break StopReason::NoProgress;
            }
        } else {
            eta *= SHRINK;
            rejects += 1;
        }
    };
    Ok((steps, reason))
}

pub(super) fn max_norm(g: &[f64]) -> f64 {
    g.chunks_exact(3)
        .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
        .fold(0.0, f64::max)
}
