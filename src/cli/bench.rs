//! `bench`: pair interactions per second and time per step, every backend side by side.

use super::args::{AdapterArgs, Explain, PotentialArgs};
use clap::Args;
use std::time::Instant;
use unisphere::backend::{BackendKind, Precision};
use unisphere::generate;
use unisphere::measure::energy::energy_and_min_distance;
use unisphere::optimize::{self, Method, Options, Phase, StopReason};
use unisphere::potential::Kind;
use unisphere::report::{self, Table};

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Point counts to time (comma-separated).
    #[arg(long, value_delimiter = ',', default_values_t = [1024usize, 4096, 16384, 65536])]
    pub n: Vec<usize>,
    /// Backends to compare (comma-separated; gpu needs a Vulkan, Metal or DX12 adapter).
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [BackendKind::Reference, BackendKind::CpuF64Simd, BackendKind::Cpu, BackendKind::Gpu])]
    pub backends: Vec<BackendKind>,
    #[command(flatten)]
    pub potential: PotentialArgs,
    /// Skip a (backend, N) whose first evaluation takes longer than this many seconds.
    #[arg(long, default_value_t = 20.0)]
    pub max_seconds: f64,
    /// Also time a whole minimization from LP(20,0), N = 4002, per backend, to gtol 1e-6
    /// (f32 backends finish in f64); --method picks L-BFGS or GD.
    #[arg(long)]
    pub minimum: bool,
    /// The method of --minimum.
    #[arg(long, value_enum, default_value_t = Method::Lbfgs)]
    pub method: Method,
    #[command(flatten)]
    pub adapter: AdapterArgs,
    /// Print the rows as JSON ({"results": [...], "minimum": [...]}).
    #[arg(long)]
    pub json: bool,
}

#[derive(serde::Serialize)]
struct Row {
    backend: String,
    device: String,
    n: usize,
    potential: Kind,
    alpha: f64,
    /// What the pair terms are computed in: "f32" or "f64".
    precision: Precision,
    /// Distinct pairs N(N−1)/2 of the energy sum per second of one energy+gradient evaluation.
    pairs_per_second: f64,
    seconds_per_eval: f64,
    /// "timestamp": GPU timestamps around the forces kernel; "wall": wall clock around a
    /// whole evaluation after a warm-up (uploads and read-backs included).
    timer: &'static str,
    /// One projected-GD step (evaluation, projection, move, renormalization).
    seconds_per_gd_step: f64,
}

#[derive(serde::Serialize)]
struct Minimum {
    backend: String,
    method: Method,
    n: usize,
    energy: f64,
    grad: f64,
    stop: StopReason,
    steps: usize,
    evaluations: usize,
    seconds: f64,
    /// Steps and evaluations per precision.
    phases: Vec<Phase>,
}

pub fn run(a: BenchArgs) -> anyhow::Result<()> {
    let mut rows = Vec::new();
    let mut minima = Vec::new();
    for &kind in &a.backends {
        // (N, seconds) of the last evaluation: all-pairs time grows as N², so a size whose
        // predicted evaluation exceeds --max-seconds is skipped before it starts.
        let mut last: Option<(usize, f64)> = None;
        for &n in &a.n {
            if let Some((n0, t0)) = last {
                let predicted = t0 * (n as f64 / n0 as f64).powi(2);
                if predicted > a.max_seconds {
                    eprintln!("bench: {kind:?} N={n}: one evaluation would take about {predicted:.0} s (> --max-seconds); skipped");
                    continue;
                }
            }
            let set = generate::random(n, 42).explained()?;
            let pot = a.potential.build(n)?;
            let mut b = match a.adapter.build(kind, pot) {
                Ok(b) => b,
                Err(e) => {
                    eprintln!("bench: skipping {kind:?}: {e:#}");
                    break;
                }
            };
            let x = set.to_flat();
            let mut g = vec![0.0; x.len()];
            let t = Instant::now();
            b.energy_grad(&x, &mut g).explained()?; // warm-up: pipelines, buffers, caches
            let first = t.elapsed().as_secs_f64();
            last = Some((n, first));
            if first > a.max_seconds {
                eprintln!(
                    "bench: {} N={n}: one evaluation took {first:.1} s; skipping larger N",
                    b.name()
                );
                break;
            }
            let reps = ((1.0 / first.max(1e-6)) as usize).clamp(2, 50);
            let (per_eval, timer) = match b.kernel_seconds(&x).explained()? {
                Some(s) => (s, "timestamp"),
                None => {
                    let t = Instant::now();
                    for _ in 0..reps {
                        b.energy_grad(&x, &mut g).explained()?;
                    }
                    (t.elapsed().as_secs_f64() / reps as f64, "wall")
                }
            };
            let steps = reps.min(10);
            let opts = Options {
                method: Method::Gd,
                max_steps: steps,
                gtol: 0.0,
                ..Default::default()
            };
            let out = optimize::optimize(&set, b.as_mut(), &opts).explained()?;
            rows.push(Row {
                backend: kind.name().to_string(),
                device: b.name(),
                n,
                potential: pot.kind,
                alpha: pot.alpha,
                precision: b.pair_precision(),
                pairs_per_second: (n as f64) * (n as f64 - 1.0) / 2.0 / per_eval,
                seconds_per_eval: per_eval,
                timer,
                seconds_per_gd_step: out.seconds / out.evaluations.max(1) as f64,
            });
        }
        if a.minimum {
            let set = generate::lp(20, 0).explained()?;
            let pot = a.potential.build(set.len())?;
            if let Ok(mut b) = a.adapter.build(kind, pot) {
                let opts = Options {
                    method: a.method,
                    max_steps: 100_000,
                    ..Default::default()
                };
                let out = optimize::optimize(&set, b.as_mut(), &opts).explained()?;
                let (energy, _) = energy_and_min_distance(&pot, &out.points.points);
                minima.push(Minimum {
                    backend: b.name(),
                    method: a.method,
                    n: set.len(),
                    energy,
                    grad: out.grad,
                    stop: out.reason,
                    steps: out.steps,
                    evaluations: out.evaluations,
                    seconds: out.seconds,
                    phases: out.phases,
                });
            }
        }
    }
    if a.json {
        println!(
            "{}",
            report::json(&serde_json::json!({"results": rows, "minimum": minima}))
        );
        return Ok(());
    }
    let mut t = Table::new([
        "backend",
        "precision",
        "N",
        "pairs/s",
        "s/eval",
        "timer",
        "s/GD step",
    ]);
    for r in &rows {
        t.row([
            r.device.clone(),
            format!("{:?}", r.precision).to_lowercase(),
            r.n.to_string(),
            format!("{:.3e}", r.pairs_per_second),
            format!("{:.4e}", r.seconds_per_eval),
            r.timer.to_string(),
            format!("{:.4e}", r.seconds_per_gd_step),
        ]);
    }
    print!("{}", t.render());
    let pot = a.potential.build(2)?;
    println!(
        "pairs/s counts the N(N−1)/2 distinct pairs of one energy + gradient evaluation; {} α = {}.",
        pot.kind, pot.alpha
    );
    for m in &minima {
        println!(
            "time to minimum, LP(20,0) N = {}, {:?}: {} {:.3} s, {} steps, {} evaluations, \
             rel. gradient {:.2e} ({}), E = {:.12e}",
            m.n, m.method, m.backend, m.seconds, m.steps, m.evaluations, m.grad, m.stop, m.energy
        );
    }
    Ok(())
}
