//! Projected gradient descent, the paper's method.

use super::{normalize, project_tangent, Options, Outcome, Run, StopReason};
use crate::points::PointSet;
use crate::potential::default_r0;

/// Consecutive rejected steps after which the run has stalled.
const MAX_REJECTS: usize = 40;
/// Accepted steps over which the energy must fall by more than its rounding level.
const STALL_WINDOW: usize = 50;

pub(super) fn run(start: &PointSet, mut run: Run, opts: &Options) -> anyhow::Result<Outcome> {
    let mut x = start.to_flat();
    let mut g = vec![0.0; x.len()];
    let mut energy = run.eval(&x, &mut g)?;
    let mut grad = project_tangent(&x, &mut g);
    // First step: move the fastest point a tenth of the typical spacing.
    let gmax = max_norm(&g);
    let mut eta = if gmax > 0.0 {
        0.1 * default_r0(start.len()) / gmax
    } else {
        0.0
    };
    let (mut x_new, mut g_new) = (x.clone(), vec![0.0; x.len()]);
    let mut steps = 0;
    let mut rejects = 0;
    run.record(0, energy, grad, eta);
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
        for ((xn, xi), gi) in x_new.iter_mut().zip(&x).zip(&g) {
            *xn = xi - eta * gi;
        }
        normalize(&mut x_new);
        let e_new = run.eval(&x_new, &mut g_new)?;
        if e_new <= energy {
            std::mem::swap(&mut x, &mut x_new);
            std::mem::swap(&mut g, &mut g_new);
            energy = e_new;
            grad = project_tangent(&x, &mut g);
            steps += 1;
            rejects = 0;
            run.record(steps, energy, grad, eta);
            eta *= 1.2;
            if steps >= STALL_WINDOW {
                let before = run.trace[run.trace.len() - 1 - STALL_WINDOW].energy;
                if before - energy <= run.backend.precision() * energy.abs() {
                    break StopReason::NoProgress;
                }
            }
        } else {
            eta *= 0.5;
            rejects += 1;
        }
    };
    Ok(run.finish(x, energy, grad, steps, reason))
}

pub(super) fn max_norm(g: &[f64]) -> f64 {
    g.chunks_exact(3)
        .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
        .fold(0.0, f64::max)
}
