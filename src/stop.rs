//! A stop request that long computations poll: a typed flag handed in by the caller (the
//! CLI's Ctrl-C flag, Python's KeyboardInterrupt, a deadline), never a signal or an
//! environment variable. Backends check it between blocks of pair terms, so one
//! evaluation of 2·10⁵ points (seconds) ends within a block when asked; the measures check
//! it between blocks of their stages.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// A shared, cheap-to-poll stop request. `StopFlag::default()` never stops.
#[derive(Clone, Debug, Default)]
pub struct StopFlag(Inner);

#[derive(Clone, Debug, Default)]
enum Inner {
    #[default]
    Never,
    Static(&'static AtomicBool),
    Shared(Arc<AtomicBool>),
}

impl StopFlag {
    /// A flag that is never set.
    pub fn never() -> StopFlag {
        StopFlag(Inner::Never)
    }

    /// A new flag of its own, set by [`StopFlag::set`] on any clone.
    pub fn new() -> StopFlag {
        StopFlag(Inner::Shared(Arc::new(AtomicBool::new(false))))
    }

    /// A process-wide flag, such as the one a signal handler stores to.
    pub fn from_static(flag: &'static AtomicBool) -> StopFlag {
        StopFlag(Inner::Static(flag))
    }

    /// Whether a stop was asked for.
    #[inline]
    pub fn is_set(&self) -> bool {
        match &self.0 {
            Inner::Never => false,
            Inner::Static(f) => f.load(Ordering::Relaxed),
            Inner::Shared(f) => f.load(Ordering::Relaxed),
        }
    }

    /// Whether this is [`StopFlag::never`] (nothing can set it): waits need not poll.
    pub fn is_never(&self) -> bool {
        matches!(self.0, Inner::Never)
    }

    /// Asks every holder of this flag to stop (no effect on [`StopFlag::never`]).
    pub fn set(&self) {
        match &self.0 {
            Inner::Never => {}
            Inner::Static(f) => f.store(true, Ordering::Relaxed),
            Inner::Shared(f) => f.store(true, Ordering::Relaxed),
        }
    }
}
