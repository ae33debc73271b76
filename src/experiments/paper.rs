//! `paper`: every experiment of the paper's Sec. 4 into one directory — the sweeps (resumable
//! tables), the fits, every figure (PNG and SVG), `data.json` with the numbers behind the
//! figures, and `index.md` that shows them next to the values the paper states.

use super::figures::{self, Distances, Hyper, QmcPoint};
use super::fit::{large_n_comparison, paper_fits, Column, LargeN, PaperFits, Selection};
use super::sweep::{self, Grid, Row, Settings};
use super::table::{self, Appender};
use super::{ExperimentError, Result};
use crate::generate;
use crate::generate::Spec;
use crate::measure::{distances, voronoi};
use crate::optimize::{self, Method, Observer, Options};
use crate::potential::{Kind, Potential};
use crate::report::plot::{self, Figure};
use crate::PointSet;
use glam::DVec3;
use std::path::Path;

/// How much of the paper to run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum Scale {
    /// Seconds: small N, few α (what CI runs).
    Test,
    /// About a minute on 2 cores: N up to ~1000, α = 1…10.
    Quick,
    /// The paper's range (N up to ~3500, α from 1 to 20) and an extension to N ≈ 10⁴.
    Full,
}

/// The grids of one scale.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Plan {
    pub scale: Scale,
    /// LP sizes (m = n or n = m − 1) with N in this range, for the α and N studies.
    pub n_range: (usize, usize),
    /// Extra LP sizes for the larger-N extension (full only).
    pub n_extension: Option<(usize, usize)>,
    /// α grid of the V3 study.
    pub alphas: Vec<f64>,
    /// α values of the V1–V4 comparison.
    pub potential_alphas: Vec<f64>,
    /// α values and repeats of the stability test (noise 0.05).
    pub noise_alphas: Vec<f64>,
    pub noise_repeats: usize,
    /// Approximate N of the generator comparisons (figures a–d, h).
    pub n_compare: usize,
    pub cap_centres: usize,
    pub lmax: usize,
}

pub fn plan(scale: Scale) -> Plan {
    let range = |a: f64, b: f64, s: f64| -> Vec<f64> {
        let k = ((b - a) / s).round() as usize;
        (0..=k).map(|i| a + s * i as f64).collect()
    };
    match scale {
        Scale::Test => Plan {
            scale,
            n_range: (100, 300),
            n_extension: None,
            alphas: vec![1.0, 3.0, 5.0, 7.0, 9.0],
            potential_alphas: vec![1.0, 7.0],
            noise_alphas: vec![1.0, 7.0],
            noise_repeats: 2,
            n_compare: 200,
            cap_centres: 500,
            lmax: 40,
        },
        Scale::Quick => Plan {
            scale,
            n_range: (200, 1000),
            n_extension: None,
            alphas: range(1.0, 10.0, 0.5),
            potential_alphas: range(1.0, 10.0, 1.0),
            noise_alphas: vec![1.0, 7.0],
            noise_repeats: 5,
            n_compare: 500,
            cap_centres: 20_000,
            lmax: 200,
        },
        Scale::Full => Plan {
            scale,
            n_range: (200, 3500),
            n_extension: Some((3500, 10_000)),
            alphas: [range(1.0, 10.0, 0.5), vec![12.0, 15.0, 20.0]].concat(),
            potential_alphas: range(1.0, 10.0, 1.0),
            noise_alphas: vec![1.0, 7.0],
            noise_repeats: 5,
            n_compare: 500,
            cap_centres: 20_000,
            lmax: 300,
        },
    }
}

/// The sweeps of a plan, each into its own table.
pub fn grids(p: &Plan) -> Vec<(&'static str, Grid)> {
    let mut sizes = sweep::lp_near_equal(p.n_range.0, p.n_range.1);
    let base = Grid {
        sizes: sizes.clone(),
        potentials: vec![Kind::V3],
        alphas: p.alphas.clone(),
        methods: vec![Method::Lbfgs],
        noises: vec![0.0],
        pre_gd: false,
        repeats: 1,
        seed: 1,
    };
    let mut out = vec![
        ("alpha", base.clone()),
        (
            "potentials",
            Grid {
                potentials: vec![Kind::V1, Kind::V2, Kind::V3, Kind::V4],
                alphas: p.potential_alphas.clone(),
                ..base.clone()
            },
        ),
        (
            "noise",
            Grid {
                alphas: p.noise_alphas.clone(),
                noises: vec![0.05],
                repeats: p.noise_repeats,
                ..base.clone()
            },
        ),
        (
            "noise_pre_gd",
            Grid {
                alphas: p.noise_alphas.clone(),
                noises: vec![0.05],
                pre_gd: true,
                repeats: p.noise_repeats,
                ..base.clone()
            },
        ),
    ];
    if let Some((lo, hi)) = p.n_extension {
        sizes = sweep::lp_near_equal(lo + 1, hi);
        out.push((
            "alpha_large_n",
            Grid {
                sizes,
                alphas: vec![1.0, 3.0, 5.0, 7.0, 9.0],
                ..base
            },
        ));
    }
    out
}

