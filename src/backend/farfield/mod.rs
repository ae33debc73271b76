//! `cpu-f64-fmm`: a fast multipole sum for the long-range potentials V = c·r^(−α) (Coulomb,
//! Riesz, V1/V3 without an exponential), energy and gradient in f64 on all cores, O(N) at a
//! requested relative accuracy.
//!
//! * A balanced tree over the points by median cuts, ⌈N/`leaf`⌉ leaves of equal counts
//!   ([`tree`]); interaction lists by a dual-tree traversal with the opening test
//!   r_T + r_S < θ·d (radii about each node's own points).
//! * Coulomb (α = 1): solid-harmonic multipole and local expansions of degree p
//!   ([`harmonic`]), θ = 0.45, M2L, M2M and L2L by rotation to the z axis (O(p³)). Any
//!   other α: Cartesian Taylor expansions of order p ([`expansion`]), θ = 0.3 or 0.25 by
//!   the tolerance (O(p⁶) per M2L, rounding near 3e-10).
//! * The near field (leaf pairs that fail the test) on the f64 SIMD pair terms of
//!   `cpu-f64-simd` ([`near`]), each pair once (the lists are symmetric).
//! * Every sum in a fixed order (per target box and leaf, whatever thread runs it): the bits
//!   do not depend on the thread count.
//!
//! The energy is E = ½ Σ_i φ_i with φ_i = Σ_{j≠i} V(r_ij) and the gradient ∇_i E = ∇φ(x_i).
//! The error is measured, not assumed: [`FarField::measure_error`] compares against exact
//! sums over a sample of targets and against a higher degree at every target.

pub mod expansion;
pub mod harmonic;
pub mod near;
pub mod tree;

use super::kernel::lanes::Lanes;
use super::kernel::{lanes64, multiversion, Isa};
use super::{Backend, Precision};
use crate::error::Result;
use crate::potential::Potential;
use crate::stop::StopFlag;
use crate::sum::NeumaierSum;
use expansion::{Lane, LaneBuf, Tables, LANES};
use harmonic::{Harmonic, Shift};
use near::{Coords, NearConsts};
use rayon::prelude::*;
use tree::{Lists, Tree};

/// The N above which one FMM evaluation at [`DEFAULT_TOL`] costs less than all pairs
/// (`cpu-f64-simd`, f64) for `pot`: below it, sum all pairs.
///
/// Measured with `farfield_bench` on LP sets (N ≈ 10⁴, 2·10⁴, 4·10⁴; AVX2, 2 threads) in
/// CPU seconds (user + system of the process, so that the other engineers' builds on the
/// same 2 cores, load 8–10, do not tilt it): Coulomb all pairs 0.10 / 0.41 s against the FMM
/// 0.16–0.23 / 0.37–0.41 s, so even near 2·10⁴; Riesz s = 0.5, 1.5 (Cartesian terms) all
/// pairs 0.41 / 1.6 s against 0.65 / 1.4 s, even near 1.5·10⁴. Idle, with the half-integer
/// all-pairs kernel (wall s, N ≈ 10⁴ / 2·10⁴): all pairs 0.11 / 0.41 against 0.13 / 0.31,
/// even near 1.3·10⁴ (other α take the slower general pair terms, so all pairs loses
/// earlier). The ratio is machine-dependent within a factor ~2 either way: near the
/// crossover the two cost the same, so the choice matters little there.
pub fn crossover(pot: &Potential) -> usize {
    if pot.alpha == 1.0 {
        20_000
    } else {
        15_000
    }
}

/// Invalid far-field settings.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum FarFieldError {
    #[error("the far-field tolerance must be a finite number in [1e-9, 1e-2], got {0}")]
    Tol(f64),
    #[error(
        "the fast multipole sum serves V = c·r^(−α) without an exponential (coulomb, riesz, \
         v1, v3), not {0}"
    )]
    Potential(String),
    #[error("far-field parameters out of range: {0}")]
    Params(String),
}

/// What an evaluation is made of: order p, opening parameter θ and leaf size.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Params {
    pub p: usize,
    pub theta: f64,
    pub leaf: usize,
    /// Solid harmonics only: each M2L pair at the degree its own separation needs (see
    /// `m2l_node_harmonic`) instead of p.
    pub adaptive: bool,
}

/// Leaves per wave of the near field (see `FarField::near_field`): a constant, so that the
/// order of every sum does not depend on the thread count.
const WAVE: usize = 256;

/// The default `--fmm-tol`: a relative tangential-gradient error well below gtol = 1e-6.
pub const DEFAULT_TOL: f64 = 1e-8;
/// The tightest tolerance: the Cartesian expansions' rounding floor is near 3e-10.
pub const MIN_TOL: f64 = 1e-9;

/// How many degrees [`FarField::made_good`] may add to the calibrated p.
pub const MAX_RAISE: usize = 3;
/// The highest degree.
pub const MAX_P: usize = 24;

/// Solid harmonics' opening angle and leaf size (see [`Params::for_tol_coulomb`]).
pub const COULOMB_THETA: f64 = 0.45;
pub const COULOMB_LEAF: usize = 80;
/// Their worst tangential error measured is COULOMB_WORST·COULOMB_FALL^p.
const COULOMB_WORST: f64 = 0.037;
const COULOMB_FALL: f64 = 0.44;

impl Params {
    /// The parameters for relative accuracy `tol` for `pot`: solid harmonics for Coulomb
    /// ([`Params::for_tol_coulomb`]), Cartesian terms for every other α ([`Params::for_tol`]).
    pub fn for_potential(pot: &Potential, tol: f64) -> std::result::Result<Params, FarFieldError> {
        if pot.alpha == 1.0 {
            Params::for_tol_coulomb(tol)
        } else {
            Params::for_tol(tol)
        }
    }

    /// Solid harmonics (1/r): θ = [`COULOMB_THETA`], leaves of [`COULOMB_LEAF`], p from the
    /// tolerance.
    pub fn for_tol_coulomb(tol: f64) -> std::result::Result<Params, FarFieldError> {
        if !(tol.is_finite() && (MIN_TOL..=0.01).contains(&tol)) {
            return Err(FarFieldError::Tol(tol));
        }
        // Measured on LP(·) (`examples/farfield_params`, N = 10⁴–10⁶, against the sum at
        // p + 3): at θ = 0.45 with leaves of 80 the tangential error grows with N and is
        // worst at N = 10⁶, ≤ 0.037·0.44^p (3.7e-7 at p = 14, 1.3e-7 at 15, 5.4e-8 at 16,
        // 1.0e-8 at 18). p is set for that worst case ≤ tol, and `FarField::made_good`
        // raises it where the start's measured error asks for it. Leaves of 64 and 96
        // measured as fast; θ = 0.5 falls to 1e-7 at N = 3·10⁵ even at p = 18 (octree,
        // stop 29).
        let p = ((tol / COULOMB_WORST).ln() / COULOMB_FALL.ln())
            .ceil()
            .clamp(4.0, MAX_P as f64) as usize;
        Ok(Params {
            p,
            theta: COULOMB_THETA,
            leaf: COULOMB_LEAF,
            adaptive: false,
        })
    }

