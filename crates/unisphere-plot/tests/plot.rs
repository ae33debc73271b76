//! The figure engine: every figure kind the paper needs renders to valid PNG and SVG; the
//! pixels land where the axes say; odd data never panic; bad input gives clear errors. (The
//! library's tests/plot.rs holds the Voronoi sphere's and the atomic writes'.)

mod common;

use std::path::Path;

use common::{assert_no_temp_files, close, decode_png, parse_svg, rng};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use unisphere_plot::{
    png, render_bytes, render_with, Bars, Corner, Figure, Format, Inset, Layer, Mark, Panel,
    PlotError, Scale, Series,
};

/// Draws `fig` into `path`, written in place (the library's `render` writes atomically).
fn render(fig: &Figure, path: &Path) -> Result<(), PlotError> {
    render_with(fig, path, |p, bytes| std::fs::write(p, bytes))
}

/// Renders `fig` to both formats in `dir` and checks the files; returns the PNG's pixels.
fn check_both(fig: &Figure, dir: &Path, name: &str, texts: &[&str]) -> Vec<[u8; 3]> {
    let png_path = dir.join(format!("{name}.png"));
    render(fig, &png_path).unwrap_or_else(|e| panic!("{name}.png: {e}"));
    let bytes = std::fs::read(&png_path).unwrap();
    let (w, h, px) = decode_png(&bytes);
    assert_eq!((w, h), fig.size, "{name}.png has the requested size");
    let svg_path = dir.join(format!("{name}.svg"));
    render(fig, &svg_path).unwrap_or_else(|e| panic!("{name}.svg: {e}"));
    let (sw, sh, all) = parse_svg(&std::fs::read(&svg_path).unwrap());
    assert_eq!((sw, sh), (fig.size.0.to_string(), fig.size.1.to_string()));
    for t in texts {
        assert!(all.contains(t), "{name}.svg lacks the text {t:?}");
    }
    assert_no_temp_files(dir);
    px
}

fn counts(rng: &mut ChaCha8Rng, n: usize, bins: usize) -> Vec<f64> {
    (0..bins)
        .map(|k| {
            let x = (k as f64 + 0.5) / bins as f64 - 0.5;
            (n as f64 * (-x * x * 40.0).exp() * rng.random_range(0.9..1.1)).round()
        })
        .collect()
}

fn lin(n: usize, lo: f64, hi: f64) -> Vec<f64> {
    (0..n)
        .map(|k| lo + (hi - lo) * k as f64 / (n - 1) as f64)
        .collect()
}

