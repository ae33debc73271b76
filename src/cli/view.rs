//! `view`: one self-contained HTML file with an interactive 3D viewer of point sets.

use super::args::{read_points, PotentialArgs};
use clap::Args;
use std::path::PathBuf;
use unisphere::view::{self, CellsShown, Colour};

#[derive(Args, Debug)]
#[command(after_help = "Examples:
  unisphere view -i best.npy -o best.html                      cells by neighbour count
  unisphere view -i start.npy -i best.npy -o gd.html           before and after, rotation linked
  unisphere view -i best.npy --color energy -p v3 -a 7 -o e.html   each point's energy share
The page is one file with everything inside (no network, no server): open it from disk,
mail it, or show it in a notebook. Drag rotates, the wheel or a pinch zooms, hovering or
clicking a point shows its index, neighbour count, nearest distance and energy share.")]
pub struct ViewArgs {
    /// Point files (.csv, .xyz, .npy, .json), one panel each, side by side (repeat -i).
    #[arg(short, long, required = true, value_name = "FILE")]
    pub input: Vec<PathBuf>,
    /// The page to write (.html).
    #[arg(short, long, value_name = "FILE")]
    pub output: PathBuf,
    /// What the cells and points are coloured by when the page opens (it can switch):
    /// degree = neighbour count, energy = each point's share of the energy (E_i / mean,
    /// in the potential of -p/-a), spacing = nearest distance in mean spacings.
    #[arg(long, visible_alias = "colour", value_enum, default_value = "degree")]
    pub color: Colour,
    /// Every Voronoi cell is embedded up to this many points; above, only the defect cells
    /// (k ≠ 6), which the page notes (the points are always all there).
    #[arg(long, value_name = "N", default_value_t = view::CELLS_UP_TO)]
    pub cells_up_to: usize,
    /// The page opens with the points drawn up to this many points (largest panel), and with
    /// them off above, where they would cover the sphere; the "points" toggle shows them.
    /// Either way, defects too small to see as cells are drawn as marks.
    #[arg(long, value_name = "N", default_value_t = view::POINTS_UP_TO)]
    pub points_up_to: usize,
    /// The potential of the energy share (-p, -a, --r0; default v3, α = 7).
    #[command(flatten)]
    pub potential: PotentialArgs,
}

fn name_of(p: &std::path::Path) -> String {
    p.file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| p.display().to_string())
}

pub fn run(a: ViewArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        a.output
            .extension()
            .is_some_and(|e| e == "html" || e == "htm"),
        "--output {}: name the page .html",
        a.output.display()
    );
    let mut sets = Vec::new();
    for p in &a.input {
        let set = read_points(p, None)?;
        let pot = a.potential.build(set.len())?;
        sets.push((name_of(p), set, pot));
    }
    let inputs: Vec<view::Input> = sets
        .iter()
        .map(|(title, set, pot)| view::Input {
            title: title.clone(),
            points: &set.points,
            potential: *pot,
        })
        .collect();
    let title = sets
        .iter()
        .map(|s| s.0.as_str())
        .collect::<Vec<_>>()
        .join(" · ");
    let opts = view::Options {
        colour: a.color,
        cells_up_to: a.cells_up_to,
        points_up_to: a.points_up_to,
        title: format!("unisphere view: {title}"),
    };
    let v = view::build(&inputs, &opts).map_err(|e| anyhow::anyhow!("-i: {e}"))?;
    unisphere::points::write_atomic(&a.output, |w| w.write_all(v.html.as_bytes()))
        .map_err(|e| anyhow::anyhow!("cannot write --output {}: {e}", a.output.display()))?;
    for ((name, _, _), p) in sets.iter().zip(&v.panels) {
        let cells = match p.cells {
            CellsShown::All => "all cells".to_string(),
            CellsShown::Defects => format!(
                "only the {} defect cells (N > --cells-up-to {})",
                p.defects, a.cells_up_to
            ),
        };
        eprintln!(
            "{name}: N = {}, {} defects, {cells}, energy share: {}",
            p.n, p.defects, p.energy
        );
    }
    eprintln!(
        "wrote {} ({})",
        a.output.display(),
        human_bytes(v.html.len() as u64)
    );
    Ok(())
}

fn human_bytes(b: u64) -> String {
    if b >= 1 << 20 {
        format!("{:.1} MB", b as f64 / 1e6)
    } else if b >= 1 << 10 {
        format!("{:.1} kB", b as f64 / 1e3)
    } else {
        format!("{b} bytes")
    }
}
