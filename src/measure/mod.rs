//! The uniformity measures of the paper, exact in f64 on the CPU: the first peak of g(r)
//! and the separation ratio R, Voronoi neighbours and defects, the structure factor S(ℓ),
//! the spherical cap variance, energies and minimum spacing; and the measures of the
//! quadrature literature ([`qmc`]): covering radius, mesh ratio, L2 cap discrepancy and the
//! worst-case error in H^s.

pub mod distances;
pub mod energy;
pub mod histogram;
pub mod qmc;
pub mod structure;
pub mod symmetry;
pub mod voronoi;

use crate::error::{Error, Result, Setting};
use crate::potential::Potential;
use crate::PointSet;
use std::collections::BTreeMap;

/// Above this N the all-pairs energies (O(N²)) run only when asked for.
pub const AUTO_ENERGY_MAX_N: usize = 20_000;

#[derive(Clone, Debug)]
pub struct Options {
    /// ν of the separation ratio R.
    pub nu: usize,
    /// ℓmax of S(ℓ) (None: not computed).
    pub lmax: Option<usize>,
    /// Monte Carlo cap centres (None: no cap variance).
    pub caps: Option<usize>,
    pub seed: u64,
    /// All-pairs energies: Some(true) always, Some(false) never, None up to AUTO_ENERGY_MAX_N.
    pub energies: Option<bool>,
    /// The Riesz s-energy for this s (any finite s; 0: the log energy).
    pub riesz: Option<f64>,
    pub potential: Option<Potential>,
    /// A second smoothness s ∈ (1, 2) for the worst-case error (H^{3/2} is always reported).
    pub wce_s: Option<f64>,
    /// The QMC distance sums (O(N²)): Some(true) always, Some(false) never, None when the
    /// all-pairs energies run.
    pub qmc: Option<bool>,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            nu: 100,
            lmax: None,
            caps: None,
            seed: 1,
            energies: None,
            riesz: None,
            potential: None,
            wce_s: None,
            qmc: None,
        }
    }
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct TypeStats {
    pub count: usize,
    pub mean: Option<f64>,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct VoronoiReport {
    pub counts: BTreeMap<usize, usize>,
    /// Number of points with k ≠ 6 neighbours.
    pub defect_count: usize,
    /// Their indices.
    pub defects: Vec<usize>,
    pub euler_sum: i64,
    /// Voronoi vertices where more than three cells meet (co-circular points), by degree;
    /// their edges of length zero are not counted as neighbours.
    pub degenerate_vertices: BTreeMap<usize, usize>,
    pub degenerate_vertex_count: usize,
    /// The defects in clusters joined by Voronoi edges: disclinations, dislocations, scars.
    pub clusters: voronoi::DefectClusters,
    /// First-peak pairs by the kinds of their ends (ordered pairs, like the peak's count).
    pub first_peak_types: BTreeMap<&'static str, TypeStats>,
    /// Histograms of the first peak by kind of pair (the paper's stacked g(r) by type).
    pub first_peak_hist: TypedHistogram,
    /// Why the Voronoi counts are missing, when they are (points on one great circle have
    /// no hull to triangulate); every other measure is still there.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub skipped: Option<String>,
}

/// Ordered-pair counts of the first peak in `FIRST_PEAK_BINS` equal bins over [min, max].
#[derive(Clone, Debug, serde::Serialize)]
pub struct TypedHistogram {
    pub edges: Vec<f64>,
    pub normal_normal: Vec<usize>,
    pub normal_defect: Vec<usize>,
    pub defect_defect: Vec<usize>,
}

pub const FIRST_PEAK_BINS: usize = 20;

#[derive(Clone, Debug, serde::Serialize)]
pub struct StructureFactor {
    pub l: Vec<usize>,
    pub s: Vec<f64>,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct Report {
    pub n: usize,
    pub first_peak: distances::FirstPeak,
    pub separation: distances::Separation,
    pub voronoi: VoronoiReport,
    pub energy: energy::Energies,
    /// The covering radius h (chord, angle, where); None when the Voronoi cells were
    /// skipped (no hull: see `voronoi.skipped`).
    pub covering_radius: Option<qmc::Covering>,
    /// The geodesic mesh ratio h/(δ/2); None with the covering radius.
    pub mesh_ratio: Option<f64>,
    /// The L2 spherical-cap discrepancy (None when the distance sums were skipped).
    pub cap_discrepancy_l2: Option<f64>,
    /// Worst-case errors: H^{3/2} first, then `Options::wce_s`'s (empty when skipped).
    pub wce: Vec<qmc::Wce>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub structure_factor: Option<StructureFactor>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cap_variance: Option<structure::CapVariance>,
}

/// The stages of [`measure_observed`], in order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// The smallest pair distances (first peak, R, minimum spacing).
    Pairs,
    /// The hull and its exact Voronoi counts.
    Voronoi,
    /// All-pairs energies (O(N²)): advances row block by row block.
    Energies,
    /// All-pairs distance sums of the QMC measures (O(N²)), row block by row block.
    Distances,
    /// S(ℓ).
    StructureFactor,
    /// The Monte Carlo cap variance.
    CapVariance,
}

impl std::fmt::Display for Stage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Stage::Pairs => "pair distances",
            Stage::Voronoi => "Voronoi cells",
            Stage::Energies => "all-pairs energies",
            Stage::Distances => "distance sums",
            Stage::StructureFactor => "structure factor",
            Stage::CapVariance => "cap variance",
        })
    }
}

