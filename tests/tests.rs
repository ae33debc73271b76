//! The integration tests: one binary (linking the library, wgpu included, once), a module
//! per area. Run one area with `cargo test --release --test tests AREA::`.

mod common;

mod converge;
mod cutoff;
mod experiments;
mod farfield;
mod generators;
mod gpu;
mod gpu_cutoff;
mod hessian;
mod interrupt;
mod kernel_f64;
mod measure;
mod optimize;
mod paper;
mod plan;
mod plot;
mod points_io;
mod potentials;
mod qmc;
mod reliability;
mod search;
mod tammes;
mod view;
mod voronoi_exact;
