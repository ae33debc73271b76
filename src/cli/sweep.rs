//! `sweep`: a grid of optimizations and measures into one table; `sweep merge`.

use super::args::explain;
use super::interrupt::{self, Interrupted};
use anyhow::{bail, Context};
use clap::{Args, Subcommand, ValueEnum};
use std::path::PathBuf;
use std::sync::Mutex;
use unisphere::backend::BackendKind;
use unisphere::experiments::sweep::{self, Grid, Settings};
use unisphere::experiments::table::{self, Appender};
use unisphere::generate::Spec;
use unisphere::optimize::{self, Method, Options};
use unisphere::potential::Kind;

const EXAMPLES: &str = "Examples:
  unisphere sweep lp --mn 3:2,4:3 -p v3 -a 1,7 -o table.csv
  unisphere sweep lp --n-range 200:3500 --near-equal -p v3 -a 1:10:1 -o alpha.csv
  unisphere sweep lp --mn 5:5 -p v3 -a 1,7 --noise 0.05 --repeats 5 -o noise.csv
  unisphere sweep ieap --res 2,3,4 -p coulomb -o ieap.csv
  unisphere sweep merge part1.csv part2.csv -o all.csv

Rerunning the same command skips the rows already in the table (resume). A row records the
settings that change it beyond its case (--gtol, --max-steps, --nu, --cutoff): a resume
with other values refuses and names them; --rerun-stale reruns those rows instead. One
sweep at a time writes a table (a lock; a second one on it refuses at once).

--shard I/K runs the I-th of K disjoint parts of the grid (K may be
$SLURM_ARRAY_TASK_COUNT), e.g. as a Slurm job array (--jobs defaults to
$SLURM_CPUS_PER_TASK there):
  #SBATCH --array=1-16 --cpus-per-task=4
  unisphere sweep lp --n-range 200:3500 -a 1:10:1 \\
      --shard $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT -o part-$SLURM_ARRAY_TASK_ID.csv
then `unisphere sweep merge part-*.csv -o all.csv`, which checks that every case of the
grid is there (exit 1 naming the missing ones, unless --allow-missing).";

#[derive(Args, Debug)]
#[command(args_conflicts_with_subcommands = true, after_help = EXAMPLES)]
pub struct SweepArgs {
    #[command(subcommand)]
    pub merge: Option<SweepCommand>,
    /// The point family to sweep over.
    #[arg(value_enum)]
    pub family: Option<Family>,
    #[command(flatten)]
    pub grid: GridArgs,
}

