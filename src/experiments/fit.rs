//! The paper's fits (Sec. 4.5), by Levenberg–Marquardt (`levenberg-marquardt`), with
//! parameter standard errors from the covariance s²(JᵀJ)⁻¹, s² = RSS/(m − p).
//!
//! - [`Model::Sigmoid`]: f(α) = C + B·[1 − S(α − A)], S(x) = 1/(1 + e^(−x)), no width
//!   parameter; C is the α → ∞ limit and C + B the α → −∞ one.
//! - [`Model::InverseSqrt`]: f(N) = a + c/√N; a is the N → ∞ extrapolation.
//! - [`Model::Exponential`]: f(α) = c∞ + d·e^(−α/τ).

use super::sweep::Row;
use crate::optimize::Method;
use crate::potential::Kind;
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{DMatrix, DVector, Dyn, Owned};
use std::collections::{BTreeMap, BTreeSet};

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Model {
    Sigmoid,
    InverseSqrt,
    Exponential,
}

#[derive(Clone, Debug, thiserror::Error, PartialEq)]
pub enum FitError {
    #[error("the {model:?} fit needs at least {need} data points with distinct x, got {got}")]
    TooFewPoints {
        model: Model,
        need: usize,
        got: usize,
    },
    #[error("the {model:?} fit got a non-finite value (x = {x}, y = {y})")]
    NonFinite { model: Model, x: f64, y: f64 },
    #[error("the {model:?} fit did not converge ({why})")]
    NoConvergence { model: Model, why: String },
    #[error("{0}")]
    NoRows(String),
    #[error("the table has several values of {flag} ({choices}): choose one with {flag}")]
    Ambiguous { flag: &'static str, choices: String },
}

/// A fitted model: parameters in [`Model::names`] order, their standard errors (None where
/// the data determine them exactly: m = p, or a singular JᵀJ), and the residuals y − f(x).
#[derive(Clone, Debug, serde::Serialize)]
pub struct Fit {
    pub model: Model,
    pub params: Vec<f64>,
    pub errors: Vec<Option<f64>>,
    pub residuals: Vec<f64>,
    /// Σ residuals².
    pub rss: f64,
    /// Degrees of freedom m − p.
    pub dof: usize,
}

impl Model {
    pub fn names(self) -> &'static [&'static str] {
        match self {
            Model::Sigmoid => &["A", "B", "C"],
            Model::InverseSqrt => &["a", "c"],
            Model::Exponential => &["c_inf", "d", "tau"],
        }
    }

    pub fn eval(self, p: &[f64], x: f64) -> f64 {
        match self {
            Model::Sigmoid => p[2] + p[1] * (1.0 - sigmoid(x - p[0])),
            Model::InverseSqrt => p[0] + p[1] / x.sqrt(),
            Model::Exponential => p[0] + p[1] * (-x / p[2]).exp(),
        }
    }

    /// ∂f/∂p at x.
    fn gradient(self, p: &[f64], x: f64) -> Vec<f64> {
        match self {
            Model::Sigmoid => {
                let s = sigmoid(x - p[0]);
                // dS/dx = S(1 − S); f = C + B − B·S(x − A).
                vec![p[1] * s * (1.0 - s), 1.0 - s, 1.0]
            }
            Model::InverseSqrt => vec![1.0, 1.0 / x.sqrt()],
            Model::Exponential => {
                let e = (-x / p[2]).exp();
                vec![1.0, e, p[1] * e * x / (p[2] * p[2])]
            }
        }
    }

