//! The progress bar: an optimizer [`Observer`] drawn with indicatif once a run takes longer
//! than a second. Besides step, energy and gradient it shows the time per step (measured
//! over the run so far) and what that makes to the step limit, and with --restarts which
//! restart is running: a run that will take a day says so after its first steps.

use std::time::{Duration, Instant};
use unisphere::optimize::{Observer, TraceRow};

pub struct Bar {
    enabled: bool,
    max_steps: usize,
    restarts: usize,
    /// The restart running (1-based), told by the step count falling back to 0.
    restart: usize,
    last_step: usize,
    /// When the current restart's step 0 was recorded.
    run_start: Option<(Instant, f64)>,
    start: Instant,
    bar: Option<indicatif::ProgressBar>,
}

impl Bar {
    pub fn new(enabled: bool, max_steps: usize) -> Bar {
        Bar {
            enabled,
            max_steps,
            restarts: 1,
            restart: 1,
            last_step: 0,
            run_start: None,
            start: Instant::now(),
            bar: None,
        }
    }

    /// Best of `k` runs: the bar shows which one is running.
    pub fn restarts(mut self, k: usize) -> Bar {
        self.restarts = k.max(1);
        self
    }
}

/// `3.2 s`, `4 min`, `2.5 h`, `3.1 d`.
pub fn human_seconds(s: f64) -> String {
    if !s.is_finite() {
        return "?".into();
    }
    if s < 1.0 {
        format!("{:.0} ms", s * 1e3)
    } else if s < 120.0 {
        format!("{s:.1} s")
    } else if s < 2.0 * 3600.0 {
        format!("{:.0} min", s / 60.0)
    } else if s < 2.0 * 86400.0 {
        format!("{:.1} h", s / 3600.0)
    } else {
        format!("{:.1} d", s / 86400.0)
    }
}

/// Seconds per step from the trace (steps taken since `t0` seconds) and the time left to
/// `max_steps`: None before the first step.
pub fn step_estimate(row: &TraceRow, t0: f64, max_steps: usize) -> Option<(f64, f64)> {
    if row.step == 0 {
        return None;
    }
    let per = (row.seconds - t0).max(0.0) / row.step as f64;
    Some((per, per * max_steps.saturating_sub(row.step) as f64))
}

impl Observer for Bar {
    fn on_step(&mut self, row: &TraceRow) {
        if row.step < self.last_step || (row.step == 0 && self.run_start.is_some()) {
            self.restart += 1;
        }
        self.last_step = row.step;
        if row.step == 0 {
            self.run_start = Some((Instant::now(), row.seconds));
        }
        if self.enabled && self.bar.is_none() && self.start.elapsed() > Duration::from_secs(1) {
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
            bar.set_position(row.step as u64);
            bar.set_message(self.status(row));
        }
    }
}

impl Bar {
    /// The bar's message at `row` (what a terminal shows after the step counter): energy,
    /// gradient, the time per step and to the step limit from the current restart's steps,
    /// and which restart runs.
    pub fn status(&self, row: &TraceRow) -> String {
        let t0 = self.run_start.map_or(0.0, |r| r.1);
        let timing = match step_estimate(row, t0, self.max_steps) {
            Some((per, left)) => format!(
                "  {}/step, ≤ {} to the step limit",
                human_seconds(per),
                human_seconds(left)
            ),
            None => String::new(),
        };
        let restart = if self.restarts > 1 {
            format!("  restart {}/{}", self.restart, self.restarts)
        } else {
            String::new()
        };
        format!(
            "E = {:.12e}  |g|rel = {:.2e}{timing}{restart}",
            row.energy, row.grad
        )
    }
}

impl Drop for Bar {
    fn drop(&mut self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(step: usize, seconds: f64) -> TraceRow {
        TraceRow {
            step,
            energy: 1.5,
            grad: 2e-3,
            step_size: 0.1,
            evaluations: step + 1,
            seconds,
        }
    }

    #[test]
    fn class7_human_seconds_picks_the_unit() {
        assert_eq!(human_seconds(0.0123), "12 ms");
        assert_eq!(human_seconds(3.21), "3.2 s");
        assert_eq!(human_seconds(119.9), "119.9 s");
        assert_eq!(human_seconds(240.0), "4 min");
        assert_eq!(human_seconds(3.0 * 3600.0), "3.0 h");
        assert_eq!(human_seconds(3.1 * 86400.0), "3.1 d");
        assert_eq!(human_seconds(f64::INFINITY), "?");
        assert_eq!(human_seconds(f64::NAN), "?");
    }

    #[test]
    fn class7_step_estimate_is_time_per_step_times_steps_left() {
        assert_eq!(step_estimate(&row(0, 5.0), 0.0, 100), None);
        // 4 steps in 9 − 1 = 8 s: 2 s a step, 96 steps left.
        let (per, left) = step_estimate(&row(4, 9.0), 1.0, 100).unwrap();
        assert_eq!((per, left), (2.0, 192.0));
        // Past the limit nothing is left; a clock that went back counts as 0 s.
        assert_eq!(step_estimate(&row(120, 12.0), 0.0, 100), Some((0.1, 0.0)));
        assert_eq!(step_estimate(&row(3, 0.5), 1.0, 10), Some((0.0, 0.0)));
    }

    /// The 2·10⁵-point all-pairs run of issue 21 (9 s a step, 10 000 steps): the bar says
    /// the day it will take, and with --restarts which restart runs, counted from the trace
    /// (the step count falls back to 0 at each restart).
    #[test]
    fn class7_the_bar_shows_the_estimate_and_the_restart() {
        let mut b = Bar::new(false, 10_000).restarts(3);
        b.on_step(&row(0, 0.0));
        assert_eq!(
            b.status(&row(0, 0.0)),
            "E = 1.500000000000e0  |g|rel = 2.00e-3  restart 1/3"
        );
        b.on_step(&row(1, 9.0));
        let s = b.status(&row(2, 18.0));
        assert_eq!(
            s,
            "E = 1.500000000000e0  |g|rel = 2.00e-3  9.0 s/step, ≤ 25.0 h to the step limit  restart 1/3"
        );
        // The second restart's clock starts at its own step 0 (trace seconds run on).
        b.on_step(&row(0, 100.0));
        b.on_step(&row(5, 110.0));
        assert_eq!(
            b.status(&row(5, 110.0)),
            "E = 1.500000000000e0  |g|rel = 2.00e-3  2.0 s/step, ≤ 5.6 h to the step limit  restart 2/3"
        );
        // One run: no restart counter.
        let mut one = Bar::new(false, 50);
        one.on_step(&row(0, 0.0));
        assert_eq!(
            one.status(&row(10, 1.0)),
            "E = 1.500000000000e0  |g|rel = 2.00e-3  100 ms/step, ≤ 4.0 s to the step limit"
        );
    }
}
