//! The quadrature literature's measures (covering radius, mesh ratio, L2 cap discrepancy,
//! worst-case error) and the Riesz s < 0 energies, against independent computations:
//! brute-force Voronoi vertices and dense samples, closed forms, a Monte Carlo estimate of
//! the discrepancy, compensated brute-force sums and the expectation for random points.

use crate::common;

use common::{rel_err, run, stderr, stdout, tmp};
use glam::DVec3;
use rand::{Rng, SeedableRng};
use unisphere::backend::{make, reference::CpuF64Scalar, Backend, BackendKind};
use unisphere::generate;
use unisphere::measure::{self, qmc, voronoi, Options};
use unisphere::optimize::{optimize, Options as OptOptions};
use unisphere::potential::{Kind, Potential};
use unisphere::sum::NeumaierSum;
use unisphere::PointSet;

fn set_of(v: &[[f64; 3]]) -> PointSet {
    PointSet::from_directions(v.iter().map(|&p| DVec3::from_array(p)))
}

/// The largest empty cap through three points, by brute force over all triples: each
/// triple's two circumcentres, kept when no point lies strictly closer than the triple.
fn brute_covering(pts: &[DVec3]) -> f64 {
    let n = pts.len();
    let mut best: f64 = 0.0;
    for i in 0..n {
        for j in i + 1..n {
            for k in j + 1..n {
                let c = (pts[j] - pts[i]).cross(pts[k] - pts[i]).normalize();
                for c in [c, -c] {
                    let r = c.distance(pts[i]);
                    if r <= best {
                        continue;
                    }
                    let empty = pts.iter().all(|p| p.distance(c) >= r * (1.0 - 1e-12));
                    if empty {
                        best = r;
                    }
                }
            }
        }
    }
    best
}

fn nearest(pts: &[DVec3], q: DVec3) -> f64 {
    pts.iter()
        .map(|p| p.distance_squared(q))
        .fold(f64::INFINITY, f64::min)
        .sqrt()
}

/// The covering radius from the exact hull equals the brute-force largest empty cap on
/// seeded random sets (N = 20–120), and a dense sample of the sphere never finds a point
/// farther from the set (N up to 2000), while it comes within its own spacing of h.
#[test]
fn covering_radius_equals_brute_force() {
    for (n, seed) in [(20, 1), (47, 2), (120, 3)] {
        let set = generate::random(n, seed).unwrap();
        let h = voronoi::voronoi(&set.points).unwrap().covering;
        let b = brute_covering(&set.points);
        assert!(
            (h.chord - b).abs() <= 1e-12,
            "N={n}: hull {} vs brute {b}",
            h.chord
        );
        let at = DVec3::from_array(h.at);
        assert!((nearest(&set.points, at) - h.chord).abs() < 1e-12);
    }
    // A dense sample (Fibonacci, M points: every point of the sphere lies within ≈ 1.1·√(4π/M)
    // of one of them) bounds h from below to within that spacing.
    let m = 200_000;
    let sample = generate::fibonacci(m).unwrap();
    let spacing = (4.0 * std::f64::consts::PI / m as f64).sqrt();
    for (n, seed) in [(500, 4), (2000, 5)] {
        let set = generate::random(n, seed).unwrap();
        let h = voronoi::voronoi(&set.points).unwrap().covering;
        use rayon::prelude::*;
        let far = sample
            .points
            .par_iter()
            .map(|&q| nearest(&set.points, q))
            .reduce(|| 0.0, f64::max);
        assert!(
            far <= h.chord + 1e-12,
            "N={n}: sample {far} > h {}",
            h.chord
        );
        assert!(
            far >= h.chord - 1.2 * spacing,
            "N={n}: sample {far} far below h {}",
            h.chord
        );
        let at = DVec3::from_array(h.at);
        assert!((nearest(&set.points, at) - h.chord).abs() < 1e-12);
        assert!((2.0 * (h.angle_deg.to_radians() / 2.0).sin() - h.chord).abs() < 1e-14);
    }
}

