//! The all-pairs GPU backend: energy and gradient from `forces.wgsl`; gradient descent runs
//! entirely on the device (`step.wgsl`, `reduce.wgsl`) and reads back 16 bytes per step;
//! L-BFGS uploads points and reads gradients once per evaluation.

use super::context::{self, AdapterReport, Gpu, GpuOptions, Transfers};
use super::split;
use crate::backend::{Backend, GdEngine, GdState, Precision};
use crate::error::{GpuError, Result};
use crate::potential::{Potential, Scaled};
use crate::sum::NeumaierSum;
use bytemuck::{Pod, Zeroable};
use std::sync::Arc;

/// Mirrors `StepParams` in step.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct StepParams {
    n: u32,
    eta: f32,
    _pad: [u32; 2],
}

const REDUCE_WG: u32 = 256;
/// j-points per forces dispatch: bounds each invocation's loop and each dispatch's run time.
const J_CHUNK: u32 = 16384;

/// Buffers and bind groups for one N, built once and reused across evaluations and steps.
/// Slots 0 and 1 hold two point sets (current and trial) with their gradients.
struct Buffers {
    n: usize,
    hi: [wgpu::Buffer; 2],
    lo: [wgpu::Buffer; 2],
    grad: [wgpu::Buffer; 2],
    result: wgpu::Buffer,
    step_params: wgpu::Buffer,
    /// Per slot, one bind group per j-chunk.
    forces_bg: [Vec<wgpu::BindGroup>; 2],
    reduce_bg: [wgpu::BindGroup; 2],
    partials_bg: wgpu::BindGroup,
    step_bg: [wgpu::BindGroup; 2],
    partial_count: u32,
}

/// The device, its pipelines and the potential's constants: shared (Arc) by the backend
/// and its device GD engine.
struct Kernels {
    gpu: Gpu,
    pot: Potential,
    wg: u32,
    forces: wgpu::ComputePipeline,
    reduce_points: wgpu::ComputePipeline,
    reduce_partials: wgpu::ComputePipeline,
    step: wgpu::ComputePipeline,
    pot_params: wgpu::Buffer,
    /// The shift of the form `pot_params` holds now (see [`Kernels::use_scaled`]).
    params_shift: std::sync::Mutex<f64>,
}

pub struct GpuBackend {
    k: Arc<Kernels>,
    bufs: Option<Arc<Buffers>>,
    stop: crate::stop::StopFlag,
}

impl GpuBackend {
    /// Opens the adapter `opts` names (or the best one) for potential `pot`.
    pub fn new(pot: Potential, opts: &GpuOptions) -> Result<GpuBackend> {
        GpuBackend::on(pot, &context::pick_adapter(opts, false)?, opts)
    }

    /// Opens a chosen adapter for potential `pot`.
    pub fn on(pot: Potential, adapter: &wgpu::Adapter, opts: &GpuOptions) -> Result<GpuBackend> {
        let gpu = Gpu::new(adapter, opts.timeout)?;
        let wg = opts.workgroup;
        if !((1..=256).contains(&wg) && wg <= gpu.info.max_compute_invocations_per_workgroup) {
            return Err(GpuError::Workgroup(wg).into());
        }
        let constants = [("WG", wg as f64)];
        let forces_mod = gpu.module("forces");
        let reduce_mod = gpu.module("reduce");
        let step_mod = gpu.module("step");
        let scaled = pot.scaled();
        let pot_params = gpu.init(
            "pot params",
            bytemuck::bytes_of(&scaled.f32_params()),
            wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        );
        let k = Kernels {
            forces: gpu.pipeline(&forces_mod, "forces", &constants),
            reduce_points: gpu.pipeline(&reduce_mod, "reduce_points", &[]),
            reduce_partials: gpu.pipeline(&reduce_mod, "reduce_partials", &[]),
            step: gpu.pipeline(&step_mod, "step", &constants),
            gpu,
            pot,
            wg,
            pot_params,
            params_shift: std::sync::Mutex::new(0.0),
        };
        Ok(GpuBackend {
            k: Arc::new(k),
            bufs: None,
            stop: Default::default(),
        })
    }

    pub fn info(&self) -> &AdapterReport {
        &self.k.gpu.info
    }

    /// Host↔device traffic so far (device GD engines included).
    pub fn transfers(&self) -> Transfers {
        self.k.gpu.transfers()
    }

