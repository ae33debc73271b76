//! Ctrl-C and SIGTERM: a process-wide flag that long-running commands poll.
//!
//! The API for any subcommand:
//! - [`install`] once, at the start of a command that polls the flag (optimize, run,
//!   generate, measure, sweep). Until then SIGINT/SIGTERM keep their default action (the
//!   process ends at once), which is right for commands that write nothing.
//! - [`requested`]: whether a stop was asked for. The library sees it through an
//!   [`Observer`] ([`Stop`], or [`Stop::with`] around a progress bar) and ends the run at
//!   the next step boundary with the best points so far.
//! - [`Interrupted`]: the error a command returns after it has saved what it could; `main`
//!   turns it into exit code [`EXIT_CODE`] (130, as shells report SIGINT).
//!
//! The handler only sets the flag (all a signal handler may safely do) and is one-shot: a
//! second Ctrl-C gets the default action and ends the process at once.

use std::sync::atomic::{AtomicBool, Ordering};
use unisphere::optimize::{Observer, TraceRow};

static FLAG: AtomicBool = AtomicBool::new(false);

/// The exit code of an interrupted command: 128 + SIGINT.
pub const EXIT_CODE: u8 = 130;

/// Returned by a command that stopped on a signal after saving what it could.
#[derive(Debug)]
pub struct Interrupted;

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("interrupted")
    }
}

impl std::error::Error for Interrupted {}

#[cfg(unix)]
extern "C" fn on_signal(_: libc::c_int) {
    FLAG.store(true, Ordering::SeqCst);
}

/// Routes SIGINT and SIGTERM to the flag (idempotent).
pub fn install() {
    #[cfg(unix)]
    // SAFETY: sigaction with a handler that only stores to an atomic, which is
    // async-signal-safe; SA_RESETHAND restores the default action after the first signal;
    // SA_RESTART resumes interrupted reads and writes.
    unsafe {
        let mut sa: libc::sigaction = std::mem::zeroed();
        sa.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
        sa.sa_flags = libc::SA_RESETHAND | libc::SA_RESTART;
        libc::sigemptyset(&mut sa.sa_mask);
        for sig in [libc::SIGINT, libc::SIGTERM] {
            libc::sigaction(sig, &sa, std::ptr::null_mut());
        }
    }
}

/// The flag as the library takes it: backends poll it inside long evaluations, so a first
/// Ctrl-C ends even a 9-second evaluation at once.
pub fn flag() -> unisphere::stop::StopFlag {
    unisphere::stop::StopFlag::from_static(&FLAG)
}

/// Whether SIGINT or SIGTERM arrived since [`install`].
pub fn requested() -> bool {
    FLAG.load(Ordering::Relaxed)
}

/// An [`Observer`] that asks the run to stop once a signal arrived, and passes every step
/// (and checkpoint) on to `inner` (a progress bar, a checkpoint writer, or `()`):
/// `Stop::with(())` stops on signals and observes nothing else.
pub struct Stop<O> {
    pub inner: O,
}

impl<O: Observer> Stop<O> {
    pub fn with(inner: O) -> Stop<O> {
        Stop { inner }
    }
}

impl<O: Observer> Observer for Stop<O> {
    fn on_step(&mut self, row: &TraceRow) {
        self.inner.on_step(row);
    }
    fn stop_requested(&self) -> bool {
        requested() || self.inner.stop_requested()
    }
    fn checkpoint_due(&mut self) -> bool {
        self.inner.checkpoint_due()
    }
    fn on_checkpoint(&mut self, points: &[f64], row: &TraceRow) {
        self.inner.on_checkpoint(points, row);
    }
}
