//! `gpu`: WGSL compute shaders through wgpu. Energy and gradient come from `forces.wgsl`;
//! gradient descent runs entirely on the device (`step.wgsl`, `reduce.wgsl`) and reads back
//! 16 bytes per step; L-BFGS uploads points and reads gradients once per evaluation.

pub mod context;

use super::{Backend, KahanSum};
use crate::optimize::gd::GdEngine;
use crate::potential::{Potential, Scaled};
use bytemuck::{Pod, Zeroable};
pub use context::{list_adapters, pick_adapter, AdapterReport, Gpu};
use wgpu::util::DeviceExt;

/// Mirrors `PotParams` in potential.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct PotParams {
    unit: f32,
    alpha: f32,
    beta: f32,
    beta_log2e: f32,
    int_alpha: u32,
    use_exp: u32,
    _pad: [u32; 2],
}

impl PotParams {
    fn new(s: &Scaled) -> PotParams {
        PotParams {
            unit: s.unit as f32,
            alpha: s.alpha as f32,
            beta: s.beta as f32,
            beta_log2e: (-s.beta * std::f64::consts::LOG2_E) as f32,
            int_alpha: s.int_alpha.unwrap_or(0),
            use_exp: (s.beta != 0.0) as u32,
            _pad: [0; 2],
        }
    }
}

/// Mirrors `StepParams` in step.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct StepParams {
    n: u32,
    eta: f32,
    _pad: [u32; 2],
}

