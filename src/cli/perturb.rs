//! `perturb`: the paper's stability test noise on a point file.

use super::args::{read_points, BackendArgs, Explain, PotentialArgs};
use clap::Args;
use std::path::PathBuf;
use unisphere::experiments::perturb::perturb;
use unisphere::optimize::{self, Options, StopReason};

#[derive(Args, Debug)]
#[command(after_help = "Example (the paper's S = 5 %):
  unisphere perturb -i lp.npy -o noisy.npy --sigma 0.05 --seed 3")]
pub struct PerturbArgs {
    /// Points to perturb (.csv, .xyz, .npy, .json).
    #[arg(short, long, value_name = "FILE")]
    pub input: PathBuf,
    /// Where to write the perturbed points (same formats; `-` for CSV on stdout).
    #[arg(short, long, value_name = "FILE")]
    pub output: PathBuf,
    /// Noise level S: each coordinate gets Gaussian noise of standard deviation S·r0,
    /// r0 = √(16η/N), before the point is projected back on the sphere.
    #[arg(long, default_value_t = 0.05)]
    pub sigma: f64,
    /// Seed of the noise: the same seed gives the same points.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Optimize first (to gtol 1e-6 with L-BFGS under -p/-a), then perturb: the paper's
    /// second stability variant.
    #[arg(long)]
    pub pre_gd: bool,
    #[command(flatten)]
    pub potential: PotentialArgs,
    #[command(flatten)]
    pub backend: BackendArgs,
}

pub fn run(a: PerturbArgs) -> anyhow::Result<()> {
    let mut set = read_points(&a.input, None)?;
    if a.pre_gd {
        let pot = a.potential.build(set.len())?;
        let mut b = a.backend.build(pot)?;
        let out = optimize::optimize(&set, b.as_mut(), &Options::default()).explained()?;
        anyhow::ensure!(
            out.reason == StopReason::Converged,
            "--pre-gd: the optimization stopped short of gtol ({}); perturb an optimized file instead",
            out.reason
        );
        set = out.points;
    }
    let noisy = perturb(&set, a.sigma, a.seed).explained()?;
    noisy.write(&a.output)?;
    if a.output.as_os_str() != "-" {
        eprintln!(
            "wrote {} points to {} (noise {}·r0 per coordinate, seed {})",
            noisy.len(),
            a.output.display(),
            a.sigma,
            a.seed
        );
    }
    Ok(())
}