#[derive(Subcommand, Debug)]
pub enum SweepCommand {
    /// Concatenate sweep tables (shards) into one, each case once, sorted.
    Merge {
        /// The tables to merge.
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
        /// The merged table (.csv, or .jsonl for JSON lines).
        #[arg(short, long)]
        output: PathBuf,
        /// Write the merged table even when cases of the grid are missing (a shard not
        /// run or cut short); they are still listed, and the exit code is 0.
        #[arg(long)]
        allow_missing: bool,
    },
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Family {
    Lp,
    Ieap,
    Pcs,
    Healpix,
    Spiral,
    Fibonacci,
    Random,
}

#[derive(Args, Debug)]
pub struct GridArgs {
    /// LP sizes as m:n pairs, comma-separated: `--mn 3:2,4:3`.
    #[arg(long, value_delimiter = ',', value_name = "M:N")]
    pub mn: Vec<String>,
    /// LP sizes by N: every LP(m,n) with LO ≤ N ≤ HI (`--n-range 200:3500`).
    #[arg(long, value_name = "LO:HI")]
    pub n_range: Option<String>,
    /// With --n-range: only m = n or as near as possible (n = m − 1), the paper's choice.
    #[arg(long, requires = "n_range")]
    pub near_equal: bool,
    /// IEAP resolutions (N = 40n(n−1)+12), comma-separated.
    #[arg(long, value_delimiter = ',')]
    pub res: Vec<u32>,
    /// PCS band counts, comma-separated.
    #[arg(long = "n", value_delimiter = ',', value_name = "N")]
    pub bands: Vec<u32>,
    /// HEALPix nside values (N = 12·nside²), comma-separated.
    #[arg(long, value_delimiter = ',')]
    pub nside: Vec<u32>,
    /// Point counts of spiral, fibonacci or random, comma-separated.
    #[arg(long, value_delimiter = ',')]
    pub count: Vec<usize>,
    /// Potentials, comma-separated (v1, v2, v3, v4, coulomb, riesz).
    #[arg(
        short = 'p',
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "v3"
    )]
    pub potential: Vec<Kind>,
    /// Exponents α: a list (`1,7`) and/or ranges FROM:TO:STEP (`1:10:1`); coulomb ignores it.
    #[arg(short = 'a', long, value_delimiter = ',', default_value = "7")]
    pub alpha: Vec<String>,
    /// Methods, comma-separated (lbfgs, gd).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "lbfgs")]
    pub method: Vec<Method>,
    /// Noise levels S, comma-separated: Gaussian noise of std S·r0 per coordinate on the
    /// start, then projection (the paper's stability test uses 0.05); 0 = none.
    #[arg(long, value_delimiter = ',', default_value = "0")]
    pub noise: Vec<f64>,
    /// Optimize before adding the noise (the paper's second stability variant).
    #[arg(long)]
    pub pre_gd: bool,
    /// Repeats of each case; repeat k uses seed SEED + k (noise and random starts).
    #[arg(long, default_value_t = 1)]
    pub repeats: usize,
    /// First seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The table (.csv, or .jsonl for JSON lines); rows are appended as cases finish.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Run only part I of K (1 ≤ I ≤ K) of the grid: every K-th case.
    #[arg(long, value_name = "I/K")]
    pub shard: Option<String>,
    /// Keep each optimized set as DIR/<case>.npy.
    #[arg(long, value_name = "DIR")]
    pub save_points: Option<PathBuf>,
    /// Cases run at once [default: $SLURM_CPUS_PER_TASK under Slurm, else the CPUs this
    /// process may run on (its affinity mask); 1 on a GPU].
    #[arg(long, short = 'j')]
    pub jobs: Option<usize>,
    /// Where energies and gradients are computed (see `optimize --help`).
    #[arg(long, value_enum, default_value_t = BackendKind::Auto)]
    pub backend: BackendKind,
    /// GPU adapter (a part of its name) [env: WGPU_ADAPTER_NAME].
    #[arg(long)]
    pub adapter: Option<String>,
    /// Converged when max tangential gradient / mean gradient norm ≤ this.
    #[arg(long, default_value_t = optimize::DEFAULT_GTOL)]
    pub gtol: f64,
    /// Step limit of each optimization.
    #[arg(long, default_value_t = 10_000)]
    pub max_steps: usize,
    /// ν of the separation ratio R.
    #[arg(long, default_value_t = 100)]
    pub nu: usize,
    #[command(flatten)]
    pub cutoff: crate::cli::args::CutoffArgs,
    /// Rerun the rows of the table made with other --gtol, --max-steps, --nu or --cutoff
    /// values (they are replaced); without it such a resume refuses and names them.
    #[arg(long)]
    pub rerun_stale: bool,
    /// Print the table of the rows this run made to stdout when done.
    #[arg(long)]
    pub print: bool,
    /// No progress bar.
    #[arg(long, short = 'q')]
    pub quiet: bool,
}

