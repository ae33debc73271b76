//! `plot`: the paper's figures from a sweep table or from point files.

use super::args::read_points;
use anyhow::Context;
use clap::{Args, Subcommand};
use std::path::{Path, PathBuf};
use unisphere::experiments::figures;
use unisphere::experiments::table;
use unisphere::points;
use unisphere::report::plot;

#[derive(Args, Debug)]
#[command(after_help = "Examples:
  unisphere plot table -i alpha.csv -x alpha -y fp_std_over_mean --by n_points -o ratio.png
  unisphere plot voronoi -i best.npy -o cells.svg
  unisphere plot distances -i lp.npy -i spiral.csv -o g.png
  unisphere plot structure -i best.npy --lmax 200 -o s.png
  unisphere plot qmc -i lp_122.csv -i lp_482.csv -i random_122.csv -i random_482.csv -o qmc.png
The format follows the extension: .png or .svg.")]
pub struct PlotArgs {
    #[command(subcommand)]
    pub what: PlotCommand,
}

#[derive(Subcommand, Debug)]
pub enum PlotCommand {
    /// Two columns of a sweep table, a series per value of --by.
    Table {
        /// A sweep table (.csv or .jsonl).
        #[arg(short, long)]
        input: PathBuf,
        /// The x column (e.g. n_points, alpha).
        #[arg(short)]
        x: String,
        /// The y column (e.g. fp_std_over_mean, fp_std, energy).
        #[arg(short)]
        y: String,
        /// One series per value of this column (e.g. alpha, potential, n_points).
        #[arg(long)]
        by: Option<String>,
        /// Logarithmic x axis.
        #[arg(long)]
        log_x: bool,
        /// Logarithmic y axis.
        #[arg(long)]
        log_y: bool,
        /// The figure (.png or .svg).
        #[arg(short, long)]
        output: PathBuf,
    },
    /// The visible hemisphere's Voronoi cells, coloured by neighbour count (defects stand out).
    Voronoi {
        /// Points (.csv, .xyz, .npy, .json).
        #[arg(short, long)]
        input: PathBuf,
        /// The direction the sphere is seen from, x,y,z.
        #[arg(
            long,
            value_delimiter = ',',
            num_args = 3,
            default_value = "0.30,-0.89,0.34"
        )]
        view: Vec<f64>,
        /// The figure (.png or .svg).
        #[arg(short, long)]
        output: PathBuf,
    },
    /// For each file: the number of points at distance r (a), by pair type (b), and the
    /// distance, scalar-product and angle densities against the random laws (c); three
    /// figures, named OUTPUT, OUTPUT-types and OUTPUT-random.
    Distances {
        /// Point files, one panel each (repeat -i).
        #[arg(short, long, required = true)]
        input: Vec<PathBuf>,
        /// The first figure (.png or .svg).
        #[arg(short, long)]
        output: PathBuf,
    },
    /// The worst-case error in H^{3/2} and the L2 cap discrepancy against N (log-log, with
    /// the N^(−3/4) and random N^(−1/2) rates): which families are QMC designs. A file's
    /// family is its name up to the last `_` (lp_122.csv and lp_482.csv: one series "lp").
    /// O(N²) per file.
    Qmc {
        /// Point files (repeat -i), several sizes per family.
        #[arg(short, long, required = true)]
        input: Vec<PathBuf>,
        /// The figure (.png or .svg).
        #[arg(short, long)]
        output: PathBuf,
    },
    /// S(ℓ) (inset ℓ ≤ 100) and the spherical cap variance of each file.
    Structure {
        /// Point files, one curve each (repeat -i).
        #[arg(short, long, required = true)]
        input: Vec<PathBuf>,
        /// Largest ℓ of S(ℓ).
        #[arg(long, default_value_t = 200)]
        lmax: usize,
        /// Random cap centres per angle of the cap variance.
        #[arg(long, default_value_t = 20_000)]
        caps: usize,
        /// The figure (.png or .svg).
        #[arg(short, long)]
        output: PathBuf,
    },
}

fn name_of(p: &std::path::Path) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| p.display().to_string())
}

/// OUTPUT with `-suffix` before its extension.
fn sibling(out: &std::path::Path, suffix: &str) -> PathBuf {
    let stem = out
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = out
        .extension()
        .map(|e| e.to_string_lossy().into_owned())
        .unwrap_or_default();
    out.with_file_name(format!("{stem}-{suffix}.{ext}"))
}

/// The figures a command writes: OUTPUT, and for `distances` its two siblings.
fn outputs(what: &PlotCommand) -> Vec<PathBuf> {
    match what {
        PlotCommand::Table { output, .. }
        | PlotCommand::Voronoi { output, .. }
        | PlotCommand::Qmc { output, .. }
        | PlotCommand::Structure { output, .. } => vec![output.clone()],
        PlotCommand::Distances { output, .. } => vec![
            output.clone(),
            sibling(output, "types"),
            sibling(output, "random"),
        ],
    }
}

