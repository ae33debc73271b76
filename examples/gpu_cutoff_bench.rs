//! Seconds per cutoff evaluation on the GPU (gpu-cutoff) against the f64 CPU cutoff, V3 α = 7,
//! LP(m,m) starts: `cargo run --release --example gpu_cutoff_bench -- RC_R0 M1 M2 …`
//! (WGPU_BACKEND=vulkan picks lavapipe here; its numbers count for correctness only).
use std::time::Instant;
use unisphere::backend::cutoff::CutoffBackend;
use unisphere::backend::gpu::{cutoff::CellOrder, GpuCutoff, GpuOptions};
use unisphere::backend::Backend;
use unisphere::potential::{Kind, Potential};

fn seconds(reps: usize, mut f: impl FnMut()) -> f64 {
    let t = Instant::now();
    for _ in 0..reps {
        f();
    }
    t.elapsed().as_secs_f64() / reps as f64
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let rc_r0: f64 = args[0].parse().unwrap();
    println!("n,gpu_eval_s,host_sort_s,neighbours,max_candidates,cpu_eval_s,cpu_build_s,adapter");
    for m in args[1..].iter().map(|s| s.parse::<u32>().unwrap()) {
        let set = unisphere::generate::lp(m, m).unwrap();
        let (n, x) = (set.len(), set.to_flat());
        let pot = Potential::new(Kind::V3, Some(7.0), None, n).unwrap();
        let rc = rc_r0 * pot.r0;
        let mut gpu = GpuCutoff::new(pot, rc, pot.r0, &GpuOptions::default()).unwrap();
        let mut g = vec![0.0; x.len()];
        // The first evaluation allocates the buffers: not timed.
        gpu.energy_grad(&x, &mut g).unwrap();
        let reps = if n > 500_000 { 2 } else { 3 };
        let t_gpu = seconds(reps, || {
            gpu.energy_grad(&x, &mut g).unwrap();
        });
        let t_sort = seconds(reps, || {
            std::hint::black_box(CellOrder::new(&x, rc));
        });
        let mut cpu = CutoffBackend::new(pot, rc, pot.r0).unwrap();
        let t_build = seconds(1, || cpu.list_mut().build(&x));
        let t_cpu = seconds(reps, || {
            cpu.energy_grad(&x, &mut g).unwrap();
        });
        println!(
            "{n},{t_gpu:.3e},{t_sort:.3e},{:.1},{},{t_cpu:.3e},{t_build:.3e},{}",
            gpu.neighbours(),
            gpu.max_candidates(),
            gpu.info().name
        );
    }
}
