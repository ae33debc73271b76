//! Adapter and device selection, shader assembly, and waiting on the device with a timeout.

use std::sync::{Arc, Mutex};
use std::time::Duration;

/// The WGSL sources, embedded at build time. `potential.wgsl` goes in front of every kernel
/// that evaluates the potential (WGSL has no includes).
pub mod wgsl {
    pub const POTENTIAL: &str = include_str!("../../../shaders/potential.wgsl");
    pub const FORCES: &str = include_str!("../../../shaders/forces.wgsl");
    pub const REDUCE: &str = include_str!("../../../shaders/reduce.wgsl");
    pub const STEP: &str = include_str!("../../../shaders/step.wgsl");
    pub const PROBE: &str = include_str!("../../../shaders/probe.wgsl");

    /// Every module as the device compiles it: (name, source).
    pub fn modules() -> Vec<(&'static str, String)> {
        vec![
            ("potential", POTENTIAL.to_string()),
            ("forces", format!("{POTENTIAL}\n{FORCES}")),
            ("reduce", REDUCE.to_string()),
            ("step", STEP.to_string()),
            ("probe", format!("{POTENTIAL}\n{PROBE}")),
        ]
    }
}

/// How long one wait on the device may take before it is an error (UNISPHERE_GPU_TIMEOUT
/// seconds, default 120): a hung driver must not hang a CI run.
pub fn poll_timeout() -> Duration {
    let secs = std::env::var("UNISPHERE_GPU_TIMEOUT")
        .ok()
        .and_then(|s| s.parse::<f64>().ok())
        .unwrap_or(120.0);
    Duration::from_secs_f64(secs)
}

const NO_ADAPTER: &str = "no GPU adapter found. Install a Vulkan driver: Mesa's lavapipe runs \
on the CPU (Debian/Ubuntu: apt-get install mesa-vulkan-drivers), or your GPU vendor's driver; \
or use --backend cpu";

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

fn instance() -> wgpu::Instance {
    // Mesa's Vulkan drivers print an error line when XDG_RUNTIME_DIR is unset (as in CI and
    // containers); compute needs no display, so point it somewhere harmless first.
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        std::env::set_var("XDG_RUNTIME_DIR", std::env::temp_dir());
    }
    // WGPU_BACKEND (vulkan, metal, dx12, gl) and friends are honoured through with_env.
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle().with_env();
    if std::env::var_os("WGPU_BACKEND").is_none() {
        desc.backends = wgpu::Backends::VULKAN | wgpu::Backends::METAL | wgpu::Backends::DX12;
    }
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
pub fn list_adapters() -> Vec<AdapterReport> {
    let adapters = pollster::block_on(instance().enumerate_adapters(wgpu::Backends::all()));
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

/// Picks an adapter: the first whose name contains `name` (or WGPU_ADAPTER_NAME), else the
/// best kind (discrete, integrated, virtual, other, CPU). `hardware_only` skips CPU adapters
/// such as lavapipe (for `--backend auto`).
pub fn pick_adapter(name: Option<&str>, hardware_only: bool) -> anyhow::Result<wgpu::Adapter> {
    let inst = instance();
    let mut adapters = pollster::block_on(inst.enumerate_adapters(wgpu::Backends::all()));
    let wanted = name
        .map(str::to_string)
        .or_else(|| std::env::var("WGPU_ADAPTER_NAME").ok());
    if let Some(w) = wanted {
        let lw = w.to_lowercase();
        let names: Vec<String> = adapters.iter().map(|a| a.get_info().name).collect();
        return adapters
            .into_iter()
            .find(|a| a.get_info().name.to_lowercase().contains(&lw))
            .ok_or_else(|| {
                anyhow::anyhow!(
                    "no GPU adapter named like `{w}`; found: {names:?} (see `unisphere devices`)"
                )
            });
    }
    adapters.retain(|a| !hardware_only || a.get_info().device_type != wgpu::DeviceType::Cpu);
    adapters.sort_by_key(|a| rank(a.get_info().device_type));
    adapters
        .into_iter()
        .next()
        .ok_or_else(|| anyhow::anyhow!(NO_ADAPTER))
}

/// A device with the adapter's full limits, and the record of a device loss.
pub struct Gpu {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: AdapterReport,
    lost: Arc<Mutex<Option<String>>>,
}

impl Gpu {
    pub fn new(adapter: &wgpu::Adapter) -> anyhow::Result<Gpu> {
        let info = report(adapter);
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("unisphere"),
            // Timestamps time the kernels in `unisphere bench` where the adapter has them.
            required_features: adapter.features() & wgpu::Features::TIMESTAMP_QUERY,
            required_limits: adapter.limits(),
            ..Default::default()
        }))
        .map_err(|e| anyhow::anyhow!("cannot open GPU device on {}: {e}", info.name))?;
        let lost = Arc::new(Mutex::new(None));
        let flag = lost.clone();
        device.set_device_lost_callback(move |reason, msg| {
            *flag.lock().expect("device-lost flag") = Some(format!("{reason:?}: {msg}"));
        });
        Ok(Gpu {
            device,
            queue,
            info,
            lost,
        })
    }

    /// Waits for `submission` to finish, with the timeout.
    pub fn wait(&self, submission: wgpu::SubmissionIndex) -> anyhow::Result<()> {
        let timeout = poll_timeout();
        self.device
            .poll(wgpu::PollType::Wait { submission_index: Some(submission), timeout: Some(timeout) })
            .map_err(|e| match e {
                wgpu::PollError::Timeout => anyhow::anyhow!(
                    "the GPU did not finish within {timeout:?} (set UNISPHERE_GPU_TIMEOUT to wait longer)"
                ),
                other => anyhow::anyhow!("waiting for the GPU failed: {other}"),
            })?;
        self.check_lost()
    }

    pub fn check_lost(&self) -> anyhow::Result<()> {
        match self.lost.lock().expect("device-lost flag").as_ref() {
            Some(why) => {
                anyhow::bail!("the GPU device was lost ({why}); rerun, or use --backend cpu")
            }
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

    /// Reads `size` bytes of `src` through a mappable staging buffer.
    pub fn read(&self, src: &wgpu::Buffer, size: u64) -> anyhow::Result<Vec<u8>> {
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
        rx.recv_timeout(poll_timeout())
            .map_err(|_| anyhow::anyhow!("the GPU never answered the read-back"))?
            .map_err(|e| anyhow::anyhow!("reading GPU memory failed: {e}"))?;
        let bytes = slice
            .get_mapped_range()
            .map_err(|e| anyhow::anyhow!("mapping GPU memory failed: {e}"))?
            .to_vec();
        staging.unmap();
        Ok(bytes)
    }
}