/// `1,7` and `1:10:1` → the values (ranges inclusive of TO, up to rounding).
pub fn parse_values(items: &[String], what: &str) -> anyhow::Result<Vec<f64>> {
    let mut out = Vec::new();
    for item in items {
        let parts: Vec<&str> = item.split(':').collect();
        let num = |s: &str| -> anyhow::Result<f64> {
            let v: f64 = s
                .trim()
                .parse()
                .with_context(|| format!("{what}: {s:?} is not a number (in {item:?})"))?;
            anyhow::ensure!(v.is_finite(), "{what}: {s:?} is not finite");
            Ok(v)
        };
        match parts.as_slice() {
            [v] => out.push(num(v)?),
            [a, b, step] => {
                let (a, b, step) = (num(a)?, num(b)?, num(step)?);
                anyhow::ensure!(
                    step > 0.0 && b >= a,
                    "{what}: range {item:?} needs FROM ≤ TO and STEP > 0"
                );
                let k = ((b - a) / step + 1e-9).floor() as usize;
                anyhow::ensure!(k < 100_000, "{what}: range {item:?} has over 100000 values");
                out.extend((0..=k).map(|i| a + step * i as f64));
            }
            _ => bail!("{what}: {item:?} is neither a number nor FROM:TO:STEP"),
        }
    }
    Ok(out)
}

fn parse_pair(s: &str, what: &str) -> anyhow::Result<(u64, u64)> {
    let (a, b) = s
        .split_once(':')
        .with_context(|| format!("{what}: {s:?} is not of the form A:B"))?;
    let p = |v: &str| -> anyhow::Result<u64> {
        v.trim()
            .parse()
            .with_context(|| format!("{what}: {v:?} is not a whole number (in {s:?})"))
    };
    Ok((p(a)?, p(b)?))
}

fn sizes(family: Family, g: &GridArgs) -> anyhow::Result<Vec<Spec>> {
    let need = |ok: bool, flag: &str| -> anyhow::Result<()> {
        anyhow::ensure!(ok, "sweep {family:?} needs {flag}", family = family);
        Ok(())
    };
    let wrong = |given: bool, flag: &str| -> anyhow::Result<()> {
        anyhow::ensure!(!given, "{flag} does not apply to {family:?}");
        Ok(())
    };
    let lp_flags = !g.mn.is_empty() || g.n_range.is_some();
    if !matches!(family, Family::Lp) {
        wrong(lp_flags, "--mn/--n-range (LP sizes)")?;
    }
    if !matches!(family, Family::Ieap) {
        wrong(!g.res.is_empty(), "--res")?;
    }
    if !matches!(family, Family::Pcs) {
        wrong(!g.bands.is_empty(), "--n")?;
    }
    if !matches!(family, Family::Healpix) {
        wrong(!g.nside.is_empty(), "--nside")?;
    }
    if !matches!(family, Family::Spiral | Family::Fibonacci | Family::Random) {
        wrong(!g.count.is_empty(), "--count")?;
    }
    Ok(match family {
        Family::Lp => {
            need(lp_flags, "--mn M:N,… or --n-range LO:HI")?;
            let mut out = Vec::new();
            for s in &g.mn {
                let (m, n) = parse_pair(s, "--mn")?;
                anyhow::ensure!(
                    m >= 1 && n <= m && m <= 100_000,
                    "--mn {s}: LP needs 1 ≤ m and 0 ≤ n ≤ m"
                );
                out.push(Spec::Lp {
                    m: m as u32,
                    n: n as u32,
                });
            }
            if let Some(r) = &g.n_range {
                let (lo, hi) = parse_pair(r, "--n-range")?;
                anyhow::ensure!(lo <= hi, "--n-range {r}: needs LO ≤ HI");
                let (lo, hi) = (lo as usize, hi as usize);
                let found = if g.near_equal {
                    sweep::lp_near_equal(lo, hi)
                } else {
                    lp_all(lo, hi)
                };
                anyhow::ensure!(!found.is_empty(), "--n-range {r}: no LP size has N in it");
                out.extend(found);
            }
            out
        }
        Family::Ieap => {
            need(!g.res.is_empty(), "--res")?;
            g.res.iter().map(|&res| Spec::Ieap { res }).collect()
        }
        Family::Pcs => {
            need(!g.bands.is_empty(), "--n")?;
            g.bands.iter().map(|&n| Spec::Pcs { n }).collect()
        }
        Family::Healpix => {
            need(!g.nside.is_empty(), "--nside")?;
            g.nside
                .iter()
                .map(|&nside| Spec::Healpix {
                    nside,
                    nested: false,
                })
                .collect()
        }
        Family::Spiral | Family::Fibonacci | Family::Random => {
            need(!g.count.is_empty(), "--count")?;
            g.count
                .iter()
                .map(|&count| match family {
                    Family::Spiral => Spec::Spiral { count },
                    Family::Fibonacci => Spec::Fibonacci { count },
                    _ => Spec::Random { count },
                })
                .collect()
        }
    })
}