/// Host↔device traffic, counted so tests can hold GD to "no point set per step".
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Transfers {
    pub uploads: usize,
    pub upload_bytes: u64,
    pub readbacks: usize,
    pub readback_bytes: u64,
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

pub struct GpuBackend {
    gpu: Gpu,
    scaled: Scaled,
    wg: u32,
    forces: wgpu::ComputePipeline,
    reduce_points: wgpu::ComputePipeline,
    reduce_partials: wgpu::ComputePipeline,
    step: wgpu::ComputePipeline,
    pot_params: wgpu::Buffer,
    bufs: Option<Buffers>,
    pub transfers: Transfers,
}

/// Points as double-f32 vec4s: hi = f32(x), lo = f32(x − hi).
fn split(x: &[f64]) -> (Vec<[f32; 4]>, Vec<[f32; 4]>) {
    x.chunks_exact(3)
        .map(|p| {
            let h = [p[0] as f32, p[1] as f32, p[2] as f32];
            let l = [
                (p[0] - h[0] as f64) as f32,
                (p[1] - h[1] as f64) as f32,
                (p[2] - h[2] as f64) as f32,
            ];
            ([h[0], h[1], h[2], 1.0], [l[0], l[1], l[2], 0.0])
        })
        .unzip()
}

impl GpuBackend {
    /// Opens `adapter` (by name, or the best one) for potential `pot`.
    pub fn new(pot: Potential, adapter: Option<&str>) -> anyhow::Result<GpuBackend> {
        GpuBackend::on(pot, &context::pick_adapter(adapter, false)?)
    }

    /// Opens a chosen adapter for potential `pot`.
    pub fn on(pot: Potential, adapter: &wgpu::Adapter) -> anyhow::Result<GpuBackend> {
        let gpu = Gpu::new(adapter)?;
        let wg: u32 = std::env::var("UNISPHERE_GPU_WG")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(64);
        anyhow::ensure!(
            (1..=256).contains(&wg) && wg <= gpu.info.max_compute_invocations_per_workgroup,
            "UNISPHERE_GPU_WG = {wg} must be in 1..=256 and within the device's workgroup limit"
        );
        let constants = [("WG", wg as f64)];
        let forces_mod = gpu.module("forces");
        let reduce_mod = gpu.module("reduce");
        let step_mod = gpu.module("step");
        let scaled = pot.scaled();
        let pot_params = gpu
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("pot params"),
                contents: bytemuck::bytes_of(&PotParams::new(&scaled)),
                usage: wgpu::BufferUsages::UNIFORM,
            });
        Ok(GpuBackend {
            forces: gpu.pipeline(&forces_mod, "forces", &constants),
            reduce_points: gpu.pipeline(&reduce_mod, "reduce_points", &[]),
            reduce_partials: gpu.pipeline(&reduce_mod, "reduce_partials", &[]),
            step: gpu.pipeline(&step_mod, "step", &constants),
            gpu,

            scaled,
            wg,
            pot_params,
            bufs: None,
            transfers: Transfers::default(),
        })
    }

    pub fn info(&self) -> &AdapterReport {
        &self.gpu.info
    }

    /// A clear error, before any work, when N points do not fit the device's buffers.
    pub fn check_fits(&self, n: usize) -> anyhow::Result<()> {
        anyhow::ensure!(
            n as u64 <= self.gpu.info.max_points,
            "N = {n} points do not fit this GPU: {} holds at most {} points per buffer (its \
             max_storage_buffer_binding_size is {} bytes); use fewer points or --backend cpu",
            self.gpu.info.name,
            self.gpu.info.max_points,
            self.gpu.info.max_storage_buffer_binding_size
        );
        Ok(())
    }

    fn buffers(&mut self, n: usize) -> anyhow::Result<&Buffers> {
        if self.bufs.as_ref().is_some_and(|b| b.n == n) {
            return Ok(self.bufs.as_ref().expect("checked"));
        }
        self.check_fits(n)?;
        let d = &self.gpu.device;
        let storage = |label: &str| {
            d.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: 16 * n as u64,
                usage: wgpu::BufferUsages::STORAGE
                    | wgpu::BufferUsages::COPY_DST
                    | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            })
        };
        let hi = [storage("hi0"), storage("hi1")];
        let lo = [storage("lo0"), storage("lo1")];
        let grad = [storage("grad0"), storage("grad1")];
        let partial_count = (n as u32).div_ceil(REDUCE_WG);
        let partial = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("partials"),
            size: 16 * partial_count as u64,
            usage: wgpu::BufferUsages::STORAGE,
            mapped_at_creation: false,
        });
        let result = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("result"),
            size: 16,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let counts = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("counts"),
            contents: bytemuck::cast_slice(&[n as u32, partial_count, 0, 0]),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let step_params = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("step params"),
            size: std::mem::size_of::<StepParams>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bg = |p: &wgpu::ComputePipeline, entries: &[(u32, &wgpu::Buffer)]| {
            let entries: Vec<wgpu::BindGroupEntry> = entries
                .iter()
                .map(|(b, buf)| wgpu::BindGroupEntry {
                    binding: *b,
                    resource: buf.as_entire_binding(),
                })
                .collect();
            d.create_bind_group(&wgpu::BindGroupDescriptor {
                label: None,
                layout: &p.get_bind_group_layout(0),
                entries: &entries,
            })
        };
        let chunks: Vec<wgpu::Buffer> = (0..(n as u32).div_ceil(J_CHUNK))
            .map(|c| {
                let (begin, end) = (c * J_CHUNK, ((c + 1) * J_CHUNK).min(n as u32));
                d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("chunk"),
                    contents: bytemuck::cast_slice(&[begin, end, (c > 0) as u32, 0]),
                    usage: wgpu::BufferUsages::UNIFORM,
                })
            })
            .collect();
        let forces_bg = [0, 1].map(|k| {
            chunks
                .iter()
                .map(|ch| {
                    bg(
                        &self.forces,
                        &[
                            (0, &self.pot_params),
                            (1, &counts),
                            (2, &hi[k]),
                            (3, &lo[k]),
                            (4, &grad[k]),
                            (5, ch),
                        ],
                    )
                })
                .collect()
        });
        let reduce_bg = [0, 1].map(|k| {
            bg(
                &self.reduce_points,
                &[(0, &counts), (1, &grad[k]), (2, &hi[k]), (3, &partial)],
            )
        });
        let partials_bg = bg(
            &self.reduce_partials,
            &[(0, &counts), (3, &partial), (4, &result)],
        );
        let step_bg = [0, 1].map(|k| {
            bg(
                &self.step,
                &[
                    (0, &step_params),
                    (1, &hi[k]),
                    (2, &lo[k]),
                    (3, &grad[k]),
                    (4, &hi[1 - k]),
                    (5, &lo[1 - k]),
                ],
            )
        });
        self.bufs = Some(Buffers {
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
        Ok(self.bufs.as_ref().expect("just built"))
    }

    fn upload(&mut self, x: &[f64], slot: usize) -> anyhow::Result<()> {
        let n = x.len() / 3;
        self.buffers(n)?;
        let b = self.bufs.as_ref().expect("built");
        let (hi, lo) = split(x);
        self.gpu
            .queue
            .write_buffer(&b.hi[slot], 0, bytemuck::cast_slice(&hi));
        self.gpu
            .queue
            .write_buffer(&b.lo[slot], 0, bytemuck::cast_slice(&lo));
        self.transfers.uploads += 1;
        self.transfers.upload_bytes += 32 * n as u64;
        Ok(())
    }

    /// Records the passes: [step slot → 1−slot], forces, [reductions] on `target`.
    fn encode(&self, step_from: Option<usize>, target: usize, reduce: bool) -> wgpu::CommandBuffer {
        let b = self.bufs.as_ref().expect("buffers exist");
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

    fn read(
        &mut self,
        which: impl Fn(&Buffers) -> &wgpu::Buffer,
        size: u64,
    ) -> anyhow::Result<Vec<u8>> {
        let b = self.bufs.as_ref().expect("buffers exist");
        let bytes = self.gpu.read(which(b), size)?;
        self.transfers.readbacks += 1;
        self.transfers.readback_bytes += size;
        Ok(bytes)
    }

    /// (energy, relative tangential gradient, max |∇_t E_i|) from the 16-byte reduction.
    fn reduced(&mut self) -> anyhow::Result<(f64, f64, f64)> {
        let n = self.bufs.as_ref().expect("buffers exist").n as f64;
        let bytes = self.read(|b| &b.result, 16)?;
        let r: &[f32] = bytemuck::cast_slice(&bytes);
        let s = self.scaled.scale;
        let mean = r[1] as f64 / n;
        let rel = if mean > 0.0 { r[2] as f64 / mean } else { 0.0 };
        Ok((0.5 * s * r[0] as f64, rel, s * r[2] as f64))
    }
}

impl Backend for GpuBackend {
    fn name(&self) -> String {
        format!("gpu ({})", self.gpu.info.name)
    }

    fn energy_grad(&mut self, x: &[f64], grad: &mut [f64]) -> anyhow::Result<f64> {
        let n = x.len() / 3;
        self.upload(x, 0)?;
        let cmd = self.encode(None, 0, false);
        self.gpu.queue.submit([cmd]);
        let bytes = self.read(|b| &b.grad[0], 16 * n as u64)?;
        let rows: &[[f32; 4]] = bytemuck::cast_slice(&bytes);
        let s = self.scaled.scale;
        let mut e = KahanSum::default();
        for (g, r) in grad.chunks_exact_mut(3).zip(rows) {
            for k in 0..3 {
                g[k] = -s * r[k] as f64;
            }
            e.add(r[3] as f64);
        }
        Ok(0.5 * s * e.value())
    }

    fn kernel_seconds(&mut self, x: &[f64]) -> anyhow::Result<Option<f64>> {
        if !self
            .gpu
            .device
            .features()
            .contains(wgpu::Features::TIMESTAMP_QUERY)
        {
            return Ok(None);
        }
        self.upload(x, 0)?;
        let d = &self.gpu.device;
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
        let b = self.bufs.as_ref().expect("buffers exist");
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
            pass.set_pipeline(&self.forces);
            for chunk in &b.forces_bg[0] {
                pass.set_bind_group(0, chunk, &[]);
                pass.dispatch_workgroups((b.n as u32).div_ceil(self.wg), 1, 1);
            }
        }
        enc.resolve_query_set(&set, 0..2, &resolved, 0);
        self.gpu.queue.submit([enc.finish()]);
        let bytes = self.gpu.read(&resolved, 16)?;
        let t: &[u64] = bytemuck::cast_slice(&bytes);
        let ticks = t[1].saturating_sub(t[0]) as f64;
        Ok(Some(
            ticks * self.gpu.queue.get_timestamp_period() as f64 * 1e-9,
        ))
    }

    fn precision(&self) -> f64 {
        1e-7
    }

    fn has_gd_engine(&self) -> bool {
        true
    }

    fn gd_engine(&mut self, start: &[f64]) -> anyhow::Result<Box<dyn GdEngine + '_>> {
        self.upload(start, 0)?;
        let cmd = self.encode(None, 0, true);
        self.gpu.queue.submit([cmd]);
        let now = self.reduced()?;
        Ok(Box::new(DeviceGd {
            b: self,
            cur: 0,
            now,
            next: now,
            evaluations: 1,
        }))
    }
}