#[test]
fn every_figure_kind_renders_to_png_and_svg() {
    let dir = tempfile::tempdir().unwrap();
    let mut r = rng(1);

    // (a) before/after histograms.
    let mut a = Panel::new("first peak", "distance r", "number of pairs");
    a.layers.push(Layer::Histogram {
        bars: vec![
            Bars::uniform("before GD", 0.06, 0.14, counts(&mut r, 500, 40)),
            Bars::uniform("after GD", 0.06, 0.14, counts(&mut r, 1500, 40)),
        ],
        stacked: false,
    });
    check_both(
        &Figure::new("(a)", vec![a]),
        dir.path(),
        "a",
        &["distance r", "number of pairs", "before GD", "after GD"],
    );

    // (b) stacked by pair type.
    let mut b = Panel::new("pair types", "distance r", "pairs");
    b.layers.push(Layer::Histogram {
        bars: ["normal–normal", "normal–defect", "defect–defect"]
            .iter()
            .map(|l| Bars::uniform(*l, 0.0, 2.0, counts(&mut r, 300, 60)))
            .collect(),
        stacked: true,
    });
    check_both(
        &Figure::new("(b)", vec![b]),
        dir.path(),
        "b",
        &["pairs", "normal–defect"],
    );

    // (c) lines against reference laws.
    let x = lin(50, 0.0, 2.0);
    let mut c = Panel::new("distances", "r", "density");
    c.layers.push(Layer::Series(Series::new(
        "random",
        x.clone(),
        x.iter().map(|r| r / 2.0 + 0.01).collect(),
        Mark::Points,
    )));
    c.layers.push(Layer::Series(Series::new(
        "r / 2",
        x.clone(),
        x.iter().map(|r| r / 2.0).collect(),
        Mark::Dashed,
    )));
    check_both(
        &Figure::new("(c)", vec![c]),
        dir.path(),
        "c",
        &["density", "r / 2"],
    );

    // (d) S(ℓ) log-log with an inset, and the cap variance.
    let ell: Vec<f64> = (2..=400).step_by(2).map(|l| l as f64).collect();
    let s: Vec<f64> = ell
        .iter()
        .map(|l| (l / 100.0f64).powi(3).min(1.0))
        .collect();
    let mut d = Panel::new("S(ℓ)", "ℓ", "S(ℓ)");
    d.x_scale = Scale::Log;
    d.y_scale = Scale::Log;
    d.layers.push(Layer::Series(Series::new(
        "after GD",
        ell.clone(),
        s.clone(),
        Mark::Line,
    )));
    let mut inset = Panel::new("ℓ ≤ 100", "inset ℓ", "");
    inset.x_range = Some((0.0, 100.0));
    inset.y_scale = Scale::Log;
    inset.layers.push(Layer::Series(Series::new(
        "",
        ell.clone(),
        s,
        Mark::LinePoints,
    )));
    d.inset = Some(Inset {
        corner: Corner::LowerRight,
        ..Inset::new(inset)
    });
    let theta = lin(40, 0.05, 1.5);
    let mut v = Panel::new("cap variance", "θ", "σ²(θ)");
    v.y_scale = Scale::Log;
    v.layers.push(Layer::Series(Series::new(
        "σ²",
        theta.clone(),
        theta.iter().map(|t| 10.0 * t.sin()).collect(),
        Mark::Line,
    )));
    check_both(
        &Figure::new("(d)", vec![d, v]),
        dir.path(),
        "d",
        &["S(ℓ)", "inset ℓ", "ℓ ≤ 100", "σ²(θ)"],
    );

    // (e) a 4-panel grid vs N, several series each.
    let n = lin(8, 200.0, 3000.0);
    let panels: Vec<Panel> = ["mean", "mean − min", "STD", "STD/mean"]
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let mut p = Panel::new(*t, "N", format!("y{i}"));
            p.x_scale = Scale::Log;
            for k in 0..4 {
                p.layers.push(Layer::Series(Series::new(
                    format!("V{}", k + 1),
                    n.clone(),
                    n.iter()
                        .map(|v| (1.0 + k as f64) / v.sqrt() + i as f64)
                        .collect(),
                    Mark::LinePoints,
                )));
            }
            p
        })
        .collect();
    let e = Figure::new("(e)", panels);
    assert_eq!(e.columns, 2);
    check_both(&e, dir.path(), "e", &["y0", "y3", "V4", "N"]);

    // (f) points with error bars and fitted curves.
    let alpha = lin(12, 1.0, 12.0);
    let y: Vec<f64> = alpha
        .iter()
        .map(|a| 0.02 + 0.03 / (1.0 + (a - 3.0f64).exp()))
        .collect();
    let mut f = Panel::new("STD/mean vs α", "α", "STD / mean");
    f.layers.push(Layer::Series(
        Series::new("N = 1000", alpha.clone(), y.clone(), Mark::Points)
            .with_err(y.iter().map(|v| v * 0.05).collect()),
    ));
    f.layers.push(Layer::Series(Series::new(
        "sigmoid fit",
        alpha,
        y,
        Mark::Dashed,
    )));
    check_both(
        &Figure::new("(f)", vec![f]),
        dir.path(),
        "f",
        &["STD / mean", "sigmoid fit"],
    );

    // (g) reference lines.
    let mut g = Panel::new("stability", "N", "STD");
    g.layers.push(Layer::Series(Series::new(
        "perturbed",
        n.clone(),
        n.iter().map(|_| 0.004).collect(),
        Mark::LinePoints,
    )));
    g.layers.push(Layer::hline(0.001, "unperturbed"));
    check_both(
        &Figure::new("(g)", vec![g]),
        dir.path(),
        "g",
        &["unperturbed", "STD"],
    );
    assert_no_temp_files(dir.path());
}

/// The RGB of palette slot 0 (blue) at `alpha` over white.
fn blue_over_white(alpha: f64) -> [u8; 3] {
    let mix = |c: f64| (c * alpha + 255.0 * (1.0 - alpha)).round() as u8;
    [mix(0.0), mix(114.0), mix(178.0)]
}

