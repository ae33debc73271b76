use super::args::{Explain, LimitArgs};
use super::interrupt::{self, Interrupted};
use anyhow::Context;
use clap::{Args, Subcommand};
use std::path::PathBuf;
use unisphere::generate::{self, Spec};
use unisphere::limits::GENERATE_BYTES_PER_POINT;
use unisphere::points::{self, Format, Written};
use unisphere::report::Table;
use unisphere::PointSet;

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
    #[command(flatten)]
    pub limits: LimitArgs,
}

/// Output options shared by every generator.
#[derive(Args, Debug, Clone)]
pub struct Output {
    /// Where to write the points: .csv (x,y,z header), .xyz, .npy (float64, shape (N,3)) or
    /// .json, chosen by extension; `-` writes CSV to stdout. Without it, only a summary prints.
    #[arg(short, long, value_name = "FILE")]
    pub output: Option<PathBuf>,
    /// The format to write, overriding the extension: theta-phi (healpy's colatitude and
    /// longitude, radians) and lon-lat (degrees) write CSV, xyz-molecular writes a count
    /// line, a comment and `X x y z` lines.
    #[arg(long, value_enum)]
    pub output_format: Option<Format>,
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
        /// How many points (any N ≥ 1).
        #[arg(long)]
        count: usize,
        #[command(flatten)]
        out: Output,
    },
    /// Fibonacci (golden-angle) points: any N.
    Fibonacci {
        /// How many points (any N ≥ 1).
        #[arg(long)]
        count: usize,
        #[command(flatten)]
        out: Output,
    },
    /// Points uniformly at random on the sphere (seeded, reproducible).
    Random {
        /// How many points (any N ≥ 1).
        #[arg(long)]
        count: usize,
        /// Seed of the random number generator (ChaCha8): the same seed, the same points.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[command(flatten)]
        out: Output,
    },
}

impl Generator {
    pub fn output(&self) -> &Output {
        match self {
            Generator::Lp { out, .. }
            | Generator::Pcs { out, .. }
            | Generator::Healpix { out, .. }
            | Generator::Ieap { out, .. }
            | Generator::Spiral { out, .. }
            | Generator::Fibonacci { out, .. }
            | Generator::Random { out, .. } => out,
        }
    }

    /// The point set these flags name (LP's --count resolved to the nearest (m, n)); None
    /// for `lp` with neither --m nor --count.
    fn spec(&self) -> Option<Spec> {
        Some(match self {
            Generator::Lp { m, n, count, .. } => match (count, m) {
                (Some(k), _) => {
                    let (m, n) = generate::lp_nearest(*k);
                    Spec::Lp { m, n }
                }
                (None, Some(m)) => Spec::Lp { m: *m, n: *n },
                (None, None) => return None,
            },
            Generator::Pcs { n, .. } => Spec::Pcs { n: *n },
            Generator::Healpix { nside, nested, .. } => Spec::Healpix {
                nside: *nside,
                nested: *nested,
            },
            Generator::Ieap { res, .. } => Spec::Ieap { res: *res },
            Generator::Spiral { count, .. } => Spec::Spiral { count: *count },
            Generator::Fibonacci { count, .. } => Spec::Fibonacci { count: *count },
            Generator::Random { count, .. } => Spec::Random { count: *count },
        })
    }

    fn seed(&self) -> u64 {
        match self {
            Generator::Random { seed, .. } => *seed,
            _ => 0,
        }
    }

    /// How many points it will make, from the closed forms, and a refusal when they do not
    /// fit the memory limit: before anything is allocated.
    pub fn count(&self, limits: &LimitArgs) -> anyhow::Result<usize> {
        let spec = self.spec();
        let n = spec.map_or(0, Spec::count);
        limits.check(&self.name(spec), n as u64, GENERATE_BYTES_PER_POINT)?;
        Ok(n)
    }

