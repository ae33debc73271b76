//! Throughput of the f64 SIMD kernel in distinct pairs N(N−1)/2 per second.
//!
//! `cargo run --release --example simd64_bench -- [N …]` (default N = 16384 32768). Each
//! case takes the best of a few runs after one warm-up; ISAs this CPU lacks are skipped.
//! `--ref` also times the f64 reference (at the smallest N only); `--only v3:7:avx512`
//! (any prefix of kind:α:isa) runs just the matching cases.

use std::time::Instant;
use unisphere::backend::reference::Reference;
use unisphere::backend::simd64::{energy_grad, Isa64};
use unisphere::backend::Backend;
use unisphere::generate;
use unisphere::potential::{Kind, Potential};

fn best_of(runs: usize, mut f: impl FnMut()) -> f64 {
    f();
    (0..runs)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let with_ref = args.iter().any(|a| a == "--ref");
    let only = args
        .iter()
        .position(|a| a == "--only")
        .map(|k| args[k + 1].clone());
    let mut ns: Vec<usize> = args.iter().filter_map(|a| a.parse().ok()).collect();
    if ns.is_empty() {
        ns = vec![16384, 32768];
    }
    let cases = [
        (Kind::V3, 7.0),
        (Kind::V3, 2.5),
        (Kind::V4, 7.0),
        (Kind::V1, 1.0),
    ];
    println!("threads: {}", rayon::current_num_threads());
    println!(
        "{:>6} {:>5} {:>5} {:>9} {:>10} {:>12}",
        "N", "kind", "α", "isa", "seconds", "pairs/s"
    );
    for &n in &ns {
        let x = generate::random(n, 42).unwrap().to_flat();
        let pairs = (n * (n - 1) / 2) as f64;
        let mut g = vec![0.0; x.len()];
        for (kind, alpha) in cases {
            let pot = Potential::new(kind, Some(alpha), None, n).unwrap();
            for isa in [Isa64::Avx512, Isa64::Avx2, Isa64::Portable] {
                if !isa.available() {
                    println!(
                        "{n:>6} {kind:>5} {alpha:>5} {:>9} skipped (not on this CPU)",
                        isa.name()
                    );
                    continue;
                }
                let case = format!("{kind}:{alpha}:{}", isa.name());
                if only.as_ref().is_some_and(|o| !case.starts_with(o.as_str())) {
                    continue;
                }
                let runs = if isa == Isa64::Portable { 1 } else { 3 };
                let t = best_of(runs, || {
                    std::hint::black_box(energy_grad(&pot, isa, &x, &mut g));
                });
                println!(
                    "{n:>6} {kind:>5} {alpha:>5} {:>9} {t:>10.4} {:>12.3e}",
                    isa.name(),
                    pairs / t
                );
            }
            if with_ref && n == ns[0] {
                let mut r = Reference::new(pot);
                let t = best_of(1, || {
                    r.energy_grad(&x, &mut g).unwrap();
                });
                println!(
                    "{n:>6} {kind:>5} {alpha:>5} {:>9} {t:>10.4} {:>12.3e}",
                    "cpu-f64",
                    pairs / t
                );
            }
        }
    }
}
