//! Beyond the paper: is the LP-derived V3 α = 7 minimum the global one, and is the lowest
//! minimum found more uniform? For each LP size: the minimum reached from the LP start (the
//! paper's recipe) and the lowest one a basin-hopping search from it finds within the
//! scale's budget, both measured by the paper's criterion (defects first, then the
//! first-peak STD/mean) and their energy.

use super::paper::Scale;
use super::sweep::Settings;
use super::Result;
use crate::backend::Backend;
use crate::generate;
use crate::measure::{distances, voronoi};
use crate::potential::{Kind, Potential};
use crate::report::plot::{Figure, Layer, Mark, Panel, Scale as AxisScale, Series};
use crate::search;
use crate::PointSet;
use std::time::Duration;

/// One LP size: its LP minimum and the search's best.
#[derive(Clone, Debug, serde::Serialize)]
pub struct GlobalRow {
    pub m: u32,
    pub n_lp: u32,
    pub n: usize,
    pub lp_energy: f64,
    pub lp_std_over_mean: f64,
    pub lp_defects: usize,
    pub best_energy: f64,
    pub best_std_over_mean: f64,
    pub best_defects: usize,
    /// Whether the best is the LP minimum itself (same fingerprint).
    pub best_is_lp: bool,
    pub hops: usize,
    pub distinct_minima: usize,
    pub seconds: f64,
    pub seconds_to_best: f64,
}

/// LP(m, n) sizes and the search's stop at each scale: the paper's LP(3,2) = 192 up to
/// N ≈ 1000 at full scale (10 minutes each, as the issue asks), one tiny size with a hop
/// limit in tests.
pub fn plan(scale: Scale) -> (Vec<(u32, u32)>, Option<usize>, Option<Duration>) {
    match scale {
        Scale::Test => (vec![(2, 1)], Some(2), None),
        Scale::Quick => (vec![(3, 2)], None, Some(Duration::from_secs(20))),
        Scale::Full => (
            vec![(3, 2), (4, 3), (5, 4), (6, 5), (7, 5)],
            None,
            Some(Duration::from_secs(600)),
        ),
    }
}

fn measure(points: &PointSet) -> Result<(f64, usize)> {
    let n = points.len();
    let sorted = distances::smallest_pairs(&points.points, distances::pairs_needed(n, 0));
    let fp = distances::first_peak(&sorted, n);
    let vor = voronoi::voronoi(&points.points)?;
    Ok((fp.std_over_mean, vor.defects.len()))
}

/// Runs the study (two walkers: walker 0 from the LP minimum, walker 1 from random starts).
pub fn study(scale: Scale, settings: &Settings) -> Result<Vec<GlobalRow>> {
    let (sizes, max_hops, budget) = plan(scale);
    let mut rows = Vec::new();
    for (m, nl) in sizes {
        let start = generate::lp(m, nl).map_err(crate::error::Error::from)?;
        let n = start.len();
        let pot =
            Potential::new(Kind::V3, Some(7.0), None, n).map_err(crate::error::Error::from)?;
        // One evaluator per walker, on the sum the plan resolves at the LP start.
        let mut first = settings
            .plan
            .prepare(pot, n)?
            .resolve(&start, settings.options.gtol)?;
        let lp = crate::optimize::optimize(&start, first.backend(), &settings.options)?;
        let sum = first.sum.clone();
        drop(first);
        let factory = || -> crate::Result<Box<dyn Backend>> {
            Ok(settings.plan.build(&sum, pot, n)?.into_backend())
        };
        let opts = search::Options {
            quench: settings.options.clone(),
            jobs: 2,
            seed: 1,
            max_hops,
            budget,
            ..search::Options::default()
        };
        let out = search::search(&lp.points, &factory, &opts, &())?;
        let best = out.best().expect("a finished quench");
        let best_points = best.points.clone().expect("kept");
        let lp_fp = search::Fingerprint::new(&lp.points, lp.energy);
        let (lp_std, lp_def) = measure(&lp.points)?;
        let (b_std, b_def) = measure(&best_points)?;
        rows.push(GlobalRow {
            m,
            n_lp: nl,
            n,
            lp_energy: lp.energy,
            lp_std_over_mean: lp_std,
            lp_defects: lp_def,
            best_energy: best.energy,
            best_std_over_mean: b_std,
            best_defects: b_def,
            best_is_lp: best.fingerprint.same(&lp_fp),
            hops: out.hops,
            distinct_minima: out.distinct_minima(),
            seconds: out.seconds,
            seconds_to_best: out.seconds_to_best,
        });
    }
    Ok(rows)
}

