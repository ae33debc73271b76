//! Throughput of the f64 SIMD kernel in distinct pairs N(N−1)/2 per second.
//!
//! `cargo run --release --example kernel_bench -- [N …]` (default N = 16384 32768). Each
//! case takes the best of a few runs after one warm-up; ISAs this CPU lacks are skipped.
//! `--ref` also times the f64 reference (at the smallest N only); `--only v3:7:avx512`
//! (any prefix of kind:α:isa) runs just the matching cases; `--runs K` times each case K
//! times (default 3) and keeps the fastest.
//!
//! Besides wall-clock pairs/s it prints pairs per CPU-second of this process times the
//! thread count: on a machine shared with other jobs that is what the wall clock would
//! give with the cores to itself (the two agree on an idle machine).

use std::time::Instant;
use unisphere::backend::kernel::{allpairs_f64::energy_grad, Isa};
use unisphere::backend::reference::CpuF64Scalar;
use unisphere::backend::Backend;
use unisphere::generate;
use unisphere::potential::{Kind, Potential};

/// CPU time of all this process's threads, in seconds (Linux; 0 elsewhere).
fn cpu_seconds() -> f64 {
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
        return 0.0;
    };
    tasks
        .filter_map(|t| std::fs::read_to_string(t.ok()?.path().join("schedstat")).ok())
        .filter_map(|s| s.split_whitespace().next()?.parse::<f64>().ok())
        .sum::<f64>()
        * 1e-9
}

/// (best wall seconds, CPU seconds of that run) over `runs` runs after a warm-up.
fn best_of(runs: usize, mut f: impl FnMut()) -> (f64, f64) {
    f();
    (0..runs)
        .map(|_| {
            let (t, c) = (Instant::now(), cpu_seconds());
            f();
            (t.elapsed().as_secs_f64(), cpu_seconds() - c)
        })
        .fold((f64::INFINITY, 0.0), |a, b| if b.0 < a.0 { b } else { a })
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let with_ref = args.iter().any(|a| a == "--ref");
    let only = args
        .iter()
        .position(|a| a == "--only")
        .map(|k| args[k + 1].clone());
    let runs: usize = args
        .iter()
        .position(|a| a == "--runs")
        .map_or(3, |k| args[k + 1].parse().expect("--runs K"));
    let mut ns: Vec<usize> = args
        .iter()
        .enumerate()
        .filter(|(k, _)| *k == 0 || args[k - 1] != "--runs")
        .filter_map(|(_, a)| a.parse().ok())
        .collect();
    if ns.is_empty() {
        ns = vec![16384, 32768];
    }
    let cases = [
        (Kind::V3, 7.0),
        (Kind::V3, 2.5),
        (Kind::V4, 7.0),
        (Kind::V1, 1.0),
    ];
    let threads = rayon::current_num_threads();
    println!("threads: {threads}");
    println!(
        "{:>6} {:>5} {:>5} {:>9} {:>9} {:>11} {:>11}",
        "N", "kind", "α", "isa", "seconds", "pairs/s", "pairs/cpu-s×threads"
    );
    let row = |n: usize, kind: Kind, alpha: f64, name: &str, (t, c): (f64, f64)| {
        let pairs = (n * (n - 1) / 2) as f64;
        println!(
            "{n:>6} {kind:>5} {alpha:>5} {name:>9} {t:>9.4} {:>11.3e} {:>11.3e}",
            pairs / t,
            pairs / c * threads as f64
        );
    };
    for &n in &ns {
        let x = generate::random(n, 42).unwrap().to_flat();
        let mut g = vec![0.0; x.len()];
        for (kind, alpha) in cases {
            let pot = Potential::new(kind, Some(alpha), None, n).unwrap();
            for isa in [Isa::Avx512, Isa::Avx2, Isa::Portable] {
                let case = format!("{kind}:{alpha}:{}", isa.name());
                if only.as_ref().is_some_and(|o| !case.starts_with(o.as_str())) {
                    continue;
                }
                if !isa.available() {
                    println!(
                        "{n:>6} {kind:>5} {alpha:>5} {:>9} skipped (not on this CPU)",
                        isa.name()
                    );
                    continue;
                }
                let runs = if isa == Isa::Portable { 1 } else { runs };
                let t = best_of(runs, || {
                    std::hint::black_box(energy_grad(&pot, isa, &x, &mut g));
                });
                row(n, kind, alpha, isa.name(), t);
            }
            if with_ref && n == ns[0] {
                let mut r = CpuF64Scalar::new(pot);
                let t = best_of(1, || {
                    r.energy_grad(&x, &mut g).unwrap();
                });
                row(n, kind, alpha, "cpu-f64", t);
            }
        }
    }
}
