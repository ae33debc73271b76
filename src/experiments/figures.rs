//! The paper's figures, built from data: each function returns a [`Figure`] (or writes a
//! Voronoi sphere) that `paper` and `plot` render. The data structs are what `paper` stores
//! in data.json.

use super::fit::{Model, PaperFits};
use super::sweep::Row;
use super::Result;
use crate::measure::{self, distances, histogram, structure, voronoi};
use crate::potential::{default_r0, Kind};
use crate::report::plot::{
    Bars, ColourBar, Corner, Figure, Inset, Layer, Mark, Panel, PlotError, Scale, Series,
};
use crate::PointSet;
use glam::DVec3;

/// Bins over [0, 2] (or [0, π], [−1, 1]) of the distance figures.
pub const BINS: usize = 200;
/// Bins over the first peak of the typed histogram.
pub const PEAK_BINS: usize = 30;

/// One set of the distance figures (a)–(c): before, and after an optimization where there
/// was one.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Distances {
    pub name: String,
    pub n: usize,
    /// Points at distance r per point, per bin of [0, 2] (ordered-pair counts / N).
    pub hist_before: Vec<f64>,
    pub hist_after: Option<Vec<f64>>,
    /// The final set by type of pair: whole range and first peak (ordered-pair counts).
    pub types_full: measure::TypedHistogram,
    pub types_peak: measure::TypedHistogram,
    /// Defects of the final set.
    pub defects: usize,
    /// Densities of r, u = cos θ and θ of the first set, `BINS` bins.
    pub density_r: Vec<f64>,
    pub density_u: Vec<f64>,
    pub density_theta: Vec<f64>,
}

fn counts_per_point(pts: &[DVec3]) -> Vec<f64> {
    let none = vec![false; pts.len()];
    let h = histogram::typed_counts(pts, &none, (0.0, 2.0), BINS);
    h.normal_normal
        .iter()
        .map(|&c| c as f64 / pts.len() as f64)
        .collect()
}

/// The data of figures (a)–(c) for `before` and, optionally, its optimized `after`.
pub fn distances(name: &str, before: &PointSet, after: Option<&PointSet>) -> Result<Distances> {
    let last = after.unwrap_or(before);
    let n = last.len();
    if n < 4 {
        return Err(crate::error::Error::TooFewPoints {
            what: "the distance figures (the first peak has 6(N−2) pairs)",
            min: 4,
            got: n,
        }
        .into());
    }
    let vor = voronoi::voronoi(&last.points)?;
    let defect: Vec<bool> = vor.degree.iter().map(|&d| d != 6).collect();
    let sorted = distances::smallest_pairs(&last.points, distances::pairs_needed(n, 0));
    let fp = distances::first_peak(&sorted, n);
    let dens = distances::histograms(&before.points, BINS);
    Ok(Distances {
        name: name.to_string(),
        n,
        hist_before: counts_per_point(&before.points),
        hist_after: after.map(|a| counts_per_point(&a.points)),
        types_full: histogram::typed_counts(&last.points, &defect, (0.0, 2.0), BINS),
        types_peak: histogram::typed_counts(&last.points, &defect, (fp.min, fp.max), PEAK_BINS),
        defects: vor.defects.len(),
        density_r: dens.r,
        density_u: dens.u,
        density_theta: dens.theta,
    })
}

/// The S(ℓ) and cap-variance data of one set (figure d).
#[derive(Clone, Debug, serde::Serialize)]
pub struct Hyper {
    pub name: String,
    pub n: usize,
    pub s: Vec<f64>,
    /// S vanishes at every odd ℓ (an antipodal set, like LP): only even ℓ are drawn.
    pub antipodal: bool,
    pub theta: Vec<f64>,
    pub cap_variance: Vec<f64>,
    pub cap_variance_over_area: Vec<f64>,
}

