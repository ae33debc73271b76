//! The paper's fits (Sec. 4.5), by Levenberg–Marquardt (`levenberg-marquardt`), with
//! parameter standard errors from the covariance s²(JᵀJ)⁻¹, s² = RSS/(m − p).
//!
//! - [`Model::Sigmoid`]: f(α) = C + B·[1 − S(α − A)], S(x) = 1/(1 + e^(−x)), no width
//!   parameter; C is the α → ∞ limit and C + B the α → −∞ one.
//! - [`Model::InverseSqrt`]: f(N) = a + c/√N; a is the N → ∞ extrapolation.
//! - [`Model::Exponential`]: f(α) = c∞ + d·e^(−α/τ).

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{DMatrix, DVector, Dyn, Owned};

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

/// The closed-form least-squares line y = a + c·t, t = 1/√x.
pub fn linear_inverse_sqrt(x: &[f64], y: &[f64]) -> Vec<f64> {
    let t: Vec<f64> = x.iter().map(|v| 1.0 / v.sqrt()).collect();
    let m = t.len() as f64;
    let (mt, my) = (t.iter().sum::<f64>() / m, y.iter().sum::<f64>() / m);
    let stt: f64 = t.iter().map(|v| (v - mt) * (v - mt)).sum();
    let sty: f64 = t.iter().zip(y).map(|(a, b)| (a - mt) * (b - my)).sum();
    let c = if stt > 0.0 { sty / stt } else { 0.0 };
    vec![my - c * mt, c]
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