    /// Cartesian Taylor terms (any α): p from the tolerance, at θ = 0.3 with leaves of 96
    /// where that takes p ≤ 12 (tol ≥ 1e-7), and θ = 0.25 with leaves of 48 below.
    /// Calibrated in tests/farfield.rs, where the error at each tolerance is measured
    /// against all pairs.
    pub fn for_tol(tol: f64) -> std::result::Result<Params, FarFieldError> {
        if !(tol.is_finite() && (MIN_TOL..=0.01).contains(&tol)) {
            return Err(FarFieldError::Tol(tol));
        }
        // Measured on LP, random and clustered sets (`examples/farfield_params`, Riesz
        // s = 0.5 and 1.5, against the sum at p + 2 or 3): the tangential error is worst on
        // LP at s = 1.5 and grows with N. At N = 10⁶ it is ≈ 0.105·0.25^p with θ = 0.25 and
        // leaves of 48 (9.9e-8 at p = 10, 2.9e-8 at 11; ≈ 7e-8 at 3·10⁵, 2e-8 at 10⁵), down
        // to a floor near 3e-10 where the Cartesian terms' cancellation costs the digits,
        // and ≤ 0.11·0.3^p with θ = 0.3 and leaves of 96 (1.9e-7 / 3.3e-8 / 1.5e-8 at
        // p = 11 / 12 / 13; the clustered set at 10⁵, s = 0.5: 1.25e-8 at 12). Since the
        // translations were blocked (stop 43) the wider opening is 14 % faster at 10⁵ for
        // tol 1e-6 and 1e-7; at 1e-8 (p = 14 against 12) it is not.
        let (theta, c, leaf): (f64, f64, usize) = if tol >= 1e-7 {
            (0.3, 0.11, 96)
        } else {
            (0.25, 0.105, 48)
        };
        let p = ((tol / c).ln() / theta.ln()).ceil().clamp(3.0, 16.0) as usize;
        Ok(Params {
            p,
            theta,
            leaf,
            adaptive: false,
        })
    }

    fn check(&self) -> std::result::Result<(), FarFieldError> {
        if !(1..=MAX_P).contains(&self.p)
            || !(self.theta > 0.0 && self.theta < 1.0)
            || !(1..=4096).contains(&self.leaf)
        {
            return Err(FarFieldError::Params(format!("{self:?}")));
        }
        Ok(())
    }
}

/// The measured error of one evaluation ([`FarField::measure_error`]), two ways:
///
/// * against exact sums at `k` evenly spaced targets: exact, but a sample misses the worst
///   points where they are few (at N = 300 002 on LP the sample saw 1/25 of the true maximum);
/// * against a reference evaluation at `reference_p` degrees, at every target: the
///   truncation error falls by ≈ 0.44 per degree (solid harmonics; θ for the Cartesian
///   terms), so the reference's own error is ≈ 8 % of the evaluation's (6–9 % for
///   the Cartesian terms) and the difference is the evaluation's error at every point, to that.
///   Where [`MAX_P`] leaves fewer degrees the difference is scaled up by 1/(1 − ρ^(rp − p));
///   at `MAX_P` itself there is no reference and only the sample. Near the Cartesian terms' rounding floor (≈ 3e-10)
///   the reference's own error is no longer small.
///
/// The reported error is the larger of the two.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Measured {
    /// Targets sampled for the exact sums.
    pub k: usize,
    /// The reference's degree; None where the evaluation's p is already the highest.
    pub reference_p: Option<usize>,
    /// max_i |∇_t E_i − ∇_t E_i^exact| / mean_i |∇E_i|, estimated: the larger of
    /// `sampled_tangential` and `reference_tangential`.
    pub rel_tangential: f64,
    /// |E − E^exact| / |E|, estimated: the larger of `sampled_energy` and `reference_energy`.
    pub rel_energy: f64,
    /// Over the k exact targets.
    pub sampled_tangential: f64,
    /// (N/k)·Σ_sample |φ_i − φ_i^exact| / (2|E|): an estimate from above of the energy's
    /// error (no cancellation between points is assumed).
    pub sampled_energy: f64,
    /// Against the reference, over every target.
    pub reference_tangential: f64,
    /// |E − E^reference| / |E|.
    pub reference_energy: f64,
}

impl Measured {
    /// Whether the estimated tangential error is above `tol` (or not a number): where
    /// [`FarField::made_good`] raises p, and where the reports say so.
    pub fn exceeds(&self, tol: f64) -> bool {
        !(self.rel_tangential <= tol)
    }
}

impl std::fmt::Display for Measured {
    /// "rel. tangential gradient error 1.7e-9, energy 4.0e-13 (at every point against p 19
    /// and at 256 exact rows)".
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "rel. tangential gradient error {:.1e}, energy {:.1e} (",
            self.rel_tangential, self.rel_energy
        )?;
        if let Some(p) = self.reference_p {
            write!(f, "at every point against p {p} and ")?;
        }
        write!(f, "at {} exact rows)", self.k)
    }
}

/// Where an evaluation's time went (wall seconds) and its work.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct Phases {
    /// Octree, interaction lists, coordinates in tree order.
    pub tree: f64,
    /// P2M and M2M.
    pub upward: f64,
    /// M2L and L2L.
    pub downward: f64,
    /// The near field and L2P.
    pub leaves: f64,
    pub nodes: usize,
    /// M2L translations.
    pub m2l: usize,
    /// Direct pairs per point (each pair counted at both ends).
    pub near_per_point: f64,
}

/// One evaluation: energy, gradient and each point's φ_i (input order).
#[derive(Clone)]
pub struct Evaluation {
    pub energy: f64,
    pub grad: Vec<f64>,
    pub phi: Vec<f64>,
}

/// The expansions: solid harmonics for 1/r, Cartesian Taylor terms for any other α.
#[derive(Clone)]
enum Scheme {
    Taylor(Tables),
    Harmonic(Harmonic),
}

impl Scheme {
    /// f64s per expansion.
    fn len(&self) -> usize {
        match self {
            Scheme::Taylor(t) => t.nt,
            Scheme::Harmonic(h) => h.len(),
        }
    }

    /// Scratch f64s for P2M, M2M, L2L and L2P.
    fn scratch(&self) -> usize {
        match self {
            Scheme::Taylor(t) => t.nt,
            Scheme::Harmonic(h) => h.shift_scratch(),
        }
    }
}

/// The backend.
#[derive(Clone)]
pub struct FarField {
    pot: Potential,
    tol: Option<f64>,
    /// The relative energy error measured by [`FarField::make_good`], where it ran: what
    /// [`Backend::precision`] reports instead of the tolerance's bound.
    energy_error: Option<f64>,
    params: Params,
    scheme: Scheme,
    nu: f64,
    c: f64,
    near: NearConsts,
    isa: Isa,
    stop: StopFlag,
    /// An evaluation already made at these points ([`FarField::remember`]): the next
    /// [`Backend::energy_grad`] there returns it instead of evaluating again.
    remembered: Remembered,
    /// Evaluations made (not counting those [`FarField::remember`] handed on).
    evaluations: Counter,
}

