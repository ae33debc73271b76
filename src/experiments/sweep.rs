//! Sweeps: a grid of sizes × potentials × α × method × noise × repeats, each case optimized
//! to convergence and measured, one [`Row`] per case.
//!
//! Cases are enumerated in a fixed order ([`Grid::cases`]); each has a [`Case::key`], so a
//! table can be resumed (rows already present are skipped) and split into disjoint shards
//! (case k belongs to shard k mod K). The CPU kernels sum in a fixed order, so a row is the
//! same bits whether its case ran alone or beside others.

use super::perturb::perturb;
use crate::backend::cutoff;
use crate::error::{Error, Result};
use crate::generate::{self, Spec};
use crate::measure::{self, distances};
use crate::optimize::{self, Method, Observer, Options};
use crate::plan::{self, Plan};
use crate::potential::{Kind, Potential};
use crate::PointSet;

/// LP sizes with N in [lo, hi] and m = n or as near as possible (n = m − 1): the paper's
/// choice for the finite-N study, by N.
pub fn lp_near_equal(lo: usize, hi: usize) -> Vec<Spec> {
    let mut out: Vec<Spec> = (1u32..)
        .take_while(|&m| generate::lp_count(m, m - 1) <= hi)
        .flat_map(|m| [Spec::Lp { m, n: m - 1 }, Spec::Lp { m, n: m }])
        .filter(|s| (lo..=hi).contains(&s.count()))
        .collect();
    out.sort_by_key(|s| s.count());
    out
}

/// The grid of a sweep.
#[derive(Clone, Debug)]
pub struct Grid {
    pub sizes: Vec<Spec>,
    pub potentials: Vec<Kind>,
    /// α values (Coulomb ignores them: α = 1).
    pub alphas: Vec<f64>,
    pub methods: Vec<Method>,
    /// Noise levels S (0: none), in units of r0.
    pub noises: Vec<f64>,
    /// Optimize before perturbing (the paper's second stability variant).
    pub pre_gd: bool,
    pub repeats: usize,
    /// Repeat k uses seed `seed + k` (the random family's start and the noise).
    pub seed: u64,
}

/// One case of a grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Case {
    pub size: Spec,
    pub potential: Kind,
    pub alpha: f64,
    pub method: Method,
    pub noise: f64,
    pub pre_gd: bool,
    pub repeat: usize,
    pub seed: u64,
    /// Its place in [`Grid::cases`], and how many cases the grid has: a table records both,
    /// so that merging shards can say which cases are missing.
    pub index: usize,
    pub of: usize,
    /// The K of the shard i of K that ran it (1: no shards).
    pub shards: usize,
}

impl Grid {
    /// Every case, in a fixed order (sizes outermost, repeats innermost).
    pub fn cases(&self) -> Vec<Case> {
        let mut out = Vec::new();
        for &size in &self.sizes {
            for &potential in &self.potentials {
                let alphas = if potential == Kind::Coulomb {
                    vec![1.0]
                } else {
                    self.alphas.clone()
                };
                for &alpha in &alphas {
                    for &method in &self.methods {
                        for &noise in &self.noises {
                            for repeat in 0..self.repeats {
                                out.push(Case {
                                    size,
                                    potential,
                                    alpha,
                                    method,
                                    noise,
                                    pre_gd: self.pre_gd && noise > 0.0,
                                    repeat,
                                    seed: self.seed + repeat as u64,
                                    index: out.len(),
                                    of: 0,
                                    shards: 1,
                                });
                            }
                        }
                    }
                }
            }
        }
        let of = out.len();
        out.iter_mut().for_each(|c| c.of = of);
        out
    }
}

/// The cases of shard `i` of `k` (1 ≤ i ≤ k): every k-th case, so shards balance sizes.
pub fn shard(cases: Vec<Case>, i: usize, k: usize) -> Vec<Case> {
    cases
        .into_iter()
        .enumerate()
        .filter(|(c, _)| c % k == i - 1)
        .map(|(_, case)| Case { shards: k, ..case })
        .collect()
}