#[test]
fn bars_land_where_the_axes_say() {
    // Two bins on fixed axes: [0, 0.5) holds 1, [0.5, 1) holds 0.5, on a 0 … 1 square. The
    // fill must span the full plot width, the left half twice as tall as the right.
    let mut p = Panel::new("", "", "");
    p.x_range = Some((0.0, 1.0));
    p.y_range = Some((0.0, 1.0));
    p.layers.push(Layer::Histogram {
        bars: vec![Bars::new("", vec![0.0, 0.5, 1.0], vec![1.0, 0.5])],
        stacked: false,
    });
    let fig = Figure {
        title: String::new(),
        panels: vec![p],
        columns: 1,
        size: (400, 400),
    };
    let (w, _, px) = decode_png(&render_bytes(&fig, Format::Png).unwrap());
    let fill = blue_over_white(0.5);
    let cols: Vec<(usize, usize)> = (0..w as usize)
        .filter_map(|x| {
            let n = (0..400).filter(|&y| close(px[y * 400 + x], fill)).count();
            (n > 0).then_some((x, n))
        })
        .collect();
    assert!(!cols.is_empty(), "no bar fill found");
    let (left, right) = (cols[0].0, cols[cols.len() - 1].0);
    let mid = (left + right) / 2;
    let height = |x: usize| cols.iter().find(|c| c.0 == x).map_or(0, |c| c.1) as f64;
    let (hl, hr) = (
        height(left + (mid - left) / 2),
        height(mid + (right - mid) / 2),
    );
    assert!(hl > 100.0, "the left bar fills the plot's height: {hl}");
    // Both stand on the x axis (the bottom), not hang from the top.
    let rows = |x: usize| -> (usize, usize) {
        let ys: Vec<usize> = (0..400).filter(|&y| close(px[y * 400 + x], fill)).collect();
        (ys[0], ys[ys.len() - 1])
    };
    let ((tl, bl), (tr, br)) = (rows(left + (mid - left) / 2), rows(mid + (right - mid) / 2));
    assert!(
        bl.abs_diff(br) <= 1 && tl < tr,
        "left rows {tl}…{bl}, right rows {tr}…{br}"
    );
    assert!(
        bl > 300,
        "the base is near the bottom of a 400-pixel image: {bl}"
    );
    assert!(
        (hl / hr - 2.0).abs() < 0.05,
        "left bar {hl} px, right bar {hr} px: counts 1 and 0.5"
    );
}

#[test]
fn log_axes_put_decades_evenly() {
    // Markers at 1, 10, 100 on log–log axes over [1, 100]²: the middle one sits at the
    // centre of the outer two.
    let mut p = Panel::new("", "", "");
    p.x_scale = Scale::Log;
    p.y_scale = Scale::Log;
    p.x_range = Some((1.0, 100.0));
    p.y_range = Some((1.0, 100.0));
    let x = vec![1.0, 10.0, 100.0];
    p.layers
        .push(Layer::Series(Series::new("", x.clone(), x, Mark::Points)));
    let fig = Figure {
        title: String::new(),
        panels: vec![p],
        columns: 1,
        size: (500, 400),
    };
    let (w, h, px) = decode_png(&render_bytes(&fig, Format::Png).unwrap());
    let blue = blue_over_white(1.0);
    let hits: Vec<(f64, f64)> = (0..h as usize)
        .flat_map(|y| (0..w as usize).map(move |x| (x, y)))
        .filter(|&(x, y)| close(px[y * w as usize + x], blue))
        .map(|(x, y)| (x as f64, y as f64))
        .collect();
    let (x0, x1) = hits
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.0), b.max(p.0)));
    let (y0, y1) = hits
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.1), b.max(p.1)));
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    // The middle marker: the pixels well away from the outer two.
    let mid: Vec<_> = hits
        .iter()
        .filter(|p| (p.0 - cx).abs() < 20.0 && (p.1 - cy).abs() < 20.0)
        .collect();
    assert!(!mid.is_empty(), "no middle marker");
    let mx = mid.iter().map(|p| p.0).sum::<f64>() / mid.len() as f64;
    let my = mid.iter().map(|p| p.1).sum::<f64>() / mid.len() as f64;
    assert!(
        (mx - cx).abs() <= 1.0 && (my - cy).abs() <= 1.0,
        "10 drawn at ({mx}, {my}), the centre is ({cx}, {cy})"
    );
    assert!(
        x1 - x0 > 300.0 && y1 - y0 > 250.0,
        "outer markers at the frame's corners"
    );
}

