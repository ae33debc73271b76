//! `fit`: the paper's extrapolation fits on a sweep table.

use clap::Args;
use std::path::PathBuf;
use unisphere::experiments::fit::{paper_fits, Column, PaperFits, Selection};
use unisphere::experiments::table;
use unisphere::optimize::Method;
use unisphere::potential::Kind;
use unisphere::report::Table;

#[derive(Args, Debug)]
#[command(
    after_help = "The fits (Levenberg–Marquardt, standard errors from s²(JᵀJ)⁻¹):
  per N:   STD/mean(α) = C + B·[1 − S(α − A)], S(x) = 1/(1 + e^(−x)); C is the α → ∞ limit
  per α:   STD/mean(N) = a(α) + c(α)/√N; a(α) is the N → ∞ extrapolation
  then     a(α) by the same sigmoid, c(α) = c∞ + d·e^(−α/τ)
Rows with noise, or whose run did not converge, are left out.

Example:
  unisphere sweep lp --n-range 200:3500 --near-equal -a 1:10:1 -o alpha.csv
  unisphere fit -i alpha.csv --json"
)]
pub struct FitArgs {
    /// A sweep table (.csv or .jsonl).
    #[arg(short, long, value_name = "FILE")]
    pub input: PathBuf,
    /// The first-peak column to fit.
    #[arg(long, value_enum, default_value_t = Column::FpStdOverMean)]
    pub column: Column,
    /// Fit the rows of this family only (needed when the table has several).
    #[arg(long)]
    pub family: Option<String>,
    /// Fit the rows of this potential only (needed when the table has several).
    #[arg(short = 'p', long, value_enum)]
    pub potential: Option<Kind>,
    /// Fit the rows of this method only (needed when the table has several).
    #[arg(long, value_enum)]
    pub method: Option<Method>,
    /// Fit only rows with α ≤ this (the sigmoid assumes STD/mean falls with α; the paper fits
    /// α ≤ 10, and past α ≈ 8–10 STD/mean rises again).
    #[arg(long)]
    pub alpha_max: Option<f64>,
    /// Print the fits as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: FitArgs) -> anyhow::Result<()> {
    let rows = table::read(&a.input)?;
    let sel = Selection {
        family: a.family,
        potential: a.potential,
        method: a.method,
        alpha_max: a.alpha_max,
    };
    let fits = paper_fits(&rows, a.column, &sel)?;
    if a.json {
        println!("{}", unisphere::report::json(&fits));
    } else {
        print!("{}", render(&fits));
    }
    Ok(())
}

fn pm(v: f64, e: Option<f64>) -> String {
    match e {
        Some(e) => format!("{v:.6e} ± {e:.1e}"),
        None => format!("{v:.6e}"),
    }
}

pub fn render(f: &PaperFits) -> String {
    let mut s = format!(
        "{:?} of {} under {} ({}), noise-free converged rows\n\n",
        f.column, f.family, f.potential, f.method
    );
    if !f.alpha_sigmoid.is_empty() {
        s.push_str("per N, sigmoid in α: C + B·[1 − S(α − A)]\n");
        let mut t = Table::new(["N", "A", "B", "C (α → ∞)", "(f(7) − C)/f(7)", "points"]);
        for r in &f.alpha_sigmoid {
            t.row([
                r.n_points.to_string(),
                pm(r.sigmoid.A, r.sigmoid.A_err),
                pm(r.sigmoid.B, r.sigmoid.B_err),
                pm(r.sigmoid.C, r.sigmoid.C_err),
                format!("{:.3} %", 100.0 * r.change_at_7),
                r.sigmoid.points.to_string(),
            ]);
        }
        s.push_str(&t.render());
        s.push('\n');
    }
    if !f.n_fit.is_empty() {
        s.push_str("per α, a(α) + c(α)/√N\n");
        let mut t = Table::new(["α", "a (N → ∞)", "c", "points"]);
        for r in &f.n_fit {
            t.row([
                r.alpha.to_string(),
                pm(r.a, r.a_err),
                pm(r.c, r.c_err),
                r.points.to_string(),
            ]);
        }
        s.push_str(&t.render());
        s.push('\n');
    }
    if let Some(p) = &f.a_sigmoid {
        s.push_str(&format!(
            "a(α) sigmoid: A = {}, B = {}, C = {}\n",
            pm(p.A, p.A_err),
            pm(p.B, p.B_err),
            pm(p.C, p.C_err)
        ));
    }
    if let Some(p) = &f.c_exponential {
        s.push_str(&format!(
            "c(α) = c∞ + d·e^(−α/τ): c∞ = {}, d = {}, τ = {}\n",
            pm(p.c_inf, p.c_inf_err),
            pm(p.d, p.d_err),
            pm(p.tau, p.tau_err)
        ));
    }
    if let Some(n) = &f.finite_n_at_7 {
        s.push_str(&format!(
            "finite-N effect at α = 7, N = {}: ({:.6e} − a(7) = {:.6e}) / value = {:.2} %\n",
            n.n_points,
            n.value,
            n.a,
            100.0 * n.relative
        ));
    }
    for n in &f.notes {
        s.push_str(&format!("note: {n}\n"));
    }
    s
}