/// S(ℓ) for ℓ ≤ `lmax` and the Monte Carlo cap variance over `centres` random caps.
pub fn hyper(name: &str, set: &PointSet, lmax: usize, centres: usize) -> Hyper {
    let s = structure::structure_factor(&set.points, lmax);
    let odd_max = s
        .iter()
        .skip(1)
        .step_by(2)
        .fold(0.0f64, |a, &v| a.max(v.abs()));
    let theta = structure::default_angles();
    let (mc, _) = structure::cap_variance_mc(&set.points, &theta, centres, 1);
    let over = theta
        .iter()
        .zip(&mc)
        .map(|(t, v)| v / (2.0 * std::f64::consts::PI * (1.0 - t.cos())))
        .collect();
    Hyper {
        name: name.to_string(),
        n: set.len(),
        antipodal: lmax >= 1 && odd_max < 1e-9,
        s,
        theta,
        cap_variance: mc,
        cap_variance_over_area: over,
    }
}

fn bars_per_point(label: &str, edges: &[f64], counts: &[usize], n: usize) -> Bars {
    Bars::new(
        label,
        edges.to_vec(),
        counts.iter().map(|&c| c as f64 / n as f64).collect(),
    )
}

fn centres(lo: f64, hi: f64, bins: usize) -> Vec<f64> {
    (0..bins)
        .map(|k| lo + (hi - lo) * (k as f64 + 0.5) / bins as f64)
        .collect()
}

fn series_by(
    rows: &[&Row],
    label: String,
    mark: Mark,
    x: impl Fn(&Row) -> f64,
    y: impl Fn(&Row) -> f64,
) -> Series {
    let mut pts: Vec<(f64, f64)> = rows.iter().map(|r| (x(r), y(r))).collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (xs, ys) = pts.into_iter().unzip();
    Series::new(label, xs, ys, mark)
}

fn wide(mut fig: Figure, columns: usize, size: (u32, u32)) -> Figure {
    fig.columns = columns.max(1);
    fig.size = size;
    fig
}

/// (a) Histograms of the number of points at distance r, before and after.
pub fn distance_histograms(sets: &[Distances]) -> Figure {
    let w = 2.0 / BINS as f64;
    let edges: Vec<f64> = (0..=BINS).map(|k| w * k as f64).collect();
    let panels = sets
        .iter()
        .map(|c| {
            let mut p = Panel::new(&c.name, "r", "points at distance r (per point, per bin)");
            let mut bars = vec![Bars::new("before GD", edges.clone(), c.hist_before.clone())];
            if let Some(after) = &c.hist_after {
                bars.push(Bars::new("after GD", edges.clone(), after.clone()));
            }
            p.layers.push(Layer::Histogram {
                bars,
                stacked: false,
            });
            p
        })
        .collect();
    Figure::new("Distances between points", panels)
}

/// (b) Stacked histograms by pair type: the whole range (top) and the first peak (bottom).
pub fn pair_types(sets: &[Distances]) -> Figure {
    let mut panels = Vec::new();
    for (range, peak) in [("whole range", false), ("first peak", true)] {
        for c in sets {
            let h = if peak { &c.types_peak } else { &c.types_full };
            let mut p = Panel::new(
                format!("{} ({range}, {} defects)", c.name, c.defects),
                "r",
                "points per point, per bin",
            );
            p.layers.push(Layer::Histogram {
                bars: vec![
                    bars_per_point("normal–normal", &h.edges, &h.normal_normal, c.n),
                    bars_per_point("normal–defect", &h.edges, &h.normal_defect, c.n),
                    bars_per_point("defect–defect", &h.edges, &h.defect_defect, c.n),
                ],
                stacked: true,
            });
            panels.push(p);
        }
    }
    let cols = sets.len();
    wide(
        Figure::new("Distances by pair type (stacked)", panels),
        cols,
        (500 * cols.max(2) as u32, 1000),
    )
}

/// (c) Densities of distances, scalar products and angles against the random-case laws
/// r/2, 1/2 and sin θ / 2.
pub fn random_laws(sets: &[Distances]) -> Figure {
    type Law = (&'static str, &'static str, f64, f64, fn(f64) -> f64);
    let laws: [Law; 3] = [
        ("distances", "r", 0.0, 2.0, |r| r / 2.0),
        ("scalar products", "u = cos θ", -1.0, 1.0, |_| 0.5),
        ("angles", "θ", 0.0, std::f64::consts::PI, |t| t.sin() / 2.0),
    ];
    let panels = laws
        .iter()
        .enumerate()
        .map(|(k, (title, xl, lo, hi, law))| {
            let x = centres(*lo, *hi, BINS);
            let mut p = Panel::new(*title, *xl, "probability density");
            for c in sets {
                let y = match k {
                    0 => c.density_r.clone(),
                    1 => c.density_u.clone(),
                    _ => c.density_theta.clone(),
                };
                p.layers.push(Layer::Series(Series::new(
                    &c.name,
                    x.clone(),
                    y,
                    Mark::Line,
                )));
            }
            p.layers.push(Layer::Series(Series::new(
                "random",
                x.clone(),
                x.iter().map(|&v| law(v)).collect(),
                Mark::Dashed,
            )));
            p
        })
        .collect();
    wide(
        Figure::new("Against points placed at random", panels),
        3,
        (1800, 600),
    )
}