/// Sees a measurement as it goes (the CLI draws a progress bar from it; the library prints
/// nothing), and may stop it.
pub trait Progress {
    /// `stage` has done `done` of `total` units of work (0 of it when it starts).
    fn on_progress(&mut self, _stage: Stage, _done: u64, _total: u64) {}
    /// Asked between stages and blocks of work: `true` ends the measurement with
    /// [`Error::Interrupted`].
    fn stop_requested(&self) -> bool {
        false
    }
}

/// Observes nothing.
impl Progress for () {}

/// From this N on, the pair search and the hull run beside a thread that polls the stop
/// request (every [`POLL`]) and reports progress: at 10⁷ points they take tens of seconds.
const POLL_N: usize = 200_000;
const POLL: std::time::Duration = std::time::Duration::from_millis(50);

/// Runs `work` on a thread of its own while this one polls `progress` every [`POLL`]:
/// Err(Interrupted) as soon as a stop is asked for (the worker is then left to finish on
/// its own and its result dropped), the result otherwise. A panic in `work` is passed on.
fn beside<T: Send + 'static>(
    progress: &mut dyn Progress,
    stage: Stage,
    work: impl FnOnce() -> T + Send + 'static,
) -> Result<T> {
    let (tx, rx) = std::sync::mpsc::channel();
    let handle = std::thread::spawn(move || {
        let _ = tx.send(work());
    });
    loop {
        match rx.recv_timeout(POLL) {
            Ok(v) => return Ok(v),
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                if progress.stop_requested() {
                    return Err(Error::Interrupted);
                }
                progress.on_progress(stage, 0, 1);
            }
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                return match handle.join() {
                    Err(panic) => std::panic::resume_unwind(panic),
                    Ok(()) => Err(Error::Interrupted),
                };
            }
        }
    }
}

/// Checks the options before any work: ν ≥ 1, caps ≥ 1, a finite Riesz s, a worst-case
/// error smoothness in (1, 2).
pub fn check_options(o: &Options) -> Result<()> {
    if o.nu == 0 {
        return Err(Error::Setting {
            name: Setting::Nu,
            rule: "must be ≥ 1",
            value: "0".into(),
        });
    }
    if o.caps == Some(0) {
        return Err(Error::Setting {
            name: Setting::Caps,
            rule: "must be ≥ 1",
            value: "0".into(),
        });
    }
    if let Some(s) = o.riesz {
        if !s.is_finite() {
            return Err(Error::Setting {
                name: Setting::Riesz,
                rule: "must be a finite number (s < 0: Σ r^|s|; 0: the log energy)",
                value: s.to_string(),
            });
        }
    }
    if let Some(s) = o.wce_s {
        if !qmc::wce_s_supported(s) {
            return Err(Error::Setting {
                name: Setting::WceS,
                rule: "must lie strictly between 1 and 2 (H^s with the distance kernel \
                       |x − y|^(2s−2); H^{3/2} is always reported)",
                value: s.to_string(),
            });
        }
    }
    Ok(())
}