/// The largest α of the fits (the paper's range).
pub const FIT_ALPHA_MAX: f64 = 10.0;

/// Values the paper states, for `index.md`.
pub const PAPER_R_LP: [(u32, u32, usize, f64); 4] = [
    (3, 2, 192, 1.93e-15),
    (3, 3, 272, 2.81e-15),
    (4, 2, 282, 2.47e-15),
    (4, 3, 372, 2.41e-15),
];
pub const PAPER_R_MSP: [(usize, f64); 4] = [(48, 0.868), (96, 1.169), (192, 0.896), (357, 0.867)];

#[derive(Clone, Debug, serde::Serialize)]
pub struct RValue {
    pub what: String,
    pub n: usize,
    pub r: Option<f64>,
    pub paper: f64,
}

/// What `paper` found, next to what the paper states.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PaperReport {
    pub plan: Plan,
    pub bins: usize,
    pub r_table: Vec<RValue>,
    pub compared: Vec<Distances>,
    pub hyper: Vec<Hyper>,
    pub fits: Option<PaperFits>,
    /// The sizes past the paper's range (full scale): measured against the fits' a + c/√N.
    pub large_n: Vec<LargeN>,
    /// The (potential, α) with the lowest first-peak STD/mean after GD, at each N of the
    /// potential comparison (its α grid: `plan.potential_alphas`).
    pub best: Vec<Best>,
    /// V3's best α at each N on the α study's grid (`plan.alphas`, finer), with STD/mean at
    /// α = 7 beside it.
    pub half_step_best: Vec<GridBest>,
    /// Mean over N of (f(7) − C)/f(7) (the paper: ~0.1 %).
    pub mean_change_at_7: Option<f64>,
    /// Per α of the stability test: mean |after − unperturbed| / unperturbed of STD/mean.
    pub stability: Vec<(f64, f64, f64)>,
    /// The quadrature measures of LP (after V3 α = 7 GD), HEALPix, IEAP, spiral, Fibonacci
    /// and random sets at the sizes of [`qmc_lp_sizes`].
    pub qmc: Vec<QmcPoint>,
    /// Per family: the log-log slope of wce(H^{3/2}) against N.
    pub qmc_slopes: Vec<(String, f64)>,
    /// Beyond the paper: the LP minimum against the lowest a search finds
    /// ([`super::global`]).
    pub global: Vec<super::global::GlobalRow>,
    pub figures: Vec<(String, String)>,
    pub seconds: f64,
}