    /// The set `spec` (this generator's) in words, as messages name it.
    fn name(&self, spec: Option<Spec>) -> String {
        match spec {
            None => "LP".into(),
            Some(Spec::Lp { m, n }) => format!("LP({m},{n})"),
            Some(Spec::Pcs { n }) => format!("PCS(n={n})"),
            Some(Spec::Healpix { nside, nested }) => {
                let order = if nested { "nested" } else { "ring" };
                format!("HEALPix(nside={nside}, {order})")
            }
            Some(Spec::Ieap { res }) => format!("IEAP(n={res})"),
            Some(Spec::Spiral { .. }) => "spiral".into(),
            Some(Spec::Fibonacci { .. }) => "fibonacci".into(),
            Some(Spec::Random { .. }) => format!("random(seed={})", self.seed()),
        }
    }

    /// Builds the point set and describes what was made.
    pub fn build(&self) -> anyhow::Result<(PointSet, String, Output)> {
        let spec = self
            .spec()
            .ok_or_else(|| anyhow::anyhow!("lp needs --m (and --n) or --count"))?;
        if let (Generator::Lp { count: Some(k), .. }, Spec::Lp { m, n }) = (self, spec) {
            eprintln!(
                "lp: N = {} from (m, n) = ({m}, {n}), the closest to {k}",
                spec.count()
            );
        }
        Ok((
            spec.build(self.seed()).explained()?,
            self.name(Some(spec)),
            self.output().clone(),
        ))
    }
}

pub fn run(args: GenerateArgs) -> anyhow::Result<()> {
    if let Some(target) = args.list {
        // The library names the parameters; the command line turns them into its flags.
        let c: Vec<(&str, usize, String)> = generate::candidates(target)
            .into_iter()
            .map(|c| {
                let flags: Vec<String> =
                    c.params.iter().map(|(k, v)| format!("--{k} {v}")).collect();
                (c.method, c.n, flags.join(" "))
            })
            .collect();
        if args.json {
            let c: Vec<_> = c
                .iter()
                .map(|(method, n, params)| serde_json::json!({"method": method, "params": params, "n": n}))
                .collect();
            println!(
                "{}",
                unisphere::report::json(&serde_json::json!({"target": target, "candidates": c}))
            );
        } else {
            let mut t = Table::new(["method", "N", "parameters"]);
            for (method, n, params) in c {
                t.row([method.to_string(), n.to_string(), params]);
            }
            print!("{}", t.render());
            println!("spiral, fibonacci and random make any N (--count).");
        }
        return Ok(());
    }
    let generator = args
        .generator
        .context("name a method (lp, pcs, healpix, ieap, spiral, fibonacci, random) or use --list N; see `unisphere generate --help`")?;
    let out = generator.output().clone();
    let format = match &out.output {
        Some(path) => Some(points::check_output(path, out.output_format)?),
        None => None,
    };
    generator.count(&args.limits)?;
    interrupt::install();
    let (set, what, _) = generator.build()?;
    match &out.output {
        Some(path) => {
            // A large file takes a while: Ctrl-C abandons it and removes the temporary file.
            match set.write_stoppable(path, format, &interrupt::requested) {
                Ok(Written::Abandoned) => {
                    eprintln!("interrupted: nothing written to {}", path.display());
                    return Err(Interrupted.into());
                }
                Ok(_) => {}
                // Checked before the work, and failed all the same (a full disk): the points
                // go to a rescue file, and the exit code says it failed.
                Err(e) if path.as_os_str() != "-" => {
                    let f = format.expect("checked with the output");
                    anyhow::bail!("{}", super::rescue::rescue(&set, f, path, &e));
                }
                Err(e) => return Err(e.into()),
            }
            if path.as_os_str() != "-" {
                eprintln!("{what}: wrote {} points to {}", set.len(), path.display());
            }
        }
        None => println!("{what}: {} points (add -o FILE to save them)", set.len()),
    }
    if interrupt::requested() {
        return Err(Interrupted.into());
    }
    Ok(())
}
