//! Seconds per energy + gradient evaluation against N, V3 α = 7 on LP(m,m): the cutoff path
//! (`cpu-f64-cutoff`, its lists reused) against all pairs (`cpu-f64-simd`, up to N = 10⁵),
//! and `gpu-cutoff` / `gpu` all pairs where an adapter is present (lavapipe's numbers count
//! for correctness only). CSV on stdout, a log-log figure to FIGURE (.png or .svg):
//!
//! `cargo run --release --example large_n_bench -- RC_R0 FIGURE M1 M2 …`
//!
//! pairs_per_s: for cpu-f64-cutoff the continuum pairs within rc + skin, for gpu-cutoff the
//! pairs within rc it counted (~(rc/(rc + skin))² fewer), for all pairs N(N−1)/2.
use std::time::Instant;
use unisphere::backend::cutoff::CutoffBackend;
use unisphere::backend::gpu::{GpuCutoff, GpuOptions};
use unisphere::backend::{cpu_f64_simd::CpuF64Simd, gpu::GpuBackend, Backend};
use unisphere::potential::{Kind, Potential};
use unisphere::report::plot::{self, Figure, Layer, Mark, Panel, Scale, Series};

/// Wall seconds per call of `f` (after one untimed call: buffers, lists) and CPU seconds.
fn timed(reps: usize, mut f: impl FnMut()) -> (f64, f64) {
    f();
    let (t, c) = (Instant::now(), cpu_seconds());
    for _ in 0..reps {
        f();
    }
    let r = reps as f64;
    (t.elapsed().as_secs_f64() / r, (cpu_seconds() - c) / r)
}

/// CPU seconds of this process, all threads.
fn cpu_seconds() -> f64 {
    let mut u = std::mem::MaybeUninit::<libc::rusage>::uninit();
    // SAFETY: getrusage fills the struct it is given.
    let u = unsafe {
        libc::getrusage(libc::RUSAGE_SELF, u.as_mut_ptr());
        u.assume_init()
    };
    let t = |v: libc::timeval| v.tv_sec as f64 + v.tv_usec as f64 * 1e-6;
    t(u.ru_utime) + t(u.ru_stime)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let rc_r0: f64 = args[0].parse().expect("RC_R0");
    let figure = std::path::PathBuf::from(&args[1]);
    let gpu_opts = GpuOptions::default();
    let mut series: Vec<(&str, Vec<f64>, Vec<f64>)> = vec![
        ("cpu-f64-cutoff", vec![], vec![]),
        ("cpu-f64-simd, all pairs", vec![], vec![]),
        ("gpu-cutoff", vec![], vec![]),
        ("gpu, all pairs", vec![], vec![]),
    ];
    let mut adapter = String::new();
    println!("n,backend,wall_s_per_eval,cpu_s_per_eval,pairs_per_s,neighbours,list_build_s");
    for m in args[2..].iter().map(|s| s.parse::<u32>().expect("M")) {
        let set = unisphere::generate::lp(m, m).unwrap();
        let (n, x) = (set.len(), set.to_flat());
        let pot = Potential::new(Kind::V3, Some(7.0), None, n).unwrap();
        let rc = rc_r0 * pot.r0;
        let mut g = vec![0.0; x.len()];
        let reps = if n > 500_000 { 3 } else { 5 };
        let mut row = |k: usize, name: &str, (wall, cpu): (f64, f64), pairs: f64, extra: &str| {
            println!(
                "{n},{name},{wall:.4e},{cpu:.4e},{:.3e},{extra}",
                pairs / wall
            );
            series[k].1.push(n as f64);
            series[k].2.push(wall);
        };
        let mut cpu = CutoffBackend::new(pot, rc, pot.r0).unwrap();
        let t = Instant::now();
        cpu.list_mut().build(&x);
        let build = t.elapsed().as_secs_f64();
        let k = cpu.list().neighbours();
        let t = timed(reps, || {
            cpu.energy_grad(&x, &mut g).unwrap();
        });
        row(
            0,
            "cpu-f64-cutoff",
            t,
            0.5 * k * n as f64,
            &format!("{k:.0},{build:.3}"),
        );
        let all = 0.5 * n as f64 * (n - 1) as f64;
        if n <= 110_000 {
            let mut b = CpuF64Simd::new(pot);
            let t = timed(1, || {
                b.energy_grad(&x, &mut g).unwrap();
            });
            row(1, "cpu-f64-simd", t, all, ",");
        }
        if let Ok(mut b) = GpuCutoff::new(pot, rc, pot.r0, &gpu_opts) {
            adapter = b.info().name.clone();
            let t = timed(if n > 500_000 { 1 } else { 2 }, || {
                b.energy_grad(&x, &mut g).unwrap();
            });
            row(2, "gpu-cutoff", t, 0.5 * b.neighbours() * n as f64, ",");
        }
        if n <= 20_000 {
            if let Ok(mut b) = GpuBackend::new(pot, &gpu_opts) {
                let t = timed(1, || {
                    b.energy_grad(&x, &mut g).unwrap();
                });
                row(3, "gpu", t, all, ",");
            }
        }
    }
    let mut p = Panel::new(
        format!("V3 α = 7 on LP(m,m), rc = {rc_r0:.1} r0"),
        "N",
        "seconds per evaluation",
    );
    (p.x_scale, p.y_scale) = (Scale::Log, Scale::Log);
    // The GPU is named once, short ("llvmpipe (LLVM 15.0.6, 256 bits)" → "llvmpipe").
    let gpu = adapter.split(" (").next().unwrap_or("").to_string();
    for (name, xs, ys) in series.into_iter().filter(|s| !s.1.is_empty()) {
        let label = match name.starts_with("gpu") {
            true => format!("{name} ({gpu})"),
            false => name.to_string(),
        };
        p.layers
            .push(Layer::Series(Series::new(label, xs, ys, Mark::LinePoints)));
    }
    let mut fig = Figure::new("Cost per evaluation against N", vec![p]);
    fig.size = (820, 600);
    plot::render(&fig, &figure).unwrap();
}