#[test]
fn a_lone_point_on_a_line_still_shows() {
    // NaN on both sides: no segment reaches (1, 1), yet it must be drawn, at the centre of
    // the fixed 0 … 2 square.
    let mut p = Panel::new("", "", "");
    p.x_range = Some((0.0, 2.0));
    p.y_range = Some((0.0, 2.0));
    p.layers.push(Layer::Series(Series::new(
        "",
        vec![0.5, 1.0, 1.5],
        vec![f64::NAN, 1.0, f64::NAN],
        Mark::Line,
    )));
    let fig = Figure {
        title: String::new(),
        panels: vec![p],
        columns: 1,
        size: (300, 300),
    };
    let (w, _, px) = decode_png(&render_bytes(&fig, Format::Png).unwrap());
    let blue = blue_over_white(1.0);
    let hits: Vec<usize> = (0..px.len()).filter(|&i| close(px[i], blue)).collect();
    assert!(!hits.is_empty(), "the lone point is not drawn");
    let spread = hits.iter().map(|i| i % w as usize).max().unwrap()
        - hits.iter().map(|i| i % w as usize).min().unwrap();
    assert!(spread < 10, "a dot, not a line: {spread} px wide");
}

#[test]
fn odd_data_draw_without_panicking() {
    let nan = f64::NAN;
    let inf = f64::INFINITY;
    let mut cases: Vec<(&str, Panel)> = Vec::new();
    let mut with = |name: &'static str, f: &dyn Fn(&mut Panel)| {
        let mut p = Panel::new(name, "x label", "y label");
        f(&mut p);
        cases.push((name, p));
    };
    with("no layers", &|_| {});
    with("empty series", &|p| {
        p.layers.push(Layer::Series(Series::new(
            "empty",
            vec![],
            vec![],
            Mark::LinePoints,
        )))
    });
    with("single point", &|p| {
        p.layers.push(Layer::Series(
            Series::new("one", vec![3.0], vec![4.0], Mark::Line).with_err(vec![0.5]),
        ))
    });
    with("all equal", &|p| {
        p.layers.push(Layer::Series(Series::new(
            "flat",
            vec![2.0; 5],
            vec![7.0; 5],
            Mark::LinePoints,
        )))
    });
    with("NaN and inf", &|p| {
        p.layers.push(Layer::Series(
            Series::new(
                "holes",
                vec![0.0, 1.0, nan, 3.0, inf, 5.0, 6.0],
                vec![1.0, nan, 2.0, 3.0, 4.0, -inf, 1e300],
                Mark::LinePoints,
            )
            .with_err(vec![nan, 1.0, -1.0, inf, 0.0, 1.0, 2.0]),
        ))
    });
    with("only NaN", &|p| {
        p.layers.push(Layer::Series(Series::new(
            "nan",
            vec![nan, nan],
            vec![nan, nan],
            Mark::Dashed,
        )))
    });
    with("log of non-positive", &|p| {
        p.x_scale = Scale::Log;
        p.y_scale = Scale::Log;
        p.layers.push(Layer::Series(
            Series::new(
                "≤ 0",
                vec![-1.0, 0.0, 1.0, 10.0, 100.0],
                vec![1.0, 2.0, 0.0, -5.0, 3.0],
                Mark::LinePoints,
            )
            .with_err(vec![5.0, 5.0, 5.0, 5.0, 5.0]),
        ));
        p.layers.push(Layer::Histogram {
            bars: vec![Bars::new(
                "bars",
                vec![-1.0, 0.0, 1.0, 2.0],
                vec![3.0, 0.0, -2.0],
            )],
            stacked: true,
        });
        p.layers.push(Layer::hline(0.0, "zero"));
    });
    with("log, nothing positive", &|p| {
        p.y_scale = Scale::Log;
        p.layers.push(Layer::Series(Series::new(
            "neg",
            vec![1.0, 2.0],
            vec![-1.0, 0.0],
            Mark::Points,
        )));
    });
    with("empty histogram", &|p| {
        p.layers.push(Layer::Histogram {
            bars: vec![Bars::new("none", vec![0.0], vec![])],
            stacked: false,
        });
        p.layers.push(Layer::Histogram {
            bars: vec![],
            stacked: true,
        });
    });
    with("histogram with NaN", &|p| {
        p.layers.push(Layer::Histogram {
            bars: vec![Bars::new(
                "nan",
                vec![0.0, nan, 2.0, 3.0],
                vec![1.0, nan, inf],
            )],
            stacked: false,
        });
    });
    with("out of range", &|p| {
        p.x_range = Some((10.0, 20.0));
        p.y_range = Some((-1.0, 1.0));
        p.layers.push(Layer::Series(
            Series::new(
                "far",
                vec![0.0, 5.0, 15.0, 30.0],
                vec![100.0, -100.0, 0.0, 1e9],
                Mark::LinePoints,
            )
            .with_err(vec![1e3, 1.0, 10.0, 1.0]),
        ));
        p.layers.push(Layer::hline(5.0, "above"));
    });
    with("tiny and huge", &|p| {
        p.layers.push(Layer::Series(Series::new(
            "extremes",
            vec![1e-300, 2e-300, 1e-299],
            vec![1e200, -1e200, 1.0],
            Mark::Line,
        )));
    });
    with("nearly equal", &|p| {
        p.layers.push(Layer::Series(Series::new(
            "ulps",
            vec![1.0, 1.0 + 1e-15, 1.0 + 2e-15],
            vec![0.3, 0.3 + 1e-16, 0.3],
            Mark::LinePoints,
        )));
    });
    with("many entries", &|p| {
        for k in 0..14 {
            p.layers.push(Layer::Series(Series::new(
                format!("a long legend label number {k}"),
                vec![0.0, 1.0],
                vec![k as f64, k as f64 + 1.0],
                Mark::Line,
            )));
        }
    });
    with("nested insets", &|p| {
        let mut inner = Panel::new("inner", "", "");
        inner.inset = Some(Inset::new(Panel::new("innermost", "", "")));
        p.inset = Some(Inset {
            width: 1.0,
            height: 1.0,
            ..Inset::new(inner)
        });
    });
    let dir = tempfile::tempdir().unwrap();
    for (name, p) in &cases {
        for size in [(640, 480), (64, 64)] {
            let fig = Figure {
                title: (*name).into(),
                panels: vec![p.clone()],
                columns: 1,
                size,
            };
            for ext in ["png", "svg"] {
                let path = dir
                    .path()
                    .join(format!("{}_{}.{ext}", name.replace(' ', "_"), size.0));
                render(&fig, &path).unwrap_or_else(|e| panic!("{name} {size:?} {ext}: {e}"));
                assert!(std::fs::metadata(&path).unwrap().len() > 0);
            }
        }
    }
    // All of them in one grid, and a figure with no panels at all.
    let grid = Figure {
        title: "grid".into(),
        panels: cases.iter().map(|(_, p)| p.clone()).collect(),
        columns: 4,
        size: (1600, 1600),
    };
    let (_, _, all) = parse_svg(&render_bytes(&grid, Format::Svg).unwrap());
    assert!(all.contains("x label") && all.contains("y label"));
    let empty = Figure::new("", vec![]);
    let (w, h, _) = decode_png(&render_bytes(&empty, Format::Png).unwrap());
    assert_eq!((w, h), empty.size);
    render_bytes(&empty, Format::Svg).unwrap();
}

