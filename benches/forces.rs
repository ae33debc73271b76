//! One energy + gradient evaluation per backend and N. Throughput is in distinct pairs
//! N(N−1)/2. Run: `cargo bench --bench forces` (GPU timings: `unisphere bench`).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use std::time::Duration;
use unisphere::backend::{make, BackendKind};
use unisphere::generate;
use unisphere::potential::{Kind, Potential};

fn forces(c: &mut Criterion) {
    for (kind, alpha) in [(Kind::V3, 7.0), (Kind::V1, 1.0)] {
        let mut group = c.benchmark_group(format!("energy_grad/{kind}-alpha{alpha}"));
        group
            .sample_size(10)
            .measurement_time(Duration::from_secs(3))
            .warm_up_time(Duration::from_millis(500));
        for n in [1024usize, 4096, 16384, 65536] {
            let set = generate::random(n, 42).unwrap();
            let x = set.to_flat();
            let pot = Potential::new(kind, Some(alpha), None, n).unwrap();
            group.throughput(Throughput::Elements((n * (n - 1) / 2) as u64));
            for backend in [BackendKind::Cpu, BackendKind::Reference] {
                if backend == BackendKind::Reference && n > 4096 {
                    continue; // the reference is ~30× slower; larger N adds minutes, not insight
                }
                let mut b = make(backend, pot).unwrap();
                let mut g = vec![0.0; x.len()];
                group.bench_with_input(BenchmarkId::new(b.name(), n), &n, |bench, _| {
                    bench.iter(|| b.energy_grad(&x, &mut g).unwrap())
                });
            }
        }
        group.finish();
    }
}

criterion_group!(benches, forces);
criterion_main!(benches);
