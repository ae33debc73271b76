//! The summary of one optimization (`optimize`, `run`), verified in f64.

use crate::measure::energy::energy_and_min_distance;
use crate::optimize::{Method, Outcome, StopReason};
use crate::points::PointSet;
use crate::potential::{Kind, Potential};

#[derive(Clone, Debug, serde::Serialize)]
pub struct RunSummary {
    pub start: String,
    pub n: usize,
    pub potential: Kind,
    pub alpha: f64,
    pub r0: f64,
    pub method: Method,
    pub backend: String,
    /// Σ_{i<j} V recomputed in f64 at the result.
    pub energy: f64,
    /// The backend's own energy at the result.
    pub energy_backend: f64,
    pub energy_start: f64,
    pub min_distance: f64,
    pub grad: f64,
    pub steps: usize,
    pub evaluations: usize,
    pub stop: StopReason,
    pub seconds: f64,
    pub restarts: usize,
}

impl RunSummary {
    /// Verifies `out` in f64 against `pot` (the start energy too); `seconds` covers the
    /// optimization and this verification.
    pub fn new(
        what: &str,
        start: &PointSet,
        pot: &Potential,
        method: Method,
        backend: String,
        restarts: usize,
        out: &Outcome,
    ) -> RunSummary {
        let clock = std::time::Instant::now();
        let (energy_start, _) = energy_and_min_distance(pot, &start.points);
        let (energy, min_distance) = energy_and_min_distance(pot, &out.points.points);
        RunSummary {
            start: what.to_string(),
            n: start.len(),
            potential: pot.kind,
            alpha: pot.alpha,
            r0: pot.r0,
            method,
            backend,
            energy,
            energy_backend: out.energy,
            energy_start,
            min_distance,
            grad: out.grad,
            steps: out.steps,
            evaluations: out.evaluations,
            stop: out.reason,
            seconds: out.seconds + clock.elapsed().as_secs_f64(),
            restarts,
        }
    }

    /// The summary as a two-column table.
    pub fn table(&self) -> String {
        super::key_values(&[
            ("start", self.start.clone()),
            ("points", self.n.to_string()),
            (
                "potential",
                format!("{} α = {} r0 = {:.9}", self.potential, self.alpha, self.r0),
            ),
            (
                "method / backend",
                format!("{:?} on {}", self.method, self.backend).to_lowercase(),
            ),
            ("energy (f64)", format!("{:.12e}", self.energy)),
            ("energy at start", format!("{:.12e}", self.energy_start)),
            ("min distance", format!("{:.12}", self.min_distance)),
            ("rel. gradient", format!("{:.2e}", self.grad)),
            (
                "steps / evals",
                format!("{} / {}", self.steps, self.evaluations),
            ),
            ("stopped", self.stop.to_string()),
            ("time", format!("{:.3} s", self.seconds)),
        ])
    }
}
