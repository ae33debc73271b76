//! `measure`: every uniformity measure of the paper, as a table or JSON.

use super::args::{read_points, CutoffArgs, Explain, LimitArgs, PotentialArgs};
use super::interrupt::{self, Interrupted};
use clap::Args;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use unisphere::limits::{MEASURE_BYTES_PER_POINT, READ_BYTES_PER_POINT};
use unisphere::measure::{self, distances, Options, Progress, Stage};
use unisphere::optimize::{hessian, HESSIAN_EIGENVALUES};
use unisphere::plan::Plan;
use unisphere::points::{self, write_atomic_stoppable, Format};
use unisphere::report::{self, key_values};

#[derive(Args, Debug)]
pub struct MeasureArgs {
    /// Points to measure (.csv, .xyz, .npy, .json; `-` reads stdin, with --format).
    #[arg(short, long, value_name = "FILE")]
    pub input: PathBuf,
    /// The format of the input, overriding its extension (needed for stdin).
    #[arg(long, value_enum)]
    pub format: Option<Format>,
    /// Print one JSON object (stable keys) instead of the table.
    #[arg(long)]
    pub json: bool,
    /// ν ≥ 1 of the separation ratio R (sums over ν distances on each side of r_{n*});
    /// R is null when ν ≥ n* = 6(N−2).
    #[arg(long, default_value_t = 100)]
    pub nu: usize,
    /// Write the all-pairs histograms of r, u = x_i·x_j and θ as CSV (with the
    /// random-points densities r/2, 1/2, sin θ/2 for comparison). O(N²) time.
    #[arg(long, value_name = "FILE")]
    pub hist: Option<PathBuf>,
    /// Write the all-pairs histogram of distances r ∈ [0, 2] by pair type as CSV: ordered-pair
    /// counts (not densities) of normal–normal, normal–defect and defect–defect pairs, with
    /// defects by the Voronoi counts (the paper's stacked g(r)). O(N²) time.
    #[arg(long, value_name = "FILE")]
    pub types_hist: Option<PathBuf>,
    /// Bins of each histogram.
    #[arg(long, default_value_t = 200)]
    pub bins: usize,
    /// Compute the structure factor S(ℓ) for ℓ ≤ LMAX (O(N·LMAX²)).
    #[arg(long)]
    pub lmax: Option<usize>,
    /// Spherical cap variance σ²(θ), θ = 2°…180°, by Monte Carlo over this many random cap
    /// centres (the paper used 20000); with --lmax also by the Legendre series from S(ℓ).
    #[arg(long, num_args = 0..=1, default_missing_value = "20000")]
    pub caps: Option<usize>,
    /// Seed of the cap centres.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Also the Riesz s-energy Σ_{i<j} r^−s, any real s: s < 0 gives Σ r^|s| (s = −1: the
    /// sum of distances), s = 0 the log energy Σ log(1/r).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub riesz: Option<f64>,
    /// Also the worst-case quadrature error in H^S(S²), 1 < S < 2, with the distance kernel
    /// |x − y|^(2S−2) (H^{3/2}, kernel |x − y|, is always reported; see README "QMC measures").
    #[arg(long, value_name = "S")]
    pub wce_s: Option<f64>,
    /// Also the energy of this potential (-p with --alpha, --r0).
    #[command(flatten)]
    pub potential: PotentialArgs,
    /// With -p: that energy from the pairs within rc plus the continuum tail (O(N·k)).
    #[command(flatten)]
    pub cutoff: CutoffArgs,
    /// With -p: the lowest eigenvalues of that potential's Hessian on the tangent space
    /// (rotations excluded), which tell a minimum from a saddle. A few hundred O(N²)
    /// products: minutes at N ≈ 4000.
    #[arg(long, requires = "potential")]
    pub hessian: bool,
    /// Compute the all-pairs energies (Coulomb, log, …) even above N = 20000 (O(N²)).
    #[arg(long, conflicts_with = "no_energies")]
    pub energies: bool,
    /// Skip the all-pairs energies.
    #[arg(long)]
    pub no_energies: bool,
    /// No progress bar.
    #[arg(long, short = 'q')]
    pub quiet: bool,
    /// Name the point group (Schoenflies: C1, Cs, D3h, Td, Oh, Ih, …): operations that take
    /// every point to within TOL × the mean spacing √(4π/N) of a point [default TOL: 1e-3].
    #[arg(
        long,
        value_name = "TOL",
        num_args = 0..=1,
        default_missing_value = "1e-3",
        allow_negative_numbers = true
    )]
    pub symmetry: Option<f64>,
    #[command(flatten)]
    pub limits: LimitArgs,
}