/// Runs the plan into `dir` (tables/, figures/, data.json, index.md). `progress(stage,
/// done, total)` is called as work proceeds; `stop` ends it early (rerun to resume).
pub fn run(
    dir: &Path,
    plan: &Plan,
    settings: &Settings,
    jobs: usize,
    stop: &(dyn Observer + Sync),
    progress: &(dyn Fn(&str, usize, usize) + Sync),
) -> Result<PaperReport> {
    let clock = std::time::Instant::now();
    let (tables, figures) = (dir.join("tables"), dir.join("figures"));
    for d in [&tables, &figures] {
        std::fs::create_dir_all(d).map_err(|source| ExperimentError::Io {
            path: d.clone(),
            source,
        })?;
    }
    let mut by_name = std::collections::BTreeMap::new();
    for (name, grid) in grids(plan) {
        let path = tables.join(format!("{name}.csv"));
        by_name.insert(
            name,
            run_sweep(&path, name, &grid, settings, jobs, stop, progress)?,
        );
    }
    if stop.stop_requested() {
        return Err(ExperimentError::Interrupted);
    }
    progress("generators", 0, 1);
    let compared = compare_generators(plan, settings)?;
    let hyper = hyperuniformity(plan, settings)?;
    let r_table = r_table()?;
    progress("qmc", 0, 1);
    let qmc = qmc_study(plan.scale, settings)?;
    let qmc_slopes = figures::qmc_slopes(&qmc);
    progress("fits", 0, 1);
    // The paper's α range: past α ≈ 10 STD/mean rises again, which no sigmoid describes.
    let sel = Selection {
        alpha_max: Some(FIT_ALPHA_MAX),
        ..Selection::default()
    };
    // Every α on the same sizes (the paper's range); the larger N are compared with the
    // fits' extrapolation, not fitted (a longer N range moves a(α), since STD/mean levels
    // off faster than 1/√N).
    let fits = paper_fits(&by_name["alpha"], Column::FpStdOverMean, &sel).ok();
    let large_n = match (&fits, by_name.get("alpha_large_n")) {
        (Some(f), Some(rows)) => large_n_comparison(rows, Column::FpStdOverMean, f),
        _ => Vec::new(),
    };
    let half_step_best = v3_best_on_grid(&by_name["alpha"]);
    let mean_change_at_7 = fits.as_ref().and_then(|f| {
        let v: Vec<f64> = f.alpha_sigmoid.iter().map(|s| s.change_at_7).collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    });
    let best = best_by_n(&by_name["potentials"]);
    let stability = stability(&by_name["noise"], &by_name["alpha"], &plan.noise_alphas);
    progress("global search", 0, 1);
    let global = super::global::study(plan.scale, settings)?;
    if stop.stop_requested() {
        return Err(ExperimentError::Interrupted);
    }
    progress("figures", 0, 1);
    let mut report = PaperReport {
        plan: plan.clone(),
        bins: figures::BINS,
        r_table,
        compared,
        hyper,
        fits,
        large_n,
        best,
        half_step_best,
        mean_change_at_7,
        stability,
        qmc,
        qmc_slopes,
        global,
        figures: Vec::new(),
        seconds: 0.0,
    };
    report.figures = draw(&figures, &report, &by_name, settings)?;
    report.seconds = clock.elapsed().as_secs_f64();
    let json = serde_json::to_string_pretty(&report).expect("serializes");
    write_text(&dir.join("data.json"), &json)?;
    write_text(&dir.join("index.md"), &index(&report))?;
    Ok(report)
}

fn write_text(path: &Path, text: &str) -> Result<()> {
    crate::points::write_atomic(path, |w| w.write_all(text.as_bytes())).map_err(|source| {
        ExperimentError::Io {
            path: path.to_path_buf(),
            source,
        }
    })
}

#[allow(clippy::too_many_arguments)]
fn run_sweep(
    path: &Path,
    name: &str,
    grid: &Grid,
    settings: &Settings,
    jobs: usize,
    stop: &(dyn Observer + Sync),
    progress: &(dyn Fn(&str, usize, usize) + Sync),
) -> Result<Vec<Row>> {
    let (appender, mut rows) = Appender::open(path)?;
    let done: std::collections::HashSet<String> = rows.iter().map(|r| r.key()).collect();
    let cases: Vec<sweep::Case> = grid
        .cases()
        .into_iter()
        .filter(|c| !done.contains(&c.key()))
        .collect();
    let total = cases.len();
    let state = std::sync::Mutex::new((appender, Vec::new(), None::<ExperimentError>, 0usize));
    progress(name, 0, total);
    sweep::run(&cases, settings, jobs, stop, &|_, result| {
        let mut g = state.lock().expect("no panic while held");
        match result {
            Ok(Some((row, _))) => match g.0.append(&row) {
                Ok(()) => g.1.push(row),
                Err(e) => g.2 = Some(e),
            },
            Ok(None) => {}
            Err(e) => g.2 = Some(e.into()),
        }
        g.3 += 1;
        progress(name, g.3, total);
    })?;
    let (_, new, err, _) = state.into_inner().expect("no panic while held");
    if let Some(e) = err {
        return Err(e);
    }
    rows.extend(new);
    table::sort(&mut rows);
    Ok(rows)
}

fn optimize_with(
    set: &PointSet,
    kind: Kind,
    alpha: Option<f64>,
    settings: &Settings,
) -> Result<PointSet> {
    let pot = Potential::new(kind, alpha, None, set.len()).map_err(crate::error::Error::from)?;
    let mut ev = settings
        .plan
        .prepare(pot, set.len())?
        .resolve(set, settings.options.gtol)?;
    let out = optimize::optimize(
        set,
        ev.backend(),
        &Options {
            ..settings.options.clone()
        },
    )?;
    Ok(out.points)
}

