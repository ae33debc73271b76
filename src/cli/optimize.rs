//! `optimize` (points from a file) and `run` (generate, then optimize).

use super::args::{read_points, BackendArgs, CutoffArgs, Explain, PotentialArgs};
use super::generate::Generator;
use super::progress::Bar;
use anyhow::Context;
use clap::Args;
use std::path::{Path, PathBuf};
use unisphere::backend::cutoff::{self, CutoffBackend, Mode, Resolved};
use unisphere::backend::{Backend, BackendKind};
use unisphere::optimize::{self, Method, Options, StopReason};
use unisphere::report::{self, CutoffRun, RunSummary};
use unisphere::PointSet;

#[derive(Args, Debug, Clone)]
pub struct OptimizeOptions {
    #[command(flatten)]
    pub potential: PotentialArgs,
    #[command(flatten)]
    pub backend: BackendArgs,
    #[command(flatten)]
    pub cutoff: CutoffArgs,
    /// lbfgs (default) reaches the minima in far fewer evaluations; gd is the paper's
    /// projected gradient descent.
    #[arg(long, value_enum, default_value_t = Method::Lbfgs, global = true)]
    pub method: Method,
    /// Stop after this many steps.
    #[arg(long, default_value_t = 10_000, global = true)]
    pub max_steps: usize,
    /// Stop when max tangential gradient / mean gradient norm ≤ this.
    #[arg(long, default_value_t = optimize::DEFAULT_GTOL, global = true)]
    pub gtol: f64,
    /// Best of K runs: the given start plus K−1 uniformly random starts (seeds --seed…).
    #[arg(long, default_value_t = 1, global = true)]
    pub restarts: usize,
    /// First seed of the random restarts.
    #[arg(long, default_value_t = 1, global = true)]
    pub seed: u64,
    /// Write step, energy, grad, step_size, evaluations, seconds per step as CSV.
    #[arg(long, value_name = "FILE", global = true)]
    pub trace: Option<PathBuf>,
    /// Stay in the backend's precision: do not finish an f32 run (cpu, gpu) in f64. Such a
    /// run can stop above gtol.
    #[arg(long, global = true)]
    pub no_polish: bool,
    /// At the end, compute the lowest eigenvalues of the Hessian on the tangent space
    /// (Lanczos, rotations excluded) and say whether the result is a minimum or a saddle.
    /// O(N²) per Hessian-vector product, a few hundred products: minutes at N ≈ 4000.
    #[arg(long, global = true)]
    pub hessian: bool,
    /// From a saddle, step along its most negative direction and optimize again (up to 10
    /// times); implies --hessian.
    #[arg(long, global = true)]
    pub escape: bool,
    /// Print the summary as JSON.
    #[arg(long, global = true)]
    pub json: bool,
    /// No progress bar.
    #[arg(long, short = 'q', global = true)]
    pub quiet: bool,
}

/// Saddles `--escape` steps away from before it reports what it has.
const MAX_ESCAPES: usize = 10;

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
    pub generator: Generator,
    #[command(flatten)]
    pub opts: OptimizeOptions,
}

pub fn run_optimize(a: OptimizeArgs) -> anyhow::Result<()> {
    let start = read_points(&a.input)?;
    let what = a.input.display().to_string();
    optimize_and_report(&start, &what, &a.opts, a.output.as_deref())
}

pub fn run_generated(a: RunArgs) -> anyhow::Result<()> {
    let (start, what, out) = a.generator.build()?;
    optimize_and_report(&start, &what, &a.opts, out.output.as_deref()).context("optimizing")
}

