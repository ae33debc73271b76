//! Subcommands. Exit codes: 0 success, 1 an error in the input or the run (the message says
//! what, where and how to fix it), 2 a usage error caught by the argument parser, 130
//! interrupted by Ctrl-C or SIGTERM (after saving what could be saved; see `interrupt`).

mod args;
mod bench;
mod devices;
mod generate;
pub mod interrupt;
mod measure;
mod optimize;
mod progress;

use clap::{Parser, Subcommand};

const ABOUT: &str = "The most uniform distributions of points on the unit sphere.

Generate point sets (lattice points on an icosahedron, spirals, HEALPix, Tegmark's IEAP,
polar subdivision, random), optimize them by gradient descent under pair potentials on the
CPU or a GPU, and measure how uniform they are (Del Bono, Nicoletti & Ricci-Tersenghi).";

const EXAMPLES: &str = "Examples:
  unisphere run lp --m 10 --n 10 -p v3 -a 7 -o best.npy   the paper's best: LP + GD with V3, α = 7
  unisphere optimize -i start.csv -o out.csv -p coulomb    Thomson problem from a file
  unisphere measure -i best.npy --json                     first peak, R, defects, energies
  unisphere generate lp --m 3 --n 2 -o lp32.csv            192 lattice points
  unisphere generate --list 1000                           which exact sizes are near N = 1000
  unisphere generate healpix --nside 8 -o hp.npy           768 HEALPix centres, numpy-readable
  unisphere bench --n 4096,16384                           CPU and GPU pairs/s side by side";

#[derive(Parser, Debug)]
#[command(name = "unisphere", version, about = ABOUT, after_help = EXAMPLES)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Make a point set with one of the paper's generators.
    Generate(generate::GenerateArgs),
    /// Minimize a pair-potential energy, starting from a point file.
    Optimize(optimize::OptimizeArgs),
    /// Measure uniformity: first peak of g(r), separation ratio R, Voronoi defects, S(ℓ),
    /// cap variance, energies, minimum spacing.
    Measure(measure::MeasureArgs),
    /// Generate, optimize and summarize in one go: `run lp --m 10 --n 10 -p v3 -a 7`.
    Run(optimize::RunArgs),
    /// Time one energy+gradient evaluation and a GD step on every backend, side by side.
    Bench(bench::BenchArgs),
    /// List the GPU adapters (name, backend, type, driver, f64/timestamp support, limits).
    Devices(devices::DevicesArgs),
}

pub fn execute(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Generate(a) => generate::run(a),
        Command::Optimize(a) => optimize::run_optimize(a),
        Command::Run(a) => optimize::run_generated(a),
        Command::Measure(a) => measure::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Devices(a) => devices::run(a),
    }
}