/// The four generators of the paper's comparisons near `n`: LP (m = n), spiral (our MSP),
/// PCS, IEAP.
fn comparison_sets(n: usize) -> Result<Vec<(String, PointSet)>> {
    let lp = sweep::lp_near_equal(1, 10 * n)
        .into_iter()
        .filter(|s| matches!(s, Spec::Lp { m, n } if m == n))
        .min_by_key(|s| s.count().abs_diff(n))
        .expect("some LP size");
    let pcs = (2u32..)
        .take_while(|&k| generate::pcs_count(k) <= 4 * n)
        .min_by_key(|&k| generate::pcs_count(k).abs_diff(n))
        .unwrap_or(2);
    let ieap = (1u32..)
        .take_while(|&k| generate::ieap_count(k) <= 4 * n)
        .min_by_key(|&k| generate::ieap_count(k).abs_diff(n))
        .unwrap_or(1);
    let spiral = n;
    Ok(vec![
        (
            match lp {
                Spec::Lp { m, n } => format!("LP({m},{n})"),
                _ => lp.to_string(),
            },
            lp.build(0)?,
        ),
        (
            format!("MSP (spiral) N={spiral}"),
            generate::spiral(spiral).map_err(crate::error::Error::from)?,
        ),
        (
            format!("PCS({pcs})"),
            generate::pcs(pcs).map_err(crate::error::Error::from)?,
        ),
        (
            format!("IEAP({ieap})"),
            generate::ieap(ieap).map_err(crate::error::Error::from)?,
        ),
    ])
}

/// The LP(m, m) of the QMC study (N = 30m² + 2), by scale; the other families are taken at
/// the nearest size they can make.
pub fn qmc_lp_sizes(scale: Scale) -> &'static [u32] {
    match scale {
        Scale::Test => &[2, 3, 4],
        Scale::Quick => &[2, 3, 4, 6, 8],
        Scale::Full => &[2, 3, 4, 6, 8, 11, 16],
    }
}

/// The nearest k ≥ 1 by `count(k)` to n.
fn nearest_param(n: usize, count: fn(u32) -> usize) -> u32 {
    (1u32..)
        .take_while(|&k| count(k) <= 4 * n)
        .min_by_key(|&k| count(k).abs_diff(n))
        .unwrap_or(1)
}

/// Seeds of the random sets of the QMC study.
const RANDOM_QMC_SEEDS: u64 = 8;
const RANDOM_QMC: &str = "random (RMS of 8 seeds)";

/// wce and cap discrepancy against N for LP (after V3 α = 7 GD), HEALPix, IEAP, spiral,
/// Fibonacci and random.
fn qmc_study(scale: Scale, settings: &Settings) -> Result<Vec<QmcPoint>> {
    let e = crate::error::Error::from;
    let mut out = Vec::new();
    for &m in qmc_lp_sizes(scale) {
        let lp = generate::lp(m, m).map_err(e)?;
        let n = lp.len();
        let lp7 = optimize_with(&lp, Kind::V3, Some(7.0), settings)?;
        let nside = nearest_param(n, |k| generate::healpix_count(k));
        let ieap = nearest_param(n, |k| generate::ieap_count(k));
        let sets = [
            ("LP + V3 α=7 GD", lp7),
            ("HEALPix", generate::healpix(nside, false).map_err(e)?),
            ("IEAP", generate::ieap(ieap).map_err(e)?),
            ("spiral", generate::spiral(n).map_err(e)?),
            ("Fibonacci", generate::fibonacci(n).map_err(e)?),
        ];
        for (family, set) in &sets {
            out.push(figures::qmc_point(family, set)?);
        }
        // Random: the root mean square over seeds (one seed's wce scatters by ~50 %), whose
        // expectation is √(4/(3N)).
        let mut p = figures::qmc_point(RANDOM_QMC, &generate::random(n, 0).map_err(e)?)?;
        let mut sq = p.wce * p.wce;
        for seed in 1..RANDOM_QMC_SEEDS {
            let set = generate::random(n, seed).map_err(e)?;
            sq += crate::measure::qmc::distance_sums(&set.points, None)
                .wce_3_2()
                .squared;
        }
        p.wce = (sq / RANDOM_QMC_SEEDS as f64).sqrt();
        p.cap_discrepancy_l2 = p.wce / 2.0;
        out.push(p);
    }
    Ok(out)
}