/// A count that clones with its value.
#[derive(Default)]
struct Counter(std::sync::atomic::AtomicUsize);

impl Clone for Counter {
    fn clone(&self) -> Self {
        Counter(self.0.load(std::sync::atomic::Ordering::Relaxed).into())
    }
}

/// [`FarField::remember`]'s evaluation. A clone (the optimizer's `f64_twin`) starts
/// without it: it is for one backend's first evaluation, and at 10⁶ points it is 56 MB.
#[derive(Default)]
struct Remembered(Option<(Vec<f64>, Evaluation)>);

impl Clone for Remembered {
    fn clone(&self) -> Self {
        Remembered(None)
    }
}

impl FarField {
    /// For relative accuracy `tol` (see [`Params::for_tol`]).
    pub fn new(pot: Potential, tol: f64) -> Result<FarField> {
        let mut f = FarField::with_params(pot, Params::for_potential(&pot, tol)?)?;
        f.tol = Some(tol);
        Ok(f)
    }

    /// [`FarField::new`] made good at `x`: its error is measured there
    /// ([`FarField::measure_error`], at every point against a higher degree and at `k`
    /// exact targets), and while it exceeds `tol` p is raised one degree at a time, at most
    /// [`MAX_RAISE`] times: p's calibration (see [`Params::for_tol_coulomb`]) is an envelope
    /// of the sets measured, not a bound. Returns the far field, its evaluation at `x` and
    /// the error measured last.
    pub fn made_good(
        pot: Potential,
        tol: f64,
        x: &[f64],
        k: usize,
        stop: &StopFlag,
    ) -> Result<(FarField, Evaluation, Measured)> {
        FarField::new(pot, tol)?.make_good(x, k, stop)
    }

    /// [`FarField::made_good`] from this far field's degree (its tolerance must be set).
    pub fn make_good(
        mut self,
        x: &[f64],
        k: usize,
        stop: &StopFlag,
    ) -> Result<(FarField, Evaluation, Measured)> {
        let tol = self.tol.expect("a far field made for a tolerance");
        let first = self.params.p;
        loop {
            self.stop = stop.clone();
            let ev = self.evaluate_stoppable(x)?;
            let measured = self.measure_error(x, &ev, k)?;
            let p = self.params.p;
            if !measured.exceeds(tol) || p >= MAX_P || p >= first + MAX_RAISE {
                self.energy_error = Some(measured.rel_energy);
                return Ok((self, ev, measured));
            }
            self = FarField::with_degree(self.pot, tol, p + 1)?;
        }
    }

    /// For `tol`, at degree `p` instead of the calibrated one (what [`FarField::made_good`]
    /// raised it to).
    pub fn with_degree(pot: Potential, tol: f64, p: usize) -> Result<FarField> {
        let params = Params {
            p,
            ..Params::for_potential(&pot, tol)?
        };
        let mut f = FarField::with_params(pot, params)?;
        f.tol = Some(tol);
        Ok(f)
    }

    pub fn with_params(pot: Potential, params: Params) -> Result<FarField> {
        if pot.beta() != 0.0 {
            return Err(FarFieldError::Potential(pot.to_string()).into());
        }
        params.check()?;
        let nu = 0.5 * pot.alpha;
        Ok(FarField {
            pot,
            tol: None,
            energy_error: None,
            params,
            scheme: if pot.alpha == 1.0 {
                Scheme::Harmonic(Harmonic::new(params.p))
            } else {
                Scheme::Taylor(Tables::new(params.p, nu))
            },
            nu,
            // V = c·r^−α: c = V(1).
            c: pot.value(1.0),
            near: NearConsts::new(&pot),
            isa: Isa::detect(),
            stop: StopFlag::never(),
            remembered: Remembered::default(),
            evaluations: Default::default(),
        })
    }

    pub fn params(&self) -> Params {
        self.params
    }

    /// The tolerance it was made for (None where the parameters were given).
    pub fn tol(&self) -> Option<f64> {
        self.tol
    }

    /// Scratch `Lane`s for P2M and L2P by lanes.
    fn lanes_scratch(&self) -> LaneBuf {
        LaneBuf::zeroed(match &self.scheme {
            Scheme::Taylor(t) => 2 * t.nt,
            Scheme::Harmonic(h) => h.lanes_scratch().max(rot_buffers_len(h)),
        })
    }

    /// A specific near-field kernel (tests compare them).
    pub fn set_isa(&mut self, isa: Isa) -> Result<()> {
        if !isa.available() {
            return Err(crate::error::Error::IsaUnavailable(isa.name()));
        }
        self.isa = isa;
        Ok(())
    }

    /// Keeps `ev`, this far field's evaluation at `x`, for the next [`Backend::energy_grad`]
    /// at `x` (the start, which [`FarField::made_good`] has evaluated already).
    pub fn remember(&mut self, x: &[f64], ev: Evaluation) {
        self.remembered = Remembered(Some((x.to_vec(), ev)));
    }

    /// Evaluations this far field has made (a remembered one handed on is not counted).
    pub fn evaluations(&self) -> usize {
        self.evaluations
            .0
            .load(std::sync::atomic::Ordering::Relaxed)
    }

    /// Energy, gradient and φ_i at `x` (flat 3N unit vectors).
    pub fn evaluate(&self, x: &[f64]) -> Evaluation {
        self.evaluate_timed(x).0
    }

    /// [`FarField::evaluate`] with the wall seconds of its phases.
    pub fn evaluate_timed(&self, x: &[f64]) -> (Evaluation, Phases) {
        self.run(x, &StopFlag::never()).expect("never stopped")
    }

    /// [`FarField::evaluate`], interrupted once the flag given to [`Backend::set_stop`]
    /// is set (every phase polls it between nodes or leaves).
    pub fn evaluate_stoppable(&self, x: &[f64]) -> Result<Evaluation> {
        self.run(x, &self.stop)
            .map(|r| r.0)
            .ok_or(crate::error::Error::Interrupted)
    }