    /// Starting points for LM: the nonlinear models are tried from several, the best kept.
    fn starts(self, x: &[f64], y: &[f64]) -> Vec<Vec<f64>> {
        let (lo, hi) = min_max(y);
        let (xlo, xhi) = min_max(x);
        let span = (xhi - xlo).max(1e-300);
        match self {
            Model::Sigmoid => {
                // Decreasing from C + B to C; the centre A somewhere over (and around) the data.
                let (first, last) = ends(x, y);
                let (c, b) = if first >= last {
                    (lo, hi - lo)
                } else {
                    (hi, lo - hi)
                };
                (0..=8)
                    .map(|k| vec![xlo - 0.25 * span + 1.5 * span * k as f64 / 8.0, b, c])
                    .collect()
            }
            Model::InverseSqrt => vec![linear_inverse_sqrt(x, y)],
            Model::Exponential => {
                let (_, last) = ends(x, y);
                (1..=6)
                    .map(|k| {
                        let tau = span * k as f64 / 4.0;
                        let (first, _) = ends(x, y);
                        vec![last, (first - last) * (xlo / tau).exp(), tau]
                    })
                    .collect()
            }
        }
    }
}

fn sigmoid(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

fn min_max(v: &[f64]) -> (f64, f64) {
    v.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &y| {
            (a.min(y), b.max(y))
        })
}

/// y at the smallest and at the largest x.
fn ends(x: &[f64], y: &[f64]) -> (f64, f64) {
    let i = (0..x.len()).min_by(|&a, &b| x[a].total_cmp(&x[b])).unwrap();
    let j = (0..x.len()).max_by(|&a, &b| x[a].total_cmp(&x[b])).unwrap();
    (y[i], y[j])
}

/// The closed-form least-squares line y = a + c·t: (a, c), c = 0 where every t is equal.
fn line(t: &[f64], y: &[f64]) -> (f64, f64) {
    let m = t.len() as f64;
    let (mt, my) = (t.iter().sum::<f64>() / m, y.iter().sum::<f64>() / m);
    let stt: f64 = t.iter().map(|v| (v - mt) * (v - mt)).sum();
    let sty: f64 = t.iter().zip(y).map(|(a, b)| (a - mt) * (b - my)).sum();
    let c = if stt > 0.0 { sty / stt } else { 0.0 };
    (my - c * mt, c)
}

/// The closed-form least-squares line y = a + c·t, t = 1/√x.
pub fn linear_inverse_sqrt(x: &[f64], y: &[f64]) -> Vec<f64> {
    let t: Vec<f64> = x.iter().map(|v| 1.0 / v.sqrt()).collect();
    let (a, c) = line(&t, y);
    vec![a, c]
}

/// The least-squares slope of ln y against ln x (the rate y ~ x^slope); None with fewer than
/// two distinct x.
pub fn log_log_slope(x: &[f64], y: &[f64]) -> Option<f64> {
    let lx: Vec<f64> = x.iter().map(|v| v.ln()).collect();
    let distinct = lx.iter().any(|&v| v != lx[0]);
    let ly: Vec<f64> = y.iter().map(|v| v.ln()).collect();
    distinct.then(|| line(&lx, &ly).1)
}

struct Problem<'a> {
    model: Model,
    x: &'a [f64],
    y: &'a [f64],
    p: DVector<f64>,
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, p: &DVector<f64>) {
        self.p.copy_from(p);
    }

    fn params(&self) -> DVector<f64> {
        self.p.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        let p = self.p.as_slice();
        let r = DVector::from_iterator(
            self.x.len(),
            self.x
                .iter()
                .zip(self.y)
                .map(|(&x, &y)| self.model.eval(p, x) - y),
        );
        r.iter().all(|v| v.is_finite()).then_some(r)
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let p = self.p.as_slice();
        let k = p.len();
        let mut j = DMatrix::zeros(self.x.len(), k);
        for (i, &x) in self.x.iter().enumerate() {
            for (c, g) in self.model.gradient(p, x).into_iter().enumerate() {
                j[(i, c)] = g;
            }
        }
        j.iter().all(|v| v.is_finite()).then_some(j)
    }
}