fn compare_generators(plan: &Plan, settings: &Settings) -> Result<Vec<Distances>> {
    comparison_sets(plan.n_compare)?
        .into_iter()
        .map(|(name, set)| {
            let after = optimize_with(&set, Kind::Coulomb, None, settings)?;
            figures::distances(&name, &set, Some(&after))
        })
        .collect()
}

/// The paper's Fig. 5–6 sets: LP after V3 α = 1 GD, MSP, PCS (N near 500).
fn hyperuniformity(plan: &Plan, settings: &Settings) -> Result<Vec<Hyper>> {
    let mut out = Vec::new();
    for (k, (name, set)) in comparison_sets(plan.n_compare)?
        .into_iter()
        .take(3)
        .enumerate()
    {
        let (name, set) = if k == 0 {
            let gd = optimize_with(&set, Kind::V3, Some(1.0), settings)?;
            (format!("{name} + V3 α=1 GD"), gd)
        } else {
            (name, set)
        };
        out.push(figures::hyper(&name, &set, plan.lmax, plan.cap_centres));
    }
    Ok(out)
}

fn r_of(set: &PointSet) -> Option<f64> {
    let n = set.len();
    let sorted = distances::smallest_pairs(&set.points, distances::pairs_needed(n, 100));
    distances::separation(&sorted, n, 100).r
}

fn r_table() -> Result<Vec<RValue>> {
    let mut out = Vec::new();
    for (m, n, count, paper) in PAPER_R_LP {
        let set = generate::lp(m, n).map_err(crate::error::Error::from)?;
        out.push(RValue {
            what: format!("LP({m},{n})"),
            n: count,
            r: r_of(&set),
            paper,
        });
    }
    for (count, paper) in PAPER_R_MSP {
        let set = generate::spiral(count).map_err(crate::error::Error::from)?;
        out.push(RValue {
            what: format!("MSP → spiral N={count}"),
            n: count,
            r: r_of(&set),
            paper,
        });
    }
    Ok(out)
}

fn best_by_n(rows: &[Row]) -> Vec<Best> {
    let mut ns: Vec<usize> = rows.iter().map(|r| r.n_points).collect();
    ns.sort();
    ns.dedup();
    let lowest = |n: usize, only: Option<Kind>| {
        rows.iter()
            .filter(|r| r.n_points == n && r.stop == "converged")
            .filter(|r| only.is_none_or(|k| r.potential == k))
            .min_by(|a, b| a.fp_std_over_mean.total_cmp(&b.fp_std_over_mean))
    };
    ns.into_iter()
        .filter_map(|n| {
            let (all, v3) = (lowest(n, None)?, lowest(n, Some(Kind::V3))?);
            Some(Best {
                n_points: n,
                potential: all.potential,
                alpha: all.alpha,
                std_over_mean: all.fp_std_over_mean,
                v3_alpha: v3.alpha,
                v3_std_over_mean: v3.fp_std_over_mean,
            })
        })
        .collect()
}

/// V3's lowest STD/mean at one N on one α grid, and the value at the paper's α = 7.
#[derive(Clone, Debug, serde::Serialize)]
pub struct GridBest {
    pub n_points: usize,
    pub alpha: f64,
    pub std_over_mean: f64,
    pub at_7: Option<f64>,
}

fn v3_best_on_grid(rows: &[Row]) -> Vec<GridBest> {
    let mut ns: Vec<usize> = rows.iter().map(|r| r.n_points).collect();
    ns.sort();
    ns.dedup();
    ns.into_iter()
        .filter_map(|n| {
            let ok = |r: &&Row| {
                r.n_points == n
                    && r.potential == Kind::V3
                    && r.stop == "converged"
                    && r.noise == 0.0
                    && r.alpha <= FIT_ALPHA_MAX
            };
            let best = rows
                .iter()
                .filter(ok)
                .min_by(|a, b| a.fp_std_over_mean.total_cmp(&b.fp_std_over_mean))?;
            let at_7 = rows
                .iter()
                .filter(ok)
                .find(|r| r.alpha == 7.0)
                .map(|r| r.fp_std_over_mean);
            Some(GridBest {
                n_points: n,
                alpha: best.alpha,
                std_over_mean: best.fp_std_over_mean,
                at_7,
            })
        })
        .collect()
}

/// The lowest first-peak STD/mean after GD at one N: over every potential and α, and
/// over V3's α.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Best {
    pub n_points: usize,
    pub potential: Kind,
    pub alpha: f64,
    pub std_over_mean: f64,
    pub v3_alpha: f64,
    pub v3_std_over_mean: f64,
}