#[test]
fn markup_in_labels_stays_text() {
    let mut p = Panel::new("a < b & c", "x <tag>", "\"y\" & 'z'");
    p.layers.push(Layer::Series(Series::new(
        "<b>bold</b>",
        vec![0.0, 1.0],
        vec![0.0, 1.0],
        Mark::Line,
    )));
    let (_, _, all) = parse_svg(&render_bytes(&Figure::new("", vec![p]), Format::Svg).unwrap());
    for t in ["a < b & c", "x <tag>", "\"y\" & 'z'", "<b>bold</b>"] {
        assert!(all.contains(t), "{t:?} in {all:?}");
    }
}

fn input_error(fig: &Figure) -> String {
    match render_bytes(fig, Format::Png) {
        Err(e @ PlotError::Input { .. }) => e.to_string(),
        other => panic!("expected an input error, got {other:?}"),
    }
}

#[test]
fn structural_mistakes_are_clear_errors() {
    let fig = |p: Panel| Figure::new("", vec![p]);
    let mut p = Panel::new("lengths", "", "");
    p.layers.push(Layer::Series(Series::new(
        "short",
        vec![1.0, 2.0],
        vec![1.0],
        Mark::Line,
    )));
    let e = input_error(&fig(p));
    assert!(
        e.contains("panel 1 \"lengths\"") && e.contains("series \"short\""),
        "{e}"
    );
    assert!(e.contains("2 x values but 1 y values"), "{e}");

    let mut p = Panel::new("errs", "", "");
    p.layers.push(Layer::Series(
        Series::new("s", vec![1.0], vec![1.0], Mark::Points).with_err(vec![]),
    ));
    assert!(input_error(&fig(p)).contains("0 error bars for 1 points"));

    let mut p = Panel::new("edges", "", "");
    p.layers.push(Layer::Histogram {
        bars: vec![Bars::new("h", vec![0.0, 1.0], vec![1.0, 2.0])],
        stacked: false,
    });
    assert!(input_error(&fig(p)).contains("2 edges for 2 counts; give counts + 1 edges"));

    let mut p = Panel::new("stack", "", "");
    p.layers.push(Layer::Histogram {
        bars: vec![
            Bars::uniform("one", 0.0, 1.0, vec![1.0, 2.0]),
            Bars::uniform("two", 0.0, 2.0, vec![1.0, 2.0]),
        ],
        stacked: true,
    });
    assert!(input_error(&fig(p)).contains("stacked bars must share their edges"));

    let mut p = Panel::new("range", "", "");
    p.y_scale = Scale::Log;
    p.y_range = Some((0.0, 10.0));
    let e = input_error(&fig(p));
    assert!(e.contains("y_range") && e.contains("> 0"), "{e}");
    let mut p = Panel::new("range", "", "");
    p.x_range = Some((2.0, 1.0));
    assert!(input_error(&fig(p)).contains("low < high"));

    let mut p = Panel::new("parent", "", "");
    p.inset = Some(Inset {
        width: 1.5,
        ..Inset::new(Panel::new("child", "", ""))
    });
    assert!(input_error(&fig(p)).contains("inset"));

    let mut f = Figure::new("", vec![Panel::new("", "", "")]);
    f.columns = 0;
    assert!(input_error(&f).contains("columns is 0"));
    f.columns = 1;
    f.size = (0, 100);
    assert!(input_error(&f).contains("size 0 × 100"));
}

