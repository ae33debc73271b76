//! STD/mean of the first peak against 1/√N for LP(m,m) minima under V3 α = 7, with the
//! paper's a + c/√N fitted on N ≤ 3002 (its range) and on every size: does the paper's
//! extrapolation hold at large N? Reads a sweep table (`sweep lp … --cutoff auto`):
//!
//! `cargo run --release --example large_n_fit_plot -- TABLE.csv FIGURE.png`
use unisphere::experiments::fit::{self, Model};
use unisphere::experiments::table;
use unisphere::report::plot::{self, Figure, Layer, Mark, Panel, Series};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let rows = table::read(std::path::Path::new(&args[0])).expect("a sweep table");
    let mut pts: Vec<(f64, f64)> = rows
        .iter()
        .map(|r| (r.n_points as f64, r.fp_std_over_mean))
        .collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut p = Panel::new(
        "LP(m,m) minima, V3 α = 7",
        "1/√N",
        "STD/mean of the first peak",
    );
    let x = |n: f64| 1.0 / n.sqrt();
    type Points = Vec<(f64, f64)>;
    let (small, large): (Points, Points) = pts.iter().partition(|p| p.0 <= 3002.0);
    for (label, set, mark) in [
        ("N ≤ 3002 (the paper's range)", &small, Mark::Points),
        ("N > 3002 (cutoff, preconditioned)", &large, Mark::Points),
    ] {
        p.layers.push(Layer::Series(Series::new(
            label,
            set.iter().map(|q| x(q.0)).collect(),
            set.iter().map(|q| q.1).collect(),
            mark,
        )));
    }
    for (label, set) in [("a + c/√N on N ≤ 3002", &small), ("a + c/√N on all", &pts)] {
        let xs: Vec<f64> = set.iter().map(|q| x(q.0)).collect();
        let ys: Vec<f64> = set.iter().map(|q| q.1).collect();
        let f = fit::fit(
            Model::InverseSqrt,
            &set.iter().map(|q| q.0).collect::<Vec<_>>(),
            &ys,
        )
        .expect("a fit");
        let (a, c) = (f.params[0], f.params[1]);
        let top = xs.iter().copied().fold(0.0, f64::max);
        let line: Vec<f64> = (0..=50).map(|k| top * k as f64 / 50.0).collect();
        p.layers.push(Layer::Series(Series::new(
            format!("{label}: a = {a:.5}"),
            line.clone(),
            line.iter().map(|t| a + c * t).collect(),
            Mark::Dashed,
        )));
    }
    let mut fig = Figure::new("Does the 1/√N extrapolation hold?", vec![p]);
    fig.size = (900, 620);
    plot::render(&fig, std::path::Path::new(&args[1])).unwrap();
}