/// Octahedron and cube: h = arccos(1/√3) = 54.7356°; icosahedron: 37.3774° (its vertex to a
/// face centre); rotated, in the measure report, with the mesh ratio 2h/δ.
#[test]
fn covering_radius_of_the_platonic_solids() {
    let s = 1.0 / 3f64.sqrt();
    let octa = set_of(&[
        [1., 0., 0.],
        [-1., 0., 0.],
        [0., 1., 0.],
        [0., -1., 0.],
        [0., 0., 1.],
        [0., 0., -1.],
    ]);
    let mut cube = Vec::new();
    for a in [-s, s] {
        for b in [-s, s] {
            for c in [-s, s] {
                cube.push([a, b, c]);
            }
        }
    }
    let cube = set_of(&cube);
    let ico = generate::lp(1, 0).unwrap();
    let ico_h = (1.0 / 3f64.sqrt() * ((5.0 + 2.0 * 5f64.sqrt()) / 5.0).sqrt())
        .acos()
        .to_degrees();
    assert!((ico_h - 37.377_368_14).abs() < 1e-7, "{ico_h}");
    let rot = glam::DQuat::from_euler(glam::EulerRot::ZYX, 0.3, -1.1, 2.0);
    for (name, set, h, delta) in [
        ("octahedron", octa, 54.735_610_317_245_35, 90.0),
        ("cube", cube, 54.735_610_317_245_35, 70.528_779_365_509_3),
        ("icosahedron", ico, ico_h, 63.434_948_822_922_01),
    ] {
        for set in [
            set.clone(),
            PointSet::from_directions(set.points.iter().map(|&p| rot * p)),
        ] {
            let r = measure::measure(&set, &Options::default()).unwrap();
            let c = r.covering_radius.unwrap();
            assert!(
                (c.angle_deg - h).abs() < 1e-9,
                "{name}: {} vs {h}",
                c.angle_deg
            );
            assert!(
                (r.mesh_ratio.unwrap() - 2.0 * h / delta).abs() < 1e-9,
                "{name}"
            );
        }
    }
}

/// D² by Monte Carlo over cap centres w, the integral over the cap height τ ∈ [−1, 1] done
/// exactly for each w (f(τ) = #{x_i·w ≥ τ}/N − (1 − τ)/2 is piecewise linear in τ):
/// (estimate, standard error).
fn discrepancy_mc(pts: &[DVec3], centres: usize, seed: u64) -> (f64, f64) {
    let n = pts.len() as f64;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let (mut s, mut s2) = (0.0, 0.0);
    for _ in 0..centres {
        let w = loop {
            let v = DVec3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            if (0.01..=1.0).contains(&v.length_squared()) {
                break v.normalize();
            }
        };
        let mut p: Vec<f64> = pts.iter().map(|x| x.dot(w)).collect();
        p.sort_by(|a, b| b.total_cmp(a));
        // On (p[k], p[k−1]) the count is k; g = k/N − 1/2 + τ/2, ∫ g² dτ = (2/3)[g³].
        let piece = |k: usize, lo: f64, hi: f64| {
            let g = |t: f64| k as f64 / n - 0.5 + 0.5 * t;
            2.0 / 3.0 * (g(hi).powi(3) - g(lo).powi(3))
        };
        let mut v = 0.0;
        let mut hi = 1.0;
        for (k, &pk) in p.iter().enumerate() {
            v += piece(k, pk, hi);
            hi = pk;
        }
        v += piece(p.len(), -1.0, hi);
        s += v;
        s2 += v * v;
    }
    let m = centres as f64;
    let mean = s / m;
    (mean, ((s2 / m - mean * mean) / (m - 1.0)).sqrt())
}

/// Stolarsky: (1/N²)Σ|x_i − x_j| + 4D² = 4/3, checked against an independent Monte Carlo
/// estimate of D² (caps of every height, 40 000 centres) to 4 standard errors.
#[test]
fn stolarsky_equals_monte_carlo_discrepancy() {
    let mut sets = vec![generate::lp(1, 0).unwrap(), generate::spiral(30).unwrap()];
    for (n, seed) in [(5, 1), (17, 2), (60, 3)] {
        sets.push(generate::random(n, seed).unwrap());
    }
    for set in &sets {
        let sums = qmc::distance_sums(&set.points, None);
        let d = sums.cap_discrepancy_l2();
        let (mc, err) = discrepancy_mc(&set.points, 40_000, 9);
        assert!(
            err < 0.03 * mc,
            "N={}: MC too noisy ({err:.2e} of {mc:.2e})",
            set.len()
        );
        assert!(
            (d * d - mc).abs() < 4.0 * err,
            "N={}: Stolarsky D² = {:.6e}, Monte Carlo {mc:.6e} ± {err:.1e}",
            set.len(),
            d * d
        );
        // And the identity itself, against a brute-force ordered-pair sum.
        let n = set.len() as f64;
        let mut s = NeumaierSum::default();
        for a in &set.points {
            for b in &set.points {
                s.add(a.distance(*b));
            }
        }
        assert!((s.value() / (n * n) + 4.0 * d * d - 4.0 / 3.0).abs() < 1e-14);
    }
    // One point: D² = 1/3 (∫ of u − u², u = (1 − τ)/2).
    let one = qmc::distance_sums(&[DVec3::Z], None);
    assert!((one.cap_discrepancy_l2().powi(2) - 1.0 / 3.0).abs() < 1e-15);
}

