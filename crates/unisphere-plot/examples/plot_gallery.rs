//! One figure of each kind the paper needs, from synthetic data, as PNG and SVG:
//!
//! `cargo run --release -p unisphere-plot --example plot_gallery -- DIR`
//!
//! (a) distance histograms before/after GD; (b) stacked histograms by pair type; (c) the
//! distance, scalar-product and angle laws of random points; (d) S(ℓ) with an inset and
//! the cap variance; (e) a 4-panel grid vs N; (f) error bars and fitted curves; (g)
//! reference lines. The numbers are made up to look like the paper's; only the drawing is
//! real. (h), the Voronoi spheres, needs the library: its example `voronoi_gallery`.

use std::path::PathBuf;

use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use unisphere_plot::{render_with, Bars, Corner, Figure, Inset, Layer, Mark, Panel, Scale, Series};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = PathBuf::from(
        std::env::args()
            .nth(1)
            .ok_or("usage: plot_gallery DIR (the folder must exist)")?,
    );
    let mut rng = ChaCha8Rng::seed_from_u64(10);
    let figures = [
        ("a_histograms", histograms(&mut rng)),
        ("b_pair_types", pair_types(&mut rng)),
        ("c_random_laws", random_laws(&mut rng)),
        ("d_structure", structure(&mut rng)),
        ("e_vs_n", versus_n(&mut rng)),
        ("f_fits", fits(&mut rng)),
        ("g_stability", stability(&mut rng)),
    ];
    for (name, fig) in &figures {
        for ext in ["png", "svg"] {
            let path = dir.join(format!("{name}.{ext}"));
            render_with(fig, &path, |p, bytes| std::fs::write(p, bytes))?;
            println!("{}", path.display());
        }
    }
    Ok(())
}

/// Counts of `n` normal samples in `bins` equal bins over [lo, hi].
fn hist(
    rng: &mut ChaCha8Rng,
    n: usize,
    mean: f64,
    sd: f64,
    lo: f64,
    hi: f64,
    bins: usize,
) -> Vec<f64> {
    let d = Normal::new(mean, sd).unwrap();
    let mut c = vec![0.0; bins];
    for _ in 0..n {
        let v: f64 = d.sample(rng);
        let k = ((v - lo) / (hi - lo) * bins as f64).floor();
        if k >= 0.0 && (k as usize) < bins {
            c[k as usize] += 1.0;
        }
    }
    c
}

/// (a) The first peak's distances before and after GD: counts, not densities.
fn histograms(rng: &mut ChaCha8Rng) -> Figure {
    let (lo, hi, bins) = (0.06, 0.14, 60);
    let mut panels = Vec::new();
    for (title, n, before_sd) in [
        ("LP(9, 9), N = 2432", 14580, 0.006),
        ("PCS, N = 2000", 11988, 0.009),
    ] {
        let mut p = Panel::new(title, "distance r", "number of pairs");
        p.layers.push(Layer::Histogram {
            bars: vec![
                Bars::uniform(
                    "before GD",
                    lo,
                    hi,
                    hist(rng, n, 0.1, before_sd, lo, hi, bins),
                ),
                Bars::uniform(
                    "after GD (V3, α = 7)",
                    lo,
                    hi,
                    hist(rng, n, 0.1, 0.0025, lo, hi, bins),
                ),
            ],
            stacked: false,
        });
        panels.push(p);
    }
    Figure::new("(a) first-peak distances before and after GD", panels)
}

/// (b) Pair types stacked, over the first peak and over the whole range.
fn pair_types(rng: &mut ChaCha8Rng) -> Figure {
    let mut panels = Vec::new();
    for (title, lo, hi, bins, scale) in [
        ("first peak", 0.07, 0.13, 40, 1.0),
        ("whole range", 0.0, 2.0, 80, 40.0),
    ] {
        let width = (hi - lo) / bins as f64;
        let counts = |rng: &mut ChaCha8Rng, n: usize, sd: f64| -> Vec<f64> {
            if scale > 1.0 {
                // The whole range: the continuum N/2 · r dr plus noise, shares per type.
                (0..bins)
                    .map(|k| {
                        let r = lo + (k as f64 + 0.5) * width;
                        (n as f64 * r / 2.0 * width * (1.0 + 0.05 * rng.random_range(-1.0..1.0)))
                            .round()
                    })
                    .collect()
            } else {
                hist(rng, n, 0.1, sd, lo, hi, bins)
            }
        };
        let mut p = Panel::new(title, "distance r", "number of pairs");
        p.layers.push(Layer::Histogram {
            bars: vec![
                Bars::uniform("normal–normal", lo, hi, counts(rng, 12000, 0.004)),
                Bars::uniform("normal–defect", lo, hi, counts(rng, 1500, 0.007)),
                Bars::uniform("defect–defect", lo, hi, counts(rng, 300, 0.009)),
            ],
            stacked: true,
        });
        panels.push(p);
    }
    Figure::new("(b) distances by pair type (stacked)", panels)
}

