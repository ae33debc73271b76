//! `optimize` (points from a file) and `run` (generate, then optimize).

use super::generate::Method as GenMethod;
use anyhow::Context;
use clap::Args;
use std::path::PathBuf;
use unisphere::backend::{self, reference, BackendKind};
use unisphere::optimize::{self, Method, Options, Outcome};
use unisphere::potential::{Kind, Potential};
use unisphere::{generate, PointSet};

#[derive(Args, Debug, Clone)]
pub struct OptimizeOptions {
    /// Pair potential: v1 = r^−α, v2 = e^(−r/r0) r^−α, v3 = (r0/r)^α, v4 = (r0/r)^α e^(−r/r0),
    /// coulomb = 1/r, riesz = r^−s (s given as --alpha). The paper's best: v3 with α = 7.
    #[arg(long, short = 'p', value_enum, global = true, default_value_t = Kind::V3)]
    pub potential: Kind,
    /// Exponent α (> 0) [default: 7 for v1–v4, the paper's best; coulomb has 1; riesz needs it].
    #[arg(long, short = 'a', global = true, allow_negative_numbers = true)]
    pub alpha: Option<f64>,
    /// Length scale r0 of v2–v4 [default: √(16η/N), η = π/√12].
    #[arg(long, global = true, allow_negative_numbers = true)]
    pub r0: Option<f64>,
    /// Where energies and gradients are computed: cpu (fast f32 SIMD, all cores), cpu-f64
    /// (the reference), gpu (WGSL through wgpu), auto (a hardware GPU if present, else cpu).
    #[arg(long, value_enum, global = true, default_value_t = BackendKind::Auto)]
    pub backend: BackendKind,
    /// GPU adapter to use: a part of its name as `unisphere devices` lists it
    /// [env: WGPU_ADAPTER_NAME].
    #[arg(long, global = true)]
    pub adapter: Option<String>,
    /// lbfgs (default) reaches the minima in far fewer evaluations; gd is the paper's
    /// projected gradient descent.
    #[arg(long, value_enum, global = true, default_value_t = Method::Lbfgs)]
    pub method: Method,
    /// Stop after this many steps.
    #[arg(long, global = true, default_value_t = 10_000)]
    pub max_steps: usize,
    /// Stop when max tangential gradient / mean gradient norm ≤ this.
    #[arg(long, global = true, default_value_t = optimize::DEFAULT_GTOL)]
    pub gtol: f64,
    /// Best of K runs: the given start plus K−1 uniformly random starts (seeds --seed…).
    #[arg(long, global = true, default_value_t = 1)]
    pub restarts: usize,
    /// First seed of the random restarts.
    #[arg(long, global = true, default_value_t = 1)]
    pub seed: u64,
    /// Write step, energy, grad, step_size, evaluations, seconds per step as CSV.
    #[arg(long, global = true, value_name = "FILE")]
    pub trace: Option<PathBuf>,
    /// Print the summary as JSON.
    #[arg(long, global = true)]
    pub json: bool,
    /// No progress bar.
    #[arg(long, short = 'q', global = true)]
    pub quiet: bool,
}

#[derive(Args, Debug)]
pub struct OptimizeArgs {
    /// Starting points (.csv, .xyz, .npy, .json).
    #[arg(short, long, value_name = "FILE")]
    pub input: PathBuf,
    /// Where to write the optimized points (same formats; `-` for CSV on stdout).
    #[arg(short, long, value_name = "FILE")]
    pub output: Option<PathBuf>,
    #[command(flatten)]
    pub opts: OptimizeOptions,
}

#[derive(Args, Debug)]
pub struct RunArgs {
    #[command(subcommand)]
    pub method: GenMethod,
    #[command(flatten)]
    pub opts: OptimizeOptions,
}

/// Reads a point file and says (once) how many points were moved onto the sphere.
pub fn read_points(path: &std::path::Path) -> anyhow::Result<PointSet> {
    let (set, report) = PointSet::read(path)?;
    if report.normalized > 0 {
        eprintln!(
            "warning: {}: normalized {} points that were off the unit sphere by more than 1e-9",
            path.display(),
            report.normalized
        );
    }
    Ok(set)
}