    /// One evaluation; None once `stop` is set (the phases skip their remaining work).
    fn run(&self, x: &[f64], stop: &StopFlag) -> Option<(Evaluation, Phases)> {
        self.evaluations
            .0
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let n = x.len() / 3;
        let mut grad = vec![0.0; 3 * n];
        let mut phi = vec![0.0; n];
        let mut ph = Phases::default();
        if n < 2 {
            let ev = Evaluation {
                energy: 0.0,
                grad,
                phi,
            };
            return Some((ev, ph));
        }
        let t0 = std::time::Instant::now();
        let tree = Tree::build(x, self.params.leaf);
        let lists = tree.lists(self.params.theta);
        let xs = Coords::gather(x, &tree.order);
        let stopped = || stop.is_set();
        if stopped() {
            return None;
        }
        let t1 = t0.elapsed().as_secs_f64();
        let mom = self.upward(&tree, &xs, stop);
        if stopped() {
            return None;
        }
        let t2 = t0.elapsed().as_secs_f64();
        let loc = self.downward(&tree, &lists, &mom, stop);
        if stopped() {
            return None;
        }
        let t3 = t0.elapsed().as_secs_f64();
        let (phi_s, g_s) = self.leaves(&tree, &lists, &xs, &loc, stop);
        if stopped() {
            return None;
        }
        let t4 = t0.elapsed().as_secs_f64();
        let near: usize = tree
            .leaves
            .iter()
            .map(|&l| {
                let nd = &tree.nodes[l as usize];
                let src: u32 = lists.p2p.of(l as usize).iter().map(|r| r.1 - r.0).sum();
                (nd.end - nd.start) as usize * src as usize
            })
            .sum();
        ph = Phases {
            tree: t1,
            upward: t2 - t1,
            downward: t3 - t2,
            leaves: t4 - t3,
            nodes: tree.nodes.len(),
            m2l: lists.m2l.items.len(),
            near_per_point: near as f64 / n as f64,
        };
        for (p, &i) in tree.order.iter().enumerate() {
            let i = i as usize;
            phi[i] = phi_s[p];
            grad[3 * i..3 * i + 3].copy_from_slice(&g_s[p]);
        }
        // Leaf by leaf in position order.
        let energy = 0.5
            * tree
                .leaves
                .iter()
                .map(|&l| {
                    let nd = &tree.nodes[l as usize];
                    phi_s[nd.start as usize..nd.end as usize]
                        .iter()
                        .copied()
                        .sum::<NeumaierSum>()
                        .value()
                })
                .sum::<NeumaierSum>()
                .value();
        Some((Evaluation { energy, grad, phi }, ph))
    }

    /// Multipoles of every node: P2M at leaves, M2M level by level from the bottom.
    fn upward(&self, tree: &Tree, xs: &Coords, stop: &StopFlag) -> Vec<f64> {
        let nt = self.scheme.len();
        let mut mom = vec![0.0; tree.nodes.len() * nt];
        for &(a, b) in tree.levels.iter().rev() {
            let (upper, lower) = mom.split_at_mut(b * nt);
            let lower = &*lower;
            let child = |ch: usize| &lower[(ch - b) * nt..(ch - b + 1) * nt];
            upper[a * nt..]
                .par_chunks_mut(nt)
                .enumerate()
                .for_each_init(
                    || (vec![0.0; self.scheme.scratch()], self.lanes_scratch()),
                    |(u, ul), (k, m)| {
                        if stop.is_set() {
                            return;
                        }
                        let nd = &tree.nodes[a + k];
                        match &self.scheme {
                            Scheme::Taylor(t) if nd.leaf() => {
                                let (s, e) = (nd.start as usize, nd.end as usize);
                                p2m_leaf_taylor(self.isa, t, xs, s, e, nd.center, m, ul)
                            }
                            Scheme::Taylor(t) => {
                                for ch in nd.first_child..nd.first_child + nd.children as u32 {
                                    let cn = &tree.nodes[ch as usize];
                                    let v = [0, 1, 2].map(|c| nd.center[c] - cn.center[c]);
                                    t.m2m(child(ch as usize), v, m, u);
                                }
                            }
                            Scheme::Harmonic(h) if nd.leaf() => {
                                let (s, e) = (nd.start as usize, nd.end as usize);
                                p2m_leaf(self.isa, h, xs, s, e, nd.center, m, ul)
                            }
                            // Below, in batches across parents.
                            Scheme::Harmonic(_) => {}
                        }
                    },
                );
            if let Scheme::Harmonic(h) = &self.scheme {
                let slots = upper[a * nt..].chunks_mut(nt).enumerate();
                let jobs = lane_batches(slots.map(|(k, m)| (&tree.nodes[a + k], m)));
                jobs.into_par_iter().for_each_init(
                    || self.lanes_scratch(),
                    |ul, job| {
                        if !stop.is_set() {
                            m2m_batch(self.isa, h, tree, child, job, ul)
                        }
                    },
                );
            }
        }
        mom
    }

    /// Locals of every node: M2L from each node's list, then L2L level by level from the top.
    fn downward(&self, tree: &Tree, lists: &Lists, mom: &[f64], stop: &StopFlag) -> Vec<f64> {
        let nt = self.scheme.len();
        let mut loc = vec![0.0; tree.nodes.len() * nt];
        if let Scheme::Harmonic(h) = &self.scheme {
            loc.par_chunks_mut(nt).enumerate().for_each_init(
                || LaneBuf::zeroed(rot_buffers_len(h)),
                |scratch, (ti, l)| {
                    let src = lists.m2l.of(ti);
                    if !src.is_empty() && !stop.is_set() {
                        m2l_node_harmonic(
                            self.isa,
                            h,
                            self.params.adaptive.then_some(self.params.theta),
                            &tree.nodes[ti],
                            src,
                            tree,
                            mom,
                            scratch,
                            l,
                        );
                    }
                },
            );
        } else {
            loc.par_chunks_mut(nt).enumerate().for_each_init(
                || {
                    (
                        LaneBuf::zeroed(nt),
                        LaneBuf::zeroed(nt),
                        LaneBuf::zeroed(nt),
                    )
                },
                |(mu, d, acc), (ti, l)| {
                    let src = lists.m2l.of(ti);
                    if src.is_empty() || stop.is_set() {
                        return;
                    }
                    self.m2l_node(&tree.nodes[ti].center, src, tree, mom, (mu, d, acc), l);
                },
            );
        }
        match &self.scheme {
            Scheme::Harmonic(h) => {
                // The children of consecutive parents fill a batch's lanes; they lie in
                // order in the next level.
                for w in tree.levels.windows(2) {
                    let ((pa, pb), (a, b)) = (w[0], w[1]);
                    let (upper, lower) = loc.split_at_mut(a * nt);
                    let upper = &*upper;
                    let parents = (pa..pb).map(|q| (&tree.nodes[q], &upper[q * nt..(q + 1) * nt]));
                    let mut rest = &mut lower[..(b - a) * nt];
                    let jobs: Vec<_> = lane_batches(parents)
                        .into_iter()
                        .map(|job| {
                            let lanes: usize = job.iter().map(|(nd, _)| nd.children as usize).sum();
                            let (head, tail) = std::mem::take(&mut rest).split_at_mut(lanes * nt);
                            rest = tail;
                            (job, head)
                        })
                        .collect();
                    debug_assert!(rest.is_empty());
                    jobs.into_par_iter().for_each_init(
                        || LaneBuf::zeroed(rot_buffers_len(h)),
                        |scratch, (job, lc)| l2l_batch(self.isa, h, tree, &job, lc, scratch),
                    );
                }
            }
            Scheme::Taylor(t) => {
                for &(a, b) in tree.levels.iter().skip(1) {
                    let (upper, lower) = loc.split_at_mut(a * nt);
                    let upper = &*upper;
                    lower[..(b - a) * nt]
                        .par_chunks_mut(nt)
                        .enumerate()
                        .for_each_init(
                            || vec![0.0; self.scheme.scratch()],
                            |u, (k, l)| {
                                let nd = &tree.nodes[a + k];
                                let pn = &tree.nodes[nd.parent as usize];
                                let o = nd.parent as usize * nt;
                                let v = [0, 1, 2].map(|c| nd.center[c] - pn.center[c]);
                                t.l2l(&upper[o..o + nt], v, l, u);
                            },
                        );
                }
            }
        }
        loc
    }

