//! The progress bar: an optimizer [`Observer`] drawn with indicatif once a run takes longer
//! than a second.

use std::time::{Duration, Instant};
use unisphere::optimize::{Observer, TraceRow};

pub struct Bar {
    enabled: bool,
    max_steps: usize,
    start: Instant,
    bar: Option<indicatif::ProgressBar>,
}

impl Bar {
    pub fn new(enabled: bool, max_steps: usize) -> Bar {
        Bar {
            enabled,
            max_steps,
            start: Instant::now(),
            bar: None,
        }
    }
}

impl Observer for Bar {
    fn on_step(&mut self, row: &TraceRow) {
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
            bar.set_message(format!(
                "E = {:.12e}  |g|rel = {:.2e}",
                row.energy, row.grad
            ));
        }
    }
}

impl Drop for Bar {
    fn drop(&mut self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}