    /// A clear error, before any work, when N points do not fit the device's buffers.
    pub fn check_fits(&self, n: usize) -> Result<(), GpuError> {
        self.k.gpu.check_fits(n)
    }

    fn buffers(&mut self, n: usize) -> Result<Arc<Buffers>> {
        if let Some(b) = self.bufs.as_ref().filter(|b| b.n == n) {
            return Ok(b.clone());
        }
        self.check_fits(n)?;
        let k = &*self.k;
        let gpu = &k.gpu;
        use wgpu::BufferUsages as U;
        let storage = |label: &str| gpu.storage(label, 16 * n as u64, U::COPY_DST | U::COPY_SRC);
        let hi = [storage("hi0"), storage("hi1")];
        let lo = [storage("lo0"), storage("lo1")];
        let grad = [storage("grad0"), storage("grad1")];
        let partial_count = (n as u32).div_ceil(REDUCE_WG);
        let partial = gpu.storage("partials", 16 * partial_count as u64, U::empty());
        let result = gpu.storage("result", 16, U::COPY_SRC);
        let counts = gpu.init(
            "counts",
            bytemuck::cast_slice(&[n as u32, partial_count, 0, 0]),
            U::UNIFORM,
        );
        let step_params = gpu.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("step params"),
            size: std::mem::size_of::<StepParams>() as u64,
            usage: U::UNIFORM | U::COPY_DST,
            mapped_at_creation: false,
        });
        let bg = |p: &wgpu::ComputePipeline, entries: &[(u32, &wgpu::Buffer)]| {
            gpu.bind_group(p, entries)
        };
        let chunks: Vec<wgpu::Buffer> = (0..(n as u32).div_ceil(J_CHUNK))
            .map(|c| {
                let (begin, end) = (c * J_CHUNK, ((c + 1) * J_CHUNK).min(n as u32));
                gpu.init(
                    "chunk",
                    bytemuck::cast_slice(&[begin, end, (c > 0) as u32, 0]),
                    U::UNIFORM,
                )
            })
            .collect();
        let forces_bg = [0, 1].map(|s| {
            chunks
                .iter()
                .map(|ch| {
                    bg(
                        &k.forces,
                        &[
                            (0, &k.pot_params),
                            (1, &counts),
                            (2, &hi[s]),
                            (3, &lo[s]),
                            (4, &grad[s]),
                            (5, ch),
                        ],
                    )
                })
                .collect()
        });
        let reduce_bg = [0, 1].map(|s| {
            bg(
                &k.reduce_points,
                &[(0, &counts), (1, &grad[s]), (2, &hi[s]), (3, &partial)],
            )
        });
        let partials_bg = bg(
            &k.reduce_partials,
            &[(0, &counts), (3, &partial), (4, &result)],
        );
        let step_bg = [0, 1].map(|s| {
            bg(
                &k.step,
                &[
                    (0, &step_params),
                    (1, &hi[s]),
                    (2, &lo[s]),
                    (3, &grad[s]),
                    (4, &hi[1 - s]),
                    (5, &lo[1 - s]),
                ],
            )
        });
        let b = Arc::new(Buffers {
            n,
            hi,
            lo,
            grad,
            result,
            step_params,
            forces_bg,
            reduce_bg,
            partials_bg,
            step_bg,
            partial_count,
        });
        self.bufs = Some(b.clone());
        Ok(b)
    }

    /// Uploads `x` into slot `slot` of buffers sized for it.
    fn upload(&mut self, x: &[f64], slot: usize) -> Result<Arc<Buffers>> {
        let n = x.len() / 3;
        let b = self.buffers(n)?;
        let (hi, lo) = split(x);
        let gpu = &self.k.gpu;
        gpu.write(&b.hi[slot], bytemuck::cast_slice(&hi));
        gpu.write(&b.lo[slot], bytemuck::cast_slice(&lo));
        Ok(b)
    }
}

impl Kernels {
    /// Puts `sc`'s constants into the uniform the shaders read, where its shift differs
    /// from the one there (one 32-byte upload, only at large α when the closest pair moved).
    fn use_scaled(&self, sc: &Scaled) {
        let mut now = self.params_shift.lock().expect("params shift");
        if *now != sc.shift {
            self.gpu
                .write(&self.pot_params, bytemuck::bytes_of(&sc.f32_params()));
            *now = sc.shift;
        }
    }

