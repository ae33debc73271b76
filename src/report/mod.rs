//! What the tool shows people and machines: aligned text tables, and the summaries that
//! commands print as a table or as JSON. Rendering returns strings; the caller prints.

pub mod palette;
#[cfg(feature = "plot")]
pub mod plot;
mod summary;
mod table;

pub use summary::{CutoffSummary, FarFieldCheck, FarFieldSummary, Run, RunSummary};
pub use table::{key_values, Table};

/// Pretty JSON of any report (what the command line prints for machines).
pub fn json<T: serde::Serialize>(value: &T) -> String {
    serde_json::to_string_pretty(value).expect("reports serialize")
}
