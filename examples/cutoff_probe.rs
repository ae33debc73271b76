//! Measures the cutoff path's actual errors against all-pairs f64 (all rows) for a range of
//! rc: `cargo run --release --example cutoff_probe -- N`.
use unisphere::backend::{cpu_f64_simd::CpuF64Simd, cutoff::CutoffBackend, Backend};
use unisphere::potential::{Kind, Potential};
use unisphere::sphere::{mean_norm, project_tangent};

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .map_or(10_000, |s| s.parse().unwrap());
    let m = ((n as f64 - 2.0) / 30.0).sqrt().round() as u32;
    let lp = unisphere::generate::lp(m, m).unwrap();
    let pot7 = Potential::new(Kind::V3, Some(7.0), None, lp.len()).unwrap();
    let t = std::time::Instant::now();
    let opt = unisphere::optimize::optimize(&lp, &mut CpuF64Simd::new(pot7), &Default::default())
        .unwrap();
    eprintln!(
        "optimized in {:.1} s, {} steps, grad {:.2e}",
        t.elapsed().as_secs_f64(),
        opt.steps,
        opt.grad
    );
    let sets = [
        ("lp", lp.clone()),
        ("lp-min-v3a7", opt.points.clone()),
        ("random", unisphere::generate::random(lp.len(), 1).unwrap()),
    ];
    for (kind, alpha) in [(Kind::V3, 7.0), (Kind::V3, 6.0), (Kind::V4, 12.0)] {
        for (name, set) in &sets {
            let n = set.len();
            let x = set.to_flat();
            let pot = Potential::new(kind, Some(alpha), None, n).unwrap();
            let mut g0 = vec![0.0; x.len()];
            let e0 = CpuF64Simd::new(pot).energy_grad(&x, &mut g0).unwrap();
            let mean = mean_norm(&g0);
            let mut t0 = g0.clone();
            project_tangent(&x, &mut t0);
            for rc in [3.0, 4.0, 5.0, 6.0, 8.0, 10.0] {
                let mut b = CutoffBackend::with_rc_units(pot, rc, n).unwrap();
                let mut g = vec![0.0; x.len()];
                let e = b.energy_grad(&x, &mut g).unwrap();
                let mc = mean_norm(&g);
                let bd = unisphere::backend::cutoff::bound(&pot, b.cutoff().rc, &x);
                project_tangent(&x, &mut g);
                let err = g
                    .chunks(3)
                    .zip(t0.chunks(3))
                    .map(|(a, b)| {
                        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2))
                            .sqrt()
                    })
                    .fold(0.0, f64::max);
                println!(
                    "{kind} a={alpha} {name} N={n} rc={rc}: rel tangential err {:.3e} bound {:.3e} energy rel err {:.3e} bound {:.3e}  (raw tail {:.3e})  mean-norm rel {:.2e}  k={:.0}",
                    err / mean, bd.rel_tangential,
                    (e - e0) / e0, bd.rel_energy,
                    b.energy_tail(n) / e0,
                    (mc - mean) / mean,
                    b.list().neighbours()
                );
            }
        }
    }
}
