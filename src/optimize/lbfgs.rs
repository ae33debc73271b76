//! L-BFGS on f(y) = E(y_i/|y_i|), y ∈ R^{3N} unconstrained: the sphere constraint is built
//! into the parametrization, so a plain quasi-Newton method applies. ∇_y f = P_i ∇E_i / |y_i|
//! with P_i the tangent projector at x_i. Backtracking line search that accepts a step by
//! the Armijo rule or, once energy differences sink below the backend's rounding level, by
//! the approximate Wolfe conditions of Hager & Zhang (2005): the energy rises by no more
//! than that rounding level and the directional derivative has dropped to at most
//! 0.8·|φ'(0)| — so f32 backends keep converging on their (accurate) gradients. Steps are
//! capped so no point moves more than half the typical spacing. From N = 5 000 on (see
//! [`super::precondition`]) the start matrix is γ·p(L + cI), the nearest-neighbour graph
//! Laplacian's Chebyshev inverse, instead of γ·I: long waves, soft at large N, then take no
//! more steps than short ones.

use super::precondition::Laplacian;
use super::{Evaluator, Options, PhaseEnd, StopReason};
use crate::error::{Error, Result};
use crate::potential::default_r0;
use crate::sphere::{max_norm, project_tangent};
use std::collections::VecDeque;

const HISTORY: usize = 8;
const ARMIJO: f64 = 1e-4;
/// Approximate Wolfe: φ'(t) ≤ (2δ − 1)·φ'(0) with δ = 0.1.
const APPROX_WOLFE: f64 = -0.8;
const MAX_BACKTRACKS: usize = 30;
const STALL_STEPS: usize = 10;

fn dot(a: &[f64], b: &[f64]) -> f64 {
    // Four running sums in a fixed order (the same bits everywhere), which the compiler
    // keeps in one vector: a single running sum waits on every add (at N = 400 the two
    // dot loops took a tenth of a search's hop).
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    let mut s = [0.0f64; 4];
    for (x, y) in ca.zip(cb) {
        for k in 0..4 {
            s[k] += x[k] * y[k];
        }
    }
    (s[0] + s[1]) + (s[2] + s[3]) + tail
}

/// Evaluates f and ∇_y f at y; returns (energy, relative tangential gradient).
fn eval(
    run: &mut Evaluator,
    y: &[f64],
    x: &mut [f64],
    len: &mut [f64],
    g: &mut [f64],
) -> Result<(f64, f64)> {
    crate::sphere::unit(y, x, len);
    let e = run.eval(x, g)?;
    let rel = project_tangent(x, g);
    for (gi, l) in g.chunks_exact_mut(3).zip(len.iter()) {
        for v in gi {
            *v /= l;
        }
    }
    Ok((e, rel))
}