/// Before any work: a figure format, an existing folder, and a place that takes a file.
fn probe(output: &Path) -> anyhow::Result<()> {
    plot::Format::from_path(output)?;
    anyhow::ensure!(
        !output.is_dir(),
        "-o {}: is a directory; give a file name in it, such as DIR/figure.png",
        output.display()
    );
    if let Some(dir) = output.parent().filter(|d| !d.as_os_str().is_empty()) {
        anyhow::ensure!(
            dir.is_dir(),
            "-o {}: the folder {} does not exist; create it first",
            output.display(),
            dir.display()
        );
    }
    points::check_writable(output).map_err(|e| {
        anyhow::anyhow!(
            "-o {}: cannot be written: {e}; choose another place",
            output.display()
        )
    })
}

/// Draws with `draw` into `output`; where the write fails (checked before, failing all the
/// same), into a rescue file, the failure noted in `failed` (the other figures are still
/// drawn, and the command exits 1).
fn save(
    output: &Path,
    draw: impl Fn(&Path) -> Result<(), plot::PlotError>,
    failed: &mut Vec<String>,
) -> anyhow::Result<()> {
    match draw(output) {
        Ok(()) => eprintln!("wrote {}", output.display()),
        Err(e @ plot::PlotError::Write { .. }) => {
            let ext = output.extension().and_then(|e| e.to_str()).unwrap_or("png");
            failed.push(super::rescue::rescue_with(
                output,
                ext,
                "the figure is",
                &e.to_string(),
                &draw,
            ));
        }
        Err(e) => return Err(e.into()),
    }
    Ok(())
}

pub fn run(a: PlotArgs) -> anyhow::Result<()> {
    for o in outputs(&a.what) {
        probe(&o)?;
    }
    let mut failed = Vec::new();
    match a.what {
        PlotCommand::Table {
            input,
            x,
            y,
            by,
            log_x,
            log_y,
            output,
        } => {
            let rows = table::read(&input)?;
            anyhow::ensure!(
                !rows.is_empty(),
                "{}: the table has no rows",
                input.display()
            );
            let fig = figures::table(&rows, (&x, &y), by.as_deref(), (log_x, log_y))
                .map_err(|e| anyhow::anyhow!("{}: {e}", input.display()))?;
            save(&output, |p| plot::render(&fig, p), &mut failed)?;
        }
        PlotCommand::Voronoi {
            input,
            view,
            output,
        } => {
            let set = read_points(&input, None)?;
            let v = glam::DVec3::new(view[0], view[1], view[2]);
            anyhow::ensure!(
                v.length() > 0.0 && v.is_finite(),
                "--view must be a non-zero direction"
            );
            let vor = unisphere::measure::voronoi::voronoi(&set.points)
                .with_context(|| format!("{}: Voronoi cells", input.display()))?;
            let title = format!("{}: {} defects", name_of(&input), vor.defects.len());
            let draw =
                |p: &Path| plot::voronoi_sphere(&set.points, &vor.degree, v.normalize(), &title, p);
            save(&output, draw, &mut failed)?;
        }
        PlotCommand::Distances { input, output } => {
            let mut sets = Vec::new();
            for p in &input {
                let set = read_points(p, None)?;
                sets.push(figures::distances(&name_of(p), &set, None)?);
            }
            let (types, laws) = (sibling(&output, "types"), sibling(&output, "random"));
            let hist = figures::distance_histograms(&sets);
            save(&output, |p| plot::render(&hist, p), &mut failed)?;
            let fig = figures::pair_types(&sets);
            save(&types, |p| plot::render(&fig, p), &mut failed)?;
            let fig = figures::random_laws(&sets);
            save(&laws, |p| plot::render(&fig, p), &mut failed)?;
        }
        PlotCommand::Qmc { input, output } => {
            let mut points = Vec::new();
            for p in &input {
                let set = read_points(p, None)?;
                let name = name_of(p);
                let family = name.rsplit_once('_').map_or(name.as_str(), |(f, _)| f);
                points.push(
                    figures::qmc_point(family, &set)
                        .with_context(|| format!("{}: QMC measures", p.display()))?,
                );
            }
            let fig = figures::qmc_vs_n(&points);
            save(&output, |p| plot::render(&fig, p), &mut failed)?;
        }
        PlotCommand::Structure {
            input,
            lmax,
            caps,
            output,
        } => {
            anyhow::ensure!(lmax >= 1, "--lmax must be ≥ 1");
            anyhow::ensure!(caps >= 1, "--caps must be ≥ 1");
            let mut sets = Vec::new();
            for p in &input {
                let set = read_points(p, None)?;
                sets.push(figures::hyper(&name_of(p), &set, lmax, caps));
            }
            let fig = figures::hyperuniformity(&sets);
            save(&output, |p| plot::render(&fig, p), &mut failed)?;
        }
    }
    if !failed.is_empty() {
        anyhow::bail!("{}", failed.join("\n"));
    }
    Ok(())
}