    /// One target's M2L sources, 8 at a time; the lanes are summed in order at the end.
    fn m2l_node(
        &self,
        ct: &[f64; 3],
        src: &[u32],
        tree: &Tree,
        mom: &[f64],
        (mu, d, acc): (&mut [Lane], &mut [Lane], &mut [Lane]),
        l: &mut [f64],
    ) {
        let Scheme::Taylor(tables) = &self.scheme else {
            unreachable!("Cartesian M2L with solid harmonics")
        };
        let nt = tables.nt;
        acc.iter_mut().for_each(|a| *a = [0.0; LANES]);
        for chunk in src.chunks(LANES) {
            let mut r = [[0.0; LANES]; 3];
            for lane in 0..LANES {
                match chunk.get(lane) {
                    Some(&s) => {
                        let cs = tree.nodes[s as usize].center;
                        for c in 0..3 {
                            r[c][lane] = ct[c] - cs[c];
                        }
                        let m = &mom[s as usize * nt..(s as usize + 1) * nt];
                        for (mu_n, v) in mu.iter_mut().zip(m) {
                            mu_n[lane] = *v;
                        }
                    }
                    None => {
                        // An empty lane: no moments, at a harmless distance.
                        r[0][lane] = 1.0;
                        r[1][lane] = 0.0;
                        r[2][lane] = 0.0;
                        for mu_n in mu.iter_mut() {
                            mu_n[lane] = 0.0;
                        }
                    }
                }
            }
            m2l_batch(self.isa, tables, self.c, self.nu, &r, mu, d, acc);
        }
        for (lk, a) in l.iter_mut().zip(acc.iter()) {
            *lk += a.iter().sum::<f64>();
        }
    }

    /// The near field, each pair once (Newton's third law): every leaf against itself
    /// (one-sided) and against its list's source ranges past it, whose sources' halves come
    /// back in buffers. Leaves go in waves of [`WAVE`] (in parallel), then each wave's
    /// results are added in leaf order, one thread: every point's sum has one order
    /// whatever the thread count. Unscaled (Σ w, Σ s·(x_i − x_j)) by position.
    fn near_field(
        &self,
        tree: &Tree,
        lists: &Lists,
        xs: &Coords,
        stop: &StopFlag,
    ) -> (Vec<f64>, Vec<[f64; 3]>) {
        let n = xs.n;
        let mut np = vec![0.0; n];
        let mut ng = vec![[0.0; 3]; n];
        type Part = (Vec<f64>, Vec<[f64; 3]>, Vec<((usize, usize), Vec<f64>)>);
        for wave in tree.leaves.chunks(WAVE) {
            if stop.is_set() {
                break;
            }
            let parts: Vec<Part> = wave
                .par_iter()
                .map(|&l| {
                    let nd = &tree.nodes[l as usize];
                    let (s, e) = (nd.start as usize, nd.end as usize);
                    let mut pn = vec![0.0; e - s];
                    let mut gn = vec![[0.0; 3]; e - s];
                    let own = [(s as u32, e as u32)];
                    near::near(self.isa, xs, &self.near, (s, e), &own, &mut pn, &mut gn);
                    let mut out = Vec::new();
                    for &(a, b) in lists.p2p.of(l as usize) {
                        let (a, b) = ((a as usize).max(e), b as usize);
                        if a >= b {
                            continue;
                        }
                        let mut buf = vec![0.0; 4 * near::block_len((a, b))];
                        near::near_block(
                            self.isa,
                            xs,
                            &self.near,
                            (s, e),
                            (a, b),
                            &mut pn,
                            &mut gn,
                            &mut buf,
                        );
                        out.push(((a, b), buf));
                    }
                    (pn, gn, out)
                })
                .collect();
            for (&l, (pn, gn, out)) in wave.iter().zip(parts) {
                let s = tree.nodes[l as usize].start as usize;
                for (k, (p, g)) in pn.iter().zip(&gn).enumerate() {
                    np[s + k] += p;
                    for c in 0..3 {
                        ng[s + k][c] += g[c];
                    }
                }
                for ((a, b), buf) in out {
                    let m = near::block_len((a, b));
                    for j in a..b {
                        let o = j - a;
                        np[j] += buf[o];
                        for c in 0..3 {
                            ng[j][c] += buf[(c + 1) * m + o];
                        }
                    }
                }
            }
        }
        (np, ng)
    }

    /// L2P and the near field at every leaf: (φ, ∇φ) by position.
    fn leaves(
        &self,
        tree: &Tree,
        lists: &Lists,
        xs: &Coords,
        loc: &[f64],
        stop: &StopFlag,
    ) -> (Vec<f64>, Vec<[f64; 3]>) {
        let n = xs.n;
        let nt = self.scheme.len();
        let (pn, gn) = self.near_field(tree, lists, xs, stop);
        let mut phi = vec![0.0; n];
        let mut g = vec![[0.0; 3]; n];
        // Disjoint output slices, one per leaf (leaves tile 0..N in position order).
        let mut parts = Vec::with_capacity(tree.leaves.len());
        let (mut rp, mut rg) = (&mut phi[..], &mut g[..]);
        for &l in &tree.leaves {
            let nd = &tree.nodes[l as usize];
            let len = (nd.end - nd.start) as usize;
            let (a, b) = std::mem::take(&mut rp).split_at_mut(len);
            let (c, d) = std::mem::take(&mut rg).split_at_mut(len);
            parts.push((l, a, c));
            rp = b;
            rg = d;
        }
        parts.into_par_iter().for_each_init(
            || self.lanes_scratch(),
            |ul, (l, ph, gr)| {
                if stop.is_set() {
                    return;
                }
                let nd = &tree.nodes[l as usize];
                let (s, e) = (nd.start as usize, nd.end as usize);
                let lo = &loc[l as usize * nt..(l as usize + 1) * nt];
                // The far field's (φ, ∇φ) into ph, gr, then the near field's added.
                match &self.scheme {
                    Scheme::Taylor(t) => {
                        l2p_leaf_taylor(self.isa, t, lo, xs, s, nd.center, ph, gr, ul)
                    }
                    Scheme::Harmonic(h) => {
                        l2p_leaf(self.isa, h, self.c, lo, xs, s, nd.center, ph, gr, ul)
                    }
                }
                for k in 0..e - s {
                    ph[k] += self.near.scale * pn[s + k];
                    for c in 0..3 {
                        gr[k][c] += self.near.grad_scale * gn[s + k][c];
                    }
                }
            },
        );
        (phi, g)
    }