/// Least-squares fit of `model` to (x, y).
pub fn fit(model: Model, x: &[f64], y: &[f64]) -> Result<Fit, FitError> {
    let k = model.names().len();
    if let Some((&a, &b)) = x.iter().zip(y).find(|(a, b)| {
        !a.is_finite() || !b.is_finite() || (model == Model::InverseSqrt && **a <= 0.0)
    }) {
        return Err(FitError::NonFinite { model, x: a, y: b });
    }
    let mut distinct: Vec<f64> = x.to_vec();
    distinct.sort_by(f64::total_cmp);
    distinct.dedup();
    if distinct.len() < k {
        return Err(FitError::TooFewPoints {
            model,
            need: k,
            got: distinct.len(),
        });
    }
    let lm = LevenbergMarquardt::new().with_patience(400);
    let mut best: Option<(f64, Vec<f64>)> = None;
    let mut why = String::from("no start converged");
    for p0 in model.starts(x, y) {
        let problem = Problem {
            model,
            x,
            y,
            p: DVector::from_vec(p0),
        };
        let (done, report) = lm.minimize(problem);
        if !report.termination.was_successful() {
            why = format!("{:?}", report.termination);
            continue;
        }
        let rss = 2.0 * report.objective_function;
        if rss.is_finite() && best.as_ref().is_none_or(|b| rss < b.0) {
            best = Some((rss, done.p.as_slice().to_vec()));
        }
    }
    let (_, params) = best.ok_or(FitError::NoConvergence { model, why })?;
    let residuals: Vec<f64> = x
        .iter()
        .zip(y)
        .map(|(&x, &y)| y - model.eval(&params, x))
        .collect();
    let rss: f64 = residuals.iter().map(|r| r * r).sum();
    let dof = x.len() - k;
    Ok(Fit {
        model,
        errors: standard_errors(model, &params, x, rss, dof),
        params,
        residuals,
        rss,
        dof,
    })
}

/// √diag(s²(JᵀJ)⁻¹); None without degrees of freedom or where JᵀJ is singular.
fn standard_errors(model: Model, p: &[f64], x: &[f64], rss: f64, dof: usize) -> Vec<Option<f64>> {
    let k = p.len();
    let none = vec![None; k];
    if dof == 0 {
        return none;
    }
    let mut jtj = DMatrix::<f64>::zeros(k, k);
    for &xi in x {
        let g = model.gradient(p, xi);
        for a in 0..k {
            for b in 0..k {
                jtj[(a, b)] += g[a] * g[b];
            }
        }
    }
    let Some(cov) = jtj.try_inverse() else {
        return none;
    };
    let s2 = rss / dof as f64;
    (0..k)
        .map(|a| {
            let v = s2 * cov[(a, a)];
            (v.is_finite() && v >= 0.0).then(|| v.sqrt())
        })
        .collect()
}

impl Fit {
    pub fn eval(&self, x: f64) -> f64 {
        self.model.eval(&self.params, x)
    }

    pub fn param(&self, name: &str) -> f64 {
        self.params[self.index(name)]
    }

    pub fn error(&self, name: &str) -> Option<f64> {
        self.errors[self.index(name)]
    }

    fn index(&self, name: &str) -> usize {
        self.model
            .names()
            .iter()
            .position(|n| *n == name)
            .expect("a parameter of this model")
    }
}

/// Which first-peak column of a sweep table the paper's fits read.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum Column {
    FpStdOverMean,
    FpStd,
    FpMeanMinusMin,
    FpMean,
}

impl Column {
    pub fn get(self, r: &Row) -> f64 {
        match self {
            Column::FpStdOverMean => r.fp_std_over_mean,
            Column::FpStd => r.fp_std,
            Column::FpMeanMinusMin => r.fp_mean_minus_min,
            Column::FpMean => r.fp_mean,
        }
    }
}

/// Which rows of a table to fit: one family, potential and method, no noise, converged.
#[derive(Clone, Debug, Default)]
pub struct Selection {
    pub family: Option<String>,
    pub potential: Option<Kind>,
    pub method: Option<Method>,
    /// Only rows with α ≤ this: the sigmoid describes a monotone fall, and past α ≈ 8–10
    /// STD/mean rises again (the paper fits α ≤ 10).
    pub alpha_max: Option<f64>,
}