#[derive(serde::Serialize)]
struct Summary {
    start: String,
    n: usize,
    potential: Kind,
    alpha: f64,
    r0: f64,
    method: Method,
    backend: String,
    /// Σ_{i<j} V recomputed in f64 at the result.
    energy: f64,
    /// The backend's own energy at the result.
    energy_backend: f64,
    energy_start: f64,
    min_distance: f64,
    grad: f64,
    steps: usize,
    evaluations: usize,
    stop: optimize::StopReason,
    seconds: f64,
    restarts: usize,
}

fn optimize_set(
    start: &PointSet,
    what: &str,
    o: &OptimizeOptions,
) -> anyhow::Result<(Outcome, Summary)> {
    let pot =
        Potential::new(o.potential, o.alpha, o.r0, start.len()).map_err(anyhow::Error::msg)?;
    anyhow::ensure!(o.restarts >= 1, "--restarts must be ≥ 1");
    let mut b = backend::make_on(o.backend, pot, o.adapter.as_deref())?;
    let opts = Options {
        method: o.method,
        max_steps: o.max_steps,
        gtol: o.gtol,
        progress: !o.quiet,
    };
    let (energy_start, _) = reference::energy_and_min_distance(&pot, &start.points);
    let mut best: Option<(Outcome, f64, f64)> = None;
    for k in 0..o.restarts {
        let s = if k == 0 {
            start.clone()
        } else {
            generate::random(start.len(), o.seed + k as u64 - 1).map_err(anyhow::Error::msg)?
        };
        let out = optimize::optimize(&s, b.as_mut(), &opts)?;
        let (e, dmin) = reference::energy_and_min_distance(&pot, &out.points.points);
        if best.as_ref().is_none_or(|(_, be, _)| e < *be) {
            best = Some((out, e, dmin));
        }
    }
    let (out, energy, min_distance) = best.expect("at least one run");
    let summary = Summary {
        start: what.to_string(),
        n: start.len(),
        potential: pot.kind,
        alpha: pot.alpha,
        r0: pot.r0,
        method: o.method,
        backend: b.name(),
        energy,
        energy_backend: out.energy,
        energy_start,
        min_distance,
        grad: out.grad,
        steps: out.steps,
        evaluations: out.evaluations,
        stop: out.reason,
        seconds: out.seconds,
        restarts: o.restarts,
    };
    if let Some(path) = &o.trace {
        optimize::write_trace(path, &out.trace)?;
    }
    Ok((out, summary))
}

fn print_summary(s: &Summary, json: bool) -> anyhow::Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(s)?);
        return Ok(());
    }
    let rows = [
        ("start", s.start.clone()),
        ("points", s.n.to_string()),
        (
            "potential",
            format!("{} α = {} r0 = {:.9}", s.potential, s.alpha, s.r0),
        ),
        (
            "method / backend",
            format!("{:?} on {}", s.method, s.backend).to_lowercase(),
        ),
        ("energy (f64)", format!("{:.12e}", s.energy)),
        ("energy at start", format!("{:.12e}", s.energy_start)),
        ("min distance", format!("{:.12}", s.min_distance)),
        ("rel. gradient", format!("{:.2e}", s.grad)),
        ("steps / evals", format!("{} / {}", s.steps, s.evaluations)),
        ("stopped", s.stop.to_string()),
        ("time", format!("{:.3} s", s.seconds)),
    ];
    for (k, v) in rows {
        println!("{k:<18} {v}");
    }
    Ok(())
}

pub fn run_optimize(a: OptimizeArgs) -> anyhow::Result<()> {
    let start = read_points(&a.input)?;
    let what = a.input.display().to_string();
    optimize_and_report(&start, &what, &a.opts, a.output.as_deref())
}

pub fn run_run(a: RunArgs) -> anyhow::Result<()> {
    let (start, what, out) = a.method.build()?;
    optimize_and_report(&start, &what, &a.opts, out.output.as_deref()).context("optimizing")
}

/// Optimizes, writes the points (if asked) and prints the summary, unless the points went
/// to stdout.
fn optimize_and_report(
    start: &PointSet,
    what: &str,
    o: &OptimizeOptions,
    output: Option<&std::path::Path>,
) -> anyhow::Result<()> {
    let (out, summary) = optimize_set(start, what, o)?;
    if let Some(path) = output {
        out.points.write(path)?;
    }
    if output != Some(std::path::Path::new("-")) {
        print_summary(&summary, o.json)?;
    }
    Ok(())
}
