//! Projected gradient descent, the paper's method. The step rule lives here once; where
//! the points and gradients live (host memory, or a GPU that keeps them on the device) is
//! a [`GdEngine`].

use super::{Evaluator, Options, Outcome, StopReason, Tracker};
use crate::backend::{GdEngine, HostEngine};
use crate::error::Result;
use crate::points::PointSet;
use crate::potential::default_r0;

/// Consecutive rejected steps after which the run has stalled.
const MAX_REJECTS: usize = 40;
/// Accepted steps over which the energy must fall by more than its rounding level.
const STALL_WINDOW: usize = 50;
/// Step growth after an accepted step, shrink after a rejected one.
const GROW: f64 = 1.2;
const SHRINK: f64 = 0.5;

pub(super) fn minimize(start: &PointSet, run: Evaluator, opts: &Options) -> Result<Outcome> {
    let Evaluator {
        backend,
        mut tracker,
    } = run;
    let precision = backend.precision();
    let x = start.to_flat();
    let mut engine: Box<dyn GdEngine + '_> = match backend.gd_engine(&x) {
        Some(device) => device?,
        None => Box::new(HostEngine::new(backend, x)?),
    };
    let (steps, reason) = step_rule(engine.as_mut(), &mut tracker, opts, start.len(), precision)?;
    let now = engine.current();
    let (energy, grad) = (now.energy, now.rel_grad);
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
) -> Result<(usize, StopReason)> {
    let now = engine.current();
    let (mut energy, mut grad, gmax) = (now.energy, now.rel_grad, now.max_grad);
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
        let e_new = engine.trial(eta)?.energy;
        if e_new <= energy {
            engine.accept();
            (energy, grad) = (e_new, engine.current().rel_grad);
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