/// One sigmoid fit of the column against α at one N.
#[derive(Clone, Debug, serde::Serialize)]
pub struct AlphaSigmoid {
    pub n_points: usize,
    #[serde(flatten)]
    pub sigmoid: SigmoidParams,
    /// (f(7) − C)/f(7): how far α = 7 is from α → ∞, relative (the paper: ~0.1 %).
    pub change_at_7: f64,
}

/// column(N; α) = a(α) + c(α)/√N at one α.
#[derive(Clone, Debug, serde::Serialize)]
pub struct NFit {
    pub alpha: f64,
    pub a: f64,
    pub c: f64,
    pub a_err: Option<f64>,
    pub c_err: Option<f64>,
    pub points: usize,
    pub rss: f64,
    /// y − f(x) at each data point, in x order of the table.
    pub residuals: Vec<f64>,
}

#[derive(Clone, Debug, serde::Serialize)]
#[allow(non_snake_case)]
pub struct SigmoidParams {
    pub A: f64,
    pub B: f64,
    pub C: f64,
    pub A_err: Option<f64>,
    pub B_err: Option<f64>,
    pub C_err: Option<f64>,
    pub points: usize,
    pub rss: f64,
    /// y − f(x) at each data point, in x order of the table.
    pub residuals: Vec<f64>,
}

impl From<&Fit> for SigmoidParams {
    fn from(f: &Fit) -> SigmoidParams {
        SigmoidParams {
            A: f.params[0],
            B: f.params[1],
            C: f.params[2],
            A_err: f.errors[0],
            B_err: f.errors[1],
            C_err: f.errors[2],
            points: f.residuals.len(),
            rss: f.rss,
            residuals: f.residuals.clone(),
        }
    }
}

impl SigmoidParams {
    /// (A, B, C) as [`Model::Sigmoid`] takes them.
    pub fn params(&self) -> [f64; 3] {
        [self.A, self.B, self.C]
    }
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct ExponentialParams {
    pub c_inf: f64,
    pub d: f64,
    pub tau: f64,
    pub c_inf_err: Option<f64>,
    pub d_err: Option<f64>,
    pub tau_err: Option<f64>,
    pub points: usize,
    pub rss: f64,
    /// y − f(x) at each data point, in x order of the table.
    pub residuals: Vec<f64>,
}

/// The size of the finite-N effect at α = 7: (column(N) − a(7))/column(N) at the largest N
/// (the paper: ~10 %).
#[derive(Clone, Debug, serde::Serialize)]
pub struct FiniteN {
    pub n_points: usize,
    pub value: f64,
    pub a: f64,
    pub relative: f64,
}

/// Every fit of the paper's Sec. 4.5 on one selection of a sweep table.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PaperFits {
    pub column: Column,
    pub family: String,
    pub potential: Kind,
    pub method: Method,
    pub alpha_sigmoid: Vec<AlphaSigmoid>,
    pub n_fit: Vec<NFit>,
    pub a_sigmoid: Option<SigmoidParams>,
    pub c_exponential: Option<ExponentialParams>,
    pub finite_n_at_7: Option<FiniteN>,
    /// Fits that could not be made, and rows left out, in words.
    pub notes: Vec<String>,
}

/// One value of `selected` when all rows agree, or an error naming the choices.
fn one<T: Clone + PartialEq + std::fmt::Display>(
    rows: &[&Row],
    given: Option<T>,
    get: impl Fn(&Row) -> T,
    flag: &'static str,
) -> Result<T, FitError> {
    if let Some(v) = given {
        return Ok(v);
    }
    let mut seen: Vec<T> = Vec::new();
    for r in rows {
        let v = get(r);
        if !seen.contains(&v) {
            seen.push(v);
        }
    }
    match seen.len() {
        1 => Ok(seen.remove(0)),
        0 => Err(FitError::NoRows(
            "no rows without noise in the table".to_string(),
        )),
        _ => Err(FitError::Ambiguous {
            flag,
            choices: seen
                .iter()
                .map(|v| v.to_string())
                .collect::<Vec<_>>()
                .join(", "),
        }),
    }
}