/// (c) Random points against the laws r/2, 1/2 and sin θ / 2.
fn random_laws(rng: &mut ChaCha8Rng) -> Figure {
    let n = 3000;
    let pts: Vec<DVec3> = (0..n)
        .map(|_| loop {
            let v = DVec3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            let l = v.length();
            if l > 0.1 && l <= 1.0 {
                break v / l;
            }
        })
        .collect();
    let bins = 50;
    let mut dist = vec![0.0; bins];
    let mut dot = vec![0.0; bins];
    let mut ang = vec![0.0; bins];
    let pairs = (n * (n - 1) / 2) as f64;
    for i in 0..n {
        for j in i + 1..n {
            let c = pts[i].dot(pts[j]).clamp(-1.0, 1.0);
            let r = (pts[i] - pts[j]).length();
            dist[((r / 2.0 * bins as f64) as usize).min(bins - 1)] += 1.0;
            dot[(((c + 1.0) / 2.0 * bins as f64) as usize).min(bins - 1)] += 1.0;
            ang[((c.acos() / std::f64::consts::PI * bins as f64) as usize).min(bins - 1)] += 1.0;
        }
    }
    // Densities so the laws can be drawn on the same axes.
    let density =
        |h: &[f64], width: f64| -> Vec<f64> { h.iter().map(|c| c / (pairs * width)).collect() };
    let centres = |lo: f64, hi: f64| -> Vec<f64> {
        (0..bins)
            .map(|k| lo + (hi - lo) * (k as f64 + 0.5) / bins as f64)
            .collect()
    };
    let law = |lo: f64, hi: f64, f: &dyn Fn(f64) -> f64| -> (Vec<f64>, Vec<f64>) {
        let x: Vec<f64> = (0..=200)
            .map(|k| lo + (hi - lo) * k as f64 / 200.0)
            .collect();
        let y = x.iter().map(|&v| f(v)).collect();
        (x, y)
    };
    let pi = std::f64::consts::PI;
    let mut panels = Vec::new();
    for (title, xl, lo, hi, h, f, name) in [
        (
            "distances",
            "r",
            0.0,
            2.0,
            &dist,
            &(|r: f64| r / 2.0) as &dyn Fn(f64) -> f64,
            "r / 2",
        ),
        (
            "scalar products",
            "cos θ",
            -1.0,
            1.0,
            &dot,
            &|_c: f64| 0.5,
            "1 / 2",
        ),
        (
            "angles",
            "θ",
            0.0,
            pi,
            &ang,
            &|t: f64| t.sin() / 2.0,
            "sin θ / 2",
        ),
    ] {
        let mut p = Panel::new(title, xl, "pair density");
        p.layers.push(Layer::Series(Series::new(
            "random, N = 3000",
            centres(lo, hi),
            density(h, (hi - lo) / bins as f64),
            Mark::Points,
        )));
        let (x, y) = law(lo, hi, f);
        p.layers.push(Layer::Series(
            Series::new(format!("law {name}"), x, y, Mark::Dashed).with_colour(1),
        ));
        panels.push(p);
    }
    let mut fig = Figure::new("(c) random points against the continuum laws", panels);
    fig.columns = 3;
    fig.size = (1500, 480);
    fig
}