pub(super) fn minimize(
    start: Vec<f64>,
    mut run: Evaluator,
    opts: &Options,
    gamma0: Option<f64>,
) -> Result<PhaseEnd> {
    let n = start.len() / 3;
    let dim = 3 * n;
    let spacing = default_r0(n);
    let mut y = start;
    let (mut x, mut len, mut g) = (vec![0.0; dim], vec![0.0; n], vec![0.0; dim]);
    let (mut energy, mut grad) = match eval(&mut run, &y, &mut x, &mut len, &mut g) {
        // Stopped inside the first evaluation: the start is all there is.
        Err(Error::Interrupted) => {
            return Ok(PhaseEnd {
                x: y,
                energy: f64::NAN,
                grad: f64::NAN,
                steps: 0,
                reason: StopReason::Interrupted,
                carry: gamma0,
            })
        }
        r => r?,
    };
    let (mut y_new, mut x_new, mut len_new, mut g_new) =
        (vec![0.0; dim], vec![0.0; dim], vec![0.0; n], vec![0.0; dim]);
    let mut history: VecDeque<(Vec<f64>, Vec<f64>, f64)> = VecDeque::new(); // (s, Δg, 1/(s·Δg))
                                                                            // H₀ = γ·M: M the Laplacian preconditioner at large N (built at the start), else I.
    let pre = opts
        .precondition
        .applies(n)
        .then(|| Laplacian::new(&x, spacing, run.backend.potential().alpha));
    let mut m_dg = vec![0.0; if pre.is_some() { dim } else { 0 }];
    // v ← T·M·T·v with T the tangent projector at x: symmetric and positive semidefinite in
    // R^{3N} (M alone is, but the vectors of the recursion are not tangent).
    let precondition = |v: &mut Vec<f64>, x: &[f64], scratch: &mut Vec<f64>| {
        if let Some(p) = &pre {
            project_tangent(x, v);
            scratch.resize(v.len(), 0.0);
            p.solve(v, scratch);
            std::mem::swap(v, scratch);
            project_tangent(x, v);
        }
    };
    let mut scratch = Vec::new();
    // y·M·y of the newest curvature pair (y·y without a preconditioner).
    let mut newest_ymy = 0.0;
    let mut d = vec![0.0; dim];
    let mut alpha = [0.0; HISTORY];
    let (mut steps, mut stalled, mut best) = (0, 0, (energy, grad, dot(&g, &g)));
    // Whether the memory was dropped since the last progress (a stall is final only then).
    let mut restarted = false;
    let mut last_gamma = gamma0.unwrap_or(0.0);
    run.tracker.record(0, energy, grad, 0.0);
    let reason = loop {
        if grad <= opts.gtol {
            break StopReason::Converged;
        }
        if steps >= opts.max_steps {
            break StopReason::MaxSteps;
        }
        if run.tracker.stop_requested() {
            break StopReason::Interrupted;
        }
        // Two-loop recursion: d = −H ∇f.
        d.copy_from_slice(&g);
        for (k, (s, yk, rho)) in history.iter().enumerate().rev() {
            alpha[k] = rho * dot(s, &d);
            d.iter_mut().zip(yk).for_each(|(di, v)| *di -= alpha[k] * v);
        }
        precondition(&mut d, &x, &mut scratch);
        let gamma = match (history.back(), gamma0) {
            (Some((_, _, rho)), _) => 1.0 / (rho * newest_ymy),
            // The scale an earlier phase learned, until this one has its own.
            (None, Some(g0)) if steps == 0 && pre.is_none() => g0,
            (None, _) => 0.1 * spacing / max_norm(&d).max(f64::MIN_POSITIVE),
        };
        last_gamma = gamma;
        d.iter_mut().for_each(|v| *v *= gamma);
        for (k, (s, yk, rho)) in history.iter().enumerate() {
            let beta = rho * dot(yk, &d);
            d.iter_mut()
                .zip(s)
                .for_each(|(di, v)| *di += (alpha[k] - beta) * v);
        }
        d.iter_mut().for_each(|v| *v = -*v);
        let mut slope = dot(&g, &d);
        if slope >= 0.0 || slope.is_nan() {
            // Not a descent direction (noise or a bad curvature pair): restart from −∇f.
            history.clear();
            d.copy_from_slice(&g);
            precondition(&mut d, &x, &mut scratch);
            let scale = 0.1 * spacing / max_norm(&d).max(f64::MIN_POSITIVE);
            d.iter_mut().for_each(|di| *di *= -scale);
            slope = dot(&g, &d);
        }
        // Cap the largest point move at half the spacing.
        let dmax = max_norm(&d);
        let mut t = if dmax > 0.5 * spacing {
            0.5 * spacing / dmax
        } else {
            1.0
        };
        let mut accepted = None;
        let mut interrupted = false;
        for _ in 0..MAX_BACKTRACKS {
            y_new
                .iter_mut()
                .zip(&y)
                .zip(&d)
                .for_each(|((yn, yi), di)| *yn = yi + t * di);
            let (e_new, rel_new) =
                match eval(&mut run, &y_new, &mut x_new, &mut len_new, &mut g_new) {
                    // Stopped inside an evaluation: end at the last accepted step.
                    Err(Error::Interrupted) => {
                        interrupted = true;
                        break;
                    }
                    r => r?,
                };
            let noise = run.backend.precision() * energy.abs();
            if e_new <= energy + ARMIJO * t * slope
                || (e_new <= energy + noise && dot(&g_new, &d) <= APPROX_WOLFE * slope)
            {
                accepted = Some((e_new, rel_new));
                break;
            }
            t *= 0.5;
        }
        if interrupted {
            break StopReason::Interrupted;
        }
        let Some((e_new, rel_new)) = accepted else {
            if history.is_empty() {
                break StopReason::Stalled;
            }
            history.clear();
            continue;
        };
        // Curvature pair; skipped when s·Δg ≤ 0 (keeps H positive definite) or Δg·H₀Δg = 0
        // (Δg normal to the sphere: γ would be infinite).
        let s: Vec<f64> = y_new.iter().zip(&y).map(|(a, b)| a - b).collect();
        let dg: Vec<f64> = g_new.iter().zip(&g).map(|(a, b)| a - b).collect();
        let sy = dot(&s, &dg);
        let ymy = if pre.is_some() {
            m_dg.copy_from_slice(&dg);
            precondition(&mut m_dg, &x_new, &mut scratch);
            dot(&dg, &m_dg)
        } else {
            dot(&dg, &dg)
        };
        if sy > 1e-12 * dot(&s, &s).sqrt() * dot(&dg, &dg).sqrt() && ymy > 0.0 {
            if history.len() == HISTORY {
                history.pop_front();
            }
            newest_ymy = ymy;
            history.push_back((s, dg, 1.0 / sy));
        }
        std::mem::swap(&mut y, &mut y_new);
        std::mem::swap(&mut x, &mut x_new);
        std::mem::swap(&mut g, &mut g_new);
        std::mem::swap(&mut len, &mut len_new);
        energy = e_new;
        grad = rel_new;
        steps += 1;
        run.tracker.record(steps, energy, grad, t);
        if run.tracker.checkpoint_due() {
            run.tracker.checkpoint(&x);
        }
        // Stalled: neither the energy (beyond its rounding level) nor the best gradient (by
        // 10 %) improved for STALL_STEPS steps. The first time, the curvature memory may be
        // stale (gradients that fell by orders of magnitude, as after nearly coincident
        // points): drop it and go on from −∇f.
        let gnorm2 = dot(&g, &g);
        if energy < best.0 - 1e-3 * run.backend.precision() * energy.abs()
            || grad < 0.9 * best.1
            || gnorm2 < 0.81 * best.2
        {
            best = (best.0.min(energy), best.1.min(grad), best.2.min(gnorm2));
            (stalled, restarted) = (0, false);
        } else {
            stalled += 1;
            if stalled >= STALL_STEPS {
                if restarted || history.is_empty() {
                    break StopReason::Stalled;
                }
                history.clear();
                (stalled, restarted) = (0, true);
            }
        }
    };
    Ok(PhaseEnd {
        x,
        energy,
        grad,
        steps,
        reason,
        carry: (last_gamma > 0.0).then_some(last_gamma),
    })
}