    /// The error of `ev` (this far field's evaluation at `x`), measured (see [`Measured`]):
    /// against exact f64 sums at `k` evenly spaced targets, O(N·k), and against one
    /// evaluation at a higher degree at every target (interrupted by the stop flag).
    pub fn measure_error(&self, x: &[f64], ev: &Evaluation, k: usize) -> Result<Measured> {
        let k = k.min(x.len() / 3).max(1);
        let (sampled_tangential, sampled_energy) = self.sample_error(x, ev, k);
        // Degrees above p for the reference, and the truncation error's fall per degree.
        let (step, rho) = match self.scheme {
            Scheme::Harmonic(_) => (3, COULOMB_FALL),
            Scheme::Taylor(_) => (2, self.params.theta),
        };
        let rp = (self.params.p + step).min(MAX_P);
        let (reference_p, reference_tangential, reference_energy) = if rp > self.params.p {
            let mut r = FarField::with_params(
                self.pot,
                Params {
                    p: rp,
                    ..self.params
                },
            )?;
            r.isa = self.isa;
            r.stop = self.stop.clone();
            let re = r.evaluate_stoppable(x)?;
            let mut d: Vec<f64> = ev.grad.iter().zip(&re.grad).map(|(a, b)| a - b).collect();
            crate::sphere::project_tangent(x, &mut d);
            // The difference is e_p − e_rp, e_rp ≈ ρ^(rp − p)·e_p: divided by 1 − ρ^(rp − p),
            // which matters only where MAX_P leaves fewer than `step` degrees.
            let c = 1.0 / (1.0 - rho.powi((rp - self.params.p) as i32));
            let mean = crate::sphere::mean_norm(&re.grad).max(f64::MIN_POSITIVE);
            let de = (ev.energy - re.energy).abs() / re.energy.abs().max(f64::MIN_POSITIVE);
            (Some(rp), c * max_norm_or_nan(&d) / mean, c * de)
        } else {
            (None, 0.0, 0.0)
        };
        Ok(Measured {
            k,
            reference_p,
            rel_tangential: nan_max(sampled_tangential, reference_tangential),
            rel_energy: nan_max(sampled_energy, reference_energy),
            sampled_tangential,
            sampled_energy,
            reference_tangential,
            reference_energy,
        })
    }