pub fn measure(set: &PointSet, o: &Options) -> Result<Report> {
    measure_observed(set, o, &mut ())
}

/// As [`measure`], with its progress shown to `progress`.
pub fn measure_observed(
    set: &PointSet,
    o: &Options,
    progress: &mut dyn Progress,
) -> Result<Report> {
    check_options(o)?;
    let pts = &set.points;
    let n = pts.len();
    if n < 4 {
        return Err(Error::TooFewPoints {
            what: "the measures (the first peak has 6(N−2) pairs)",
            min: 4,
            got: n,
        });
    }
    let stage = |p: &mut dyn Progress, s: Stage| {
        if p.stop_requested() {
            return Err(Error::Interrupted);
        }
        p.on_progress(s, 0, 1);
        Ok(())
    };
    stage(progress, Stage::Pairs)?;
    // R needs ν distances beyond n* = 6(N − 2); a larger ν than n* gives no R, so it is
    // not worth fetching more.
    let ns = 6 * (n - 2);
    let needed = distances::pairs_needed(n, o.nu.min(ns));
    // The pair search and the hull cannot poll a stop inside (a parallel sort, the
    // triangulation library): at large N they run beside a thread that polls it.
    let shared = (n >= POLL_N).then(|| std::sync::Arc::new(pts.to_vec()));
    let sorted = match &shared {
        Some(p) => {
            let p = p.clone();
            beside(progress, Stage::Pairs, move || {
                distances::smallest_pairs(&p, needed)
            })?
        }
        None => distances::smallest_pairs(pts, needed),
    };
    let first_peak = distances::first_peak(&sorted, n);
    let separation = distances::separation(&sorted, n, o.nu);
    stage(progress, Stage::Voronoi)?;
    let vor = match &shared {
        Some(p) => {
            let p = p.clone();
            beside(progress, Stage::Voronoi, move || voronoi::voronoi(&p))?
        }
        None => voronoi::voronoi(pts),
    };
    // A set with no hull (all on one great circle) still has its distances and energies.
    let (vor, skipped) = match vor {
        Ok(v) => (v, None),
        Err(Error::Triangulation) => (
            voronoi::Voronoi {
                counts: BTreeMap::new(),
                defects: Vec::new(),
                euler_sum: 0,
                degenerate_vertices: BTreeMap::new(),
                degenerate_vertex_count: 0,
                degree: vec![6; n],
                // Never reported: the covering radius is None without cells.
                covering: qmc::Covering {
                    chord: f64::NAN,
                    angle_deg: f64::NAN,
                    at: [f64::NAN; 3],
                },
                clusters: Default::default(),
            },
            Some(
                "no Voronoi cells: the points span no solid hull (all on one great circle, \
                 or nearly); the other measures stand"
                    .to_string(),
            ),
        ),
        Err(e) => return Err(e),
    };
    let defect = |i: u32| vor.degree[i as usize] != 6;
    let names = ["normal_normal", "normal_defect", "defect_defect"];
    let (lo, hi) = (first_peak.min, first_peak.max);
    let width = (hi - lo) / FIRST_PEAK_BINS as f64;
    let mut hist = [[0usize; FIRST_PEAK_BINS]; 3];
    let mut sums = [(0usize, 0.0f64); 3];
    for &(d, i, j) in &sorted[..3 * (n - 2)] {
        let kind = defect(i) as usize + defect(j) as usize;
        let bin = if width > 0.0 {
            (((d - lo) / width) as usize).min(FIRST_PEAK_BINS - 1)
        } else {
            0
        };
        hist[kind][bin] += 2;
        sums[kind].0 += 2;
        sums[kind].1 += 2.0 * d;
    }
    let first_peak_types = names
        .iter()
        .zip(sums)
        .map(|(&k, (c, s))| {
            (
                k,
                TypeStats {
                    count: c,
                    mean: (c > 0).then(|| s / c as f64),
                },
            )
        })
        .collect();
    let first_peak_hist = TypedHistogram {
        edges: (0..=FIRST_PEAK_BINS)
            .map(|k| lo + width * k as f64)
            .collect(),
        normal_normal: hist[0].to_vec(),
        normal_defect: hist[1].to_vec(),
        defect_defect: hist[2].to_vec(),
    };
    let min_distance = sorted[0].0;
    let mut energy = energy::Energies {
        harmonic: energy::harmonic(pts),
        min_distance,
        min_angle_deg: (2.0 * (min_distance / 2.0).min(1.0).asin()).to_degrees(),
        riesz_s: o.riesz,
        potential_name: o.potential.map(|p| p.to_string()),
        ..Default::default()
    };
    if o.energies.unwrap_or(n <= AUTO_ENERGY_MAX_N) {
        stage(progress, Stage::Energies)?;
        let (c, l, r, p) =
            energy::pair_energies_observed(pts, o.riesz, o.potential.as_ref(), &mut |d, t| {
                progress.on_progress(Stage::Energies, d, t);
                !progress.stop_requested()
            })
            .ok_or(Error::Interrupted)?;
        (energy.coulomb, energy.log, energy.riesz, energy.potential) = (Some(c), Some(l), r, p);
    }
    let covering_radius = skipped.is_none().then_some(vor.covering);
    let mesh_ratio = covering_radius.map(|h| h.mesh_ratio(energy.min_angle_deg));
    let (mut cap_discrepancy_l2, mut wce) = (None, Vec::new());
    if o.qmc.or(o.energies).unwrap_or(n <= AUTO_ENERGY_MAX_N) {
        stage(progress, Stage::Distances)?;
        let t = o.wce_s.filter(|&s| s != qmc::WCE_S).map(|s| 2.0 * s - 2.0);
        let sums = qmc::distance_sums_observed(pts, t, &mut |d, t| {
            progress.on_progress(Stage::Distances, d, t);
            !progress.stop_requested()
        })
        .ok_or(Error::Interrupted)?;
        energy.distance_sum = Some(sums.distance_sum());
        cap_discrepancy_l2 = Some(sums.cap_discrepancy_l2());
        wce.push(sums.wce_3_2());
        wce.extend(sums.wce_t());
    }
    if o.lmax.is_some() {
        stage(progress, Stage::StructureFactor)?;
    }
    let structure_factor = o.lmax.map(|lmax| {
        let s = structure::structure_factor(pts, lmax);
        StructureFactor {
            l: (0..=lmax).collect(),
            s,
        }
    });
    if o.caps.is_some() {
        stage(progress, Stage::CapVariance)?;
    }
    let cap_variance = o.caps.map(|centres| {
        let theta = structure::default_angles();
        let (mc, err) = structure::cap_variance_mc(pts, &theta, centres, o.seed);
        let over: Vec<f64> = theta
            .iter()
            .zip(&mc)
            .map(|(t, v)| v / (2.0 * std::f64::consts::PI * (1.0 - t.cos())))
            .collect();
        let legendre = structure_factor
            .as_ref()
            .map(|sf| structure::cap_variance_legendre(&sf.s, n, &theta));
        structure::CapVariance {
            theta,
            monte_carlo: mc,
            monte_carlo_error: err,
            monte_carlo_over_area: over,
            legendre,
            centres,
            seed: o.seed,
        }
    });
    Ok(Report {
        n,
        first_peak,
        separation,
        voronoi: VoronoiReport {
            counts: vor.counts,
            defect_count: vor.defects.len(),
            defects: vor.defects,
            euler_sum: vor.euler_sum,
            degenerate_vertices: vor.degenerate_vertices,
            degenerate_vertex_count: vor.degenerate_vertex_count,
            clusters: vor.clusters,
            first_peak_types: if skipped.is_some() {
                BTreeMap::new()
            } else {
                first_peak_types
            },
            first_peak_hist,
            skipped,
        },
        energy,
        covering_radius,
        mesh_ratio,
        cap_discrepancy_l2,
        wce,
        structure_factor,
        cap_variance,
    })
}