impl Case {
    /// What identifies a case in a table (resume, merge).
    pub fn key(&self) -> String {
        let (m, n) = self.size.params();
        key(
            self.size.family(),
            m,
            n,
            self.potential,
            self.alpha,
            self.method,
            self.noise,
            self.pre_gd,
            self.repeat,
            self.seed,
        )
    }

    /// A file stem for the case's points, where they are saved.
    pub fn file_stem(&self) -> String {
        let (m, n) = self.size.params();
        let size = match n {
            Some(n) => format!("{}-{m}-{n}", self.size.family()),
            None => format!("{}-{m}", self.size.family()),
        };
        format!(
            "{size}_{}-a{}_{}_noise{}{}_rep{}_seed{}",
            self.potential,
            self.alpha,
            self.method,
            self.noise,
            if self.pre_gd { "_pregd" } else { "" },
            self.repeat,
            self.seed
        )
    }
}

#[allow(clippy::too_many_arguments)]
fn key(
    family: &str,
    m: u64,
    n: Option<u64>,
    potential: Kind,
    alpha: f64,
    method: Method,
    noise: f64,
    pre_gd: bool,
    repeat: usize,
    seed: u64,
) -> String {
    let n = n.map(|v| v.to_string()).unwrap_or_default();
    format!("{family}|{m}|{n}|{potential}|{alpha}|{method}|{noise}|{pre_gd}|{repeat}|{seed}")
}

/// One row of a sweep table: the case, the run and the measures of the result, and the
/// first peak of the start (`start_`, after any noise) for "before and after".
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Row {
    pub family: String,
    pub m: u64,
    pub n: Option<u64>,
    pub n_points: usize,
    pub potential: Kind,
    pub alpha: f64,
    pub r0: f64,
    pub method: Method,
    pub backend: String,
    pub noise: f64,
    pub pre_gd: bool,
    pub repeat: usize,
    pub seed: u64,
    pub gtol: f64,
    /// The step limit, ν of R and the cutoff (`none`, `auto:TOL`, or rc/r0) the row was
    /// made with: settings outside the key that change the row, checked on resume.
    pub max_steps: usize,
    pub nu: usize,
    pub cutoff: String,
    /// Σ_{i<j} V at the result, in f64.
    pub energy: f64,
    /// The relative tangential gradient reached.
    pub rel_grad: f64,
    /// converged, max-steps, stalled (interrupted runs are never written).
    pub stop: String,
    pub steps: usize,
    pub seconds: f64,
    pub fp_mean: f64,
    pub fp_min: f64,
    pub fp_max: f64,
    pub fp_mean_minus_min: f64,
    pub fp_std: f64,
    pub fp_std_over_mean: f64,
    #[serde(rename = "R")]
    pub r: Option<f64>,
    #[serde(rename = "R_alt")]
    pub r_alt: Option<f64>,
    pub v5: usize,
    pub v6: usize,
    pub v7: usize,
    pub defects: usize,
    pub start_fp_mean: f64,
    pub start_fp_min: f64,
    pub start_fp_max: f64,
    pub start_fp_mean_minus_min: f64,
    pub start_fp_std: f64,
    pub start_fp_std_over_mean: f64,
    #[serde(rename = "start_R")]
    pub start_r: Option<f64>,
    /// The case's place in its grid and the grid's case count (what `sweep merge` checks
    /// completeness with). Not the shard: a merged table equals a single run's.
    pub case: usize,
    pub cases: usize,
}

impl Row {
    pub fn key(&self) -> String {
        key(
            &self.family,
            self.m,
            self.n,
            self.potential,
            self.alpha,
            self.method,
            self.noise,
            self.pre_gd,
            self.repeat,
            self.seed,
        )
    }

    pub fn size(&self) -> Option<Spec> {
        Spec::from_params(&self.family, self.m, self.n)
    }
}