/// Per α: the mean over N and repeats of |STD/mean after GD − unperturbed| / unperturbed,
/// and the same before GD.
fn stability(noise: &[Row], clean: &[Row], alphas: &[f64]) -> Vec<(f64, f64, f64)> {
    alphas
        .iter()
        .filter_map(|&a| {
            let (mut after, mut before, mut k) = (0.0, 0.0, 0usize);
            for r in noise.iter().filter(|r| r.alpha == a) {
                let Some(u) = clean
                    .iter()
                    .find(|c| c.alpha == a && c.n_points == r.n_points)
                else {
                    continue;
                };
                after += (r.fp_std_over_mean - u.fp_std_over_mean).abs() / u.fp_std_over_mean;
                before +=
                    (r.start_fp_std_over_mean - u.fp_std_over_mean).abs() / u.fp_std_over_mean;
                k += 1;
            }
            (k > 0).then(|| (a, before / k as f64, after / k as f64))
        })
        .collect()
}

/// Draws every figure into `dir` (PNG and SVG); returns (file stem, caption).
fn draw(
    dir: &Path,
    rep: &PaperReport,
    tables: &std::collections::BTreeMap<&str, Vec<Row>>,
    settings: &Settings,
) -> Result<Vec<(String, String)>> {
    let mut out: Vec<(String, String)> = Vec::new();
    let mut save = |stem: &str, caption: &str, fig: &Figure| -> Result<()> {
        for ext in ["png", "svg"] {
            plot::render(fig, &dir.join(format!("{stem}.{ext}")))?;
        }
        out.push((stem.to_string(), caption.to_string()));
        Ok(())
    };
    save(
        "g_before_after",
        "(a) Histograms of the number of points at distance r, before and after Coulomb GD.",
        &figures::distance_histograms(&rep.compared),
    )?;
    save(
        "g_types",
        "(b) Stacked histograms by pair type after Coulomb GD: normal–normal, normal–defect, defect–defect; whole range (top) and first peak (bottom).",
        &figures::pair_types(&rep.compared),
    )?;
    save(
        "random_laws",
        "(c) Distances, scalar products and angles against the random-case laws r/2, 1/2 and sin θ / 2.",
        &figures::random_laws(&rep.compared),
    )?;
    save(
        "hyperuniformity",
        "(d) S(ℓ) (inset: ℓ ≤ 100; even ℓ only for antipodal sets) and the spherical cap variance σ²(θ) and σ²/area.",
        &figures::hyperuniformity(&rep.hyper),
    )?;
    for kind in [Kind::V1, Kind::V2, Kind::V3, Kind::V4] {
        if let Some(fig) = figures::first_peak_vs_n(&tables["potentials"], kind) {
            save(
                &format!("first_peak_{kind}"),
                &format!("(e) First-peak mean (with r0), mean − min, STD and STD/mean vs N under {kind}, before and after GD."),
                &fig,
            )?;
        }
    }
    if let Some(f) = &rep.fits {
        save(
            "extrapolation",
            "(f) STD/mean vs α with sigmoid fits and the N → ∞ curve; vs 1/√N with linear fits; a(α) and c(α) with their sigmoid and exponential fits.",
            &figures::extrapolation(&alpha_rows(tables), f),
        )?;
    }
    save(
        "stability",
        "(g) STD and STD/mean vs N for perturbed LP sets before and after V3 GD, with the unperturbed values.",
        &figures::stability(&tables["noise"], &tables["alpha"], &rep.plan.noise_alphas),
    )?;
    if !rep.qmc.is_empty() {
        save(
            "qmc",
            "(i) Worst-case error of equal-weight quadrature in H^3/2 (distance kernel) and the L2 cap discrepancy (D = wce/2 by Stolarsky) against N, log-log, with the optimal rate N^(−3/4) and random points' N^(−1/2).",
            &figures::qmc_vs_n(&rep.qmc),
        )?;
    }
    if !rep.global.is_empty() {
        save(
            "global",
            "(beyond the paper) V3 α = 7: the LP minimum against the lowest minimum a basin-hopping search found: energy gap per pair, first-peak STD/mean and Voronoi defects against N.",
            &super::global::figure(&rep.global),
        )?;
    }
    let n = rep.plan.n_compare;
    let sets = comparison_sets(n)?;
    let lp7 = optimize_with(&sets[0].1, Kind::V3, Some(7.0), settings)?;
    let mut spheres = vec![(format!("{} + V3 α=7 GD", sets[0].0), lp7)];
    spheres.extend(sets.into_iter().skip(1));
    spheres.push((
        format!("random N={n}"),
        generate::random(n, 1).map_err(crate::error::Error::from)?,
    ));
    for (k, (name, set)) in spheres.iter().enumerate() {
        let vor = voronoi::voronoi(&set.points)?;
        let stem = format!("voronoi_{k}");
        for ext in ["png", "svg"] {
            plot::voronoi_sphere(
                &set.points,
                &vor.degree,
                VIEW,
                &format!("{name}: {} defects", vor.defects.len()),
                &dir.join(format!("{stem}.{ext}")),
            )?;
        }
        out.push((
            stem,
            format!("(h) Voronoi cells of {name}, coloured by neighbour count."),
        ));
    }
    Ok(out)
}

