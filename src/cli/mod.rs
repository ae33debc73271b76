//! Subcommands. Exit codes: 0 success, 1 an error in the input or the run (the message says
//! what, where and how to fix it), 2 a usage error caught by the argument parser, 130
//! interrupted by Ctrl-C or SIGTERM (after saving what could be saved; see `interrupt`).

mod args;
mod bench;
mod devices;
mod fit;
mod generate;
pub mod interrupt;
mod measure;
mod optimize;
mod paper;
mod perturb;
mod plot;
mod progress;
mod rescue;
mod search;
mod sweep;
mod tammes;
mod view;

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
    /// Add the paper's stability-test noise to a point file (Gaussian, std S·r0 per
    /// coordinate, projected back on the sphere).
    Perturb(perturb::PerturbArgs),
    /// Run a grid of optimizations (sizes × potentials × α × method × noise × repeats) and
    /// measure each into one table; resumable and shardable.
    Sweep(Box<sweep::SweepArgs>),
    /// The paper's fits on a sweep table: sigmoid in α per N, a + c/√N per α, and the
    /// α → ∞, N → ∞ extrapolations.
    Fit(fit::FitArgs),
    /// Draw the paper's figures from a sweep table or point files (PNG or SVG).
    Plot(plot::PlotArgs),
    /// Reproduce the paper: its sweeps, fits and figures, and index.md with the paper's
    /// numbers beside ours (`--scale test|quick|full`).
    Paper(paper::PaperArgs),
    /// Global minima by basin hopping: the lowest distinct minima found, with counts,
    /// defects and point groups (`search random --count 100 -p coulomb --budget 10`).
    Search(Box<search::SearchArgs>),
    /// An interactive 3D viewer of point files: one self-contained HTML page (cells by
    /// neighbour count, energy share or spacing; several files side by side).
    View(view::ViewArgs),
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
        Command::Sweep(a) => sweep::run(*a),
        Command::Perturb(a) => perturb::run(a),
        Command::Fit(a) => fit::run(a),
        Command::Paper(a) => paper::run(a),
        Command::Plot(a) => plot::run(a),
        Command::Search(a) => search::run(*a),
        Command::View(a) => view::run(a),
    }
}

#[cfg(test)]
mod tests {
    use super::Cli;
    use clap::CommandFactory;

    /// Options and subcommands without help text, anywhere below `cmd`.
    fn blank_help(cmd: &clap::Command, path: &str, blank: &mut Vec<String>) {
        for arg in cmd.get_arguments() {
            let id = arg.get_id().as_str();
            if id == "help" || id == "version" || arg.is_hide_set() {
                continue;
            }
            let help = arg.get_help().map(|h| h.to_string()).unwrap_or_default();
            if help.trim().is_empty() {
                blank.push(format!("{path} --{id}"));
            }
        }
        for sub in cmd.get_subcommands() {
            let name = format!("{path} {}", sub.get_name());
            let about = sub.get_about().map(|h| h.to_string()).unwrap_or_default();
            if about.trim().is_empty() && sub.get_name() != "help" {
                blank.push(format!("{name} (no about)"));
            }
            blank_help(sub, &name, blank);
        }
    }

    /// Every option and subcommand, anywhere in the tree, has help text (the issue found
    /// `measure -a`/`--r0`, `--count` and `bench -p`/`--json` blank).
    #[test]
    fn every_option_in_the_command_tree_has_help() {
        let mut cmd = Cli::command();
        cmd.build();
        let mut blank = Vec::new();
        blank_help(&cmd, "unisphere", &mut blank);
        assert!(blank.is_empty(), "blank help: {blank:#?}");
    }

    /// The walk can fail: a blank option two levels down is caught.
    #[test]
    fn the_help_walk_catches_a_blank_option() {
        let cmd = clap::Command::new("x").subcommand(
            clap::Command::new("y")
                .about("documented")
                .arg(clap::Arg::new("undocumented").long("undocumented")),
        );
        let mut blank = Vec::new();
        blank_help(&cmd, "x", &mut blank);
        assert_eq!(blank, ["x y --undocumented"]);
    }
}