/// GD with the points, gradients and reductions on the device.
struct DeviceGd<'a> {
    b: &'a mut GpuBackend,
    cur: usize,
    now: (f64, f64, f64),
    next: (f64, f64, f64),
    evaluations: usize,
}

impl GdEngine for DeviceGd<'_> {
    fn current(&self) -> (f64, f64, f64) {
        self.now
    }

    fn trial(&mut self, eta: f64) -> anyhow::Result<f64> {
        let bufs = self.b.bufs.as_ref().expect("buffers exist");
        // x − η∇E with ∇E = −scale·grad.xyz.
        let p = StepParams {
            n: bufs.n as u32,
            eta: (eta * self.b.scaled.scale) as f32,
            _pad: [0; 2],
        };
        self.b
            .gpu
            .queue
            .write_buffer(&bufs.step_params, 0, bytemuck::bytes_of(&p));
        let cmd = self.b.encode(Some(self.cur), 1 - self.cur, true);
        self.b.gpu.queue.submit([cmd]);
        self.evaluations += 1;
        self.next = self.b.reduced()?;
        Ok(self.next.0)
    }

    fn accept(&mut self) {
        self.cur = 1 - self.cur;
        self.now = self.next;
    }

    fn points(&mut self) -> anyhow::Result<Vec<f64>> {
        let n = self.b.bufs.as_ref().expect("buffers exist").n as u64;
        let cur = self.cur;
        let hi = self.b.read(|b| &b.hi[cur], 16 * n)?;
        let lo = self.b.read(|b| &b.lo[cur], 16 * n)?;
        let (hi, lo): (&[[f32; 4]], &[[f32; 4]]) =
            (bytemuck::cast_slice(&hi), bytemuck::cast_slice(&lo));
        let mut x: Vec<f64> = hi
            .iter()
            .zip(lo)
            .flat_map(|(h, l)| (0..3).map(move |k| h[k] as f64 + l[k] as f64))
            .collect();
        crate::optimize::normalize(&mut x);
        Ok(x)
    }

    fn evaluations(&self) -> usize {
        self.evaluations
    }
}

