//! The paper's experiments on top of the library: sweeps over sizes, potentials and α
//! ([`sweep`]), the stability test's noise ([`perturb`]), the paper's fits ([`fit`]), the
//! sweep tables they read and write ([`table`]), the figures' data and builders
//! ([`figures`]), the whole reproduction with its index ([`paper`]) and its section beyond
//! the paper, the LP minimum against a global search ([`global`]).

#[cfg(feature = "plot")]
pub mod figures;
pub mod fit;
#[cfg(feature = "plot")]
pub mod global;
#[cfg(feature = "plot")]
pub mod paper;
pub mod perturb;
pub mod sweep;
pub mod table;

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    #[error(transparent)]
    Run(#[from] crate::error::Error),
    #[error("{}: {why}", path.display())]
    Table { path: PathBuf, why: String },
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Fit(#[from] fit::FitError),
    #[cfg(feature = "plot")]
    #[error(transparent)]
    Plot(#[from] crate::report::plot::PlotError),
    /// The observer asked to stop; what was finished is saved (rerun to resume).
    #[error("interrupted")]
    Interrupted,
}

pub type Result<T, E = ExperimentError> = std::result::Result<T, E>;