/// Averages of the column over repeats, keyed by (N, α bits).
fn means(rows: &[&Row], column: Column) -> BTreeMap<(usize, u64), f64> {
    let mut acc: BTreeMap<(usize, u64), (f64, usize)> = BTreeMap::new();
    for r in rows {
        let e = acc.entry((r.n_points, r.alpha.to_bits())).or_default();
        e.0 += column.get(r);
        e.1 += 1;
    }
    acc.into_iter()
        .map(|(k, (s, c))| (k, s / c as f64))
        .collect()
}

/// The paper's fits on a sweep table: per N the sigmoid in α, per α the 1/√N line, then
/// a(α) by the sigmoid and c(α) by the exponential.
pub fn paper_fits(rows: &[Row], column: Column, sel: &Selection) -> Result<PaperFits, FitError> {
    let mut notes = Vec::new();
    let clean: Vec<&Row> = rows
        .iter()
        .filter(|r| r.noise == 0.0 && sel.alpha_max.is_none_or(|m| r.alpha <= m))
        .collect();
    let family = one(&clean, sel.family.clone(), |r| r.family.clone(), "--family")?;
    let potential = one(&clean, sel.potential, |r| r.potential, "--potential")?;
    let method = one(&clean, sel.method, |r| r.method, "--method")?;
    let chosen: Vec<&Row> = clean
        .into_iter()
        .filter(|r| r.family == family && r.potential == potential && r.method == method)
        .collect();
    let unconverged = chosen.iter().filter(|r| r.stop != "converged").count();
    if unconverged > 0 {
        notes.push(format!(
            "{unconverged} rows left out: their run did not converge (stop ≠ converged)"
        ));
    }
    let chosen: Vec<&Row> = chosen
        .into_iter()
        .filter(|r| r.stop == "converged")
        .collect();
    if chosen.is_empty() {
        return Err(FitError::NoRows(format!(
            "no converged rows without noise for {family}, {potential}, {method}"
        )));
    }
    let data = means(&chosen, column);
    let ns: Vec<usize> = data
        .keys()
        .map(|k| k.0)
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    let alphas: Vec<f64> = {
        let mut a: Vec<f64> = data.keys().map(|k| f64::from_bits(k.1)).collect();
        a.sort_by(f64::total_cmp);
        a.dedup();
        a
    };
    let mut alpha_sigmoid = Vec::new();
    for &n in &ns {
        let (x, y): (Vec<f64>, Vec<f64>) = data
            .iter()
            .filter(|(k, _)| k.0 == n)
            .map(|(k, v)| (f64::from_bits(k.1), *v))
            .unzip();
        if x.len() < 3 {
            continue;
        }
        match fit(Model::Sigmoid, &x, &y) {
            Ok(f) => {
                let at7 = f.eval(7.0);
                alpha_sigmoid.push(AlphaSigmoid {
                    n_points: n,
                    change_at_7: (at7 - f.params[2]) / at7,
                    sigmoid: SigmoidParams::from(&f),
                });
            }
            Err(e) => notes.push(format!("N = {n}: {e}")),
        }
    }
    if alpha_sigmoid.is_empty() {
        notes.push("no sigmoid in α: each N needs at least 3 values of α".into());
    }
    // Every α is fitted on the same sizes: STD/mean levels off faster than 1/√N, so a(α)
    // from a longer N range is not comparable with one from a shorter (a zigzag in a(α)).
    let common: BTreeSet<usize> = ns
        .iter()
        .copied()
        .filter(|&n| alphas.iter().all(|a| data.contains_key(&(n, a.to_bits()))))
        .collect();
    let partial: Vec<usize> = ns.iter().copied().filter(|n| !common.contains(n)).collect();
    if !partial.is_empty() {
        notes.push(format!(
            "{} sizes (N = {}…{}) lack some α and are left out of the a + c/√N fits, so every α is fitted on the same {} sizes",
            partial.len(),
            partial[0],
            partial[partial.len() - 1],
            common.len()
        ));
    }
    let mut n_fit = Vec::new();
    for &a in &alphas {
        let (x, y): (Vec<f64>, Vec<f64>) = data
            .iter()
            .filter(|(k, _)| k.1 == a.to_bits() && common.contains(&k.0))
            .map(|(k, v)| (k.0 as f64, *v))
            .unzip();
        if x.len() < 2 {
            continue;
        }
        match fit(Model::InverseSqrt, &x, &y) {
            Ok(f) => n_fit.push(NFit {
                alpha: a,
                a: f.params[0],
                c: f.params[1],
                a_err: f.errors[0],
                c_err: f.errors[1],
                points: x.len(),
                rss: f.rss,
                residuals: f.residuals.clone(),
            }),
            Err(e) => notes.push(format!("α = {a}: {e}")),
        }
    }
    if n_fit.is_empty() {
        notes.push("no 1/√N fit: each α needs at least 2 sizes".into());
    }
    let xs: Vec<f64> = n_fit.iter().map(|f| f.alpha).collect();
    // a(α) and c(α) over α, where there are enough α.
    let mut over_alpha = |model: Model, what: &str, get: fn(&NFit) -> f64| -> Option<Fit> {
        if xs.len() < 3 {
            return None;
        }
        let ys: Vec<f64> = n_fit.iter().map(get).collect();
        fit(model, &xs, &ys)
            .map_err(|e| notes.push(format!("{what}: {e}")))
            .ok()
    };
    let a_sigmoid = over_alpha(Model::Sigmoid, "a(α)", |f| f.a).map(|f| SigmoidParams::from(&f));
    let c_exponential =
        over_alpha(Model::Exponential, "c(α)", |f| f.c).map(|f| ExponentialParams {
            c_inf: f.params[0],
            d: f.params[1],
            tau: f.params[2],
            c_inf_err: f.errors[0],
            d_err: f.errors[1],
            tau_err: f.errors[2],
            points: f.residuals.len(),
            rss: f.rss,
            residuals: f.residuals,
        });
    let finite_n_at_7 = n_fit.iter().find(|f| f.alpha == 7.0).and_then(|f| {
        let (&(n, _), &value) = data
            .iter()
            .filter(|(k, _)| k.1 == 7.0f64.to_bits() && common.contains(&k.0))
            .max_by_key(|(k, _)| k.0)?;
        Some(FiniteN {
            n_points: n,
            value,
            a: f.a,
            relative: (value - f.a) / value,
        })
    });
    Ok(PaperFits {
        column,
        family,
        potential,
        method,
        alpha_sigmoid,
        n_fit,
        a_sigmoid,
        c_exponential,
        finite_n_at_7,
        notes,
    })
}