/// V_t = ∫∫|x − y|^t dσdσ = 2^(t+1)/(t + 2), against Simpson's rule on ∫(2 − 2u)^(t/2) du/2.
#[test]
fn mean_distance_power_is_the_sphere_mean() {
    for t in [0.3, 0.5, 1.0, 1.4, 1.9] {
        // u = 1 − v²/2 (v the chord): ∫_0^2 v^t · v/2 dv, smooth for Simpson.
        let k = 20_000;
        let h = 2.0 / k as f64;
        let f = |v: f64| v.powf(t) * v / 2.0;
        let mut s = f(0.0) + f(2.0);
        for i in 1..k {
            s += f(i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
        }
        let simpson = s * h / 3.0;
        assert!(
            (simpson - qmc::mean_distance_power(t)).abs() < 1e-9,
            "t={t}: {simpson} vs {}",
            qmc::mean_distance_power(t)
        );
    }
}

/// wce² ≥ 0 and never 0 at finite N, equal to V_t − (1/N²)Σ|x_i − x_j|^t by brute force
/// within its stated rounding bound, for s = 3/2 and other s.
#[test]
fn wce_is_positive_and_equals_brute_force() {
    let mut sets = vec![
        generate::lp(1, 0).unwrap(),
        generate::lp(4, 2).unwrap(),
        generate::healpix(8, false).unwrap(),
        generate::fibonacci(1000).unwrap(),
    ];
    for (n, seed) in [(4, 1), (50, 2), (777, 3)] {
        sets.push(generate::random(n, seed).unwrap());
    }
    for set in &sets {
        let n = set.len() as f64;
        for s in [1.5, 1.1, 1.25, 1.8] {
            let t = 2.0 * s - 2.0;
            let sums = qmc::distance_sums(&set.points, (s != 1.5).then_some(t));
            let w = if s == 1.5 {
                sums.wce_3_2()
            } else {
                sums.wce_t().unwrap()
            };
            assert_eq!(w.s, s);
            assert!(w.squared > 0.0, "N={n} s={s}: wce² = {}", w.squared);
            assert!(w.squared_rounding_bound < 1e-6 * w.squared);
            let mut b = NeumaierSum::default();
            for i in 0..set.len() {
                for j in i + 1..set.len() {
                    b.add(2.0 * set.points[i].distance(set.points[j]).powf(t));
                }
            }
            let brute = qmc::mean_distance_power(t) - b.value() / (n * n);
            // The brute force rounds like the pass; allow both their bounds.
            assert!(
                (brute - w.squared).abs() <= 2.0 * w.squared_rounding_bound,
                "N={n} s={s}: {brute:.15e} vs {:.15e} (bound {:.1e})",
                w.squared,
                w.squared_rounding_bound
            );
        }
    }
}

/// Random points: E[wce²] = V_t/N exactly, so wce falls like N^(−1/2): the mean of wce² over
/// seeded sets matches V_t/N, and the log-log slope of √mean(wce²) fits −1/2.
#[test]
fn wce_of_random_points_falls_like_n_to_the_minus_half() {
    let sizes = [100usize, 200, 400, 800, 1600, 3200];
    let seeds = 12;
    for s in [1.5, 1.25] {
        let t = 2.0 * s - 2.0;
        let v = qmc::mean_distance_power(t);
        let (mut lx, mut ly) = (Vec::new(), Vec::new());
        for &n in &sizes {
            let vals: Vec<f64> = (0..seeds)
                .map(|k| {
                    let set = generate::random(n, 1000 * n as u64 + k).unwrap();
                    let sums = qmc::distance_sums(&set.points, (s != 1.5).then_some(t));
                    if s == 1.5 {
                        sums.wce_3_2().squared
                    } else {
                        sums.wce_t().unwrap().squared
                    }
                })
                .collect();
            let mean = vals.iter().sum::<f64>() / seeds as f64;
            let sd =
                (vals.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (seeds - 1) as f64).sqrt();
            let se = sd / (seeds as f64).sqrt();
            assert!(
                (mean - v / n as f64).abs() < 4.0 * se,
                "s={s} N={n}: mean wce² {mean:.4e} vs V/N {:.4e} ± {se:.1e}",
                v / n as f64
            );
            lx.push((n as f64).ln());
            ly.push(0.5 * mean.ln());
        }
        let k = lx.len() as f64;
        let (mx, my) = (lx.iter().sum::<f64>() / k, ly.iter().sum::<f64>() / k);
        let slope = lx
            .iter()
            .zip(&ly)
            .map(|(x, y)| (x - mx) * (y - my))
            .sum::<f64>()
            / lx.iter().map(|x| (x - mx).powi(2)).sum::<f64>();
        assert!((slope + 0.5).abs() < 0.05, "s={s}: slope {slope}");
    }
}

/// Riesz s < 0 (and the log energy at s = 0) in `measure` ≡ a compensated brute-force sum;
/// the sum of distances equals the s = −1 energy.
#[test]
fn riesz_negative_energies_equal_brute_force() {
    for set in [
        generate::random(300, 7).unwrap(),
        generate::lp(5, 1).unwrap(),
    ] {
        for s in [-1.0, -0.5, -1.7, -3.0, 0.0] {
            let r = measure::measure(
                &set,
                &Options {
                    riesz: Some(s),
                    ..Default::default()
                },
            )
            .unwrap();
            let mut b = NeumaierSum::default();
            for i in 0..set.len() {
                for j in i + 1..set.len() {
                    let d = set.points[i].distance(set.points[j]);
                    b.add(if s == 0.0 { -d.ln() } else { d.powf(-s) });
                }
            }
            let e = r.energy.riesz.unwrap();
            assert!(
                ((e - b.value()) / b.value()).abs() < 1e-14,
                "s={s}: {e} vs {}",
                b.value()
            );
            if s == -1.0 {
                let d = r.energy.distance_sum.unwrap();
                assert!(((d - e) / e).abs() < 1e-14);
            }
            if s == 0.0 {
                assert!(((e - r.energy.log.unwrap()) / e).abs() < 1e-14);
            }
        }
    }
}

/// The optimizer's Riesz s < 0 is V = −r^|s| on every kernel: the reference energy is
/// −Σ r^|s| (brute force), its gradient the finite differences, the f64 SIMD and f32
/// (`cpu`, `gpu` on lavapipe) kernels equal it; s = 0 and s ≤ −2 are refused.
#[test]
fn riesz_negative_potential_on_every_kernel() {
    let set = generate::random(401, 3).unwrap();
    let x = set.to_flat();
    for s in [-1.0, -0.5, -1.5] {
        let pot = Potential::new(Kind::Riesz, Some(s), None, set.len()).unwrap();
        let mut g_ref = vec![0.0; x.len()];
        let e_ref = CpuF64Scalar::new(pot).energy_grad(&x, &mut g_ref).unwrap();
        let mut b = NeumaierSum::default();
        for i in 0..set.len() {
            for j in i + 1..set.len() {
                b.add(-set.points[i].distance(set.points[j]).powf(-s));
            }
        }
        assert!(((e_ref - b.value()) / b.value()).abs() < 1e-13, "s={s}");
        // Finite differences of the energy along the gradient's own coordinates.
        let h = 1e-6;
        for k in [0usize, 7, 600] {
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[k] += h;
            xm[k] -= h;
            let mut g = vec![0.0; x.len()];
            let ep = CpuF64Scalar::new(pot).energy_grad(&xp, &mut g).unwrap();
            let em = CpuF64Scalar::new(pot).energy_grad(&xm, &mut g).unwrap();
            let fd = (ep - em) / (2.0 * h);
            assert!(
                (fd - g_ref[k]).abs() < 1e-5 * g_ref[k].abs().max(1.0),
                "s={s} k={k}: fd {fd} vs {}",
                g_ref[k]
            );
        }
        let mut kinds = vec![(BackendKind::CpuF64Simd, 1e-13), (BackendKind::Cpu, 1e-6)];
        let gpu = unisphere::backend::gpu::GpuBackend::new(pot, &Default::default());
        match gpu {
            Ok(_) => kinds.push((BackendKind::Gpu, 1e-5)),
            Err(e) => eprintln!("skipped gpu: {e}"),
        }
        for (kind, tol) in kinds {
            let mut be: Box<dyn Backend> = make(kind, pot).unwrap();
            let mut g = vec![0.0; x.len()];
            let e = be.energy_grad(&x, &mut g).unwrap();
            let (ee, ge) = (((e - e_ref) / e_ref).abs(), rel_err(&g, &g_ref));
            assert!(
                ee < tol && ge < 10.0 * tol,
                "{kind:?} s={s}: energy {ee:.1e} grad {ge:.1e}"
            );
        }
    }
    for bad in [0.0, -2.0, -2.5, f64::NAN] {
        let e = Potential::new(Kind::Riesz, Some(bad), None, 10).unwrap_err();
        assert!(e.to_string().contains("Riesz exponent"), "{e}");
    }
    // V1 keeps α > 0.
    assert!(Potential::new(Kind::V1, Some(-1.0), None, 10).is_err());
}

/// Maximising the sum of distances: `optimize -p riesz -a -1` from random points raises
/// Σ|x_i − x_j| and lowers wce (a QMC-design direction) and converges.
#[test]
fn optimizing_riesz_minus_one_maximises_the_sum_of_distances() {
    let start = generate::random(200, 21).unwrap();
    let pot = Potential::new(Kind::Riesz, Some(-1.0), None, start.len()).unwrap();
    let out = optimize(&start, &mut CpuF64Scalar::new(pot), &OptOptions::default()).unwrap();
    let before = qmc::distance_sums(&start.points, None);
    let after = qmc::distance_sums(&out.points.points, None);
    assert!(after.distance_sum() > before.distance_sum());
    assert!((out.energy + after.distance_sum()).abs() < 1e-9 * after.distance_sum());
    assert!(after.wce_3_2().value < 0.5 * before.wce_3_2().value);
    assert!(
        matches!(out.reason, unisphere::optimize::StopReason::Converged),
        "{:?}",
        out.reason
    );
}

/// The CLI: table rows, --json keys, --wce-s, and the errors worded with flag names.
#[test]
fn cli_reports_the_qmc_measures() {
    let dir = tempfile::tempdir().unwrap();
    let f = tmp(&dir, "p.csv");
    let o = run(&[
        "generate",
        "random",
        "--count",
        "300",
        "-o",
        f.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(&[
        "measure",
        "-i",
        f.to_str().unwrap(),
        "--json",
        "--wce-s",
        "1.25",
        "--riesz",
        "-1",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let set = PointSet::read(&f).unwrap().0;
    let r = measure::measure(
        &set,
        &Options {
            wce_s: Some(1.25),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(
        v["covering_radius"]["chord"].as_f64(),
        Some(r.covering_radius.unwrap().chord)
    );
    assert!(v["covering_radius"]["angle_deg"].is_f64());
    assert_eq!(v["mesh_ratio"].as_f64(), r.mesh_ratio);
    assert_eq!(v["cap_discrepancy_l2"].as_f64(), r.cap_discrepancy_l2);
    assert_eq!(v["wce"][0]["s"].as_f64(), Some(1.5));
    assert_eq!(v["wce"][1]["s"].as_f64(), Some(1.25));
    assert_eq!(v["wce"][1]["value"].as_f64(), Some(r.wce[1].value));
    assert!(v["wce"][0]["squared_rounding_bound"].is_f64());
    assert_eq!(v["energy"]["distance_sum"].as_f64(), r.energy.distance_sum);
    assert_eq!(v["energy"]["riesz"].as_f64(), r.energy.distance_sum);
    let o = run(&["measure", "-i", f.to_str().unwrap()]);
    let t = stdout(&o);
    for row in [
        "covering radius",
        "mesh ratio",
        "cap discrepancy L2",
        "wce H^{3/2}",
        "Σ distances",
    ] {
        assert!(t.contains(row), "no {row} in\n{t}");
    }
    for bad in ["2", "1", "0.5", "nan"] {
        let o = run(&["measure", "-i", f.to_str().unwrap(), "--wce-s", bad]);
        assert!(!o.status.success());
        assert!(
            stderr(&o).contains("--wce-s must lie strictly between 1 and 2"),
            "{}",
            stderr(&o)
        );
    }
    let o = run(&[
        "optimize",
        "-i",
        f.to_str().unwrap(),
        "-o",
        tmp(&dir, "o.csv").to_str().unwrap(),
        "-p",
        "riesz",
        "-a",
        "0",
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("--potential riesz needs --alpha S > 0 or −2 < S < 0"),
        "{}",
        stderr(&o)
    );
}

/// The QMC figure: two log-log panels (wce, D) with a series per family and the two rates;
/// the random rate is √(4/(3N)) (D: half of it), the data are the measures' own; the slope of
/// a QMC family is near −3/4 and random's near −1/2; `plot qmc` writes it from point files.
#[test]
fn qmc_figure_holds_the_measures_and_the_rates() {
    use unisphere::experiments::figures::{qmc_point, qmc_slopes, qmc_vs_n};
    use unisphere::report::plot::{Layer, Scale};
    let mut pts = Vec::new();
    for (k, n) in [200usize, 800, 3200].into_iter().enumerate() {
        pts.push(qmc_point("Fibonacci", &generate::fibonacci(n).unwrap()).unwrap());
        // Random: the mean wce² of several seeds, so the slope fit is not one seed's noise.
        let mut p = qmc_point("random", &generate::random(n, 5).unwrap()).unwrap();
        let m: f64 = (0..16)
            .map(|s| {
                qmc::distance_sums(
                    &generate::random(n, 100 * k as u64 + s).unwrap().points,
                    None,
                )
                .wce_3_2()
                .squared
            })
            .sum::<f64>()
            / 16.0;
        p.wce = m.sqrt();
        pts.push(p);
    }
    let direct = measure::measure(&generate::fibonacci(800).unwrap(), &Options::default()).unwrap();
    assert_eq!(pts[2].wce, direct.wce[0].value);
    assert_eq!(
        pts[2].cap_discrepancy_l2,
        direct.cap_discrepancy_l2.unwrap()
    );
    let slopes = qmc_slopes(&pts);
    let slope = |f: &str| slopes.iter().find(|s| s.0 == f).unwrap().1;
    assert!((slope("Fibonacci") + 0.75).abs() < 0.05, "{slopes:?}");
    assert!((slope("random") + 0.5).abs() < 0.08, "{slopes:?}");
    let fig = qmc_vs_n(&pts);
    assert_eq!(fig.panels.len(), 2);
    for (panel, factor) in fig.panels.iter().zip([1.0, 0.5]) {
        assert_eq!((panel.x_scale, panel.y_scale), (Scale::Log, Scale::Log));
        let series: Vec<_> = panel
            .layers
            .iter()
            .filter_map(|l| match l {
                Layer::Series(s) => Some(s),
                _ => None,
            })
            .collect();
        assert_eq!(series.len(), 4);
        let random = series
            .iter()
            .find(|s| s.label.contains("(random, RMS)"))
            .unwrap();
        for (x, y) in random.x.iter().zip(&random.y) {
            assert!((y - factor * (4.0 / (3.0 * x)).sqrt()).abs() < 1e-15);
        }
        let fast = series
            .iter()
            .find(|s| s.label.contains("N^(−3/4)"))
            .unwrap();
        let r = fast.y[0] / fast.y[fast.y.len() - 1];
        let want = (fast.x[fast.x.len() - 1] / fast.x[0]).powf(0.75);
        assert!((r / want - 1.0).abs() < 1e-12);
    }
    let dir = tempfile::tempdir().unwrap();
    let mut args = vec!["plot".to_string(), "qmc".into()];
    for (name, set) in [
        ("fib_200", generate::fibonacci(200).unwrap()),
        ("fib_500", generate::fibonacci(500).unwrap()),
        ("rnd_200", generate::random(200, 1).unwrap()),
    ] {
        let p = tmp(&dir, &format!("{name}.csv"));
        set.write(&p).unwrap();
        args.extend(["-i".into(), p.to_str().unwrap().to_string()]);
    }
    let png = tmp(&dir, "q.png");
    args.extend(["-o".into(), png.to_str().unwrap().to_string()]);
    let o = run(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(o.status.success(), "{}", stderr(&o));
    let b = std::fs::read(&png).unwrap();
    assert!(b.len() > 1000 && b.starts_with(b"\x89PNG\r\n\x1a\n"));
}