/// (d) S(ℓ) with an inset for ℓ ≤ 100 (even ℓ only for antipodal sets), the cap variance
/// σ²(θ) and σ²/area.
pub fn hyperuniformity(sets: &[Hyper]) -> Figure {
    let mut sp = Panel::new("structure factor", "ℓ", "S(ℓ)");
    let mut inset = Panel::new("ℓ ≤ 100", "ℓ", "S(ℓ)");
    for (k, h) in sets.iter().enumerate() {
        let (l, s): (Vec<f64>, Vec<f64>) = (1..h.s.len())
            .filter(|l| !h.antipodal || l % 2 == 0)
            .map(|l| (l as f64, h.s[l]))
            .unzip();
        let label = if h.antipodal {
            format!("{} (even ℓ)", h.name)
        } else {
            h.name.clone()
        };
        let (li, si): (Vec<f64>, Vec<f64>) = l
            .iter()
            .zip(&s)
            .filter(|(l, _)| **l <= 100.0)
            .map(|(a, b)| (*a, *b))
            .unzip();
        sp.layers.push(Layer::Series(
            Series::new(&label, l, s, Mark::Line).with_colour(k),
        ));
        // The main legend names the curves; the inset repeats their colours.
        inset.layers.push(Layer::Series(
            Series::new("", li, si, Mark::Line).with_colour(k),
        ));
    }
    sp.layers.push(Layer::HLine {
        y: 1.0,
        label: "S = 1 (random)".into(),
        colour: Some(sets.len()),
    });
    // The y range is the data's (issue 20: head room made it run to twice the peak); the
    // inset sits upper right, over the lower tail, and the legend where no data is.
    sp.inset = Some(Inset {
        corner: Corner::UpperRight,
        width: 0.42,
        height: 0.4,
        ..Inset::new(inset)
    });
    let mut cap = Panel::new("spherical cap variance", "θ (rad)", "σ²(θ)");
    let mut cap_n = Panel::new("normalized by the cap area", "θ (rad)", "σ²(θ) / s(θ)");
    for (k, h) in sets.iter().enumerate() {
        cap.layers.push(Layer::Series(
            Series::new(
                &h.name,
                h.theta.clone(),
                h.cap_variance.clone(),
                Mark::LinePoints,
            )
            .with_colour(k),
        ));
        cap_n.layers.push(Layer::Series(
            Series::new(
                &h.name,
                h.theta.clone(),
                h.cap_variance_over_area.clone(),
                Mark::LinePoints,
            )
            .with_colour(k),
        ));
    }
    wide(
        Figure::new("Hyperuniformity", vec![sp, cap, cap_n]),
        3,
        (1800, 600),
    )
}

type Get = fn(&Row) -> f64;