/// (d) S(ℓ) log-log with an inset for ℓ ≤ 100 (even ℓ only), and the cap variance.
fn structure(rng: &mut ChaCha8Rng) -> Figure {
    let ell: Vec<f64> = (2..=600).step_by(2).map(|l| l as f64).collect();
    // A uniform set: S(ℓ) ≈ 0 up to ℓ ~ 110, then ≈ 1 (noise on top); random points: ≈ 1.
    let lp: Vec<f64> = ell
        .iter()
        .map(|&l| ((l / 110.0).powi(3).min(1.0) + 2e-6) * (1.0 + 0.3 * rng.random_range(-1.0..1.0)))
        .collect();
    let rnd: Vec<f64> = ell
        .iter()
        .map(|_| 1.0 + 0.15 * rng.random_range(-1.0..1.0))
        .collect();
    let mut s = Panel::new("S(ℓ), N = 2432", "ℓ", "S(ℓ)");
    s.x_scale = Scale::Log;
    s.y_scale = Scale::Log;
    s.layers.push(Layer::Series(
        Series::new("LP after GD", ell.clone(), lp.clone(), Mark::Line).with_colour(0),
    ));
    s.layers.push(Layer::Series(
        Series::new("random", ell.clone(), rnd, Mark::Line).with_colour(1),
    ));
    let mut inset = Panel::new("ℓ ≤ 100", "ℓ", "S(ℓ)");
    inset.y_scale = Scale::Log;
    inset.x_range = Some((0.0, 100.0));
    // Same colour as the main panel's curve; no label, the parent's legend says it.
    inset.layers.push(Layer::Series(
        Series::new("", ell.clone(), lp, Mark::LinePoints).with_colour(0),
    ));
    s.inset = Some(Inset {
        panel: Box::new(inset),
        corner: Corner::LowerRight,
        width: 0.45,
        height: 0.45,
    });
    let theta: Vec<f64> = (1..=90)
        .map(|k| k as f64 * std::f64::consts::PI / 180.0)
        .collect();
    let area: Vec<f64> = theta
        .iter()
        .map(|t| 2.0 * std::f64::consts::PI * (1.0 - t.cos()))
        .collect();
    let n = 2432.0;
    let var_lp: Vec<f64> = theta
        .iter()
        .map(|t| 0.08 * (n * t.sin()).sqrt() * (1.0 + 0.1 * rng.random_range(-1.0..1.0)))
        .collect();
    let var_rnd: Vec<f64> = area
        .iter()
        .map(|a| n * a / (4.0 * std::f64::consts::PI) * (1.0 - a / (4.0 * std::f64::consts::PI)))
        .collect();
    let mut v = Panel::new("cap variance", "cap angle θ (rad)", "σ²(θ)");
    v.y_scale = Scale::Log;
    v.layers.push(Layer::Series(Series::new(
        "LP after GD",
        theta.clone(),
        var_lp.clone(),
        Mark::Line,
    )));
    v.layers.push(Layer::Series(Series::new(
        "random",
        theta.clone(),
        var_rnd.clone(),
        Mark::Dashed,
    )));
    let mut va = Panel::new("cap variance per area", "cap angle θ (rad)", "σ²(θ) / area");
    va.x_scale = Scale::Log;
    va.y_scale = Scale::Log;
    let per = |v: &[f64]| -> Vec<f64> { v.iter().zip(&area).map(|(v, a)| v / a).collect() };
    va.layers.push(Layer::Series(Series::new(
        "LP after GD",
        theta.clone(),
        per(&var_lp),
        Mark::Line,
    )));
    va.layers.push(Layer::Series(Series::new(
        "random",
        theta,
        per(&var_rnd),
        Mark::Dashed,
    )));
    let mut fig = Figure::new("(d) structure factor and cap variance", vec![s, v, va]);
    fig.columns = 3;
    fig.size = (1650, 520);
    fig
}

