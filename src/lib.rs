//! unisphere: the most uniform distributions of points on the unit sphere.
//!
//! Generators ([`generate`]), a point-set type with file formats ([`points`]), the paper's
//! potentials ([`potential`]), backends that evaluate energies and gradients on the CPU or a
//! GPU ([`backend`]), optimizers ([`optimize`]) and the uniformity measures of Del Bono,
//! Nicoletti & Ricci-Tersenghi, "The most uniform distribution of points on the sphere"
//! ([`measure`]).
//!
//! ```
//! use unisphere::{backend, generate, measure, optimize, potential::{Kind, Potential}};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let start = generate::lp(4, 4)?; // 482 lattice points
//! let pot = Potential::new(Kind::V3, Some(7.0), None, start.len())?;
//! let mut cpu = backend::make(backend::BackendKind::Cpu, pot)?;
//! let out = optimize::optimize(&start, cpu.as_mut(), &optimize::Options::default())?;
//! let report = measure::measure(&out.points, &measure::Options::default())?;
//! assert_eq!(report.voronoi.counts[&5], 12);
//! # Ok(())
//! # }
//! ```

//!
//! The crate is layered; an arrow only points down (ARCHITECTURE.md draws it):
//! `points`, `potential`, `sum`, `sphere`, `grid`, `error` → `generate`, `backend` → `optimize`,
//! `measure` → `plan` → `report`. The command line (`src/cli`, behind the default `cli`
//! feature) sits on top; the library prints nothing, reads no environment variable and
//! returns typed [`Error`]s.

pub mod backend;
pub mod error;
pub mod experiments;
pub mod generate;
pub mod grid;
pub mod limits;
pub mod measure;
pub mod optimize;
pub mod plan;
pub mod points;
pub mod potential;
pub mod report;
pub mod search;
pub mod sphere;
pub mod stop;
pub mod sum;
pub mod view;

pub use error::{Error, Result};
pub use points::PointSet;