/// Every LP(m,n), n ≤ m, with N in [lo, hi], by N.
fn lp_all(lo: usize, hi: usize) -> Vec<Spec> {
    let mut out: Vec<Spec> = (1u32..)
        .take_while(|&m| unisphere::generate::lp_count(m, 0) <= hi)
        .flat_map(|m| (0..=m).map(move |n| Spec::Lp { m, n }))
        .filter(|s| (lo..=hi).contains(&s.count()))
        .collect();
    out.sort_by_key(|s| s.count());
    out
}

pub fn run(args: SweepArgs) -> anyhow::Result<()> {
    if let Some(SweepCommand::Merge {
        inputs,
        output,
        allow_missing,
    }) = args.merge
    {
        let rows = table::merge(&inputs)?;
        let (total, missing, shards) = table::missing_cases(&inputs)?;
        if !missing.is_empty() {
            let list: Vec<String> = missing
                .iter()
                .take(20)
                .map(|c| match shards {
                    Some(k) => format!("#{c} (shard {}/{k})", c % k + 1),
                    None => format!("#{c}"),
                })
                .collect();
            eprintln!(
                "{} of {total} cases of the grid are missing: {}{}; {}",
                missing.len(),
                list.join(", "),
                if missing.len() > 20 { ", …" } else { "" },
                if shards.is_some() {
                    "rerun those shards (the same command resumes)".to_string()
                } else {
                    "with --shard I/K, case #c is in shard I = (c mod K) + 1; rerun it (the \
                     same command resumes)"
                        .to_string()
                }
            );
            if !allow_missing {
                bail!(
                    "sweep merge: not writing {}: {} of {total} cases missing; pass \
                     --allow-missing to write the {} rows there are",
                    output.display(),
                    missing.len(),
                    rows.len()
                );
            }
        }
        table::write(&output, &rows)?;
        eprintln!(
            "merged {} tables: wrote {} rows to {}",
            inputs.len(),
            rows.len(),
            output.display()
        );
        return Ok(());
    }
    let family = args
        .family
        .context("name a family (lp, ieap, pcs, healpix, spiral, fibonacci, random) or `merge`; see `unisphere sweep --help`")?;
    let g = &args.grid;
    let grid = Grid {
        sizes: sizes(family, g)?,
        potentials: g.potential.clone(),
        alphas: parse_values(&g.alpha, "--alpha")?,
        methods: g.method.clone(),
        noises: g.noise.clone(),
        pre_gd: g.pre_gd,
        repeats: g.repeats,
        seed: g.seed,
    };
    anyhow::ensure!(grid.repeats >= 1, "--repeats must be ≥ 1");
    for &s in &grid.noises {
        anyhow::ensure!(
            s.is_finite() && s >= 0.0,
            "--noise must be finite and ≥ 0, got {s}"
        );
    }
    anyhow::ensure!(
        !grid.pre_gd || grid.noises.iter().any(|&s| s > 0.0),
        "--pre-gd needs a --noise > 0"
    );
    let output = g
        .output
        .clone()
        .context("give the table's file with -o (e.g. -o table.csv)")?;
    let mut cases = grid.cases();
    if let Some(s) = &g.shard {
        // K may be $SLURM_ARRAY_TASK_COUNT, unexpanded where the shell did not know it.
        let s = &s.replace(
            "$SLURM_ARRAY_TASK_COUNT",
            &std::env::var("SLURM_ARRAY_TASK_COUNT").unwrap_or_default(),
        );
        let (i, k) = s
            .split_once('/')
            .and_then(|(i, k)| {
                Some((
                    i.trim().parse::<usize>().ok()?,
                    k.trim().parse::<usize>().ok()?,
                ))
            })
            .filter(|&(i, k)| k >= 1 && (1..=k).contains(&i))
            .with_context(|| format!("--shard {s}: give I/K with 1 ≤ I ≤ K, e.g. --shard 3/8"))?;
        cases = sweep::shard(cases, i, k);
    }
    if let Some(dir) = &g.save_points {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("--save-points {}: cannot create it", dir.display()))?;
        unisphere::points::check_writable(&dir.join("case.npy")).map_err(|e| {
            anyhow::anyhow!("--save-points {}: cannot be written: {e}", dir.display())
        })?;
    }
    anyhow::ensure!(
        g.cutoff.cutoff == unisphere::backend::cutoff::Mode::None
            || matches!(g.backend, BackendKind::Auto | BackendKind::Gpu),
        "--cutoff runs on the CPU in f64 (cpu-f64-cutoff) or with --backend gpu (gpu-cutoff); \
         drop --backend {} or use --cutoff none",
        g.backend.name()
    );
    let settings = Settings {
        plan: crate::cli::args::plan(g.backend, g.adapter.as_deref(), &g.cutoff),
        options: Options {
            gtol: g.gtol,
            max_steps: g.max_steps,
            ..Options::default()
        },
        nu: g.nu,
    };
    let (mut appender, existing) = Appender::open(&output)?;
    // Rows made with other settings: a refusal that names them, or (--rerun-stale) a
    // rerun of their cases.
    let mut stale = Vec::new();
    let mut kept = Vec::new();
    for r in existing {
        let d = settings.differences(&r);
        if d.is_empty() {
            kept.push(r);
        } else {
            stale.push((r, d));
        }
    }
    if !stale.is_empty() {
        let (r, d) = &stale[0];
        let what: Vec<String> = d
            .iter()
            .map(|(name, row, now)| format!("--{} {row} (this run: {now})", name.replace('_', "-")))
            .collect();
        if !g.rerun_stale {
            bail!(
                "{}: {} row(s) were made with other settings, e.g. {} α = {} with {}; \
                 rerun with those settings to resume, give a new -o file, or pass \
                 --rerun-stale to rerun those rows with these",
                output.display(),
                stale.len(),
                r.family,
                r.alpha,
                what.join(", ")
            );
        }
        eprintln!(
            "{}: rerunning {} row(s) made with other settings ({})",
            output.display(),
            stale.len(),
            what.join(", ")
        );
        appender.replace_rows(&kept)?;
    }
    let done: std::collections::HashSet<String> = kept.iter().map(|r| r.key()).collect();
    let total = cases.len();
    cases.retain(|c| !done.contains(&c.key()));
    let skipped = total - cases.len();
    let jobs = g.jobs.unwrap_or(match g.backend {
        BackendKind::Gpu => 1,
        _ => default_jobs(),
    });
    if g.jobs.is_none() && g.backend != BackendKind::Gpu {
        if let Ok(v) = std::env::var("SLURM_CPUS_PER_TASK") {
            eprintln!("--jobs {jobs}: from SLURM_CPUS_PER_TASK={v}");
        }
    }
    anyhow::ensure!(jobs >= 1, "--jobs must be ≥ 1");
    if skipped > 0 {
        eprintln!(
            "{}: {skipped} of {total} cases already done, {} to run",
            output.display(),
            cases.len()
        );
    }
    let bar = (!g.quiet).then(|| {
        let bar = indicatif::ProgressBar::with_draw_target(
            Some(cases.len() as u64),
            indicatif::ProgressDrawTarget::stderr(),
        );
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:30}] case {pos}/{len} {msg}",
            )
            .expect("valid template")
            .progress_chars("=> "),
        );
        bar
    });
    let state = Mutex::new((appender, Vec::new(), Vec::new()));
    interrupt::install();
    let stop = interrupt::Stop::with(());
    sweep::run(&cases, &settings, jobs, &stop, &|case, result| {
        let mut guard = state.lock().expect("no panics while holding it");
        let (appender, rows, failures) = &mut *guard;
        match result {
            Ok(Some((row, points))) => {
                let saved = match &g.save_points {
                    Some(dir) => points
                        .write(&dir.join(format!("{}.npy", case.file_stem())))
                        .map_err(|e| anyhow::anyhow!(e)),
                    None => Ok(()),
                };
                match saved.and_then(|_| appender.append(&row).map_err(Into::into)) {
                    Ok(()) => rows.push(row),
                    Err(e) => failures.push(format!("{}: {e:#}", case.key())),
                }
            }
            Ok(None) => {}
            Err(e) => failures.push(format!(
                "{} (α = {}, noise {}, repeat {}): {:#}",
                case.size,
                case.alpha,
                case.noise,
                case.repeat,
                explain(e)
            )),
        }
        if let Some(b) = &bar {
            b.inc(1);
            b.set_message(format!("{} {} α={}", case.size, case.potential, case.alpha));
        }
    })
    .map_err(explain)?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let (_, rows, failures) = state.into_inner().expect("no panics while holding it");
    if interrupt::requested() {
        eprintln!(
            "interrupted: {} rows written to {}; the cases that were running are not; rerun the same command to resume",
            rows.len(),
            output.display()
        );
        return Err(Interrupted.into());
    }
    if args.grid.print && !rows.is_empty() {
        print!("{}", summary_table(&rows));
    }
    let not_converged = rows.iter().filter(|r| r.stop != "converged").count();
    eprintln!(
        "wrote {} rows to {}{}",
        rows.len(),
        output.display(),
        if not_converged > 0 {
            format!(
                " ({not_converged} did not converge: see their `stop` column; raise --max-steps or --gtol)"
            )
        } else {
            String::new()
        }
    );
    if !failures.is_empty() {
        for f in &failures {
            eprintln!("failed: {f}");
        }
        bail!(
            "{} of {} cases failed (listed above); rerun the same command to retry them",
            failures.len(),
            cases.len()
        );
    }
    Ok(())
}