/// (e) The four first-peak measures vs N for V1–V4 after GD (solid) and the start (dashed).
fn versus_n(rng: &mut ChaCha8Rng) -> Figure {
    let n: Vec<f64> = (0..14).map(|k| 200.0 * 1.22f64.powi(k)).collect();
    let r0 = |n: f64| (16.0 * std::f64::consts::PI / 12f64.sqrt() / n).sqrt();
    let mut panels = vec![
        Panel::new("first-peak mean", "N", "mean r"),
        Panel::new("mean − min", "N", "mean − min"),
        Panel::new("STD", "N", "STD"),
        Panel::new("STD / mean", "N", "STD / mean"),
    ];
    for p in &mut panels {
        p.x_scale = Scale::Log;
        p.y_scale = Scale::Log;
    }
    panels[0].layers.push(Layer::Series(
        Series::new(
            "r₀ = √(16η/N)",
            n.clone(),
            n.iter().map(|&v| r0(v)).collect(),
            Mark::Line,
        )
        .with_colour(6),
    ));
    for (k, name) in ["V1", "V2", "V3", "V4"].iter().enumerate() {
        let q = 1.0 + 0.15 * k as f64;
        let jitter = |rng: &mut ChaCha8Rng| 1.0 + 0.04 * rng.random_range(-1.0..1.0);
        let mean: Vec<f64> = n
            .iter()
            .map(|&v| r0(v) * (0.99 - 0.01 * k as f64))
            .collect();
        let std_after: Vec<f64> = n
            .iter()
            .map(|&v| 0.012 * q * r0(v) * (1.0 + 3.0 / v.sqrt()) * jitter(rng))
            .collect();
        let std_before: Vec<f64> = std_after.iter().map(|s| s * 3.5).collect();
        let mm_after: Vec<f64> = std_after.iter().map(|s| s * 2.8).collect();
        let mm_before: Vec<f64> = std_before.iter().map(|s| s * 2.5).collect();
        let ratio = |s: &[f64]| -> Vec<f64> { s.iter().zip(&mean).map(|(s, m)| s / m).collect() };
        let label = |what: &str| format!("{name} {what}");
        let (after, before) = (label("after"), label("before"));
        let (lab_a, lab_b) = (after.as_str(), before.as_str());
        panels[0].layers.push(Layer::Series(
            Series::new(lab_a, n.clone(), mean.clone(), Mark::LinePoints).with_colour(k),
        ));
        for (p, a, b) in [(1, &mm_after, &mm_before), (2, &std_after, &std_before)] {
            panels[p].layers.push(Layer::Series(
                Series::new(lab_a, n.clone(), a.clone(), Mark::LinePoints).with_colour(k),
            ));
            panels[p].layers.push(Layer::Series(
                Series::new(lab_b, n.clone(), b.clone(), Mark::Dashed).with_colour(k),
            ));
        }
        panels[3].layers.push(Layer::Series(
            Series::new(lab_a, n.clone(), ratio(&std_after), Mark::LinePoints).with_colour(k),
        ));
        panels[3].layers.push(Layer::Series(
            Series::new(lab_b, n.clone(), ratio(&std_before), Mark::Dashed).with_colour(k),
        ));
    }
    // One legend for the grid: the labels stay on panel 3 (STD) only.
    for p in [0, 1, 3] {
        for l in &mut panels[p].layers {
            if let Layer::Series(s) = l {
                if !s.label.starts_with('r') {
                    s.label.clear();
                }
            }
        }
    }
    let mut fig = Figure::new(
        "(e) first-peak measures vs N, α = 7 (solid: after GD, dashed: start)",
        panels,
    );
    fig.size = (1400, 1040);
    fig
}

