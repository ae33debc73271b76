//! Seconds per energy + gradient evaluation of the fast multipole sum (`cpu-f64-fmm`) and of
//! all pairs (`cpu-f64-simd`) against N, at three tolerances, with the true error of each
//! FMM evaluation (against all pairs where that was run) and the error the tool measures.
//!
//! cargo run --release --example farfield_bench -- [--kinds coulomb,riesz0.5,riesz1.5]
//!     [--sizes 10000,100000,1000000] [--tols 1e-6,1e-8,1e-10] [--allpairs-max 200000]
//!     [--set lp|random|clustered] [--reps 3]
//!     [--sweep [--thetas 0.25,0.35,0.5] [--ps 6,9,12,15] [--leaves 48,96,192]]
//!     [--adaptive]  (--sweep: error and time over θ, p, leaf at the first size; with
//!     --adaptive each also with per-pair M2L degrees) [--csv FILE] [--figure FILE.png|svg]
//!     (one CSV row per timing; the figure: wall seconds per evaluation against N, log-log,
//!     a series per kind and method, with each FMM line's fitted slope in its legend)

use std::io::Write;
use std::time::Instant;
use unisphere::backend::farfield::{FarField, Params};
use unisphere::backend::kernel::{allpairs_f64, Isa};
use unisphere::experiments::fit::log_log_slope;
use unisphere::potential::{Kind, Potential};
use unisphere::report::plot::{self, Figure, Layer, Mark, Panel, Scale, Series};
use unisphere::sphere::{mean_norm, project_tangent};

mod common;
use common::points;

fn arg<'a>(args: &'a [String], name: &str) -> Option<&'a str> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).map(|s| s.as_str()))
}

fn potential(kind: &str, n: usize) -> Potential {
    match kind {
        "coulomb" => Potential::new(Kind::Coulomb, None, None, n).unwrap(),
        k if k.starts_with("riesz") => {
            let s: f64 = k[5..].parse().expect("riesz<s>");
            Potential::new(Kind::Riesz, Some(s), None, n).unwrap()
        }
        _ => panic!("kind {kind}: coulomb or riesz<s>"),
    }
}

/// max_i |∇_t a_i − ∇_t b_i| / mean_i |∇b_i| and |Ea − Eb|/|Eb|.
fn errors(x: &[f64], (ea, ga): (f64, &[f64]), (eb, gb): (f64, &[f64])) -> (f64, f64) {
    let mean = mean_norm(gb);
    let mut d: Vec<f64> = ga.iter().zip(gb).map(|(a, b)| a - b).collect();
    project_tangent(x, &mut d);
    let max = d
        .chunks_exact(3)
        .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
        .fold(0.0, f64::max);
    (max / mean, ((ea - eb) / eb).abs())
}

/// CPU seconds of this process so far (user + system, all threads), from /proc.
fn cpu_seconds() -> f64 {
    let s = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // Fields after the command's closing parenthesis: utime and stime are the 12th and 13th.
    let rest = s.rsplit(')').next().unwrap_or("");
    let f: Vec<f64> = rest
        .split_whitespace()
        .skip(11)
        .take(2)
        .map(|v| v.parse().unwrap_or(0.0))
        .collect();
    f.iter().sum::<f64>() / 100.0
}