/// One size outside the fitted range: the measured value against a(α) + c(α)/√N of the
/// fit over the paper's range (extrapolated in N, never refitted).
#[derive(Clone, Debug, serde::Serialize)]
pub struct LargeN {
    pub n_points: usize,
    pub alpha: f64,
    pub measured: f64,
    pub predicted: f64,
    /// (measured − predicted) / measured.
    pub relative: f64,
}

/// The rows of `rows` (converged, no noise, the fit's family/potential/method) at the α
/// of `fits.n_fit`, each against its per-α fit extrapolated to its N.
pub fn large_n_comparison(rows: &[Row], column: Column, fits: &PaperFits) -> Vec<LargeN> {
    let chosen: Vec<&Row> = rows
        .iter()
        .filter(|r| {
            r.noise == 0.0
                && r.stop == "converged"
                && r.family == fits.family
                && r.potential == fits.potential
                && r.method == fits.method
        })
        .collect();
    let data = means(&chosen, column);
    let mut out = Vec::new();
    for (&(n, a_bits), &measured) in &data {
        let alpha = f64::from_bits(a_bits);
        if let Some(f) = fits.n_fit.iter().find(|f| f.alpha == alpha) {
            let predicted = f.a + f.c / (n as f64).sqrt();
            out.push(LargeN {
                n_points: n,
                alpha,
                measured,
                predicted,
                relative: (measured - predicted) / measured,
            });
        }
    }
    out.sort_by(|x, y| {
        x.alpha
            .total_cmp(&y.alpha)
            .then(x.n_points.cmp(&y.n_points))
    });
    out
}