/// How every case of a sweep is run.
#[derive(Clone, Debug)]
pub struct Settings {
    /// What evaluates each case, resolved per case at its start by the plan layer; with a
    /// cutoff the energies are cutoff energies with the continuum tail, within the bound
    /// `auto` meets (its tolerance defaults to gtol/10).
    pub plan: Plan,
    /// Method and seed come from the case; gtol, max_steps, polish from here.
    pub options: Options,
    /// ν of the separation ratio R.
    pub nu: usize,
}

impl Settings {
    /// The cutoff as a row records it: `none`, `auto:TOL` (the tolerance auto meets) or
    /// rc/r0.
    pub fn cutoff_label(&self) -> String {
        match self.plan.cutoff {
            cutoff::Mode::None => "none".into(),
            cutoff::Mode::Auto => {
                format!("auto:{}", self.plan.cutoff_tol_or(self.options.gtol / 10.0))
            }
            cutoff::Mode::Rc(rc) => rc.to_string(),
        }
    }

    /// The settings outside the case key that `row` was made with and these would not
    /// make: (setting, the row's value, these settings' value). Empty when a rerun of the
    /// row's case would give the row. (Method, seed and the case's own parameters are in
    /// the key; `backend` is not compared: every backend ends on the same f64 minimum.)
    pub fn differences(&self, row: &Row) -> Vec<(&'static str, String, String)> {
        let mut out = Vec::new();
        let mut cmp = |name, a: String, b: String| {
            if a != b {
                out.push((name, a, b));
            }
        };
        cmp("gtol", row.gtol.to_string(), self.options.gtol.to_string());
        cmp(
            "max_steps",
            row.max_steps.to_string(),
            self.options.max_steps.to_string(),
        );
        cmp("nu", row.nu.to_string(), self.nu.to_string());
        cmp("cutoff", row.cutoff.clone(), self.cutoff_label());
        out
    }
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            plan: Plan::default(),
            options: Options::default(),
            nu: 100,
        }
    }
}

/// A case's result: its row and the optimized points. None when the run was interrupted
/// (nothing of it is kept: an interrupted run is not a minimum).
pub type CaseResult = Result<Option<(Row, PointSet)>>;

/// The start of a case: generated, optionally optimized, perturbed; None on interrupt.
pub fn start_points(
    case: &Case,
    settings: &Settings,
    stop: &dyn Observer,
) -> Result<Option<PointSet>> {
    let set = case.size.build(case.seed)?;
    if case.noise == 0.0 {
        return Ok(Some(set));
    }
    let set = if case.pre_gd {
        match minimize(&set, case, settings, stop)? {
            Some((out, _)) => out.points,
            None => return Ok(None),
        }
    } else {
        set
    };
    Ok(Some(perturb(&set, case.noise, case.seed)?))
}

fn potential(case: &Case, n: usize) -> Result<Potential> {
    let alpha = (case.potential != Kind::Coulomb).then_some(case.alpha);
    Ok(Potential::new(case.potential, alpha, None, n)?)
}

/// Optimizes `set` as the case says, on the evaluator the plan resolves at `set`; None
/// when `stop` asked to stop.
fn minimize(
    set: &PointSet,
    case: &Case,
    settings: &Settings,
    stop: &dyn Observer,
) -> Result<Option<(optimize::Outcome, plan::Sum)>> {
    let pot = potential(case, set.len())?;
    let mut ev = settings
        .plan
        .prepare(pot, set.len())?
        .resolve(set, settings.options.gtol)?;
    let opts = Options {
        method: case.method,
        ..settings.options.clone()
    };
    let out = optimize::optimize_observed(set, ev.backend(), &opts, &mut Stop(stop))?;
    Ok((out.reason != optimize::StopReason::Interrupted).then_some((out, ev.sum)))
}

/// Passes only the stop request of a shared observer (a sweep's cases run in parallel).
struct Stop<'a>(&'a dyn Observer);

impl Observer for Stop<'_> {
    fn stop_requested(&self) -> bool {
        self.0.stop_requested()
    }
}