/// Data in every corner: the legend goes outside, right of all the data (issue 20: legends
/// covered the first-peak mean and the S(ℓ) data, and the y range grew to make room).
#[test]
fn a_legend_that_fits_no_corner_goes_outside_the_axes() {
    let mut p = Panel::new("full", "x", "y");
    let xs = lin(41, 0.0, 1.0);
    for k in 0..4 {
        let ys: Vec<f64> = xs.iter().map(|&x| (x * 13.0 + k as f64).sin()).collect();
        p.layers.push(Layer::Series(Series::new(
            format!("series number {k}"),
            xs.clone(),
            ys,
            Mark::Points,
        )));
    }
    let svg = render_bytes(&Figure::new("", vec![p]), Format::Svg).unwrap();
    let text = std::str::from_utf8(&svg).unwrap();
    let doc = roxmltree::Document::parse(text).unwrap();
    let max_cx = doc
        .descendants()
        .filter(|n| n.has_tag_name("circle"))
        .filter_map(|n| n.attribute("cx")?.parse::<f64>().ok())
        .fold(f64::NEG_INFINITY, f64::max);
    let label_x: Vec<f64> = doc
        .descendants()
        .filter(|n| n.has_tag_name("text"))
        .filter(|n| {
            n.text()
                .is_some_and(|t| t.trim().starts_with("series number"))
        })
        .filter_map(|n| n.attribute("x")?.parse::<f64>().ok())
        .collect();
    assert_eq!(label_x.len(), 4);
    for x in label_x {
        assert!(
            x > max_cx,
            "a legend label at x = {x} within the data (max {max_cx})"
        );
    }
    // The y range stays the data's: no tick label above 1.5 for data within ±1.
    let ticks: Vec<f64> = doc
        .descendants()
        .filter(|n| n.has_tag_name("text"))
        .filter_map(|n| n.text()?.trim().replace('−', "-").parse::<f64>().ok())
        .collect();
    assert!(ticks.iter().all(|&t| t <= 1.5), "ticks {ticks:?}");
}