/// Energy above the lowest found (per pair), STD/mean and defects against N, LP and best.
pub fn figure(rows: &[GlobalRow]) -> Figure {
    let n: Vec<f64> = rows.iter().map(|r| r.n as f64).collect();
    let pairs = |r: &GlobalRow| (r.n * (r.n - 1) / 2) as f64;
    let mut gap = Panel::new("energy above the lowest found, per pair", "N", "ΔE / pairs");
    gap.x_scale = AxisScale::Log;
    gap.layers.push(Layer::Series(Series::new(
        "LP + V3 α=7",
        n.clone(),
        rows.iter()
            // The same minimum quenched twice differs by rounding only: 0, not 1e-17.
            .map(|r| {
                if r.best_is_lp {
                    0.0
                } else {
                    (r.lp_energy - r.best_energy.min(r.lp_energy)) / pairs(r)
                }
            })
            .collect(),
        Mark::LinePoints,
    )));
    let mut std = Panel::new("first-peak STD/mean", "N", "STD/mean");
    std.x_scale = AxisScale::Log;
    let mut def = Panel::new("Voronoi defects", "N", "defects");
    def.x_scale = AxisScale::Log;
    for (label, s, d) in [
        (
            "LP + V3 α=7",
            rows.iter().map(|r| r.lp_std_over_mean).collect::<Vec<_>>(),
            rows.iter().map(|r| r.lp_defects as f64).collect::<Vec<_>>(),
        ),
        (
            "lowest found by search",
            rows.iter().map(|r| r.best_std_over_mean).collect(),
            rows.iter().map(|r| r.best_defects as f64).collect(),
        ),
    ] {
        std.layers.push(Layer::Series(Series::new(
            label,
            n.clone(),
            s,
            Mark::LinePoints,
        )));
        def.layers.push(Layer::Series(Series::new(
            label,
            n.clone(),
            d,
            Mark::LinePoints,
        )));
    }
    Figure::new(
        "Is the LP minimum global? V3 α = 7, basin hopping from LP",
        vec![gap, std, def],
    )
}

/// The section of index.md.
pub fn section(rows: &[GlobalRow]) -> String {
    let mut s = String::from(
        "## Beyond the paper: is the LP minimum global? Is the global minimum more uniform?\n\n\
         V3 α = 7 from each LP start (the paper's recipe) against the lowest minimum a basin-hopping \
         search (`unisphere search`, two walkers: one from the LP minimum, one from random starts) \
         found in its budget. The paper's criterion ranks defects first, then the first-peak \
         STD/mean. \"The lowest found\" is not proven global.\n\n\
         | LP | N | E (LP) | E (lowest found) | STD/mean LP | STD/mean lowest | defects LP | defects lowest | lowest is LP | hops | minima | s |\n\
         | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- | ---: | ---: | ---: |\n",
    );
    for r in rows {
        s += &format!(
            "| ({},{}) | {} | {:.9} | {:.9} | {:.5} | {:.5} | {} | {} | {} | {} | {} | {:.0} |\n",
            r.m,
            r.n_lp,
            r.n,
            r.lp_energy,
            r.best_energy,
            r.lp_std_over_mean,
            r.best_std_over_mean,
            r.lp_defects,
            r.best_defects,
            if r.best_is_lp { "yes" } else { "no" },
            r.hops,
            r.distinct_minima,
            r.seconds
        );
    }
    s += "\nThe figure `global` (below) shows the same against N.\n";
    s
}
