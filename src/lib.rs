//! unisphere: the most uniform distributions of points on the unit sphere.
//!
//! Generators ([`generate`]), a point-set type with file formats ([`points`]), potentials
//! and optimizers, and the uniformity measures of Del Bono, Nicoletti & Ricci-Tersenghi,
//! "The most uniform distribution of points on the sphere".

pub mod backend;
pub mod generate;
pub mod measure;
pub mod optimize;
pub mod points;
pub mod potential;

pub use points::PointSet;
