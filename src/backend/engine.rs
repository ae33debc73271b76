//! Where projected gradient descent keeps its state: a [`GdEngine`] holds the current
//! points with their energy and gradient, and evaluates trial steps. The step rule itself
//! (optimize::gd) is written once above it; [`HostEngine`] runs it on any [`Backend`] with
//! the points in host memory, and the GPU backend has an engine that keeps them on the device.

use super::Backend;
use crate::error::{Error, Result};
use crate::sphere::{max_norm, normalize, project_tangent};
use crate::sum::NeumaierSum;

/// Energy and gradient summary of one point set.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GdState {
    pub energy: f64,
    /// max_i |∇_t E_i| / mean_i |∇E_i|: what gtol is compared with.
    pub rel_grad: f64,
    /// max_i |∇_t E_i|
    pub max_grad: f64,
}

/// A trapezoid-rule energy difference and Σ_i |x'_i − x_i|, which bounds its error from
/// gradient errors: |error| ≤ max_i |δ∇E_i| · moved.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Difference {
    pub value: f64,
    pub moved: f64,
}

/// The state GD moves: a current point set with its energy and gradient, and a trial.
pub trait GdEngine {
    fn current(&self) -> GdState;
    /// Evaluates the trial x' = normalize(x − η ∇_t E(x)) and returns its state.
    fn trial(&mut self, eta: f64) -> Result<GdState>;
    /// E(trial) − E(current) by the trapezoid rule on the Euclidean gradients,
    /// ½ Σ_i (∇E_i(x) + ∇E_i(x'))·(x'_i − x_i): free of the cancellation in the difference
    /// of two large energies, with an error of third order in the step. None where the
    /// engine does not keep what it needs (device engines).
    fn trial_difference(&self) -> Option<Difference> {
        None
    }
    /// Makes the last trial the current points.
    fn accept(&mut self);
    /// The current points (flat, 3N).
    fn points(&mut self) -> Result<Vec<f64>>;
    /// Energy evaluations so far.
    fn evaluations(&self) -> usize;
}

/// One evaluation, with a clear error when the energy is not finite.
pub fn checked_eval(backend: &mut dyn Backend, x: &[f64], g: &mut [f64]) -> Result<f64> {
    let e = backend.energy_grad(x, g)?;
    if !e.is_finite() {
        return Err(Error::NonFiniteEnergy(e));
    }
    Ok(e)
}

/// GD on host arrays, with any backend.
pub struct HostEngine<'a> {
    backend: &'a mut dyn Backend,
    evaluations: usize,
    x: Vec<f64>,
    /// Tangential and full Euclidean gradients at x.
    g: Vec<f64>,
    full: Vec<f64>,
    x_new: Vec<f64>,
    g_new: Vec<f64>,
    full_new: Vec<f64>,
    now: GdState,
    next: GdState,
}

impl<'a> HostEngine<'a> {
    /// Evaluates the start `x` (flat, unit vectors).
    pub fn new(backend: &'a mut dyn Backend, x: Vec<f64>) -> Result<HostEngine<'a>> {
        let dim = x.len();
        let (mut g, mut full) = (vec![0.0; dim], vec![0.0; dim]);
        let now = state(backend, &x, &mut g, &mut full)?;
        Ok(HostEngine {
            backend,
            evaluations: 1,
            x,
            g,
            full,
            x_new: vec![0.0; dim],
            g_new: vec![0.0; dim],
            full_new: vec![0.0; dim],
            now,
            next: now,
        })
    }
}

/// Evaluates x: the full gradient in `full`, its tangential part in `g`.
fn state(backend: &mut dyn Backend, x: &[f64], g: &mut [f64], full: &mut [f64]) -> Result<GdState> {
    let energy = checked_eval(backend, x, full)?;
    g.copy_from_slice(full);
    let rel_grad = project_tangent(x, g);
    Ok(GdState {
        energy,
        rel_grad,
        max_grad: max_norm(g),
    })
}

impl GdEngine for HostEngine<'_> {
    fn current(&self) -> GdState {
        self.now
    }
    fn trial(&mut self, eta: f64) -> Result<GdState> {
        for ((xn, xi), gi) in self.x_new.iter_mut().zip(&self.x).zip(&self.g) {
            *xn = xi - eta * gi;
        }
        normalize(&mut self.x_new);
        self.evaluations += 1;
        self.next = state(
            self.backend,
            &self.x_new,
            &mut self.g_new,
            &mut self.full_new,
        )?;
        Ok(self.next)
    }
    fn trial_difference(&self) -> Option<Difference> {
        let (mut s, mut moved) = (NeumaierSum::default(), 0.0);
        for i in (0..self.x.len()).step_by(3) {
            let mut d2 = 0.0;
            for k in i..i + 3 {
                let d = self.x_new[k] - self.x[k];
                s.add(0.5 * (self.full[k] + self.full_new[k]) * d);
                d2 += d * d;
            }
            moved += f64::sqrt(d2);
        }
        Some(Difference {
            value: s.value(),
            moved,
        })
    }
    fn accept(&mut self) {
        std::mem::swap(&mut self.x, &mut self.x_new);
        std::mem::swap(&mut self.g, &mut self.g_new);
        std::mem::swap(&mut self.full, &mut self.full_new);
        self.now = self.next;
    }
    fn points(&mut self) -> Result<Vec<f64>> {
        Ok(self.x.clone())
    }
    fn evaluations(&self) -> usize {
        self.evaluations
    }
}