/// (e) First-peak mean (with r0), mean − min, STD and STD/mean vs N under one potential,
/// before (the start) and after GD, a series per α. None without rows of that potential.
pub fn first_peak_vs_n(rows: &[Row], kind: Kind) -> Option<Figure> {
    let rows: Vec<&Row> = rows.iter().filter(|r| r.potential == kind).collect();
    let mut alphas: Vec<f64> = rows.iter().map(|r| r.alpha).collect();
    alphas.sort_by(f64::total_cmp);
    alphas.dedup();
    let a0 = *alphas.first()?;
    let first: Vec<&Row> = rows.iter().copied().filter(|r| r.alpha == a0).collect();
    let measures: [(&str, Get, Get, Scale); 4] = [
        ("mean", |r| r.fp_mean, |r| r.start_fp_mean, Scale::Log),
        (
            "mean − min",
            |r| r.fp_mean_minus_min,
            |r| r.start_fp_mean_minus_min,
            Scale::Log,
        ),
        ("STD", |r| r.fp_std, |r| r.start_fp_std, Scale::Log),
        (
            "STD/mean",
            |r| r.fp_std_over_mean,
            |r| r.start_fp_std_over_mean,
            Scale::Linear,
        ),
    ];
    let n_of = |r: &Row| r.n_points as f64;
    let panels = measures
        .iter()
        .map(|(name, after, before, yscale)| {
            let mut p = Panel::new(format!("first-peak {name}"), "N", *name);
            p.x_scale = Scale::Log;
            p.y_scale = *yscale;
            // The start in black, apart from the α series (which past the palette's size
            // are coloured by α, with a colour bar).
            p.layers.push(Layer::Series(
                series_by(
                    &first,
                    "start, before GD".into(),
                    Mark::LinePoints,
                    n_of,
                    before,
                )
                .with_colour(BLACK_SLOT),
            ));
            let shaded = alphas.len() > MAX_LEGEND_SERIES;
            let bar = ColourBar {
                label: format!("{kind} α"),
                lo: alphas[0],
                hi: alphas[alphas.len() - 1],
                scale: Scale::Linear,
            };
            for (k, &a) in alphas.iter().enumerate() {
                let sel: Vec<&Row> = rows.iter().copied().filter(|r| r.alpha == a).collect();
                let sr = series_by(&sel, format!("{kind} α={a}"), Mark::LinePoints, n_of, after);
                p.layers.push(Layer::Series(if shaded {
                    sr.with_colour(k).with_shade(bar.shade(a))
                } else {
                    sr
                }));
            }
            if shaded {
                p.colour_bar = Some(bar);
            }
            if *name == "mean" {
                let (ns, r0): (Vec<f64>, Vec<f64>) = first
                    .iter()
                    .map(|r| (r.n_points as f64, default_r0(r.n_points)))
                    .unzip();
                p.layers.push(Layer::Series(
                    Series::new("r0 = √(16η/N)", ns, r0, Mark::Dashed).with_colour(GREY_SLOT),
                ));
            }
            p
        })
        .collect();
    Some(Figure::new(format!("First peak vs N, {kind}"), panels))
}

/// More series than this in one panel are coloured on the continuous map with a colour
/// bar (the palette has 10 colours).
const MAX_LEGEND_SERIES: usize = 9;
/// Palette slots of black and grey (`report::plot`'s Okabe–Ito order).
const BLACK_SLOT: usize = 6;
const GREY_SLOT: usize = 8;

fn grid(lo: f64, hi: f64) -> Vec<f64> {
    (0..=100)
        .map(|k| lo + (hi - lo) * k as f64 / 100.0)
        .collect()
}