    /// Records the passes: [step slot → 1−slot], forces, [reductions] on `target`.
    fn encode(
        &self,
        b: &Buffers,
        step_from: Option<usize>,
        target: usize,
        reduce: bool,
    ) -> wgpu::CommandBuffer {
        let groups = (b.n as u32).div_ceil(self.wg);
        let mut enc = self.gpu.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: None,
                timestamp_writes: None,
            });
            if let Some(from) = step_from {
                pass.set_pipeline(&self.step);
                pass.set_bind_group(0, &b.step_bg[from], &[]);
                pass.dispatch_workgroups(groups, 1, 1);
            }
            pass.set_pipeline(&self.forces);
            for chunk in &b.forces_bg[target] {
                pass.set_bind_group(0, chunk, &[]);
                pass.dispatch_workgroups(groups, 1, 1);
            }
            if reduce {
                pass.set_pipeline(&self.reduce_points);
                pass.set_bind_group(0, &b.reduce_bg[target], &[]);
                pass.dispatch_workgroups(b.partial_count, 1, 1);
                pass.set_pipeline(&self.reduce_partials);
                pass.set_bind_group(0, &b.partials_bg, &[]);
                pass.dispatch_workgroups(1, 1, 1);
            }
        }
        enc.finish()
    }

    /// The state from the 16-byte reduction, in the scaled form `sc` the pass ran with.
    fn reduced(&self, b: &Buffers, sc: &Scaled) -> Result<GdState, GpuError> {
        let bytes = self.gpu.read(&b.result, 16)?;
        let r: &[f32] = bytemuck::cast_slice(&bytes);
        let mean = r[1] as f64 / b.n as f64;
        let rel = if mean > 0.0 { r[2] as f64 / mean } else { 0.0 };
        Ok(GdState {
            energy: 0.5 * sc.scale * r[0] as f64,
            rel_grad: rel,
            max_grad: sc.grad_factor().abs() * r[2] as f64,
        })
    }
}

impl Backend for GpuBackend {
    fn name(&self) -> String {
        format!("gpu ({})", self.k.gpu.info.name)
    }

    fn energy_grad(&mut self, x: &[f64], grad: &mut [f64]) -> Result<f64> {
        let n = x.len() / 3;
        let sc = crate::backend::cpu_f32::scaled_at(&self.k.pot, x);
        let b = self.upload(x, 0)?;
        let k = &*self.k;
        k.use_scaled(&sc);
        let sub = k.gpu.queue.submit([k.encode(&b, None, 0, false)]);
        // The host waits polling the stop flag: Ctrl-C ends an evaluation of seconds (10⁵
        // points on lavapipe) within 50 ms; the abandoned dispatches finish on the device.
        if !k.gpu.wait_stoppable(sub, &self.stop)? {
            return Err(crate::error::Error::Interrupted);
        }
        let bytes = k.gpu.read(&b.grad[0], 16 * n as u64)?;
        let rows: &[[f32; 4]] = bytemuck::cast_slice(&bytes);
        let gf = sc.grad_factor();
        let mut e = NeumaierSum::default();
        for (g, r) in grad.chunks_exact_mut(3).zip(rows) {
            for c in 0..3 {
                g[c] = gf * r[c] as f64;
            }
            e.add(r[3] as f64);
        }
        Ok(0.5 * sc.scale * e.value())
    }

    fn set_stop(&mut self, stop: crate::stop::StopFlag) {
        self.stop = stop;
    }

    fn stop_flag(&self) -> crate::stop::StopFlag {
        self.stop.clone()
    }

