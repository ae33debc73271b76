#![allow(clippy::needless_range_loop)]
//! The uniformity measures against brute force, closed forms and the paper's values.

use crate::common;

use common::{run, stderr, tmp};
use glam::{DQuat, DVec3};
use std::collections::BTreeMap;
use unisphere::generate;
use unisphere::measure::{self, distances, structure, voronoi, Options};
use unisphere::PointSet;

fn all_ordered_distances(set: &PointSet) -> Vec<f64> {
    let mut d = Vec::new();
    for i in 0..set.len() {
        for j in 0..set.len() {
            if i != j {
                d.push(set.points[i].distance(set.points[j]));
            }
        }
    }
    d.sort_by(f64::total_cmp);
    d
}

/// Table 1(a) of the paper: LP(3,2), (3,3), (4,2), (4,3) have R ≈ 1e-15 (ν = 100).
#[test]
fn separation_ratio_of_the_paper_lp_table() {
    for (m, n) in [(3, 2), (3, 3), (4, 2), (4, 3)] {
        let set = generate::lp(m, n).unwrap();
        let r = measure::measure(&set, &Options::default())
            .unwrap()
            .separation
            .r
            .unwrap();
        assert!(r.abs() < 1e-13, "LP({m},{n}): R = {r}");
    }
    // A spiral set has no separated peak: R is of order 1 (the paper's MSP table: 0.87–1.17).
    let r = measure::measure(&generate::spiral(192).unwrap(), &Options::default())
        .unwrap()
        .separation
        .r
        .unwrap();
    assert!(r > 0.3 && r < 3.0, "spiral R = {r}");
}

#[test]
fn first_peak_and_r_equal_brute_force() {
    for set in [
        generate::random(60, 4).unwrap(),
        generate::lp(2, 1).unwrap(),
        generate::spiral(150).unwrap(),
    ] {
        let n = set.len();
        let d = all_ordered_distances(&set);
        let ns = 6 * (n - 2);
        let peak = &d[..ns];
        let mean = peak.iter().sum::<f64>() / ns as f64;
        let std = (peak.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / ns as f64).sqrt();
        let rep = measure::measure(
            &set,
            &Options {
                nu: 20,
                ..Default::default()
            },
        )
        .unwrap();
        let f = &rep.first_peak;
        assert_eq!(f.count, ns);
        assert!((f.mean - mean).abs() < 1e-14 && (f.std - std).abs() < 1e-13);
        assert_eq!((f.min, f.max), (peak[0], peak[ns - 1]));
        assert!((f.std_over_mean - std / mean).abs() < 1e-12);
        // R with 1-based indices r_1 ≤ r_2 ≤ …
        let r = |k: usize| d[k - 1];
        let nu = 20;
        let num: f64 = (ns - nu..ns).map(|i| r(ns) - r(i)).sum();
        let den: f64 = (ns + 1..=ns + nu).map(|i| r(i) - r(ns)).sum();
        let got = rep.separation.r.unwrap();
        assert!(
            (got - num / den).abs() <= 1e-12 * (num / den).abs().max(1e-3),
            "{got} vs {}",
            num / den
        );
        // The alternative ratio is null when r_{n*} = r_{n*−ν} (LP(2,1): a whole orbit ends the peak).
        match rep.separation.alt {
            Some(got) => assert!(
                (got - (r(ns + nu) - r(ns)) / (r(ns) - r(ns - nu))).abs()
                    < 1e-9 * got.abs().max(1.0)
            ),
            None => assert_eq!(r(ns), r(ns - nu)),
        }
    }
}

#[test]
fn smallest_pairs_are_exact() {
    let set = generate::random(3000, 8).unwrap();
    let m = 9000;
    let got = distances::smallest_pairs(&set.points, m);
    let mut all = Vec::new();
    for i in 0..set.len() {
        for j in i + 1..set.len() {
            all.push(set.points[i].distance(set.points[j]));
        }
    }
    all.sort_by(f64::total_cmp);
    assert_eq!(got.len(), m);
    for (k, (d, _, _)) in got.iter().enumerate() {
        assert_eq!(*d, all[k], "pair {k}");
    }
}