/// (V, dV/dr) of `pot` at each r, evaluated by potential.wgsl on the device: the test that
/// keeps the WGSL and Rust potentials in lockstep.
pub fn probe_potential(
    pot: &Potential,
    rs: &[f32],
    adapter: Option<&str>,
) -> anyhow::Result<Vec<(f64, f64)>> {
    let gpu = Gpu::new(&context::pick_adapter(adapter, false)?)?;
    let s = pot.scaled();
    let d = &gpu.device;
    let params = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: None,
        contents: bytemuck::bytes_of(&PotParams::new(&s)),
        usage: wgpu::BufferUsages::UNIFORM,
    });
    let input = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: None,
        contents: bytemuck::cast_slice(rs),
        usage: wgpu::BufferUsages::STORAGE,
    });
    let out = d.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size: 8 * rs.len() as u64,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let module = gpu.module("probe");
    let pipe = gpu.pipeline(&module, "probe", &[]);
    let bg = d.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout: &pipe.get_bind_group_layout(0),
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: params.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: input.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 2,
                resource: out.as_entire_binding(),
            },
        ],
    });
    let mut enc = d.create_command_encoder(&Default::default());
    {
        let mut pass = enc.begin_compute_pass(&Default::default());
        pass.set_pipeline(&pipe);
        pass.set_bind_group(0, &bg, &[]);
        pass.dispatch_workgroups((rs.len() as u32).div_ceil(64), 1, 1);
    }
    gpu.queue.submit([enc.finish()]);
    let bytes = gpu.read(&out, 8 * rs.len() as u64)?;
    let ws: &[[f32; 2]] = bytemuck::cast_slice(&bytes);
    Ok(rs
        .iter()
        .zip(ws)
        .map(|(&r, w)| (s.scale * w[0] as f64, -s.scale * w[1] as f64 * r as f64))
        .collect())
}