    fn kernel_seconds(&mut self, x: &[f64]) -> Result<Option<f64>> {
        if !self
            .k
            .gpu
            .device
            .features()
            .contains(wgpu::Features::TIMESTAMP_QUERY)
        {
            return Ok(None);
        }
        let b = self.upload(x, 0)?;
        let k = &*self.k;
        let d = &k.gpu.device;
        let set = d.create_query_set(&wgpu::QuerySetDescriptor {
            label: None,
            ty: wgpu::QueryType::Timestamp,
            count: 2,
        });
        let resolved = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("timestamps"),
            size: 16,
            usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let mut enc = d.create_command_encoder(&Default::default());
        {
            let writes = wgpu::ComputePassTimestampWrites {
                query_set: &set,
                beginning_of_pass_write_index: Some(0),
                end_of_pass_write_index: Some(1),
            };
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: None,
                timestamp_writes: Some(writes),
            });
            pass.set_pipeline(&k.forces);
            for chunk in &b.forces_bg[0] {
                pass.set_bind_group(0, chunk, &[]);
                pass.dispatch_workgroups((b.n as u32).div_ceil(k.wg), 1, 1);
            }
        }
        enc.resolve_query_set(&set, 0..2, &resolved, 0);
        k.gpu.queue.submit([enc.finish()]);
        let bytes = k.gpu.read(&resolved, 16)?;
        let t: &[u64] = bytemuck::cast_slice(&bytes);
        let ticks = t[1].saturating_sub(t[0]) as f64;
        Ok(Some(
            ticks * k.gpu.queue.get_timestamp_period() as f64 * 1e-9,
        ))
    }

    fn precision(&self) -> f64 {
        1e-7
    }

    fn potential(&self) -> Potential {
        self.k.pot
    }

    fn pair_precision(&self) -> Precision {
        Precision::F32
    }

    fn gd_engine(&mut self, start: &[f64]) -> Option<Result<Box<dyn GdEngine>>> {
        Some(
            self.device_gd(start)
                .map(|e| Box::new(e) as Box<dyn GdEngine>),
        )
    }
}

impl GpuBackend {
    /// GD with the points on the device, from `start`.
    pub fn device_gd(&mut self, start: &[f64]) -> Result<DeviceGd> {
        // The shift is chosen at the start and kept: GD's accepted steps lower the energy,
        // so the largest term grows by far less than f32's headroom above it (2^126).
        let sc = crate::backend::cpu_f32::scaled_at(&self.k.pot, start);
        let b = self.upload(start, 0)?;
        let k = self.k.clone();
        k.use_scaled(&sc);
        k.gpu.queue.submit([k.encode(&b, None, 0, true)]);
        let now = k.reduced(&b, &sc)?;
        Ok(DeviceGd {
            k,
            sc,
            b,
            cur: 0,
            now,
            next: now,
            evaluations: 1,
        })
    }
}

/// GD with the points, gradients and reductions on the device.
pub struct DeviceGd {
    k: Arc<Kernels>,
    /// The scaled form of this run (its shift fixed at the start).
    sc: Scaled,
    b: Arc<Buffers>,
    cur: usize,
    now: GdState,
    next: GdState,
    evaluations: usize,
}

impl GdEngine for DeviceGd {
    fn current(&self) -> GdState {
        self.now
    }

    fn trial(&mut self, eta: f64) -> Result<GdState> {
        let (k, b) = (&*self.k, &*self.b);
        // x − η∇E with ∇E = grad_factor·grad.xyz.
        let p = StepParams {
            n: b.n as u32,
            eta: (-eta * self.sc.grad_factor()) as f32,
            _pad: [0; 2],
        };
        k.use_scaled(&self.sc);
        k.gpu.write(&b.step_params, bytemuck::bytes_of(&p));
        k.gpu
            .queue
            .submit([k.encode(b, Some(self.cur), 1 - self.cur, true)]);
        self.evaluations += 1;
        self.next = k.reduced(b, &self.sc)?;
        Ok(self.next)
    }

    fn accept(&mut self) {
        self.cur = 1 - self.cur;
        self.now = self.next;
    }

    fn points(&mut self) -> Result<Vec<f64>> {
        let (k, b) = (&*self.k, &*self.b);
        let size = 16 * b.n as u64;
        let hi = k.gpu.read(&b.hi[self.cur], size)?;
        let lo = k.gpu.read(&b.lo[self.cur], size)?;
        let (hi, lo): (&[[f32; 4]], &[[f32; 4]]) =
            (bytemuck::cast_slice(&hi), bytemuck::cast_slice(&lo));
        let mut x: Vec<f64> = hi
            .iter()
            .zip(lo)
            .flat_map(|(h, l)| (0..3).map(move |c| h[c] as f64 + l[c] as f64))
            .collect();
        crate::sphere::normalize(&mut x);
        Ok(x)
    }

    fn evaluations(&self) -> usize {
        self.evaluations
    }
}