/// (f) STD/mean vs α with the sigmoid fits and the N → ∞ curve; vs 1/√N with the linear
/// fits; a(α) and c(α) with their sigmoid and exponential fits.
pub fn extrapolation(rows: &[Row], f: &PaperFits) -> Figure {
    let fit_max = f.n_fit.iter().map(|n| n.alpha).fold(f64::NAN, f64::max);
    let fitted_n: Vec<usize> = f.alpha_sigmoid.iter().map(|s| s.n_points).collect();
    let mut ns: Vec<usize> = rows.iter().map(|r| r.n_points).collect();
    ns.sort();
    ns.dedup();
    let mut pa = Panel::new("STD/mean vs α, sigmoid fits", "α", "STD/mean");
    // Past the palette's size the N are told apart by a colour bar, not a legend.
    let by_n = ColourBar {
        label: "N".into(),
        lo: *ns.first().unwrap_or(&1) as f64,
        hi: *ns.last().unwrap_or(&1) as f64,
        scale: Scale::Log,
    };
    let shaded = ns.len() > MAX_LEGEND_SERIES;
    let tint = |sr: Series, n: usize, k: usize| {
        if shaded {
            sr.with_colour(k).with_shade(by_n.shade(n as f64))
        } else {
            sr.with_colour(k)
        }
    };
    for (k, &n) in ns.iter().enumerate() {
        let sel: Vec<&Row> = rows.iter().filter(|r| r.n_points == n).collect();
        let (inside, outside): (Vec<&Row>, Vec<&Row>) = sel
            .iter()
            .partition(|r| fit_max.is_nan() || r.alpha <= fit_max);
        let label = format!("N={n}");
        pa.layers.push(Layer::Series(tint(
            series_by(
                &inside,
                label,
                Mark::Points,
                |r| r.alpha,
                |r| r.fp_std_over_mean,
            ),
            n,
            k,
        )));
        if !outside.is_empty() {
            // α past the fit range: hollow-looking crosses in grey, apart from the fits.
            pa.layers.push(Layer::Series(
                series_by(
                    &outside,
                    String::new(),
                    Mark::Points,
                    |r| r.alpha,
                    |r| r.fp_std_over_mean,
                )
                .with_colour(GREY_SLOT),
            ));
        }
        if let Some(s) = f.alpha_sigmoid.iter().find(|s| s.n_points == n) {
            let (lo, hi) = min_max(inside.iter().map(|r| r.alpha));
            let xs = grid(lo, hi);
            let ys = xs
                .iter()
                .map(|&x| Model::Sigmoid.eval(&s.sigmoid.params(), x))
                .collect();
            pa.layers.push(Layer::Series(tint(
                Series::new("", xs, ys, Mark::Dashed),
                n,
                k,
            )));
        }
    }
    if rows.iter().any(|r| r.alpha > fit_max) {
        let ys: Vec<f64> = rows.iter().map(|r| r.fp_std_over_mean).collect();
        let (lo, hi) = min_max(ys.into_iter());
        pa.layers.push(Layer::Series(
            Series::new(
                format!("fit range α ≤ {fit_max} (grey: outside)"),
                vec![fit_max, fit_max],
                vec![lo, hi],
                Mark::Dashed,
            )
            .with_colour(GREY_SLOT),
        ));
    }
    if shaded {
        pa.colour_bar = Some(by_n.clone());
    }
    let (alo, _) = min_max(rows.iter().map(|r| r.alpha));
    if let Some(a) = &f.a_sigmoid {
        let xs = grid(alo, fit_max);
        let ys = xs
            .iter()
            .map(|&x| Model::Sigmoid.eval(&a.params(), x))
            .collect();
        pa.layers.push(Layer::Series(
            Series::new("N → ∞", xs, ys, Mark::Line).with_colour(BLACK_SLOT),
        ));
    }
    let mut pn = Panel::new("STD/mean vs 1/√N, linear fits", "1/√N", "STD/mean");
    let inv = |r: &Row| 1.0 / (r.n_points as f64).sqrt();
    let by_alpha = ColourBar {
        label: "α".into(),
        lo: f.n_fit.first().map_or(0.0, |n| n.alpha),
        hi: f.n_fit.last().map_or(1.0, |n| n.alpha),
        scale: Scale::Linear,
    };
    let shaded_a = f.n_fit.len() > MAX_LEGEND_SERIES;
    for (slot, nf) in f.n_fit.iter().enumerate() {
        let tint = |sr: Series| {
            if shaded_a {
                sr.with_colour(slot).with_shade(by_alpha.shade(nf.alpha))
            } else {
                sr.with_colour(slot)
            }
        };
        let sel: Vec<&Row> = rows.iter().filter(|r| r.alpha == nf.alpha).collect();
        let (fitted, extra): (Vec<&Row>, Vec<&Row>) = sel
            .iter()
            .partition(|r| fitted_n.is_empty() || fitted_n.contains(&r.n_points));
        pn.layers.push(Layer::Series(tint(series_by(
            &fitted,
            format!("α={}", nf.alpha),
            Mark::Points,
            inv,
            |r| r.fp_std_over_mean,
        ))));
        if !extra.is_empty() {
            // Sizes outside the fit (the large-N comparison): grey, against the line.
            pn.layers.push(Layer::Series(
                series_by(
                    &extra,
                    "larger N, not fitted".into(),
                    Mark::Points,
                    inv,
                    |r| r.fp_std_over_mean,
                )
                .with_colour(GREY_SLOT),
            ));
        }
        let xmax = sel.iter().map(|r| inv(r)).fold(0.0, f64::max);
        pn.layers.push(Layer::Series(tint(Series::new(
            "",
            vec![0.0, xmax],
            vec![nf.a, nf.a + nf.c * xmax],
            Mark::Dashed,
        ))));
    }
    if shaded_a {
        pn.colour_bar = Some(by_alpha);
    }
    let xs: Vec<f64> = f.n_fit.iter().map(|n| n.alpha).collect();
    let err = |e: Option<f64>| e.unwrap_or(0.0);
    let mut pa_inf = Panel::new("STD/mean(∞; α), sigmoid fit", "α", "a(α)");
    pa_inf.layers.push(Layer::Series(
        Series::new(
            "a(α)",
            xs.clone(),
            f.n_fit.iter().map(|n| n.a).collect(),
            Mark::Points,
        )
        .with_err(f.n_fit.iter().map(|n| err(n.a_err)).collect()),
    ));
    let mut pc = Panel::new("c(α), exponential fit", "α", "c(α)");
    pc.layers.push(Layer::Series(
        Series::new(
            "c(α)",
            xs.clone(),
            f.n_fit.iter().map(|n| n.c).collect(),
            Mark::Points,
        )
        .with_err(f.n_fit.iter().map(|n| err(n.c_err)).collect()),
    ));
    let (lo, hi) = min_max(xs.iter().copied());
    let g = grid(lo, hi);
    if let Some(a) = &f.a_sigmoid {
        let ys = g
            .iter()
            .map(|&x| Model::Sigmoid.eval(&a.params(), x))
            .collect();
        pa_inf.layers.push(Layer::Series(Series::new(
            "sigmoid fit",
            g.clone(),
            ys,
            Mark::Dashed,
        )));
    }
    if let Some(c) = &f.c_exponential {
        let ys = g
            .iter()
            .map(|&x| Model::Exponential.eval(&[c.c_inf, c.d, c.tau], x))
            .collect();
        pc.layers.push(Layer::Series(Series::new(
            "exponential fit",
            g.clone(),
            ys,
            Mark::Dashed,
        )));
    }
    wide(
        Figure::new(
            format!("The α → ∞ and N → ∞ extrapolations ({})", f.potential),
            vec![pa, pn, pa_inf, pc],
        ),
        2,
        (1600, 1200),
    )
}