/// Hull faces by brute force: (i, j, k) is a face iff every other point lies on one side.
fn brute_force_degrees(set: &PointSet) -> Vec<usize> {
    let p = &set.points;
    let n = p.len();
    let mut nb = vec![std::collections::BTreeSet::new(); n];
    for i in 0..n {
        for j in i + 1..n {
            for k in j + 1..n {
                let normal = (p[j] - p[i]).cross(p[k] - p[i]);
                let side = |q: DVec3| normal.dot(q - p[i]);
                let (mut pos, mut neg) = (false, false);
                for (l, &q) in p.iter().enumerate() {
                    if l != i && l != j && l != k {
                        let s = side(q);
                        pos |= s > 1e-12;
                        neg |= s < -1e-12;
                    }
                }
                if !(pos && neg) {
                    for (a, b) in [(i, j), (j, k), (i, k)] {
                        nb[a].insert(b);
                        nb[b].insert(a);
                    }
                }
            }
        }
    }
    nb.iter().map(|s| s.len()).collect()
}

#[test]
fn voronoi_neighbours_equal_the_brute_force_hull() {
    for seed in 0..5 {
        let set = generate::random(40, seed).unwrap();
        let v = voronoi::voronoi(&set.points).unwrap();
        assert_eq!(v.degree, brute_force_degrees(&set), "seed {seed}");
        assert_eq!(v.euler_sum, 12);
    }
}

#[test]
fn voronoi_counts_on_lp_octahedron_icosahedron() {
    for (m, n) in [(1, 0), (2, 0), (2, 1), (3, 2), (4, 4), (6, 1), (8, 3)] {
        let set = generate::lp(m, n).unwrap();
        let v = voronoi::voronoi(&set.points).unwrap();
        let expected: BTreeMap<usize, usize> = if set.len() == 12 {
            [(5, 12)].into()
        } else {
            [(5, 12), (6, set.len() - 12)].into()
        };
        assert_eq!(v.counts, expected, "LP({m},{n})");
    }
    let octa = PointSet::new(vec![
        DVec3::X,
        -DVec3::X,
        DVec3::Y,
        -DVec3::Y,
        DVec3::Z,
        -DVec3::Z,
    ]);
    let v = voronoi::voronoi(&octa.points).unwrap();
    assert_eq!(v.counts, [(4, 6)].into());
    // Rotated and slightly perturbed octahedron: still 6 four-fold points.
    let q = DQuat::from_axis_angle(DVec3::new(1.0, 2.0, 3.0).normalize(), 0.7);
    let jitter = PointSet::from_directions(
        octa.points
            .iter()
            .enumerate()
            .map(|(i, &p)| q * p + DVec3::splat(1e-3 * i as f64)),
    );
    assert_eq!(
        voronoi::voronoi(&jitter.points).unwrap().counts,
        [(4, 6)].into()
    );
    for n in [100, 1000, 10000] {
        let v = voronoi::voronoi(&generate::random(n, 3).unwrap().points).unwrap();
        assert_eq!(v.euler_sum, 12);
        assert_eq!(v.counts.values().sum::<usize>(), n);
    }
    assert!(voronoi::voronoi(&octa.points[..3]).is_err());
}

#[test]
fn typed_first_peak_pairs_on_lp() {
    let set = generate::lp(4, 2).unwrap();
    let rep = measure::measure(&set, &Options::default()).unwrap();
    let t = &rep.voronoi.first_peak_types;
    // 12 five-fold points, far apart: 12·5 normal–defect bonds (both directions), no defect–defect.
    assert_eq!(t["defect_defect"].count, 0);
    assert_eq!(t["normal_defect"].count, 2 * 12 * 5);
    assert_eq!(
        t.values().map(|s| s.count).sum::<usize>(),
        rep.first_peak.count
    );
}

#[test]
fn structure_factor_fast_equals_direct_and_symmetries() {
    for set in [
        generate::random(250, 2).unwrap(),
        generate::lp(3, 2).unwrap(),
        generate::spiral(300).unwrap(),
    ] {
        let fast = structure::structure_factor(&set.points, 40);
        let direct = structure::structure_factor_direct(&set.points, 40);
        for (l, (a, b)) in fast.iter().zip(&direct).enumerate() {
            assert!((a - b).abs() < 1e-9 * b.abs().max(1.0), "ℓ={l}: {a} vs {b}");
        }
        assert!((fast[0] - set.len() as f64).abs() < 1e-9);
    }
    // Antipodal sets: S(ℓ) = 0 for odd ℓ.
    for set in [generate::lp(4, 0).unwrap(), generate::lp(3, 3).unwrap()] {
        let s = structure::structure_factor(&set.points, 30);
        for l in (1..=30).step_by(2) {
            assert!(s[l].abs() < 1e-10, "ℓ={l}: {}", s[l]);
        }
        assert!(s[2..].iter().step_by(2).any(|v| v.abs() > 1e-6));
    }
}