/// Runs one case: start, optimization, measures. `stop` is asked at every step.
pub fn run_case(case: &Case, settings: &Settings, stop: &dyn Observer) -> CaseResult {
    let clock = std::time::Instant::now();
    let Some(start) = start_points(case, settings, stop)? else {
        return Ok(None);
    };
    let n = start.len();
    if n < 4 {
        return Err(Error::TooFewPoints {
            what: "a sweep case (the first peak has 6(N−2) pairs)",
            min: 4,
            got: n,
        });
    }
    let pot = potential(case, n)?;
    let Some((out, sum)) = minimize(&start, case, settings, stop)? else {
        return Ok(None);
    };
    let backend_name = out
        .phases
        .last()
        .map(|p| p.backend.clone())
        .unwrap_or_default();
    let seconds = clock.elapsed().as_secs_f64();
    let energy = plan::energy(&sum, &pot, &out.points);
    let report = measure::measure(
        &out.points,
        &measure::Options {
            nu: settings.nu,
            energies: Some(false),
            ..Default::default()
        },
    )?;
    if report.voronoi.skipped.is_some() {
        // A row's defect counts must be real ones.
        return Err(Error::Triangulation);
    }
    let sorted = distances::smallest_pairs(&start.points, distances::pairs_needed(n, settings.nu));
    let sp = distances::first_peak(&sorted, n);
    let s_sep = distances::separation(&sorted, n, settings.nu);
    let (fp, vor) = (&report.first_peak, &report.voronoi);
    let count = |k: usize| vor.counts.get(&k).copied().unwrap_or(0);
    let (m, nn) = case.size.params();
    let row = Row {
        family: case.size.family().to_string(),
        m,
        n: nn,
        n_points: n,
        potential: case.potential,
        alpha: pot.alpha,
        r0: pot.r0,
        method: case.method,
        backend: backend_name,
        noise: case.noise,
        pre_gd: case.pre_gd,
        repeat: case.repeat,
        seed: case.seed,
        gtol: settings.options.gtol,
        max_steps: settings.options.max_steps,
        nu: settings.nu,
        cutoff: settings.cutoff_label(),
        energy,
        rel_grad: out.grad,
        stop: stop_name(out.reason).to_string(),
        steps: out.steps,
        seconds,
        fp_mean: fp.mean,
        fp_min: fp.min,
        fp_max: fp.max,
        fp_mean_minus_min: fp.mean_minus_min,
        fp_std: fp.std,
        fp_std_over_mean: fp.std_over_mean,
        r: report.separation.r,
        r_alt: report.separation.alt,
        v5: count(5),
        v6: count(6),
        v7: count(7),
        defects: vor.defect_count,
        start_fp_mean: sp.mean,
        start_fp_min: sp.min,
        start_fp_max: sp.max,
        start_fp_mean_minus_min: sp.mean_minus_min,
        start_fp_std: sp.std,
        start_fp_std_over_mean: sp.std_over_mean,
        start_r: s_sep.r,
        case: case.index,
        cases: case.of,
    };
    Ok(Some((row, out.points)))
}

/// The stop reason as the table writes it (serde's kebab-case name).
pub fn stop_name(r: optimize::StopReason) -> &'static str {
    match r {
        optimize::StopReason::Converged => "converged",
        optimize::StopReason::MaxSteps => "max-steps",
        optimize::StopReason::Stalled => "stalled",
        optimize::StopReason::Interrupted => "interrupted",
    }
}

/// Runs `cases` on `jobs` threads (each case's kernels share them), calling `done` with
/// each result as it comes. Cases not yet started when `stop` asks are skipped.
pub fn run(
    cases: &[Case],
    settings: &Settings,
    jobs: usize,
    stop: &(dyn Observer + Sync),
    done: &(dyn Fn(&Case, CaseResult) + Sync),
) -> Result<()> {
    use rayon::prelude::*;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.max(1))
        .build()
        .map_err(|e| Error::Setting {
            name: crate::error::Setting::Jobs,
            rule: "could not start that many threads",
            value: format!("{jobs} ({e})"),
        })?;
    pool.install(|| {
        cases.par_iter().with_max_len(1).for_each(|case| {
            if !stop.stop_requested() {
                done(case, run_case(case, settings, stop));
            }
        })
    });
    Ok(())
}
