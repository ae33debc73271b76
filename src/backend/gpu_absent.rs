//! `backend::gpu` in a build without the `gpu` feature: the options a plan carries, and no
//! device. Every request for a GPU backend is [`GpuError::NotBuilt`], which says how to get
//! one; `auto` runs on the CPU.

use std::time::Duration;

use crate::error::{Error, GpuError};

/// The GPU options a [`Plan`](crate::plan::Plan) carries (as in a build with GPUs, less the
/// graphics APIs to search). Only a named adapter changes anything here: it is an error.
#[derive(Clone, Debug)]
pub struct GpuOptions {
    /// Use the first adapter whose name contains this (case-insensitive).
    pub adapter: Option<String>,
    /// Invocations per workgroup of the forces and step kernels.
    pub workgroup: u32,
    /// How long one wait on the device may take before it is an error.
    pub timeout: Duration,
}

impl Default for GpuOptions {
    fn default() -> Self {
        GpuOptions {
            adapter: None,
            workgroup: 64,
            timeout: Duration::from_secs(120),
        }
    }
}

/// The error for any GPU backend in this build.
pub fn not_built() -> Error {
    GpuError::NotBuilt.into()
}