fn min_max(v: impl Iterator<Item = f64>) -> (f64, f64) {
    v.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    })
}

/// (g) STD and STD/mean vs N for perturbed sets before and after GD, with the unperturbed
/// values (`clean`: noise-free rows of the same sweep grid).
pub fn stability(noise: &[Row], clean: &[Row], alphas: &[f64]) -> Figure {
    let mut panels = Vec::new();
    let n_of = |r: &Row| r.n_points as f64;
    let measures: [(&str, Get, Get); 2] = [
        ("STD", |r| r.fp_std, |r| r.start_fp_std),
        (
            "STD/mean",
            |r| r.fp_std_over_mean,
            |r| r.start_fp_std_over_mean,
        ),
    ];
    for (name, after, before) in measures {
        let s = noise.first().map_or(0.0, |r| r.noise);
        let mut p = Panel::new(format!("{name} with noise {s}·r0"), "N", name);
        p.x_scale = Scale::Log;
        p.y_scale = Scale::Log;
        for (k, &a) in alphas.iter().enumerate() {
            let sel: Vec<&Row> = noise.iter().filter(|r| r.alpha == a).collect();
            let un: Vec<&Row> = clean.iter().filter(|r| r.alpha == a).collect();
            let slot = 3 * k;
            p.layers.push(Layer::Series(
                series_by(
                    &sel,
                    format!("α={a}: perturbed, before GD"),
                    Mark::Points,
                    n_of,
                    before,
                )
                .with_colour(slot),
            ));
            p.layers.push(Layer::Series(
                series_by(
                    &sel,
                    format!("α={a}: perturbed, after GD"),
                    Mark::Points,
                    n_of,
                    after,
                )
                .with_colour(slot + 1),
            ));
            p.layers.push(Layer::Series(
                series_by(
                    &un,
                    format!("α={a}: unperturbed, after GD"),
                    Mark::Line,
                    n_of,
                    after,
                )
                .with_colour(slot + 2),
            ));
        }
        if let Some(&a0) = alphas.first() {
            let start: Vec<&Row> = clean.iter().filter(|r| r.alpha == a0).collect();
            p.layers.push(Layer::Series(series_by(
                &start,
                "start (no noise, no GD)".into(),
                Mark::Dashed,
                n_of,
                before,
            )));
        }
        panels.push(p);
    }
    wide(Figure::new("Stability under noise", panels), 2, (1600, 700))
}