/// The progress of a long measurement on stderr (after a second), and Ctrl-C.
struct Bar {
    enabled: bool,
    start: Instant,
    bar: Option<indicatif::ProgressBar>,
}

impl Progress for Bar {
    fn on_progress(&mut self, stage: Stage, done: u64, total: u64) {
        if self.enabled && self.bar.is_none() && self.start.elapsed() > Duration::from_secs(1) {
            let bar = indicatif::ProgressBar::with_draw_target(
                Some(total),
                indicatif::ProgressDrawTarget::stderr(),
            );
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{elapsed_precise} {msg} [{bar:30}] {percent}%",
                )
                .expect("valid template")
                .progress_chars("=> "),
            );
            self.bar = Some(bar);
        }
        if let Some(bar) = &self.bar {
            bar.set_length(total);
            bar.set_position(done);
            bar.set_message(stage.to_string());
        }
    }
    fn stop_requested(&self) -> bool {
        interrupt::requested()
    }
}

impl Drop for Bar {
    fn drop(&mut self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

pub fn run(a: MeasureArgs) -> anyhow::Result<()> {
    interrupt::install();
    // The histogram files are checked before the measures, not after them.
    for (flag, path) in [("--hist", &a.hist), ("--types-hist", &a.types_hist)] {
        if let Some(p) = path {
            points::check_writable(p).map_err(|e| {
                anyhow::anyhow!(
                    "{flag} {}: cannot be written: {e}; choose another place",
                    p.display()
                )
            })?;
        }
    }
    if let Some(n) = points::peek_len(&a.input) {
        a.limits.check(
            "measuring",
            n as u64,
            MEASURE_BYTES_PER_POINT + READ_BYTES_PER_POINT,
        )?;
    }
    let set = read_points(&a.input, a.format)?;
    a.limits
        .check("measuring", set.len() as u64, MEASURE_BYTES_PER_POINT)?;
    let potential = a.potential.build_if_given(set.len())?;
    anyhow::ensure!(a.bins >= 1, "--bins must be ≥ 1");
    let energies = if a.energies {
        Some(true)
    } else if a.no_energies {
        Some(false)
    } else {
        None
    };
    let opts = Options {
        nu: a.nu,
        lmax: a.lmax,
        caps: a.caps,
        seed: a.seed,
        energies,
        riesz: a.riesz,
        potential,
        wce_s: a.wce_s,
        qmc: None,
    };
    measure::check_options(&opts).explained()?;
    let mut bar = Bar {
        enabled: !a.quiet,
        start: Instant::now(),
        bar: None,
    };
    // The potential's energy on the cutoff where one is asked for: the plan layer decides.
    let plan = Plan {
        cutoff: a.cutoff.cutoff,
        cutoff_tol: a.cutoff.cutoff_tol,
        stop: interrupt::flag(),
        ..Plan::default()
    };
    let measured = unisphere::plan::measure_observed(&set, &opts, &plan, &mut bar);
    if matches!(measured, Err(unisphere::Error::Interrupted)) {
        eprintln!("interrupted: nothing measured");
    }
    let measured = measured.explained()?;
    let report = &measured.report;
    drop(bar);
    if let Some(path) = &a.hist {
        let h = distances::histograms(&set.points, a.bins);
        write_atomic_stoppable(path, &interrupt::requested, |w| h.write_csv(w)).map_err(|e| {
            if points::is_stopped(&e) {
                Interrupted.into()
            } else {
                anyhow::anyhow!("{}: cannot write: {e}", path.display())
            }
        })?;
    }
    if let Some(path) = &a.types_hist {
        let mut defect = vec![false; set.len()];
        for &i in &report.voronoi.defects {
            defect[i] = true;
        }
        let h =
            unisphere::measure::histogram::typed_counts(&set.points, &defect, (0.0, 2.0), a.bins);
        write_atomic_stoppable(path, &interrupt::requested, |w| h.write_csv(w)).map_err(|e| {
            if points::is_stopped(&e) {
                Interrupted.into()
            } else {
                anyhow::anyhow!("{}: cannot write: {e}", path.display())
            }
        })?;
    }
    if interrupt::requested() {
        eprintln!("interrupted");
        return Err(Interrupted.into());
    }
    // Lanczos polls the flag at every step.
    let hessian = match (a.hessian, potential) {
        (true, Some(pot)) => match hessian::lowest_eigenvalues(
            &set.points,
            &pot,
            HESSIAN_EIGENVALUES,
            &hessian::LanczosOptions {
                stop: interrupt::flag(),
                ..Default::default()
            },
        ) {
            Err(unisphere::error::HessianError::Interrupted) => {
                eprintln!("interrupted during --hessian: nothing was written");
                return Err(Interrupted.into());
            }
            h => Some(h.explained()?),
        },
        _ => None,
    };
    let group = match a.symmetry {
        Some(t) => {
            anyhow::ensure!(
                t.is_finite() && t > 0.0,
                "--symmetry TOL must be a finite number > 0 (a fraction of the mean spacing), got {t}"
            );
            let tol = t * unisphere::measure::symmetry::default_tolerance(set.len())
                / unisphere::measure::symmetry::DEFAULT_RELATIVE_TOLERANCE;
            Some(unisphere::measure::symmetry::point_group(&set.points, tol).explained()?)
        }
        None => None,
    };
    if a.json {
        let mut v = serde_json::to_value(&measured)?;
        if let Some(g) = &group {
            v["symmetry"] = serde_json::to_value(g)?;
        }
        if let Some(h) = &hessian {
            v["hessian"] = serde_json::to_value(h)?;
        }
        println!("{}", report::json(&v));
        return Ok(());
    }
    print!(
        "{}",
        table(report, measured.cutoff.as_ref(), hessian.as_ref())
    );
    if let Some(g) = &group {
        print!(
            "{}",
            key_values(&[(
                "      point group",
                format!(
                    "{} (order {}, tolerance {:.1e} chord)",
                    g.name, g.order, g.tolerance
                )
            )])
        );
    }
    Ok(())
}

/// The report for people: one line a measure.
fn table(
    report: &measure::Report,
    cutoff: Option<&unisphere::backend::cutoff::Bound>,
    hessian: Option<&hessian::HessianReport>,
) -> String {
    let f = &report.first_peak;
    let opt = |v: Option<f64>| v.map_or("—".to_string(), |x| format!("{x:.6e}"));
    let energy = |v: Option<f64>| v.map_or("—".to_string(), |x| format!("{x:.12e}"));
    let mut rows: Vec<(&str, String)> = vec![
        ("points", report.n.to_string()),
        (
            "first peak",
            format!("{} ordered pairs (the 6(N−2) smallest)", f.count),
        ),
        (
            "  mean / min / max",
            format!("{:.12} / {:.12} / {:.12}", f.mean, f.min, f.max),
        ),
        ("  mean − min", format!("{:.6e}", f.mean_minus_min)),
        (
            "  STD, STD/mean",
            format!("{:.6e}, {:.6e}", f.std, f.std_over_mean),
        ),
        (
            "separation R",
            format!(
                "ν = {}: R = {}, alt = {}",
                report.separation.nu,
                opt(report.separation.r),
                opt(report.separation.alt)
            ),
        ),
    ];
    let v = &report.voronoi;
    let counts: Vec<String> = v
        .counts
        .iter()
        .map(|(k, c)| format!("V{k} = {c}"))
        .collect();
    match &v.skipped {
        Some(why) => rows.push(("Voronoi neighbours", format!("skipped: {why}"))),
        None => rows.push(("Voronoi neighbours", counts.join(", "))),
    }
    rows.push((
        "  defects (k ≠ 6)",
        format!("{}   Σ(6−k)V_k = {}", v.defect_count, v.euler_sum),
    ));
    if v.skipped.is_none() && v.defect_count > 0 {
        let c = &v.clusters;
        let charges: Vec<String> = c
            .by_charge
            .iter()
            .rev()
            .map(|(q, k)| match q {
                0 => format!("0 ×{k}"),
                _ => format!("{q:+} ×{k}"),
            })
            .collect();
        rows.push((
            "  defect clusters",
            format!(
                "{} by charge Σ(6−k): {}; largest {} defects",
                c.count,
                charges.join(", "),
                c.largest
            ),
        ));
    }
    if v.degenerate_vertex_count > 0 {
        let by: Vec<String> = v
            .degenerate_vertices
            .iter()
            .map(|(d, c)| format!("{c} of degree {d}"))
            .collect();
        rows.push((
            "  degenerate vertices",
            format!(
                "{} (co-circular points: {}; their zero-length edges are not neighbours)",
                v.degenerate_vertex_count,
                by.join(", ")
            ),
        ));
    }
    let types: Vec<String> = v
        .first_peak_types
        .iter()
        .map(|(k, t)| format!("{k} {} pairs, mean {}", t.count, opt(t.mean)))
        .collect();
    rows.push(("  first peak by type", types.join("; ")));
    let e = &report.energy;
    rows.push(("energy: coulomb", energy(e.coulomb)));
    rows.push(("        log", energy(e.log)));
    rows.push(("        harmonic", format!("{:.12e}", e.harmonic)));
    if let (Some(s), Some(val)) = (e.riesz_s, e.riesz) {
        let what = if s == 0.0 { " (log energy)" } else { "" };
        rows.push(("        riesz", format!("s = {s}{what}: {val:.12e}")));
    }
    if let Some(d) = e.distance_sum {
        rows.push(("        Σ distances", format!("{d:.12e}  (Riesz s = −1)")));
    }
    if let (Some(name), Some(val)) = (&e.potential_name, e.potential) {
        rows.push(("        potential", format!("{name}: {val:.12e}")));
        if let Some(b) = cutoff {
            rows.push((
                "        (cutoff)",
                format!(
                    "rc = {:.3} r0, pairs within rc + continuum tail; rel. error ≤ {:.1e}",
                    b.rc_r0, b.rel_energy
                ),
            ));
        }
    }
    if e.coulomb.is_none() {
        rows.push((
            "",
            format!(
                "(all-pairs energies, Σ distances, wce and cap discrepancy skipped above N = {}; add --energies)",
                measure::AUTO_ENERGY_MAX_N
            ),
        ));
    }
    rows.push((
        "min distance",
        format!(
            "{:.12}  (Tammes angle {:.8}°)",
            e.min_distance, e.min_angle_deg
        ),
    ));
    rows.extend(qmc_rows(report));
    if let Some(sf) = &report.structure_factor {
        let show: Vec<String> =
            sf.s.iter()
                .take(9)
                .enumerate()
                .map(|(l, s)| format!("S({l}) = {s:.4}"))
                .collect();
        rows.push((
            "structure factor",
            format!(
                "{} … (ℓ ≤ {}; --json for all)",
                show.join(", "),
                sf.l.len() - 1
            ),
        ));
    }
    if let Some(cv) = &report.cap_variance {
        rows.push((
            "cap variance",
            format!(
                "{} angles, {} centres (--json for the curves)",
                cv.theta.len(),
                cv.centres
            ),
        ));
    }
    if let Some(h) = hessian {
        rows.push(("Hessian", h.describe()));
    }
    key_values(&rows)
}

/// The quadrature literature's rows: covering radius, mesh ratio, cap discrepancy, wce.
fn qmc_rows(report: &measure::Report) -> Vec<(&'static str, String)> {
    let mut rows = Vec::new();
    if let (Some(h), Some(m)) = (&report.covering_radius, report.mesh_ratio) {
        rows.push((
            "covering radius",
            format!(
                "{:.12} chord  ({:.8}°; farthest Voronoi vertex)",
                h.chord, h.angle_deg
            ),
        ));
        rows.push(("mesh ratio", format!("{m:.9}  (h/(δ/2), geodesic)")));
    }
    if let Some(d) = report.cap_discrepancy_l2 {
        rows.push(("cap discrepancy L2", format!("{d:.9e}  (Stolarsky, exact)")));
    }
    for w in &report.wce {
        rows.push((
            if w.s == measure::qmc::WCE_S {
                "wce H^{3/2}"
            } else {
                "wce H^s"
            },
            format!(
                "s = {}: {:.9e}  (wce² = {:.9e} ± {:.1e} rounding)",
                w.s, w.value, w.squared, w.squared_rounding_bound
            ),
        ));
    }
    rows
}
