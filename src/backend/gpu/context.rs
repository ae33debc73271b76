//! Adapter and device selection, shader assembly, and waiting on the device with a timeout.

use crate::error::{GpuError, Result};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use wgpu::util::DeviceExt;

/// The WGSL sources, embedded at build time. `potential.wgsl` and `sum.wgsl` go in front of
/// every kernel that evaluates the potential or sums compensated (WGSL has no includes).
pub mod wgsl {
    pub const POTENTIAL: &str = include_str!("../../../shaders/potential.wgsl");
    pub const SUM: &str = include_str!("../../../shaders/sum.wgsl");
    pub const FORCES: &str = include_str!("../../../shaders/forces.wgsl");
    pub const REDUCE: &str = include_str!("../../../shaders/reduce.wgsl");
    pub const STEP: &str = include_str!("../../../shaders/step.wgsl");
    pub const PROBE: &str = include_str!("../../../shaders/probe.wgsl");
    pub const SWITCH: &str = include_str!("../../../shaders/switch.wgsl");
    pub const SWITCH_PROBE: &str = include_str!("../../../shaders/switch_probe.wgsl");
    pub const CELLS: &str = include_str!("../../../shaders/cells.wgsl");

    /// Every module as the device compiles it: (name, source).
    pub fn modules() -> Vec<(&'static str, String)> {
        vec![
            ("potential", POTENTIAL.to_string()),
            ("sum", SUM.to_string()),
            ("forces", format!("{POTENTIAL}\n{SUM}\n{FORCES}")),
            ("reduce", format!("{SUM}\n{REDUCE}")),
            ("step", STEP.to_string()),
            ("probe", format!("{POTENTIAL}\n{PROBE}")),
            ("switch", SWITCH.to_string()),
            ("switch_probe", format!("{SWITCH}\n{SWITCH_PROBE}")),
            ("cells", format!("{POTENTIAL}\n{SUM}\n{SWITCH}\n{CELLS}")),
        ]
    }
}

/// How the GPU is chosen and driven. The library reads no environment variables: the
/// command line fills these from its flags and from WGPU_ADAPTER_NAME, WGPU_BACKEND,
/// UNISPHERE_GPU_WG and UNISPHERE_GPU_TIMEOUT.
#[derive(Clone, Debug)]
pub struct GpuOptions {
    /// Use the first adapter whose name contains this (case-insensitive).
    pub adapter: Option<String>,
    /// The graphics APIs to search.
    pub backends: wgpu::Backends,
    /// Invocations per workgroup of the forces and step kernels.
    pub workgroup: u32,
    /// How long one wait on the device may take before it is an error: a hung driver must
    /// not hang a CI run.
    pub timeout: Duration,
}

impl Default for GpuOptions {
    fn default() -> Self {
        GpuOptions {
            adapter: None,
            backends: wgpu::Backends::VULKAN | wgpu::Backends::METAL | wgpu::Backends::DX12,
            workgroup: 64,
            timeout: Duration::from_secs(120),
        }
    }
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct AdapterReport {
    pub name: String,
    pub backend: String,
    pub device_type: String,
    pub driver: String,
    pub driver_info: String,
    pub shader_f64: bool,
    pub timestamp_query: bool,
    pub max_storage_buffer_binding_size: u64,
    pub max_buffer_size: u64,
    pub max_compute_workgroup_size_x: u32,
    pub max_compute_invocations_per_workgroup: u32,
    pub max_compute_workgroup_storage_size: u32,
    /// The most points one buffer binding holds (vec4<f32> per point).
    pub max_points: u64,
}

fn instance(opts: &GpuOptions) -> wgpu::Instance {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
    desc.backends = opts.backends;
    wgpu::Instance::new(desc)
}

fn report(a: &wgpu::Adapter) -> AdapterReport {
    let info = a.get_info();
    let limits = a.limits();
    let features = a.features();
    AdapterReport {
        name: info.name,
        backend: format!("{:?}", info.backend),
        device_type: format!("{:?}", info.device_type),
        driver: info.driver,
        driver_info: info.driver_info,
        shader_f64: features.contains(wgpu::Features::SHADER_F64),
        timestamp_query: features.contains(wgpu::Features::TIMESTAMP_QUERY),
        max_storage_buffer_binding_size: limits.max_storage_buffer_binding_size,
        max_buffer_size: limits.max_buffer_size,
        max_compute_workgroup_size_x: limits.max_compute_workgroup_size_x,
        max_compute_invocations_per_workgroup: limits.max_compute_invocations_per_workgroup,
        max_compute_workgroup_storage_size: limits.max_compute_workgroup_storage_size,
        max_points: limits
            .max_storage_buffer_binding_size
            .min(limits.max_buffer_size)
            / 16,
    }
}

/// Every adapter wgpu finds, described.
pub fn list_adapters(opts: &GpuOptions) -> Vec<AdapterReport> {
    let adapters = pollster::block_on(instance(opts).enumerate_adapters(opts.backends));
    adapters.iter().map(report).collect()
}

fn rank(t: wgpu::DeviceType) -> u8 {
    match t {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Other => 3,
        wgpu::DeviceType::Cpu => 4,
    }
}

/// Picks an adapter: the first whose name contains `opts.adapter`, else the best kind
/// (discrete, integrated, virtual, other, CPU). `hardware_only` skips CPU adapters such as
/// lavapipe (for the `auto` backend).
pub fn pick_adapter(opts: &GpuOptions, hardware_only: bool) -> Result<wgpu::Adapter, GpuError> {
    let inst = instance(opts);
    let mut adapters = pollster::block_on(inst.enumerate_adapters(opts.backends));
    if let Some(w) = &opts.adapter {
        let lw = w.to_lowercase();
        let found: Vec<String> = adapters.iter().map(|a| a.get_info().name).collect();
        return adapters
            .into_iter()
            .find(|a| a.get_info().name.to_lowercase().contains(&lw))
            .ok_or_else(|| GpuError::NoAdapterNamed {
                wanted: w.clone(),
                found,
            });
    }
    adapters.retain(|a| !hardware_only || a.get_info().device_type != wgpu::DeviceType::Cpu);
    adapters.sort_by_key(|a| rank(a.get_info().device_type));
    adapters.into_iter().next().ok_or(GpuError::NoAdapter)
}

/// Host↔device traffic, counted so tests can hold GD to "no point set per step". Every
/// write and read-back goes through [`Gpu::write`] and [`Gpu::read`], which count it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Transfers {
    pub uploads: usize,
    pub upload_bytes: u64,
    pub readbacks: usize,
    pub readback_bytes: u64,
}

