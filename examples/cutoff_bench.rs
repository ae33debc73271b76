//! Seconds per cutoff evaluation vs N (and all-pairs f64 SIMD where N allows):
//! `cargo run --release --example cutoff_bench -- RC_R0 M1 M2 …` (LP(m,m) starts, V3 α = 7).
use std::time::Instant;
use unisphere::backend::{
    cpu64::Fast64,
    cutoff::{self, CutoffBackend},
    Backend,
};
use unisphere::potential::{Kind, Potential};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let rc: f64 = args[0].parse().unwrap();
    for m in args[1..].iter().map(|s| s.parse::<u32>().unwrap()) {
        let set = unisphere::generate::lp(m, m).unwrap();
        let n = set.len();
        let x = set.to_flat();
        let pot = Potential::new(Kind::V3, Some(7.0), None, n).unwrap();
        let mut b = CutoffBackend::with_rc_units(pot, rc, n).unwrap();
        let mut g = vec![0.0; x.len()];
        let t = Instant::now();
        b.list_mut().build(&x);
        let build = t.elapsed().as_secs_f64();
        let (t, cpu) = (Instant::now(), cpu_seconds());
        let reps = 5;
        for _ in 0..reps {
            b.energy_grad(&x, &mut g).unwrap();
        }
        let eval = t.elapsed().as_secs_f64() / reps as f64;
        let eval_cpu = (cpu_seconds() - cpu) / reps as f64;
        let t = Instant::now();
        cutoff::eval_direct(&pot, rc * pot.r0, &x, &mut g);
        let direct = t.elapsed().as_secs_f64();
        let all = if n <= 200_000 {
            let t = Instant::now();
            Fast64::new(pot).energy_grad(&x, &mut g).unwrap();
            format!("{:.3e}", t.elapsed().as_secs_f64())
        } else {
            "-".into()
        };
        println!(
            "N = {n}: rc = {rc} r0, {:.0} neighbours/pt, {:.0} % of the SIMD lanes in reach, {:.1} MB lists: build {build:.3} s, eval {eval:.4} s wall, {eval_cpu:.4} s CPU ({:.2e} pairs/s in reach), direct {direct:.3} s, all-pairs simd {all} s",
            b.list().neighbours(),
            100.0 * b.list().efficiency(),
            b.list().bytes() as f64 / 1e6,
            0.5 * b.list().neighbours() * n as f64 / eval
        );
    }
}

/// CPU seconds of this process (all threads): a load-independent cost where wall time is
/// shared with other work.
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