/// (f) STD/mean vs α with sigmoid fits, and vs 1/√N with linear fits: error bars + curves.
fn fits(rng: &mut ChaCha8Rng) -> Figure {
    let sig = |x: f64| 1.0 / (1.0 + (-x).exp());
    let model = |a: f64, n: f64| 0.02 + 0.45 / n.sqrt() + 0.03 * (1.0 - sig(a - 3.0));
    let alphas: Vec<f64> = (1..=12).map(|a| a as f64).collect();
    let mut vs_alpha = Panel::new("STD/mean vs α", "α", "STD / mean");
    let mut vs_n = Panel::new("STD/mean vs 1/√N", "1/√N", "STD / mean");
    for (k, n) in [500.0, 1000.0, 2000.0, 3000.0].iter().enumerate() {
        let y: Vec<f64> = alphas
            .iter()
            .map(|&a| model(a, *n) * (1.0 + 0.02 * rng.random_range(-1.0..1.0)))
            .collect();
        let e: Vec<f64> = y.iter().map(|v| v * 0.02).collect();
        vs_alpha.layers.push(Layer::Series(
            Series::new(format!("N = {n}"), alphas.clone(), y, Mark::Points)
                .with_err(e)
                .with_colour(k),
        ));
        let fine: Vec<f64> = (0..=110).map(|i| 1.0 + 11.0 * i as f64 / 110.0).collect();
        let fit: Vec<f64> = fine.iter().map(|&a| model(a, *n)).collect();
        vs_alpha.layers.push(Layer::Series(
            Series::new("", fine, fit, Mark::Dashed).with_colour(k),
        ));
    }
    let ns = [300.0, 500.0, 800.0, 1200.0, 2000.0, 3000.0];
    for (k, a) in [1.0, 4.0, 7.0].iter().enumerate() {
        let x: Vec<f64> = ns.iter().map(|n: &f64| 1.0 / n.sqrt()).collect();
        let y: Vec<f64> = ns
            .iter()
            .map(|&n| model(*a, n) * (1.0 + 0.02 * rng.random_range(-1.0..1.0)))
            .collect();
        let e: Vec<f64> = y.iter().map(|v| v * 0.025).collect();
        vs_n.layers.push(Layer::Series(
            Series::new(format!("α = {a}"), x, y, Mark::Points)
                .with_err(e)
                .with_colour(k + 4),
        ));
        let line_x = vec![0.0, 0.06];
        let line_y: Vec<f64> = line_x
            .iter()
            .map(|&s| 0.02 + 0.03 * (1.0 - sig(a - 3.0)) + 0.45 * s)
            .collect();
        vs_n.layers.push(Layer::Series(
            Series::new("", line_x, line_y, Mark::Dashed).with_colour(k + 4),
        ));
    }
    let mut a_panel = Panel::new("a(α) and c(α)", "α", "a(α), c(α)/10");
    let a: Vec<f64> = alphas
        .iter()
        .map(|&al| 0.02 + 0.03 * (1.0 - sig(al - 3.0)))
        .collect();
    let c: Vec<f64> = alphas
        .iter()
        .map(|&al| (0.45 + 0.2 * (-al / 2.0).exp()) / 10.0)
        .collect();
    let ea: Vec<f64> = a.iter().map(|v| v * 0.05).collect();
    let ec: Vec<f64> = c.iter().map(|v| v * 0.05).collect();
    a_panel.layers.push(Layer::Series(
        Series::new("a(α), N → ∞", alphas.clone(), a, Mark::Points)
            .with_err(ea)
            .with_colour(0),
    ));
    a_panel.layers.push(Layer::Series(
        Series::new(
            "sigmoid fit",
            alphas.clone(),
            alphas
                .iter()
                .map(|&al| 0.02 + 0.03 * (1.0 - sig(al - 3.0)))
                .collect(),
            Mark::Dashed,
        )
        .with_colour(0),
    ));
    a_panel.layers.push(Layer::Series(
        Series::new("c(α) / 10", alphas.clone(), c, Mark::Points)
            .with_err(ec)
            .with_colour(1),
    ));
    a_panel.layers.push(Layer::Series(
        Series::new(
            "exponential fit",
            alphas.clone(),
            alphas
                .iter()
                .map(|&al| (0.45 + 0.2 * (-al / 2.0).exp()) / 10.0)
                .collect(),
            Mark::Dashed,
        )
        .with_colour(1),
    ));
    let mut fig = Figure::new("(f) fits", vec![vs_alpha, vs_n, a_panel]);
    fig.columns = 3;
    fig.size = (1650, 520);
    fig
}

/// (g) Stability: perturbed sets before and after GD, the unperturbed values marked.
fn stability(rng: &mut ChaCha8Rng) -> Figure {
    let n: Vec<f64> = [400.0, 700.0, 1000.0, 1500.0, 2000.0, 2500.0, 3000.0].to_vec();
    let mut std_p = Panel::new("STD", "N", "STD");
    let mut ratio_p = Panel::new("STD / mean", "N", "STD / mean");
    let unperturbed_std = 0.0009;
    let unperturbed_ratio = 0.0125;
    let j = |rng: &mut ChaCha8Rng| 1.0 + 0.05 * rng.random_range(-1.0..1.0);
    let before: Vec<f64> = n.iter().map(|_| 0.0045 * j(rng)).collect();
    let after: Vec<f64> = n.iter().map(|_| unperturbed_std * 1.02 * j(rng)).collect();
    std_p.layers.push(Layer::Series(Series::new(
        "perturbed, before GD",
        n.clone(),
        before.clone(),
        Mark::LinePoints,
    )));
    std_p.layers.push(Layer::Series(Series::new(
        "perturbed, after GD",
        n.clone(),
        after.clone(),
        Mark::LinePoints,
    )));
    std_p
        .layers
        .push(Layer::hline(unperturbed_std, "unperturbed"));
    let rb: Vec<f64> = before.iter().map(|v| v / 0.07).collect();
    let ra: Vec<f64> = after.iter().map(|v| v / 0.072).collect();
    ratio_p.layers.push(Layer::Series(Series::new(
        "perturbed, before GD",
        n.clone(),
        rb,
        Mark::LinePoints,
    )));
    ratio_p.layers.push(Layer::Series(Series::new(
        "perturbed, after GD",
        n.clone(),
        ra,
        Mark::LinePoints,
    )));
    ratio_p
        .layers
        .push(Layer::hline(unperturbed_ratio, "unperturbed"));
    ratio_p.y_scale = Scale::Log;
    Figure::new(
        "(g) stability under noise σ = 0.05 r₀ (V3, α = 7)",
        vec![std_p, ratio_p],
    )
}