/// The direction the Voronoi spheres are seen from: off every symmetry axis of LP.
pub const VIEW: DVec3 = DVec3::new(0.30, -0.89, 0.34);

fn alpha_rows(tables: &std::collections::BTreeMap<&str, Vec<Row>>) -> Vec<Row> {
    let mut rows = tables["alpha"].clone();
    if let Some(extra) = tables.get("alpha_large_n") {
        rows.extend(extra.iter().cloned());
    }
    rows
}

fn fmt_opt(v: Option<f64>) -> String {
    v.map_or("—".into(), |v| format!("{v:.3e}"))
}

/// index.md: every figure, and the reproduced numbers beside the paper's.
pub fn index(rep: &PaperReport) -> String {
    let mut s = format!(
        "# The most uniform distribution of points on the sphere — reproduced\n\n\
         Scale `{:?}`, made by `unisphere paper` in {:.0} s. Every optimization ran to a \
         converged minimum (relative gradient ≤ gtol) unless its table row says otherwise. \
         Tables: `tables/*.csv`; the numbers behind the figures: `data.json`.\n\n",
        rep.plan.scale, rep.seconds
    );
    s.push_str("## Paper vs reproduced\n\n### Separation ratio R (ν = 100), generator output\n\n");
    s.push_str("| set | N | R (paper) | R (here) |\n|---|---|---|---|\n");
    for r in &rep.r_table {
        s.push_str(&format!(
            "| {} | {} | {:.3e} | {} |\n",
            r.what,
            r.n,
            r.paper,
            fmt_opt(r.r)
        ));
    }
    s.push_str("\nMSP is Mathematica's SpherePoints, whose algorithm is unpublished; our stand-in is the generalized spiral, so its R differs in value but not in kind (≈ 1: no separated first peak).\n\n");
    let grid_words = |a: &[f64]| match (a.first(), a.last(), a.len()) {
        (Some(lo), Some(hi), k) if k > 1 => {
            format!("α = {lo}…{hi} in steps of {}", (hi - lo) / (k - 1) as f64)
        }
        (Some(lo), _, _) => format!("α = {lo}"),
        _ => "no α".into(),
    };
    let fine: Vec<f64> = rep
        .plan
        .alphas
        .iter()
        .copied()
        .filter(|&a| a <= FIT_ALPHA_MAX)
        .collect();
    s.push_str(&format!(
        "### The best potential\n\nPaper: of V1–V4, V3 with α = 7 gives the lowest STD/mean; at equal α V4 does better than V3 but needs more care at high α.\n\n\
         Two α grids: the potential comparison (V1–V4) runs on **{}**; the V3 α study on **{}**. \
         Each best α below is the lowest converged STD/mean on its grid; \"vs α = 7\" is how much lower than at the paper's α = 7 it is.\n\n\
         | N | lowest STD/mean (V1–V4 grid) | potential | α | V3's lowest (V1–V4 grid) | V3's α (V1–V4 grid) | V3's α (V3 grid) | V3's lowest (V3 grid) | vs α = 7 (V3 grid) |\n|---|---|---|---|---|---|---|---|---|\n",
        grid_words(&rep.plan.potential_alphas),
        grid_words(&fine)
    ));
    for b in &rep.best {
        let fine = rep.half_step_best.iter().find(|g| g.n_points == b.n_points);
        let (fa, fv, f7) = match fine {
            Some(g) => (
                format!("{}", g.alpha),
                format!("{:.6e}", g.std_over_mean),
                g.at_7.map_or("—".into(), |v| {
                    format!("{:.3} %", 100.0 * (v - g.std_over_mean) / v)
                }),
            ),
            None => ("—".into(), "—".into(), "—".into()),
        };
        s.push_str(&format!(
            "| {} | {:.6e} | {} | {} | {:.6e} | {} | {} | {} | {} |\n",
            b.n_points,
            b.std_over_mean,
            b.potential,
            b.alpha,
            b.v3_std_over_mean,
            b.v3_alpha,
            fa,
            fv,
            f7
        ));
    }
    if let Some(f) = &rep.fits {
        s.push_str(&format!(
            "\n### α → ∞ and N → ∞ (V3, fits over α ≤ {FIT_ALPHA_MAX})\n\n"
        ));
        if let Some(c) = rep.mean_change_at_7 {
            s.push_str(&format!(
                "- Change from α = 7 to α → ∞, (f(7) − C)/f(7), mean over N: **{:.3} %** (paper: ~0.1 %).\n",
                100.0 * c
            ));
        }
        if let Some(n) = &f.finite_n_at_7 {
            s.push_str(&format!(
                "- Finite-N effect at α = 7, N = {}: (STD/mean − a(7))/STD/mean = **{:.1} %** (paper: ~10 %).\n",
                n.n_points,
                100.0 * n.relative
            ));
        }
        if let Some(a) = &f.a_sigmoid {
            s.push_str(&format!(
                "- a(α) sigmoid: A = {:.4}, B = {:.4e}, C = a(∞) = {:.6e}.\n",
                a.A, a.B, a.C
            ));
        }
        if let Some(c) = &f.c_exponential {
            s.push_str(&format!(
                "- c(α) = c∞ + d·e^(−α/τ): c∞ = {:.4e}, d = {:.4e}, τ = {:.3}.\n",
                c.c_inf, c.d, c.tau
            ));
        }
        for note in &f.notes {
            s.push_str(&format!("- note: {note}\n"));
        }
        if !rep.large_n.is_empty() {
            s.push_str("\n#### Larger N, against the fits' extrapolation\n\nEvery α above is fitted on the same sizes (the paper's range); the larger sizes, run at fewer α, are not fitted but compared with a(α) + c(α)/√N of those fits.\n\n| N | α | STD/mean measured | a + c/√N | (measured − predicted)/measured |\n|---|---|---|---|---|\n");
            for l in &rep.large_n {
                s.push_str(&format!(
                    "| {} | {} | {:.6e} | {:.6e} | {:+.2} % |\n",
                    l.n_points,
                    l.alpha,
                    l.measured,
                    l.predicted,
                    100.0 * l.relative
                ));
            }
        }
    }
    s.push_str("\n### Stability (noise 0.05·r0, V3)\n\nPaper: α = 7 recovers the unperturbed values much faster than α = 1.\n\n| α | mean \\|Δ(STD/mean)\\|/unperturbed before GD | after GD |\n|---|---|---|\n");
    for (a, before, after) in &rep.stability {
        s.push_str(&format!(
            "| {a} | {:.3} % | {:.4} % |\n",
            100.0 * before,
            100.0 * after
        ));
    }
    s.push_str("\nEvery run here goes on to a converged minimum, so from a perturbed start both α return to the unperturbed minimum; the paper's GD ran a fixed budget, where α = 7 got there sooner.\n");
    if !rep.qmc_slopes.is_empty() {
        s.push_str("\n### Quadrature: which families are QMC designs\n\nwce² = 4/3 − (1/N²)Σ|x_i − x_j| in H^3/2(S²) (the distance kernel); a QMC design sequence has wce = O(N^(−3/4)), i.i.d. random points E[wce²] = 4/(3N). The L2 cap discrepancy is wce/2 (Stolarsky).\n\n| family | slope of log wce vs log N | wce at the largest N |\n|---|---|---|\n");
        for (f, slope) in &rep.qmc_slopes {
            let last = rep
                .qmc
                .iter()
                .filter(|p| &p.family == f)
                .max_by_key(|p| p.n);
            s.push_str(&format!(
                "| {f} | {slope:.3} | {} |\n",
                last.map_or("—".into(), |p| format!("{:.3e} (N = {})", p.wce, p.n))
            ));
        }
    }
    if !rep.global.is_empty() {
        s.push('\n');
        s.push_str(&super::global::section(&rep.global));
    }
    s.push_str("\n## Figures\n\n");
    for (stem, caption) in &rep.figures {
        s.push_str(&format!(
            "### {stem}\n\n{caption}\n\n![{stem}](figures/{stem}.png)\n\n"
        ));
    }
    s
}
