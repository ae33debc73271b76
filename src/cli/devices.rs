//! `devices`: the GPU adapters wgpu finds, and what they can do.

use clap::Args;
use unisphere::backend::gpu;
use unisphere::report;

#[derive(Args, Debug)]
pub struct DevicesArgs {
    /// Print the adapters as JSON ({"adapters": [...]}, the fields of the table).
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: DevicesArgs) -> anyhow::Result<()> {
    let list = gpu::list_adapters(&super::args::gpu_options(None));
    if a.json {
        println!("{}", report::json(&serde_json::json!({ "adapters": list })));
        return Ok(());
    }
    if list.is_empty() {
        println!("no GPU adapters. Install a Vulkan driver (Debian/Ubuntu: apt-get install mesa-vulkan-drivers for lavapipe on the CPU) or your GPU's driver.");
        return Ok(());
    }
    for (k, d) in list.iter().enumerate() {
        println!("[{k}] {}", d.name);
        println!(
            "    backend {}  type {}  driver {} {}",
            d.backend, d.device_type, d.driver, d.driver_info
        );
        println!(
            "    shader f64 {}  timestamp queries {}",
            d.shader_f64, d.timestamp_query
        );
        println!(
            "    max storage binding {} B ({} points)  max workgroup {} invocations, {} B shared",
            d.max_storage_buffer_binding_size,
            d.max_points,
            d.max_compute_invocations_per_workgroup,
            d.max_compute_workgroup_storage_size
        );
    }
    println!("Pick one with --adapter NAME (a part of its name) or WGPU_ADAPTER_NAME; WGPU_BACKEND=vulkan|metal|dx12 limits the APIs searched.");
    Ok(())
}