/// Best wall seconds of `reps` runs, and the CPU seconds of that run (on a loaded machine
/// CPU/threads is the wall time an idle one would take, within the parallel efficiency).
fn time<T>(reps: usize, mut f: impl FnMut() -> T) -> ((f64, f64), T) {
    let mut best = (f64::INFINITY, 0.0);
    let mut out = None;
    for _ in 0..reps {
        let (t, c) = (Instant::now(), cpu_seconds());
        let r = f();
        let w = t.elapsed().as_secs_f64();
        if w < best.0 {
            best = (w, cpu_seconds() - c);
        }
        out = Some(r);
    }
    (best, out.unwrap())
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let list = |name: &str, def: &str| -> Vec<String> {
        arg(&args, name)
            .unwrap_or(def)
            .split(',')
            .map(String::from)
            .collect()
    };
    let kinds = list("--kinds", "coulomb,riesz0.5,riesz1.5");
    let sizes: Vec<usize> = list("--sizes", "10000,100000")
        .iter()
        .map(|s| s.parse().unwrap())
        .collect();
    let tols: Vec<f64> = list("--tols", "1e-6,1e-8,1e-10")
        .iter()
        .map(|s| s.parse().unwrap())
        .collect();
    let all_max: usize = arg(&args, "--allpairs-max")
        .unwrap_or("200000")
        .parse()
        .unwrap();
    let set = arg(&args, "--set").unwrap_or("lp");
    let reps: usize = arg(&args, "--reps").unwrap_or("3").parse().unwrap();
    let mut csv = arg(&args, "--csv").map(|path| {
        let mut f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
        writeln!(
            f,
            "kind,n_points,method,tol,p,seconds,cpu_seconds,tangential_error,energy_error,error,\
             measured_tangential,sampled_tangential"
        )
        .unwrap();
        f
    });
    // (kind, method) → (N, wall seconds), in the order first met.
    let mut series: Vec<(String, Vec<f64>, Vec<f64>)> = Vec::new();
    let mut add = |name: String, n: usize, s: f64| match series.iter_mut().find(|e| e.0 == name) {
        Some(e) => {
            e.1.push(n as f64);
            e.2.push(s);
        }
        None => series.push((name, vec![n as f64], vec![s])),
    };
    let isa = Isa::detect();
    println!(
        "threads {}, isa {}, load {}",
        rayon::current_num_threads(),
        isa.name(),
        std::fs::read_to_string("/proc/loadavg")
            .unwrap_or_default()
            .trim()
    );
    if args.iter().any(|a| a == "--sweep") {
        let n = sizes[0];
        let x = points(n, set);
        let n = x.len() / 3;
        for kind in &kinds {
            let pot = potential(kind, n);
            let mut g = vec![0.0; x.len()];
            let e = allpairs_f64::energy_grad(&pot, isa, &x, &mut g);
            let nums = |name: &str, def: &str| -> Vec<f64> {
                list(name, def).iter().map(|s| s.parse().unwrap()).collect()
            };
            for theta in nums("--thetas", "0.25,0.35,0.5") {
                for p in nums("--ps", "6,9,12,15").into_iter().map(|v| v as usize) {
                    for leaf in nums("--leaves", "48,96,192")
                        .into_iter()
                        .map(|v| v as usize)
                    {
                        for adaptive in [false, true] {
                            if adaptive && !args.iter().any(|a| a == "--adaptive") {
                                continue;
                            }
                            let params = Params {
                                p,
                                theta,
                                leaf,
                                adaptive,
                            };
                            let f = FarField::with_params(pot, params).unwrap();
                            let ((s, c), (ev, ph)) = time(1, || f.evaluate_timed(&x));
                            let (et, ee) = errors(&x, (ev.energy, &ev.grad), (e, &g));
                            println!(
                                "sweep {kind} N {n} theta {theta} p {p} leaf {leaf} adaptive \
                                 {adaptive}: {s:.4} s ({c:.2} cpu s), tangential {et:.2e}, \
                                 energy {ee:.2e}; {ph:?}"
                            );
                        }
                    }
                }
            }
        }
        return;
    }
    for &n0 in &sizes {
        let x = points(n0, set);
        let n = x.len() / 3;
        for kind in &kinds {
            let pot = potential(kind, n);
            let mut g = vec![0.0; x.len()];
            let exact = (n <= all_max).then(|| {
                let ((s, c), e) = time(1, || allpairs_f64::energy_grad(&pot, isa, &x, &mut g));
                println!("{kind} N {n}: all pairs {s:.4} s ({c:.2} cpu s)");
                add(format!("{kind}, all pairs"), n, s);
                if let Some(f) = csv.as_mut() {
                    writeln!(f, "{kind},{n},all pairs,,,{s},{c},0,0,exact,,").unwrap();
                }
                e
            });
            for &tol in &tols {
                let f = FarField::new(pot, tol).unwrap();
                let ((s, c), (ev, ph)) = time(reps, || f.evaluate_timed(&x));
                // The error the tool reports (`FarField::measure_error`), beside the true one
                // where all pairs were run.
                let m = f.measure_error(&x, &ev, 256).unwrap();
                let (et, ee, how) = match exact {
                    Some(e) => {
                        let (et, ee) = errors(&x, (ev.energy, &ev.grad), (e, &g));
                        (et, ee, "true")
                    }
                    None => (m.rel_tangential, m.rel_energy, "measured"),
                };
                println!(
                    "{kind} N {n}: fmm tol {tol:.0e} ({:?}) {s:.4} s ({c:.2} cpu s), {how} \
                     tangential {et:.2e}, energy {ee:.2e}; measured {:.2e} (against p {:?} \
                     {:.2e}, sampled {:.2e}); {ph:?}",
                    f.params(),
                    m.rel_tangential,
                    m.reference_p,
                    m.reference_tangential,
                    m.sampled_tangential
                );
                add(format!("{kind}, fmm tol {tol:.0e}"), n, s);
                if let Some(out) = csv.as_mut() {
                    let p = f.params().p;
                    let how = how.split(' ').next().unwrap();
                    writeln!(
                        out,
                        "{kind},{n},fmm {tol:.0e},{tol:e},{p},{s},{c},{et:e},{ee:e},{how},{:e},{:e}",
                        m.rel_tangential,
                        m.sampled_tangential
                    )
                    .unwrap();
                }
            }
        }
    }
    if let Some(path) = arg(&args, "--figure") {
        let mut p = Panel::new(
            format!(
                "energy + gradient, f64, {} threads",
                rayon::current_num_threads()
            ),
            "N",
            "wall seconds per evaluation",
        );
        (p.x_scale, p.y_scale) = (Scale::Log, Scale::Log);
        for (name, xs, ys) in series {
            let label = match log_log_slope(&xs, &ys) {
                Some(slope) => format!("{name} (slope {slope:.2})"),
                None => name,
            };
            p.layers
                .push(Layer::Series(Series::new(label, xs, ys, Mark::LinePoints)));
        }
        let mut fig = Figure::new("Far field (FMM) against all pairs", vec![p]);
        fig.size = (820, 600);
        plot::render(&fig, std::path::Path::new(path)).unwrap();
    }
}