#[cfg(test)]
mod same_sizes_tests {
    use super::*;

    fn row(n: usize, alpha: f64, y: f64) -> Row {
        Row {
            family: "lp".into(),
            m: 1,
            n: Some(1),
            n_points: n,
            potential: Kind::V3,
            alpha,
            r0: 0.1,
            method: Method::Lbfgs,
            backend: "cpu".into(),
            noise: 0.0,
            pre_gd: false,
            repeat: 0,
            seed: 1,
            gtol: 1e-10,
            max_steps: 10_000,
            nu: 1,
            cutoff: "none".into(),
            energy: 1.0,
            rel_grad: 0.0,
            stop: "converged".into(),
            steps: 1,
            seconds: 0.0,
            fp_mean: 1.0,
            fp_min: 1.0,
            fp_max: 1.0,
            fp_mean_minus_min: 0.0,
            fp_std: y,
            fp_std_over_mean: y,
            r: None,
            r_alt: None,
            v5: 12,
            v6: 0,
            v7: 0,
            defects: 12,
            start_fp_mean: 1.0,
            start_fp_min: 1.0,
            start_fp_max: 1.0,
            start_fp_mean_minus_min: 0.0,
            start_fp_std: y,
            start_fp_std_over_mean: y,
            start_r: None,
            case: 0,
            cases: 1,
        }
    }

    /// The regression of issue 20: sizes present at only some α (the large-N sweep) must
    /// not enter those α's a + c/√N fits; they are compared with the extrapolation instead.
    #[test]
    fn every_alpha_is_fitted_on_the_same_sizes() {
        let law = |a: f64, n: usize| 0.04 + 0.001 * a + (0.5 + 0.1 * a) / (n as f64).sqrt();
        let alphas = [1.0, 2.0, 3.0, 4.0, 5.0];
        let mut rows = Vec::new();
        for n in [200, 300, 500, 800, 1200] {
            for &a in &alphas {
                rows.push(row(n, a, law(a, n)));
            }
        }
        // Larger N only at odd α, off the law (STD/mean levels off faster than 1/√N).
        for n in [4000, 9000] {
            for a in [1.0, 3.0, 5.0] {
                rows.push(row(n, a, law(a, n) - 0.002));
            }
        }
        let f = paper_fits(&rows, Column::FpStdOverMean, &Selection::default()).unwrap();
        for nf in &f.n_fit {
            assert_eq!(
                nf.points, 5,
                "α = {}: fitted on the common sizes only",
                nf.alpha
            );
            assert!(
                (nf.a - (0.04 + 0.001 * nf.alpha)).abs() < 1e-9,
                "a({})",
                nf.alpha
            );
        }
        assert!(f
            .notes
            .iter()
            .any(|n| n.contains("left out of the a + c/√N")));
        assert_eq!(f.finite_n_at_7.as_ref().map(|x| x.n_points), None);
        let cmp = large_n_comparison(&rows, Column::FpStdOverMean, &f);
        let big: Vec<&LargeN> = cmp.iter().filter(|l| l.n_points >= 4000).collect();
        assert_eq!(big.len(), 6);
        for l in big {
            assert!((l.predicted - law(l.alpha, l.n_points)).abs() < 1e-9);
            assert!((l.measured - l.predicted + 0.002).abs() < 1e-9);
        }
    }
}