/// Optimizes, writes the points (if asked) and prints the summary, unless the points went
/// to stdout.
fn optimize_and_report(
    start: &PointSet,
    what: &str,
    o: &OptimizeOptions,
    output: Option<&Path>,
) -> anyhow::Result<()> {
    let pot = o.potential.build(start.len())?;
    let tol = o.cutoff.cutoff_tol.unwrap_or(o.gtol / 10.0);
    let resolved = cutoff::resolve(o.cutoff.cutoff, &pot, &start.to_flat(), tol).explained()?;
    let mut cut = match &resolved {
        Resolved::Cutoff {
            rc_r0,
            start: bound,
        } => {
            anyhow::ensure!(
                o.backend.backend == BackendKind::Auto,
                "--cutoff runs on the CPU in f64 (cpu-f64-cutoff); drop --backend {} or use \
                 --cutoff none",
                o.backend.backend.name()
            );
            anyhow::ensure!(
                !(o.hessian || o.escape),
                "--hessian and --escape sum all pairs (O(N²)); use them with --cutoff none"
            );
            Some((
                CutoffBackend::with_rc_units(pot, *rc_r0, start.len()).explained()?,
                *bound,
                *rc_r0,
            ))
        }
        Resolved::AllPairs { .. } => None,
    };
    let mut all_pairs;
    let b: &mut dyn Backend = match cut.as_mut() {
        Some((c, _, _)) => c,
        None => {
            all_pairs = o.backend.build(pot)?;
            all_pairs.as_mut()
        }
    };
    let opts = Options {
        method: o.method,
        max_steps: o.max_steps,
        gtol: o.gtol,
        restarts: o.restarts,
        seed: o.seed,
        polish: !o.no_polish,
        hessian: o.hessian || o.escape,
        escapes: if o.escape { MAX_ESCAPES } else { 0 },
    };
    let mut bar = Bar::new(!o.quiet, o.max_steps);
    let out = optimize::optimize_observed(start, b, &opts, &mut bar).explained()?;
    drop(bar);
    let name = b.name();
    let mut summary = match &cut {
        Some((c, bound, rc_r0)) => RunSummary::with_cutoff(
            what,
            start,
            &pot,
            o.method,
            name,
            (o.gtol, o.restarts),
            &out,
            &CutoffRun {
                rc_r0: *rc_r0,
                auto: o.cutoff.cutoff == Mode::Auto,
                tol: (o.cutoff.cutoff == Mode::Auto).then_some(tol),
                start: *bound,
                neighbours: 2.0 * c.list().entries() as f64 / start.len() as f64,
                list_builds: c.list().builds(),
            },
        ),
        None => RunSummary::new(
            what,
            start,
            &pot,
            o.method,
            name,
            (o.gtol, o.restarts),
            &out,
        ),
    };
    if let Resolved::AllPairs {
        reason: Some(reason),
    } = &resolved
    {
        eprintln!("note: --cutoff auto sums all pairs: {reason}");
        summary.all_pairs_reason = Some(reason.clone());
    }
    if let Some(path) = &o.trace {
        optimize::write_trace(path, &out.trace).explained()?;
    }
    if let Some(path) = output {
        out.points.write(path)?;
    }
    if output != Some(Path::new("-")) {
        if o.json {
            println!("{}", report::json(&summary));
        } else {
            print!("{}", summary.table());
        }
    }
    if let Some(hint) = hint(out.reason, out.grad, o.gtol) {
        eprintln!("note: {hint}");
    }
    Ok(())
}

/// What to do when a run stopped short of gtol.
fn hint(reason: StopReason, grad: f64, gtol: f64) -> Option<String> {
    match reason {
        StopReason::Converged => None,
        StopReason::MaxSteps => Some(format!(
            "not converged: relative gradient {grad:.2e} > gtol {gtol:.0e} after --max-steps; \
             raise --max-steps or use --method lbfgs"
        )),
        StopReason::Stalled => Some(format!(
            "not converged: the energy stopped falling at relative gradient {grad:.2e} > gtol \
             {gtol:.0e}; this gtol is below what f64 resolves here: raise --gtol, or use \
             --method lbfgs"
        )),
        StopReason::Interrupted => Some(format!(
            "not converged: interrupted at relative gradient {grad:.2e} > gtol {gtol:.0e}; \
             optimize the written points again to go on"
        )),
    }
}