/// Shaded series take the colour map's colour, stay out of the legend, and the colour bar
/// says what they mean.
#[test]
fn shaded_series_use_the_colour_map_and_a_colour_bar() {
    use unisphere_plot::{colour_map, ColourBar};
    let bar = ColourBar {
        label: "N".into(),
        lo: 100.0,
        hi: 10_000.0,
        scale: Scale::Log,
    };
    assert!((bar.shade(1000.0) - 0.5).abs() < 1e-12);
    let mut p = Panel::new("many", "α", "STD/mean");
    let ns: Vec<f64> = (0..15).map(|k| 100.0 * 1.38f64.powi(k)).collect();
    for (k, &n) in ns.iter().enumerate() {
        p.layers.push(Layer::Series(
            Series::new(
                format!("N={n:.0}"),
                vec![1.0, 2.0],
                vec![k as f64, k as f64 + 0.5],
                Mark::Points,
            )
            .with_colour(0)
            .with_shade(bar.shade(n)),
        ));
    }
    p.colour_bar = Some(bar.clone());
    let svg = render_bytes(&Figure::new("", vec![p]), Format::Svg).unwrap();
    let text = std::str::from_utf8(&svg).unwrap();
    assert!(
        !text.contains("N=100<") && !text.contains(">N=100"),
        "shaded series in a legend"
    );
    let fills: std::collections::HashSet<String> = roxmltree::Document::parse(text)
        .unwrap()
        .descendants()
        .filter(|n| n.has_tag_name("circle"))
        .filter_map(|n| n.attribute("fill").map(|f| f.to_uppercase()))
        .collect();
    for &n in &ns {
        let [r, g, b] = colour_map(bar.shade(n));
        let want = format!("#{r:02X}{g:02X}{b:02X}");
        assert!(fills.contains(&want), "N = {n}: no marker in {want}");
    }
    let (_, _, all) = parse_svg(&svg);
    assert!(
        all.lines().any(|l| l.trim() == "N"),
        "the colour bar's label"
    );
    assert!(
        all.contains("10³") || all.contains("1000"),
        "a tick of the bar: {all}"
    );
}

/// A curve high up and curves low down, over the whole x range: no corner is free, the
/// middle of the right edge is, and the legend goes there, inside the axes (issue 20: in the
/// first-peak STD/mean panel it went under the axes and made its panel shorter than the
/// others).
#[test]
fn a_legend_goes_to_a_free_middle_when_no_corner_is() {
    let mut p = Panel::new("middle", "x", "y");
    let xs = lin(41, 0.0, 1.0);
    for (k, level) in [(0, 1.0), (1, 0.02), (2, 0.0)] {
        let ys: Vec<f64> = xs.iter().map(|&x| level + 0.01 * x).collect();
        p.layers.push(Layer::Series(
            Series::new(
                format!("series number {k}"),
                xs.clone(),
                ys,
                Mark::LinePoints,
            )
            // One slot, so every marker is a circle (the markers cycle with the slot).
            .with_colour(0),
        ));
    }
    let svg = render_bytes(&Figure::new("", vec![p]), Format::Svg).unwrap();
    let text = std::str::from_utf8(&svg).unwrap();
    let doc = roxmltree::Document::parse(text).unwrap();
    let circles: Vec<(f64, f64)> = doc
        .descendants()
        .filter(|n| n.has_tag_name("circle"))
        .filter_map(|n| {
            Some((
                n.attribute("cx")?.parse::<f64>().ok()?,
                n.attribute("cy")?.parse::<f64>().ok()?,
            ))
        })
        .collect();
    let labels: Vec<(f64, f64)> = doc
        .descendants()
        .filter(|n| n.has_tag_name("text"))
        .filter(|n| {
            n.text()
                .is_some_and(|t| t.trim().starts_with("series number"))
        })
        .filter_map(|n| {
            Some((
                n.attribute("x")?.parse::<f64>().ok()?,
                n.attribute("y")?.parse::<f64>().ok()?,
            ))
        })
        .collect();
    assert_eq!(labels.len(), 3);
    // The data's markers (not the legend's, which sit on their labels' lines).
    let (max_cx, min_cy, max_cy) = circles
        .iter()
        .filter(|c| labels.iter().all(|l| (c.1 - l.1).abs() > 8.0))
        .fold(
            (f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY),
            |(a, b, c), &(x, y)| (a.max(x), b.min(y), c.max(y)),
        );
    let mid = (min_cy + max_cy) / 2.0;
    for &(x, y) in &labels {
        assert!(
            x < max_cx,
            "the legend is inside the axes: label at x = {x}"
        );
        assert!(
            (y - mid).abs() < 0.25 * (max_cy - min_cy),
            "the legend is halfway up: label at y = {y}, data from {min_cy} to {max_cy}; \
             labels {labels:?}"
        );
    }
}
