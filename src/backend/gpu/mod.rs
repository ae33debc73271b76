//! `gpu`: WGSL compute shaders through wgpu. `allpairs` is the all-pairs backend
//! (`forces.wgsl`, with gradient descent on the device), `cutoff` the cutoff one
//! (`cells.wgsl`); `context` opens the device and holds what both share: buffers, bind
//! groups, counted writes and read-backs, the size check. Each shader has a Rust twin held
//! equal to it by a probe (`probe_potential`, `cutoff::probe_switch`).

mod allpairs;
pub mod context;
pub mod cutoff;

use crate::error::Result;
use crate::potential::Potential;
use crate::sphere::split_f32;
pub use allpairs::{DeviceGd, GpuBackend, StepParams};
pub use context::{list_adapters, pick_adapter, AdapterReport, Gpu, GpuOptions, Transfers};
pub use cutoff::GpuCutoff;
/// The adapter type `pick_adapter` returns (wgpu's).
pub use wgpu::Adapter;

/// Points as double-f32 vec4s: hi = f32(x), lo = f32(x − hi).
fn split(x: &[f64]) -> (Vec<[f32; 4]>, Vec<[f32; 4]>) {
    x.chunks_exact(3)
        .map(|p| {
            let [(h0, l0), (h1, l1), (h2, l2)] = [0, 1, 2].map(|k| split_f32(p[k]));
            ([h0, h1, h2, 1.0], [l0, l1, l2, 0.0])
        })
        .unzip()
}

/// (V, dV/dr) of `pot` at each r, evaluated by potential.wgsl on the device: the test that
/// keeps the WGSL and Rust potentials in lockstep.
pub fn probe_potential(pot: &Potential, rs: &[f32], opts: &GpuOptions) -> Result<Vec<(f64, f64)>> {
    let s = pot.scaled();
    let ws = probe(opts, "probe", bytemuck::bytes_of(&s.f32_params()), rs)?;
    Ok(rs
        .iter()
        .zip(ws)
        .map(|(&r, w)| {
            (
                s.scale * w[0] as f64,
                s.grad_factor() * w[1] as f64 * r as f64,
            )
        })
        .collect())
}

/// Runs the probe shader `name` (entry point of the same name; bindings: 0 the uniform
/// `params`, 1 the inputs, 2 two f32 out per input) over `rs`: how a WGSL function is held
/// equal to its Rust twin.
pub(crate) fn probe(
    opts: &GpuOptions,
    name: &str,
    params: &[u8],
    rs: &[f32],
) -> Result<Vec<[f32; 2]>> {
    let gpu = Gpu::new(&context::pick_adapter(opts, false)?, opts.timeout)?;
    use wgpu::BufferUsages as U;
    let params = gpu.init("probe params", params, U::UNIFORM);
    let input = gpu.init("probe input", bytemuck::cast_slice(rs), U::STORAGE);
    let out = gpu.storage("probe output", 8 * rs.len() as u64, U::COPY_SRC);
    let module = gpu.module(name);
    let pipe = gpu.pipeline(&module, name, &[]);
    let bg = gpu.bind_in_order(&pipe, &[&params, &input, &out]);
    let d = &gpu.device;
    let mut enc = d.create_command_encoder(&Default::default());
    {
        let mut pass = enc.begin_compute_pass(&Default::default());
        pass.set_pipeline(&pipe);
        pass.set_bind_group(0, &bg, &[]);
        pass.dispatch_workgroups((rs.len() as u32).div_ceil(64), 1, 1);
    }
    gpu.queue.submit([enc.finish()]);
    let bytes = gpu.read(&out, 8 * rs.len() as u64)?;
    Ok(bytemuck::cast_slice(&bytes).to_vec())
}