/// A device with the adapter's full limits, the record of a device loss, and the count of
/// host↔device traffic.
pub struct Gpu {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: AdapterReport,
    timeout: Duration,
    lost: Arc<Mutex<Option<String>>>,
    transfers: Mutex<Transfers>,
}

impl Gpu {
    pub fn new(adapter: &wgpu::Adapter, timeout: Duration) -> Result<Gpu, GpuError> {
        let info = report(adapter);
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("unisphere"),
            // Timestamps time the kernels in `unisphere bench` where the adapter has them.
            required_features: adapter.features() & wgpu::Features::TIMESTAMP_QUERY,
            required_limits: adapter.limits(),
            ..Default::default()
        }))
        .map_err(|e| GpuError::Open {
            adapter: info.name.clone(),
            message: e.to_string(),
        })?;
        let lost = Arc::new(Mutex::new(None));
        let flag = lost.clone();
        device.set_device_lost_callback(move |reason, msg| {
            *flag.lock().expect("device-lost flag") = Some(format!("{reason:?}: {msg}"));
        });
        Ok(Gpu {
            device,
            queue,
            info,
            timeout,
            lost,
            transfers: Mutex::new(Transfers::default()),
        })
    }

    /// Host↔device traffic through this device so far.
    pub fn transfers(&self) -> Transfers {
        *self.transfers.lock().expect("transfer counter")
    }

    /// A clear error, before any work, when N points do not fit the device's buffers.
    pub fn check_fits(&self, n: usize) -> Result<(), GpuError> {
        let info = &self.info;
        if n as u64 > info.max_points {
            return Err(GpuError::TooManyPoints {
                n,
                adapter: info.name.clone(),
                max_points: info.max_points,
                binding: info.max_storage_buffer_binding_size,
            });
        }
        Ok(())
    }

    /// A storage buffer of `size` bytes, with `usage` besides STORAGE.
    pub fn storage(&self, label: &str, size: u64, usage: wgpu::BufferUsages) -> wgpu::Buffer {
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size,
            usage: wgpu::BufferUsages::STORAGE | usage,
            mapped_at_creation: false,
        })
    }

    /// A buffer holding `contents` from creation (set up once, not counted as traffic).
    pub fn init(&self, label: &str, contents: &[u8], usage: wgpu::BufferUsages) -> wgpu::Buffer {
        self.device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents,
                usage,
            })
    }

    /// The bind group of `pipeline`'s group 0 with `entries` as (binding, buffer).
    pub fn bind_group(
        &self,
        pipeline: &wgpu::ComputePipeline,
        entries: &[(u32, &wgpu::Buffer)],
    ) -> wgpu::BindGroup {
        let entries: Vec<wgpu::BindGroupEntry> = entries
            .iter()
            .map(|(b, buf)| wgpu::BindGroupEntry {
                binding: *b,
                resource: buf.as_entire_binding(),
            })
            .collect();
        self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout: &pipeline.get_bind_group_layout(0),
            entries: &entries,
        })
    }

    /// [`Gpu::bind_group`] with the buffers at bindings 0, 1, 2, … in order.
    pub fn bind_in_order(
        &self,
        pipeline: &wgpu::ComputePipeline,
        buffers: &[&wgpu::Buffer],
    ) -> wgpu::BindGroup {
        let entries: Vec<(u32, &wgpu::Buffer)> = buffers
            .iter()
            .enumerate()
            .map(|(k, b)| (k as u32, *b))
            .collect();
        self.bind_group(pipeline, &entries)
    }

    /// Writes `bytes` to `dst` at offset 0 through the queue, counted.
    pub fn write(&self, dst: &wgpu::Buffer, bytes: &[u8]) {
        self.queue.write_buffer(dst, 0, bytes);
        let mut t = self.transfers.lock().expect("transfer counter");
        t.uploads += 1;
        t.upload_bytes += bytes.len() as u64;
    }

    /// Waits for `submission` to finish, with the timeout.
    pub fn wait(&self, submission: wgpu::SubmissionIndex) -> Result<(), GpuError> {
        let timeout = self.timeout;
        self.device
            .poll(wgpu::PollType::Wait {
                submission_index: Some(submission),
                timeout: Some(timeout),
            })
            .map_err(|e| match e {
                wgpu::PollError::Timeout => GpuError::Timeout(timeout),
                other => GpuError::Wait(other.to_string()),
            })?;
        self.check_lost()
    }

    /// Waits for `submission` in slices of 50 ms, polling `stop` between them: Ok(false)
    /// once it is set (the work goes on on the device, and later submissions queue behind
    /// it), Ok(true) when the work is done. With a flag that can never be set it returns
    /// at once (the read that follows waits).
    pub fn wait_stoppable(
        &self,
        submission: wgpu::SubmissionIndex,
        stop: &crate::stop::StopFlag,
    ) -> Result<bool, GpuError> {
        if stop.is_never() {
            return Ok(true);
        }
        let start = std::time::Instant::now();
        loop {
            match self.device.poll(wgpu::PollType::Wait {
                submission_index: Some(submission.clone()),
                timeout: Some(std::time::Duration::from_millis(50)),
            }) {
                Ok(_) => {
                    self.check_lost()?;
                    return Ok(true);
                }
                Err(wgpu::PollError::Timeout) => {}
                Err(other) => return Err(GpuError::Wait(other.to_string())),
            }
            self.check_lost()?;
            if stop.is_set() {
                return Ok(false);
            }
            if start.elapsed() > self.timeout {
                return Err(GpuError::Timeout(self.timeout));
            }
        }
    }

    pub fn check_lost(&self) -> Result<(), GpuError> {
        match self.lost.lock().expect("device-lost flag").as_ref() {
            Some(why) => Err(GpuError::Lost(why.clone())),
            None => Ok(()),
        }
    }

    /// Compiles one of [`wgsl::modules`].
    pub fn module(&self, name: &str) -> wgpu::ShaderModule {
        let src = wgsl::modules()
            .into_iter()
            .find(|(n, _)| *n == name)
            .expect("known shader")
            .1;
        self.device
            .create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(name),
                source: wgpu::ShaderSource::Wgsl(src.into()),
            })
    }

    pub fn pipeline(
        &self,
        module: &wgpu::ShaderModule,
        entry: &str,
        constants: &[(&str, f64)],
    ) -> wgpu::ComputePipeline {
        self.device
            .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry),
                layout: None,
                module,
                entry_point: Some(entry),
                compilation_options: wgpu::PipelineCompilationOptions {
                    constants,
                    ..Default::default()
                },
                cache: None,
            })
    }

    /// Reads `size` bytes of `src` through a mappable staging buffer, counted.
    pub fn read(&self, src: &wgpu::Buffer, size: u64) -> Result<Vec<u8>, GpuError> {
        let staging = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = self.device.create_command_encoder(&Default::default());
        enc.copy_buffer_to_buffer(src, 0, &staging, 0, size);
        let idx = self.queue.submit([enc.finish()]);
        let slice = staging.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.wait(idx)?;
        rx.recv_timeout(self.timeout)
            .map_err(|_| GpuError::Readback("the GPU never answered".into()))?
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        let bytes = slice
            .get_mapped_range()
            .map_err(|e| GpuError::Readback(format!("mapping failed: {e}")))?
            .to_vec();
        staging.unmap();
        let mut t = self.transfers.lock().expect("transfer counter");
        t.readbacks += 1;
        t.readback_bytes += size;
        Ok(bytes)
    }
}