#[test]
fn cap_variance_vanishes_at_half_sphere_for_lp_and_series_matches_monte_carlo() {
    let half = [std::f64::consts::FRAC_PI_2];
    let lp = generate::lp(4, 4).unwrap();
    let (mc, _) = structure::cap_variance_mc(&lp.points, &half, 5000, 3);
    assert!(mc[0] < 1e-12, "σ²(π/2) = {}", mc[0]);
    let s = structure::structure_factor(&lp.points, 60);
    assert!(structure::cap_variance_legendre(&s, lp.len(), &half)[0].abs() < 1e-9);
    // Random set: the Legendre series (ℓ ≤ 600) and 20 000 Monte Carlo centres agree.
    let set = generate::random(100, 11).unwrap();
    let thetas: Vec<f64> = [30.0f64, 60.0, 90.0, 120.0]
        .iter()
        .map(|d| d.to_radians())
        .collect();
    let (mc, err) = structure::cap_variance_mc(&set.points, &thetas, 20_000, 5);
    let s = structure::structure_factor(&set.points, 600);
    let series = structure::cap_variance_legendre(&s, set.len(), &thetas);
    for k in 0..thetas.len() {
        let tol = 4.0 * err[k] + 0.01 * series[k];
        assert!(
            (mc[k] - series[k]).abs() < tol,
            "θ={}: MC {} ± {} vs series {}",
            thetas[k],
            mc[k],
            err[k],
            series[k]
        );
    }
}

#[test]
fn every_metric_is_rotation_invariant() {
    let set = generate::random(500, 21).unwrap();
    let rot = set.rotated(DQuat::from_axis_angle(
        DVec3::new(-0.2, 0.9, 0.4).normalize(),
        2.1,
    ));
    let o = Options {
        lmax: Some(20),
        energies: Some(true),
        riesz: Some(2.0),
        ..Default::default()
    };
    let (a, b) = (
        measure::measure(&set, &o).unwrap(),
        measure::measure(&rot, &o).unwrap(),
    );
    let close = |x: f64, y: f64| (x - y).abs() <= 1e-9 * x.abs().max(1e-12);
    assert!(
        close(a.first_peak.mean, b.first_peak.mean) && close(a.first_peak.std, b.first_peak.std)
    );
    assert!(close(a.separation.r.unwrap(), b.separation.r.unwrap()));
    assert_eq!(a.voronoi.counts, b.voronoi.counts);
    assert!(
        close(a.energy.coulomb.unwrap(), b.energy.coulomb.unwrap())
            && close(a.energy.harmonic, b.energy.harmonic)
    );
    assert!(close(a.energy.riesz.unwrap(), b.energy.riesz.unwrap()));
    for (x, y) in a
        .structure_factor
        .unwrap()
        .s
        .iter()
        .zip(&b.structure_factor.unwrap().s)
    {
        assert!((x - y).abs() < 1e-8 * x.abs().max(1.0));
    }
}

#[test]
fn energies_equal_brute_force() {
    let set = generate::random(120, 6).unwrap();
    let o = Options {
        energies: Some(true),
        riesz: Some(3.0),
        ..Default::default()
    };
    let e = measure::measure(&set, &o).unwrap().energy;
    let (mut c, mut l, mut h, mut r, mut dmin) = (0.0, 0.0, 0.0, 0.0, f64::INFINITY);
    for i in 0..set.len() {
        for j in i + 1..set.len() {
            let d = set.points[i].distance(set.points[j]);
            (c, l, h, r) = (c + 1.0 / d, l - d.ln(), h + d * d, r + d.powi(-3));
            dmin = dmin.min(d);
        }
    }
    let rel = |a: f64, b: f64| ((a - b) / b).abs();
    assert!(
        rel(e.coulomb.unwrap(), c) < 1e-13
            && rel(e.log.unwrap(), l) < 1e-12
            && rel(e.harmonic, h) < 1e-12
    );
    assert!(rel(e.riesz.unwrap(), r) < 1e-13);
    assert_eq!(e.min_distance, dmin);
    assert!((e.min_angle_deg - (2.0 * (dmin / 2.0).asin()).to_degrees()).abs() < 1e-12);
}

