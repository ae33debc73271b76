//! `paper`: the whole paper — sweeps, fits, figures and index.md — into one directory.

use super::args::gpu_options;
use super::interrupt::{self, Interrupted};
use clap::Args;
use std::path::PathBuf;
use unisphere::backend::BackendKind;
use unisphere::experiments::paper::{self, Scale};
use unisphere::experiments::sweep::Settings;

#[derive(Args, Debug)]
#[command(
    after_help = "Writes DIR/index.md (the figures and the reproduced numbers next to the paper's),
DIR/data.json (the numbers behind every figure), DIR/figures/*.png|svg and DIR/tables/*.csv
(one sweep table per experiment). Rerunning the same command resumes the sweeps.

Examples:
  unisphere paper --out paper-quick              ≤ 10 minutes on 2 cores
  unisphere paper --out paper-full --scale full  the paper's range, and N up to 10⁴"
)]
pub struct PaperArgs {
    /// The directory to write into (created if needed).
    #[arg(long, short, value_name = "DIR")]
    pub out: PathBuf,
    /// test: seconds (CI); quick: N ≤ ~1000, α = 1…10; full: N ≤ ~3500, α up to 20, and
    /// N up to 10⁴ for the extrapolation.
    #[arg(long, value_enum, default_value_t = Scale::Quick)]
    pub scale: Scale,
    /// Cases run at once [default: the number of cores].
    #[arg(long, short = 'j')]
    pub jobs: Option<usize>,
    /// Where energies and gradients are computed (see `optimize --help`).
    #[arg(long, value_enum, default_value_t = BackendKind::Auto)]
    pub backend: BackendKind,
    /// No progress bar.
    #[arg(long, short = 'q')]
    pub quiet: bool,
}

pub fn run(a: PaperArgs) -> anyhow::Result<()> {
    // A file where the folder goes fails later as "FILE/tables: Not a directory".
    if a.out.exists() && !a.out.is_dir() {
        anyhow::bail!(
            "--out {}: is a file, not a folder; paper writes a folder (tables/, figures/, \
             data.json, index.md): give a new name or an existing folder",
            a.out.display()
        );
    }
    // Every output checked before the sweeps (an hour at --scale full): the folders are
    // made, and each place takes a file.
    let (tables, figures) = (a.out.join("tables"), a.out.join("figures"));
    for d in [&tables, &figures] {
        std::fs::create_dir_all(d).map_err(|e| {
            anyhow::anyhow!(
                "--out {}: cannot create {}: {e}; choose another place",
                a.out.display(),
                d.display()
            )
        })?;
    }
    for p in [
        tables.join("sweep.csv"),
        figures.join("figure.png"),
        a.out.join("data.json"),
        a.out.join("index.md"),
    ] {
        unisphere::points::check_writable(&p).map_err(|e| {
            anyhow::anyhow!(
                "--out {}: {} cannot be written: {e}; choose another place",
                a.out.display(),
                p.display()
            )
        })?;
    }
    let plan = paper::plan(a.scale);
    let settings = Settings {
        plan: unisphere::plan::Plan {
            backend: a.backend,
            gpu: gpu_options(None),
            // Every case's evaluator polls it inside an evaluation.
            stop: interrupt::flag(),
            ..Default::default()
        },
        ..Settings::default()
    };
    let jobs = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    anyhow::ensure!(jobs >= 1, "--jobs must be ≥ 1");
    let bar = (!a.quiet).then(|| {
        let bar = indicatif::ProgressBar::with_draw_target(
            Some(1),
            indicatif::ProgressDrawTarget::stderr(),
        );
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{elapsed_precise} {msg:14} [{bar:30}] {pos}/{len}",
            )
            .expect("valid template")
            .progress_chars("=> "),
        );
        bar
    });
    interrupt::install();
    let stop = interrupt::Stop::with(());
    let progress = |stage: &str, done: usize, total: usize| {
        if let Some(b) = &bar {
            b.set_message(stage.to_string());
            b.set_length(total.max(1) as u64);
            b.set_position(done as u64);
        }
    };
    let report = match paper::run(&a.out, &plan, &settings, jobs, &stop, &progress) {
        Err(unisphere::experiments::ExperimentError::Interrupted) => {
            if let Some(b) = &bar {
                b.abandon();
            }
            eprintln!(
                "interrupted: the finished sweep rows are in {}; rerun the same command to resume",
                a.out.join("tables").display()
            );
            return Err(Interrupted.into());
        }
        // A write that fails after the checks (a full disk): the finished sweep rows are
        // whole in tables/ (each row is written once, whole), and a rerun resumes them.
        Err(
            e @ (unisphere::experiments::ExperimentError::Io { .. }
            | unisphere::experiments::ExperimentError::Plot(
                unisphere::report::plot::PlotError::Write { .. },
            )),
        ) => {
            if let Some(b) = &bar {
                b.abandon();
            }
            anyhow::bail!(
                "{e}\nthe finished sweep rows are kept in {}; free the space (or fix the \
                 folder) and rerun the same command: the sweeps resume and the figures, \
                 data.json and index.md are written",
                tables.display()
            );
        }
        r => r?,
    };
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    eprintln!(
        "wrote {} figures, data.json and index.md to {} in {:.0} s",
        report.figures.len(),
        a.out.display(),
        report.seconds
    );
    Ok(())
}