    /// Against exact f64 sums at `k` (1 ≤ k ≤ N) evenly spaced targets: the tangential
    /// gradient's and the energy's relative errors (see [`Measured`]).
    fn sample_error(&self, x: &[f64], ev: &Evaluation, k: usize) -> (f64, f64) {
        let n = x.len() / 3;
        if n < 2 {
            return (0.0, 0.0);
        }
        let identity: Vec<u32> = (0..n as u32).collect();
        let xs = Coords::gather(x, &identity);
        let rows: Vec<(f64, f64)> = (0..k)
            .into_par_iter()
            .map(|s| {
                let i = s * n / k;
                let (mut p, mut g) = ([0.0], [[0.0; 3]]);
                near::near(
                    self.isa,
                    &xs,
                    &self.near,
                    (i, i + 1),
                    &[(0, n as u32)],
                    &mut p,
                    &mut g,
                );
                let pe = self.near.scale * p[0];
                let ge = g[0].map(|v| self.near.grad_scale * v);
                let xi = &x[3 * i..3 * i + 3];
                let d: [f64; 3] = std::array::from_fn(|c| ev.grad[3 * i + c] - ge[c]);
                let radial: f64 = (0..3).map(|c| d[c] * xi[c]).sum();
                let t = (0..3)
                    .map(|c| (d[c] - radial * xi[c]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                (t, (ev.phi[i] - pe).abs())
            })
            .collect();
        let mean = crate::sphere::mean_norm(&ev.grad).max(f64::MIN_POSITIVE);
        let max_t = rows.iter().map(|r| r.0).fold(0.0, nan_max);
        let sum_e: f64 = rows.iter().map(|r| r.1).sum();
        (
            max_t / mean,
            (n as f64 / k as f64) * sum_e / (2.0 * ev.energy.abs()).max(f64::MIN_POSITIVE),
        )
    }
}

/// The larger of two errors, NaN if either is (`f64::max` would drop a NaN and report 0).
fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// max_i |v_i| over the 3-vectors of `v`, NaN if any is NaN.
fn max_norm_or_nan(v: &[f64]) -> f64 {
    v.chunks_exact(3)
        .map(|p| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt())
        .fold(0.0, nan_max)
}

/// Solid-harmonic M2L of one target's sources by rotation ([`Harmonic::rot_batch`]),
/// `LANES` at a time; lanes summed in order.
///
/// Each pair gets the degree its own separation needs: the truncation error of a pair
/// with ρ = (r_T + r_S)/d falls as ρ^(p+1), so a pair far inside the opening test
/// (ρ < θ) meets the worst accepted pair's bound θ^(p+1) at p' + 1 = (p + 1)·ln θ/ln ρ.
/// Sources are batched by that degree (highest first, then list order).
#[allow(clippy::too_many_arguments)]
fn m2l_node_harmonic(
    isa: Isa,
    h: &Harmonic,
    adaptive: Option<f64>,
    target: &tree::Node,
    src: &[u32],
    tree: &Tree,
    mom: &[f64],
    scratch: &mut [Lane],
    l: &mut [f64],
) {
    let (nc, len) = (h.nc, h.len());
    let [xr, xi, acc_r, acc_i, rs] = rot_buffers(h, scratch);
    let ct = &target.center;
    let theta = adaptive.unwrap_or(1.0);
    let bound = (h.p + 1) as f64 * theta.ln();
    let mut order: Vec<(usize, u32)> = src
        .iter()
        .map(|&s| {
            if adaptive.is_none() {
                return (h.p, s);
            }
            let sn = &tree.nodes[s as usize];
            let d = (0..3)
                .map(|c| (ct[c] - sn.center[c]).powi(2))
                .sum::<f64>()
                .sqrt();
            let rho = (target.radius + sn.radius) / d;
            let pk = if rho > 0.0 && rho < theta {
                ((bound / rho.ln()).ceil() as usize)
                    .saturating_sub(1)
                    .clamp(1, h.p)
            } else {
                h.p
            };
            (pk, s)
        })
        .collect();
    order.sort_by(|a, b| b.0.cmp(&a.0));
    for chunk in order.chunks(LANES) {
        let pk = chunk[0].0;
        let mut r = [[0.0; LANES]; 3];
        for lane in 0..LANES {
            match chunk.get(lane) {
                Some(&(_, s)) => {
                    let cs = tree.nodes[s as usize].center;
                    for c in 0..3 {
                        r[c][lane] = ct[c] - cs[c];
                    }
                    h.spread_scaled(&mom[s as usize * len..(s as usize + 1) * len], lane, xr, xi);
                }
                None => {
                    // An empty lane: no moments, at a harmless distance.
                    r[0][lane] = 1.0;
                    r[1][lane] = 0.0;
                    r[2][lane] = 0.0;
                    clear_lane(lane, xr, xi);
                }
            }
        }
        rot_batch(isa, h, Shift::M2L, pk, &r, xr, xi, rs, acc_r, acc_i);
    }
    // Lanes in order, then the scaling back to L_k^l.
    let scale = h.rot_scale();
    for t in 0..nc {
        l[t] += acc_r[t].iter().sum::<f64>() * scale[t];
        l[nc + t] += acc_i[t].iter().sum::<f64>() * scale[t];
    }
}

/// Lanes for [`rot_buffers`]: four expansions and the rotation scratch.
fn rot_buffers_len(h: &Harmonic) -> usize {
    4 * h.nc + h.rot_scratch()
}

/// Lane `lane` of the expansion (xr, xi) emptied: a batch's unused lane adds nothing.
fn clear_lane(lane: usize, xr: &mut [Lane], xi: &mut [Lane]) {
    for (a, b) in xr.iter_mut().zip(xi.iter_mut()) {
        a[lane] = 0.0;
        b[lane] = 0.0;
    }
}

/// The four expansions and the rotation scratch of a [`rot_batch`] in `scratch`
/// ([`rot_buffers_len`] lanes).
fn rot_buffers<'a>(h: &Harmonic, scratch: &'a mut [Lane]) -> [&'a mut [Lane]; 5] {
    let nc = h.nc;
    let (xr, rest) = scratch.split_at_mut(nc);
    let (xi, rest) = rest.split_at_mut(nc);
    let (acc_r, rest) = rest.split_at_mut(nc);
    let (acc_i, rest) = rest.split_at_mut(nc);
    let (rs, _) = rest.split_at_mut(h.rot_scratch());
    acc_r.iter_mut().for_each(|a| *a = [0.0; LANES]);
    acc_i.iter_mut().for_each(|a| *a = [0.0; LANES]);
    [xr, xi, acc_r, acc_i, rs]
}

/// The non-leaf nodes of `nodes` (in order, each with its slot) in batches whose children
/// fill at most `LANES` lanes of one [`rot_batch`]: with two children a node, a batch a
/// node would leave 6 of 8 lanes empty.
fn lane_batches<'n, T>(
    nodes: impl Iterator<Item = (&'n tree::Node, T)>,
) -> Vec<Vec<(&'n tree::Node, T)>> {
    let mut jobs: Vec<Vec<(&tree::Node, T)>> = Vec::new();
    let mut lanes = LANES;
    for (nd, slot) in nodes.filter(|(nd, _)| !nd.leaf()) {
        let c = nd.children as usize;
        if lanes + c > LANES {
            jobs.push(Vec::new());
            lanes = 0;
        }
        jobs.last_mut().unwrap().push((nd, slot));
        lanes += c;
    }
    jobs
}

/// M2M of each node's children into its multipole (the node's slot), one batch by rotation
/// for `job` ([`lane_batches`]); `child(k)` is node k's multipole. Lanes past the children
/// hold nothing at offset 0 (the identity).
fn m2m_batch<'a>(
    isa: Isa,
    h: &Harmonic,
    tree: &Tree,
    child: impl Fn(usize) -> &'a [f64],
    job: Vec<(&tree::Node, &mut [f64])>,
    scratch: &mut [Lane],
) {
    let nc = h.nc;
    let [xr, xi, acc_r, acc_i, rs] = rot_buffers(h, scratch);
    let mut r = [[0.0; LANES]; 3];
    let mut lane = 0;
    for (nd, _) in &job {
        for ch in nd.first_child as usize..nd.first_child as usize + nd.children as usize {
            h.spread_scaled(child(ch), lane, xr, xi);
            for c in 0..3 {
                r[c][lane] = tree.nodes[ch].center[c] - nd.center[c];
            }
            lane += 1;
        }
    }
    for l in lane..LANES {
        clear_lane(l, xr, xi);
    }
    rot_batch(isa, h, Shift::M2M, h.p, &r, xr, xi, rs, acc_r, acc_i);
    // Each node's lanes in order, then the multipoles' scaling back.
    let scale = h.rot_scale();
    let mut lane = 0;
    for (nd, m) in job {
        let own = lane..lane + nd.children as usize;
        for t in 0..nc {
            m[t] += acc_r[t][own.clone()].iter().sum::<f64>() / scale[t];
            m[nc + t] += acc_i[t][own.clone()].iter().sum::<f64>() / scale[t];
        }
        lane = own.end;
    }
}

/// L2L of each node's local (`job`: [`lane_batches`] of nodes and locals) to its children,
/// one batch by rotation, added to `lc`: the children's locals, in order.
fn l2l_batch(
    isa: Isa,
    h: &Harmonic,
    tree: &Tree,
    job: &[(&tree::Node, &[f64])],
    lc: &mut [f64],
    scratch: &mut [Lane],
) {
    let (nc, len) = (h.nc, h.len());
    let [xr, xi, acc_r, acc_i, rs] = rot_buffers(h, scratch);
    let mut r = [[0.0; LANES]; 3];
    let mut lane = 0;
    for (nd, lp) in job {
        for ch in nd.first_child as usize..nd.first_child as usize + nd.children as usize {
            h.spread_local(lp, lane, xr, xi);
            for c in 0..3 {
                r[c][lane] = tree.nodes[ch].center[c] - nd.center[c];
            }
            lane += 1;
        }
    }
    for l in lane..LANES {
        clear_lane(l, xr, xi);
    }
    rot_batch(isa, h, Shift::L2L, h.p, &r, xr, xi, rs, acc_r, acc_i);
    let scale = h.rot_scale();
    for (lane, l) in lc.chunks_exact_mut(len).enumerate() {
        for t in 0..nc {
            l[t] += acc_r[t][lane] * scale[t];
            l[nc + t] += acc_i[t][lane] * scale[t];
        }
    }
}

/// The offsets from `center` of the points at positions `j..j + count` on lanes; the lanes
/// past `count` at offset 0 (finite, and ignored by the callers).
#[inline(always)]
fn offsets(xs: &Coords, j: usize, count: usize, center: [f64; 3]) -> [Lane; 3] {
    std::array::from_fn(|c| {
        std::array::from_fn(|l| {
            if l < count {
                xs.c[c][j + l] - center[c]
            } else {
                0.0
            }
        })
    })
}