/// Any two numeric columns of a sweep table, a series per value of `by` (e.g. alpha).
pub fn table(
    rows: &[Row],
    (x, y): (&str, &str),
    by: Option<&str>,
    (log_x, log_y): (bool, bool),
) -> std::result::Result<Figure, PlotError> {
    let values: Vec<serde_json::Map<String, serde_json::Value>> = rows
        .iter()
        .map(|r| match serde_json::to_value(r) {
            Ok(serde_json::Value::Object(m)) => m,
            _ => unreachable!("a row serializes to an object"),
        })
        .collect();
    let columns = super::table::COLUMNS.join(", ");
    let num = |m: &serde_json::Map<String, serde_json::Value>,
               c: &str|
     -> std::result::Result<f64, PlotError> {
        match m.get(c) {
            Some(v) => Ok(v.as_f64().unwrap_or(f64::NAN)),
            None => Err(PlotError::NoColumn {
                column: c.into(),
                columns: columns.clone(),
            }),
        }
    };
    let key = |m: &serde_json::Map<String, serde_json::Value>| -> String {
        by.and_then(|b| m.get(b))
            .map(|v| match v {
                serde_json::Value::String(s) => s.clone(),
                other => other.to_string(),
            })
            .unwrap_or_default()
    };
    if let Some(b) = by {
        if !super::table::COLUMNS.contains(&b) {
            return Err(PlotError::NoColumn {
                column: b.into(),
                columns,
            });
        }
    }
    let mut groups: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for m in &values {
        let (k, p) = (key(m), (num(m, x)?, num(m, y)?));
        match groups.iter_mut().find(|g| g.0 == k) {
            Some(g) => g.1.push(p),
            None => groups.push((k, vec![p])),
        }
    }
    // Numeric groups in numeric order, names in the table's order.
    groups.sort_by(|a, b| match (a.0.parse::<f64>(), b.0.parse::<f64>()) {
        (Ok(p), Ok(q)) => p.total_cmp(&q),
        _ => std::cmp::Ordering::Equal,
    });
    let mut panel = Panel::new(format!("{y} vs {x}"), x, y);
    panel.x_scale = if log_x { Scale::Log } else { Scale::Linear };
    panel.y_scale = if log_y { Scale::Log } else { Scale::Linear };
    for (k, mut pts) in groups {
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (xs, ys) = pts.into_iter().unzip();
        let label = match by {
            Some(b) => format!("{b} = {k}"),
            None => y.to_string(),
        };
        panel
            .layers
            .push(Layer::Series(Series::new(label, xs, ys, Mark::LinePoints)));
    }
    Ok(Figure::new("", vec![panel]))
}

/// One set's quadrature measures (the QMC figure's data): wce in H^{3/2} and the L2 cap
/// discrepancy (Stolarsky: D = wce/2), with the covering radius and mesh ratio.
#[derive(Clone, Debug, serde::Serialize)]
pub struct QmcPoint {
    pub family: String,
    pub n: usize,
    pub wce: f64,
    pub wce_squared_rounding_bound: f64,
    pub cap_discrepancy_l2: f64,
    pub covering_angle_deg: f64,
    pub mesh_ratio: f64,
}

/// The QMC measures of `set` (all pairs, O(N²): the distance sums in f64).
pub fn qmc_point(family: &str, set: &PointSet) -> Result<QmcPoint> {
    let r = measure::measure(
        set,
        &measure::Options {
            energies: Some(false),
            qmc: Some(true),
            ..Default::default()
        },
    )?;
    let w = r.wce[0];
    Ok(QmcPoint {
        family: family.to_string(),
        n: set.len(),
        wce: w.value,
        wce_squared_rounding_bound: w.squared_rounding_bound,
        cap_discrepancy_l2: r.cap_discrepancy_l2.unwrap_or(f64::NAN),
        covering_angle_deg: r.covering_radius.map_or(f64::NAN, |h| h.angle_deg),
        mesh_ratio: r.mesh_ratio.unwrap_or(f64::NAN),
    })
}

