use super::args::Explain;
use anyhow::Context;
use clap::{Args, Subcommand};
use std::path::PathBuf;
use unisphere::report::Table;
use unisphere::{generate, PointSet};

#[derive(Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
pub struct GenerateArgs {
    #[command(subcommand)]
    pub generator: Option<Generator>,
    /// List the sizes each exact family (lp, pcs, healpix, ieap) can make near N, and exit.
    #[arg(long, value_name = "N")]
    pub list: Option<usize>,
    /// Print the list as JSON.
    #[arg(long, requires = "list")]
    pub json: bool,
}

/// Output options shared by every generator.
#[derive(Args, Debug, Clone)]
pub struct Output {
    /// Where to write the points: .csv (x,y,z header), .xyz, .npy (float64, shape (N,3)) or
    /// .json, chosen by extension; `-` writes CSV to stdout. Without it, only a summary prints.
    #[arg(short, long, value_name = "FILE")]
    pub output: Option<PathBuf>,
}

/// The point-set families.
#[derive(Subcommand, Debug)]
pub enum Generator {
    /// Icosadeltahedral lattice points LP(m,n): N = 10(m²+mn+n²)+2, exactly 12 five-fold
    /// defects at the icosahedron vertices. The paper's best starting point for optimization.
    Lp {
        /// First lattice index (m ≥ 1).
        #[arg(long, required_unless_present = "count")]
        m: Option<u32>,
        /// Second lattice index (0 ≤ n ≤ m); n = 0 or n = m give achiral sets.
        #[arg(long, default_value_t = 0)]
        n: u32,
        /// Pick the (m, n) whose N is closest to COUNT instead.
        #[arg(long, conflicts_with = "m")]
        count: Option<usize>,
        #[command(flatten)]
        out: Output,
    },
    /// Polar Coordinates Subdivision: n−1 latitude rings without poles (n = 21 gives 484).
    Pcs {
        /// Number of latitude bands (n ≥ 2).
        #[arg(long)]
        n: u32,
        #[command(flatten)]
        out: Output,
    },
    /// HEALPix pixel centres, 12·nside² points, equal to healpy's pix2vec.
    Healpix {
        /// Resolution parameter (a power of 2 for --nested).
        #[arg(long)]
        nside: u32,
        /// NESTED pixel order instead of RING.
        #[arg(long)]
        nested: bool,
        #[command(flatten)]
        out: Output,
    },
    /// Tegmark's icosahedron equal-area pixelization, N = 40n(n−1)+12.
    Ieap {
        /// Resolution n ≥ 1.
        #[arg(long)]
        res: u32,
        #[command(flatten)]
        out: Output,
    },
    /// Generalized spiral points (Rakhmanov–Saff–Zhou): any N. Our stand-in for Mathematica's
    /// SpherePoints (MSP), whose algorithm is not published.
    Spiral {
        #[arg(long)]
        count: usize,
        #[command(flatten)]
        out: Output,
    },
    /// Fibonacci (golden-angle) points: any N.
    Fibonacci {
        #[arg(long)]
        count: usize,
        #[command(flatten)]
        out: Output,
    },
    /// Points uniformly at random on the sphere (seeded, reproducible).
    Random {
        #[arg(long)]
        count: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[command(flatten)]
        out: Output,
    },
}

impl Generator {
    /// Builds the point set and describes what was made.
    pub fn build(&self) -> anyhow::Result<(PointSet, String, Output)> {
        Ok(match self {
            Generator::Lp { m, n, count, out } => {
                let (m, n) = match (count, m) {
                    (Some(k), _) => {
                        let (m, n) = generate::lp_nearest(*k);
                        eprintln!(
                            "lp: N = {} from (m, n) = ({m}, {n}), the closest to {k}",
                            generate::lp_count(m, n)
                        );
                        (m, n)
                    }
                    (None, Some(m)) => (*m, *n),
                    (None, None) => anyhow::bail!("lp needs --m (and --n) or --count"),
                };
                (
                    generate::lp(m, n).explained()?,
                    format!("LP({m},{n})"),
                    out.clone(),
                )
            }
            Generator::Pcs { n, out } => (
                generate::pcs(*n).explained()?,
                format!("PCS(n={n})"),
                out.clone(),
            ),
            Generator::Healpix { nside, nested, out } => {
                let order = if *nested { "nested" } else { "ring" };
                (
                    generate::healpix(*nside, *nested).explained()?,
                    format!("HEALPix(nside={nside}, {order})"),
                    out.clone(),
                )
            }
            Generator::Ieap { res, out } => (
                generate::ieap(*res).explained()?,
                format!("IEAP(n={res})"),
                out.clone(),
            ),
            Generator::Spiral { count, out } => (
                generate::spiral(*count).explained()?,
                "spiral".into(),
                out.clone(),
            ),
            Generator::Fibonacci { count, out } => (
                generate::fibonacci(*count).explained()?,
                "fibonacci".into(),
                out.clone(),
            ),
            Generator::Random { count, seed, out } => (
                generate::random(*count, *seed).explained()?,
                format!("random(seed={seed})"),
                out.clone(),
            ),
        })
    }
}

pub fn run(args: GenerateArgs) -> anyhow::Result<()> {
    if let Some(target) = args.list {
        let c = generate::candidates(target);
        if args.json {
            println!(
                "{}",
                unisphere::report::json(&serde_json::json!({"target": target, "candidates": c}))
            );
        } else {
            let mut t = Table::new(["method", "N", "parameters"]);
            for x in c {
                t.row([x.method.to_string(), x.n.to_string(), x.params]);
            }
            print!("{}", t.render());
            println!("spiral, fibonacci and random make any N (--count).");
        }
        return Ok(());
    }
    let generator = args
        .generator
        .context("name a method (lp, pcs, healpix, ieap, spiral, fibonacci, random) or use --list N; see `unisphere generate --help`")?;
    let (set, what, out) = generator.build()?;
    match &out.output {
        Some(path) => {
            set.write(path)?;
            if path.as_os_str() != "-" {
                eprintln!("{what}: wrote {} points to {}", set.len(), path.display());
            }
        }
        None => println!("{what}: {} points (add -o FILE to save them)", set.len()),
    }
    Ok(())
}