/// Cases at once by default: what Slurm gave the task ($SLURM_CPUS_PER_TASK), else the
/// CPUs of this process's affinity mask (`available_parallelism` reads it), so a task
/// bound to one CPU runs one case.
fn default_jobs() -> usize {
    std::env::var("SLURM_CPUS_PER_TASK")
        .ok()
        .and_then(|v| v.trim().parse::<usize>().ok())
        .filter(|&n| n >= 1)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

fn summary_table(rows: &[sweep::Row]) -> String {
    let mut t = unisphere::report::Table::new([
        "case", "N", "pot", "α", "noise", "stop", "steps", "STD/mean", "R", "defects",
    ]);
    let mut rows = rows.to_vec();
    table::sort(&mut rows);
    for r in &rows {
        let size = r
            .size()
            .map(|s| s.to_string())
            .unwrap_or_else(|| r.family.clone());
        t.row([
            size,
            r.n_points.to_string(),
            r.potential.to_string(),
            r.alpha.to_string(),
            r.noise.to_string(),
            r.stop.clone(),
            r.steps.to_string(),
            format!("{:.6e}", r.fp_std_over_mean),
            r.r.map_or("—".into(), |v| format!("{v:.3e}")),
            r.defects.to_string(),
        ]);
    }
    t.render()
}