/// The least-squares slope of log y against log N for each family (the rate wce ~ N^slope).
pub fn qmc_slopes(points: &[QmcPoint]) -> Vec<(String, f64)> {
    let mut families: Vec<&str> = Vec::new();
    for p in points {
        if !families.contains(&p.family.as_str()) {
            families.push(&p.family);
        }
    }
    families
        .into_iter()
        .filter_map(|f| {
            let (x, y): (Vec<f64>, Vec<f64>) = points
                .iter()
                .filter(|p| p.family == f && p.wce > 0.0)
                .map(|p| (p.n as f64, p.wce))
                .unzip();
            if x.is_empty() {
                return None;
            }
            super::fit::log_log_slope(&x, &y).map(|s| (f.to_string(), s))
        })
        .collect()
}

/// wce in H^{3/2} and the L2 cap discrepancy against N, log-log, a series per family, with
/// the rates drawn in: N^(−3/4) (optimal in H^{3/2}: QMC designs follow it) through the
/// first point of the family that falls fastest, and √(4/(3N)), the root-mean-square wce of
/// i.i.d. random points (E[wce²] = (4/3)/N exactly).
pub fn qmc_vs_n(points: &[QmcPoint]) -> Figure {
    let mut families: Vec<&str> = Vec::new();
    for p in points {
        if !families.contains(&p.family.as_str()) {
            families.push(&p.family);
        }
    }
    let (lo, hi) = min_max(points.iter().map(|p| p.n as f64));
    let ns: Vec<f64> = (0..=20)
        .map(|k| lo * (hi / lo).powf(k as f64 / 20.0))
        .collect();
    let slopes = qmc_slopes(points);
    let fastest = slopes
        .iter()
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|s| s.0.clone());
    let anchor = fastest.and_then(|f| {
        points
            .iter()
            .filter(|p| p.family == f)
            .min_by_key(|p| p.n)
            .map(|p| (p.n as f64, p.wce))
    });
    let panel = |title: &str, y: &str, get: fn(&QmcPoint) -> f64, factor: f64| {
        let mut p = Panel::new(title, "N", y);
        p.x_scale = Scale::Log;
        p.y_scale = Scale::Log;
        for (k, f) in families.iter().enumerate() {
            let mut sel: Vec<&QmcPoint> = points.iter().filter(|q| q.family == *f).collect();
            sel.sort_by_key(|q| q.n);
            let (x, v): (Vec<f64>, Vec<f64>) = sel.iter().map(|q| (q.n as f64, get(q))).unzip();
            p.layers.push(Layer::Series(
                Series::new(*f, x, v, Mark::LinePoints).with_colour(k),
            ));
        }
        if let Some((n0, w0)) = anchor {
            let y: Vec<f64> = ns
                .iter()
                .map(|n| factor * w0 * (n / n0).powf(-0.75))
                .collect();
            p.layers.push(Layer::Series(
                Series::new("∝ N^(−3/4) (QMC designs)", ns.clone(), y, Mark::Dashed)
                    .with_colour(families.len()),
            ));
        }
        let y: Vec<f64> = ns
            .iter()
            .map(|n| factor * (4.0 / (3.0 * n)).sqrt())
            .collect();
        p.layers.push(Layer::Series(
            Series::new("√(4/(3N)) (random, RMS)", ns.clone(), y, Mark::Dashed)
                .with_colour(families.len() + 1),
        ));
        // The data's range (and the random rate's start); the legend goes where the measured
        // placement finds room, not into head room grown for it (that squeezed the curves
        // into the lower half).
        let (y0, y1) = min_max(
            points
                .iter()
                .map(get)
                .chain([factor * (4.0 / (3.0 * lo)).sqrt()])
                .filter(|v| *v > 0.0),
        );
        p.y_range = Some((y0 / 1.3, y1 * 1.3));
        p
    };
    wide(
        Figure::new(
            "Which families are QMC designs: worst-case error and cap discrepancy vs N",
            vec![
                panel(
                    "worst-case error in H^3/2 (distance kernel)",
                    "wce",
                    |q| q.wce,
                    1.0,
                ),
                panel(
                    "L2 spherical-cap discrepancy (Stolarsky)",
                    "D",
                    |q| q.cap_discrepancy_l2,
                    0.5,
                ),
            ],
        ),
        2,
        (1600, 800),
    )
}