#[test]
fn histograms_match_brute_force_and_integrate_to_one() {
    let set = generate::random(300, 2).unwrap();
    let h = distances::histograms(&set.points, 40);
    for dens in [&h.r, &h.u] {
        assert!((dens.iter().sum::<f64>() * 2.0 / 40.0 - 1.0).abs() < 1e-12);
    }
    assert!((h.theta.iter().sum::<f64>() * std::f64::consts::PI / 40.0 - 1.0).abs() < 1e-12);
    let mut counts = [0usize; 40];
    for i in 0..set.len() {
        for j in 0..set.len() {
            if i != j {
                let k = ((set.points[i].distance(set.points[j]) / 2.0 * 40.0) as usize).min(39);
                counts[k] += 1;
            }
        }
    }
    let mut theta = [0usize; 40];
    for i in 0..set.len() {
        for j in 0..set.len() {
            if i != j {
                let a = set.points[i].dot(set.points[j]).clamp(-1.0, 1.0).acos();
                theta[((a / std::f64::consts::PI * 40.0) as usize).min(39)] += 1;
            }
        }
    }
    let pairs = (set.len() * (set.len() - 1)) as f64;
    for k in 0..40 {
        assert!((h.r[k] - counts[k] as f64 / pairs / 0.05).abs() < 1e-12);
        let dt = std::f64::consts::PI / 40.0;
        assert!(
            (h.theta[k] - theta[k] as f64 / pairs / dt).abs() < 1e-12,
            "θ bin {k}"
        );
    }
}

#[test]
fn cli_measure_json_keys_hist_and_errors() {
    let dir = tempfile::tempdir().unwrap();
    let pts = tmp(&dir, "lp.npy");
    generate::lp(3, 2).unwrap().write(&pts).unwrap();
    let hist = tmp(&dir, "g.csv");
    let o = run(&[
        "measure",
        "-i",
        pts.to_str().unwrap(),
        "--json",
        "--lmax",
        "10",
        "--caps",
        "500",
        "--hist",
        hist.to_str().unwrap(),
        "--bins",
        "50",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for key in [
        "count",
        "mean",
        "min",
        "max",
        "mean_minus_min",
        "std",
        "std_over_mean",
    ] {
        assert!(v["first_peak"][key].is_number(), "first_peak.{key}");
    }
    for key in ["nu", "R", "alt"] {
        assert!(v["separation"].get(key).is_some(), "separation.{key}");
    }
    assert_eq!(v["voronoi"]["counts"]["5"], 12);
    assert_eq!(v["voronoi"]["counts"]["6"], 180);
    assert_eq!(v["voronoi"]["euler_sum"], 12);
    // LP's 12 five-fold cells are isolated: 12 clusters of one defect, charge +1.
    assert_eq!(v["voronoi"]["clusters"]["count"], 12);
    assert_eq!(v["voronoi"]["clusters"]["by_charge"]["1"], 12);
    assert_eq!(v["voronoi"]["clusters"]["largest"], 1);
    for key in [
        "coulomb",
        "log",
        "harmonic",
        "min_distance",
        "min_angle_deg",
    ] {
        assert!(v["energy"][key].is_number(), "energy.{key}");
    }
    assert_eq!(v["structure_factor"]["l"].as_array().unwrap().len(), 11);
    assert_eq!(v["cap_variance"]["theta"].as_array().unwrap().len(), 90);
    let text = std::fs::read_to_string(&hist).unwrap();
    assert!(text.starts_with("r,g,g_random,u,p_u,p_u_random,theta,p_theta,p_theta_random\n"));
    assert_eq!(text.lines().count(), 51);
    // Human table.
    let o = run(&["measure", "-i", pts.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("V5 = 12"));
    // Too few points, duplicates: clear errors.
    let small = tmp(&dir, "small.csv");
    std::fs::write(&small, "x,y,z\n1,0,0\n0,1,0\n0,0,1\n").unwrap();
    let o = run(&["measure", "-i", small.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("at least 4 points"), "{}", stderr(&o));
    let dup = tmp(&dir, "dup.csv");
    std::fs::write(&dup, "x,y,z\n1,0,0\n0,1,0\n0,0,1\n0,0,-1\n1,0,0\n").unwrap();
    let o = run(&["measure", "-i", dup.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("duplicates"), "{}", stderr(&o));
}
