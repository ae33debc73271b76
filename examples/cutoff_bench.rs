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
        let t = Instant::now();
        let reps = 3;
        for _ in 0..reps {
            b.energy_grad(&x, &mut g).unwrap();
        }
        let eval = t.elapsed().as_secs_f64() / reps as f64;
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
            "N = {n}: rc = {rc} r0, {:.0} list entries/pt, {:.1} MB lists: build {build:.3} s, eval {eval:.4} s, direct {direct:.3} s, all-pairs simd {all} s",
            b.list().entries() as f64 / n as f64,
            b.list().bytes() as f64 / 1e6
        );
    }
}