multiversion! {
    /// P2M of a leaf's points `s..e` (positions) about `center`, `LANES` at a time,
    /// compiled for `isa`'s features.
    fn p2m_leaf(
        h: &Harmonic,
        xs: &Coords,
        s: usize,
        e: usize,
        center: [f64; 3],
        mom: &mut [f64],
        scratch: &mut [Lane],
    ) {
        for j in (s..e).step_by(LANES) {
            let count = (e - j).min(LANES);
            h.p2m_lanes(&offsets(xs, j, count, center), count, mom, scratch);
        }
    }
}

multiversion! {
    /// L2P of the local `lo` (times the kernel's constant `c`) at the leaf's points from
    /// position `s` about `center`, into `ph`, `gr` (one entry per point), `LANES` at a
    /// time, compiled for `isa`'s features.
    fn l2p_leaf(
        h: &Harmonic,
        c: f64,
        lo: &[f64],
        xs: &Coords,
        s: usize,
        center: [f64; 3],
        ph: &mut [f64],
        gr: &mut [[f64; 3]],
        scratch: &mut [Lane],
    ) {
        l2p_points(xs, s, center, c, ph, gr, |v| h.l2p_lanes(lo, v, scratch));
    }
}

/// A leaf's L2P, `LANES` points at a time: `lanes` takes the offsets of the points at
/// positions `s..` from `center` and gives their (φ, ∇φ), stored times `c` into `ph`, `gr`.
#[inline(always)]
fn l2p_points(
    xs: &Coords,
    s: usize,
    center: [f64; 3],
    c: f64,
    ph: &mut [f64],
    gr: &mut [[f64; 3]],
    mut lanes: impl FnMut(&[Lane; 3]) -> (Lane, [Lane; 3]),
) {
    let len = ph.len();
    for k0 in (0..len).step_by(LANES) {
        let count = (len - k0).min(LANES);
        let (pf, gf) = lanes(&offsets(xs, s + k0, count, center));
        for l in 0..count {
            ph[k0 + l] = c * pf[l];
            gr[k0 + l] = [0, 1, 2].map(|d| c * gf[d][l]);
        }
    }
}

multiversion! {
    /// A translation of one batch by rotation (O(p³), [`Harmonic::rot_batch`]), compiled
    /// for `isa`'s features (the loops are written for the compiler to vectorize over the
    /// 8 lanes).
    fn rot_batch(
        h: &Harmonic,
        op: Shift,
        p: usize,
        r: &[Lane; 3],
        xr: &mut [Lane],
        xi: &mut [Lane],
        scratch: &mut [Lane],
        acc_r: &mut [Lane],
        acc_i: &mut [Lane],
    ), lanes L in lanes64 {
        h.rot_batch::<{ <L as Lanes>::FUSED }>(op, p, r, xr, xi, scratch, acc_r, acc_i);
    }
}

multiversion! {
    /// M2L of one batch by Cartesian derivatives, compiled for `isa`'s features (the loops
    /// are written for the compiler to vectorize over the 8 lanes).
    fn m2l_batch(
        t: &Tables,
        c: f64,
        nu: f64,
        r: &[Lane; 3],
        mu: &[Lane],
        d: &mut [Lane],
        acc: &mut [Lane],
    ), lanes L in lanes64 {
        t.derivatives(c, nu, r, d);
        t.m2l::<{ <L as Lanes>::FUSED }>(mu, d, acc);
    }
}

multiversion! {
    /// Cartesian P2M of a leaf's points `s..e` (positions) about `center`, `LANES` at a
    /// time, added to `mom`; `scratch` holds 2·nt lanes.
    fn p2m_leaf_taylor(
        t: &Tables,
        xs: &Coords,
        s: usize,
        e: usize,
        center: [f64; 3],
        mom: &mut [f64],
        scratch: &mut [Lane],
    ) {
        let (acc, u) = scratch.split_at_mut(t.nt);
        acc.iter_mut().for_each(|a| *a = [0.0; LANES]);
        for j in (s..e).step_by(LANES) {
            let count = (e - j).min(LANES);
            let w = std::array::from_fn(|l| if l < count { 1.0 } else { 0.0 });
            t.p2m_lanes(&w, &offsets(xs, j, count, center), acc, u);
        }
        for (m, a) in mom.iter_mut().zip(acc.iter()) {
            *m += a.iter().sum::<f64>();
        }
    }
}

multiversion! {
    /// Cartesian L2P of the local `lo` at the leaf's points from position `s` about
    /// `center`, into `ph`, `gr` (one entry per point), `LANES` at a time.
    fn l2p_leaf_taylor(
        t: &Tables,
        lo: &[f64],
        xs: &Coords,
        s: usize,
        center: [f64; 3],
        ph: &mut [f64],
        gr: &mut [[f64; 3]],
        scratch: &mut [Lane],
    ), lanes L in lanes64 {
        // The kernel's constant is in the local already (the derivatives carry it).
        l2p_points(xs, s, center, 1.0, ph, gr, |v| {
            t.l2p_lanes::<{ <L as Lanes>::FUSED }>(lo, v, scratch)
        });
    }
}

impl Backend for FarField {
    fn name(&self) -> String {
        let p = self.params;
        match self.tol {
            Some(tol) => format!(
                "cpu-f64-fmm (tol {tol:.0e}: p = {}, θ = {}, leaf {})",
                p.p, p.theta, p.leaf
            ),
            None => format!(
                "cpu-f64-fmm (p = {}, θ = {}, leaf {})",
                p.p, p.theta, p.leaf
            ),
        }
    }

    fn energy_grad(&mut self, x: &[f64], grad: &mut [f64]) -> Result<f64> {
        let ev = match self.remembered.0.take() {
            Some((at, ev)) if at == x => ev,
            _ => self.evaluate_stoppable(x)?,
        };
        grad.copy_from_slice(&ev.grad);
        Ok(ev.energy)
    }

    fn set_stop(&mut self, stop: StopFlag) {
        self.stop = stop;
    }

    fn stop_flag(&self) -> StopFlag {
        self.stop.clone()
    }

    fn precision(&self) -> f64 {
        // What the optimizer asks of it: how small an energy difference between nearby
        // points it resolves. While the tree and its lists stay the same the far field's
        // error is a smooth function of the points, so differences are exact to rounding;
        // across a rebuild they are off by at most twice its absolute error. That error is
        // measured at the start where `make_good` ran (9e-13 of E on a Thomson minimum at
        // N = 10⁴, tol 1e-7, where the bound 1e-2·tol was 1e-9: at that bound the energy's
        // last falls, 1e-7 a step, read as a stall at relative gradient 2.8e-6).
        let bound = match self.energy_error {
            Some(e) if e.is_finite() => 2.0 * e,
            _ => 1e-2 * self.tol.unwrap_or(MIN_TOL),
        };
        bound.max(1e-14)
    }

    fn potential(&self) -> Potential {
        self.pot
    }

    fn pair_precision(&self) -> Precision {
        Precision::F64
    }

    fn f64_twin(&self) -> Result<Box<dyn Backend>> {
        // Its pair terms are f64: a run finishes on itself (the same energy function).
        Ok(Box::new(self.clone()))
    }
}
