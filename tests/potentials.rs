//! The potentials, their gradients, and the fast CPU backend against the f64 reference.

use crate::common;

use common::rel_err;
use unisphere::backend::cpu_f32::CpuF32;
use unisphere::backend::kernel::Isa;
use unisphere::backend::reference::CpuF64Scalar;
use unisphere::backend::Backend;
use unisphere::error::PotentialError;
use unisphere::generate;
use unisphere::potential::{Kind, Potential};

const KINDS: [Kind; 4] = [Kind::V1, Kind::V2, Kind::V3, Kind::V4];
const ALPHAS: [f64; 5] = [1.0, 2.5, 6.0, 7.0, 12.0];

#[test]
fn closed_forms_of_each_kind() {
    let n = 500;
    let r0 = (16.0 * std::f64::consts::PI / 12f64.sqrt() / n as f64).sqrt();
    for alpha in ALPHAS {
        for r in [0.01, 0.1, 0.7, 1.9] {
            let v = |k| Potential::new(k, Some(alpha), None, n).unwrap().value(r);
            let rel = |a: f64, b: f64| ((a - b) / b).abs();
            assert!(rel(v(Kind::V1), r.powf(-alpha)) < 1e-14);
            assert!(rel(v(Kind::V2), (-r / r0).exp() * r.powf(-alpha)) < 1e-14);
            assert!(rel(v(Kind::V3), (r0 / r).powf(alpha)) < 1e-13);
            assert!(rel(v(Kind::V4), (r0 / r).powf(alpha) * (-r / r0).exp()) < 1e-13);
        }
    }
    let c = Potential::new(Kind::Coulomb, None, None, 10).unwrap();
    assert_eq!(c.value(0.5), 2.0);
}

#[test]
fn slope_is_the_derivative_and_scaled_form_agrees() {
    for kind in KINDS {
        for alpha in ALPHAS {
            let p = Potential::new(kind, Some(alpha), None, 1000).unwrap();
            let s = p.scaled();
            for r in [0.03, 0.1, 0.5, 1.5] {
                let h = 1e-6 * r;
                let fd = (p.value(r + h) - p.value(r - h)) / (2.0 * h);
                let (v, dv) = p.value_slope(r);
                assert!(
                    ((dv - fd) / fd).abs() < 1e-7,
                    "{kind} α={alpha} r={r}: {dv} vs {fd}"
                );
                let (v2, s2) = s.value_slope_over_r(r);
                assert!(((v2 - v) / v).abs() < 1e-12 && ((s2 * r - dv) / dv).abs() < 1e-12);
            }
        }
    }
}

#[test]
fn bad_parameters_are_typed_errors_in_the_librarys_words() {
    let e = Potential::new(Kind::V3, Some(0.0), None, 10).unwrap_err();
    assert_eq!(e, PotentialError::Alpha(0.0));
    assert_eq!(e.to_string(), "α must be a finite number > 0, got 0");
    assert!(Potential::new(Kind::V3, Some(f64::NAN), None, 10).is_err());
    assert!(Potential::new(Kind::V3, Some(-1.0), None, 10).is_err());
    assert_eq!(
        Potential::new(Kind::Riesz, None, None, 10).unwrap_err(),
        PotentialError::RieszNeedsAlpha
    );
    assert_eq!(Potential::new(Kind::V3, None, None, 10).unwrap().alpha, 7.0);
    assert_eq!(
        Potential::new(Kind::V2, Some(2.0), Some(-0.1), 10).unwrap_err(),
        PotentialError::R0(-0.1)
    );
    let e = Potential::new(Kind::Coulomb, Some(2.0), None, 10).unwrap_err();
    assert!(e.to_string().contains("v1"), "{e}");
    assert_eq!(
        Potential::new(Kind::V3, Some(7.0), None, 0).unwrap_err(),
        PotentialError::NoPoints
    );
    // No flag names below the command line.
    for e in [
        PotentialError::Alpha(0.0),
        PotentialError::RieszNeedsAlpha,
        PotentialError::R0(0.0),
        PotentialError::CoulombAlpha(2.0),
    ] {
        assert!(!e.to_string().contains("--"), "{e}");
    }
}

/// The reference gradient equals central finite differences of the reference energy.
#[test]
fn reference_gradient_matches_finite_differences() {
    let set = generate::random(40, 3).unwrap();
    let x = set.to_flat();
    for kind in KINDS {
        for alpha in [1.0, 2.5, 7.0] {
            let pot = Potential::new(kind, Some(alpha), None, set.len()).unwrap();
            let mut b = CpuF64Scalar::new(pot);
            let mut g = vec![0.0; x.len()];
            b.energy_grad(&x, &mut g).unwrap();
            let mut scratch = vec![0.0; x.len()];
            for c in [0, 7, 50, 119] {
                let h = 1e-6;
                let (mut xp, mut xm) = (x.clone(), x.clone());
                xp[c] += h;
                xm[c] -= h;
                let ep = b.energy_grad(&xp, &mut scratch).unwrap();
                let em = b.energy_grad(&xm, &mut scratch).unwrap();
                let fd = (ep - em) / (2.0 * h);
                let scale = g.iter().map(|v| v.abs()).fold(0.0, f64::max);
                assert!(
                    (fd - g[c]).abs() < 1e-6 * scale,
                    "{kind} α={alpha} coord {c}: {} vs {fd}",
                    g[c]
                );
            }
        }
    }
}

/// The reference energy against a plain double loop over i < j.
#[test]
fn reference_energy_is_the_pair_sum() {
    let set = generate::random(300, 9).unwrap();
    let pot = Potential::new(Kind::V4, Some(2.5), None, set.len()).unwrap();
    let mut direct = 0.0;
    for i in 0..set.len() {
        for j in i + 1..set.len() {
            direct += pot.value(set.points[i].distance(set.points[j]));
        }
    }
    let mut g = vec![0.0; 900];
    let e = CpuF64Scalar::new(pot)
        .energy_grad(&set.to_flat(), &mut g)
        .unwrap();
    assert!(((e - direct) / direct).abs() < 1e-12);
}

#[test]
fn energy_is_rotation_invariant() {
    let set = generate::random(200, 5).unwrap();
    let q = glam::DQuat::from_axis_angle(glam::DVec3::new(0.3, -0.5, 0.8).normalize(), 1.234);
    let rot = set.rotated(q);
    for kind in KINDS {
        let pot = Potential::new(kind, Some(7.0), None, set.len()).unwrap();
        let mut g = vec![0.0; 600];
        let e1 = CpuF64Scalar::new(pot)
            .energy_grad(&set.to_flat(), &mut g)
            .unwrap();
        let e2 = CpuF64Scalar::new(pot)
            .energy_grad(&rot.to_flat(), &mut g)
            .unwrap();
        assert!(((e1 - e2) / e1).abs() < 1e-12);
    }
}

/// The fast kernels (every ISA this CPU has, and the portable one) equal the reference on
/// seeded random and LP inputs, N not a multiple of the lane or block width. Each pair term
/// carries a few f32 ulps in 1/r, which the energy's power r^−α multiplies by α and the
/// gradient's r^−(α+2) by α + 2: the tolerance is (3 + α)·2e-7 (8e-7 for Coulomb, 3e-6 for
/// α = 12).
#[test]
fn fast_cpu_matches_reference() {
    let sets = [
        generate::random(1003, 17).unwrap(),
        generate::lp(7, 3).unwrap(),
        generate::random(4099, 2).unwrap(),
    ];
    for set in &sets {
        let x = set.to_flat();
        for kind in KINDS {
            for alpha in [1.0, 2.5, 7.0, 12.0] {
                let pot = Potential::new(kind, Some(alpha), None, set.len()).unwrap();
                let mut g_ref = vec![0.0; x.len()];
                let e_ref = CpuF64Scalar::new(pot).energy_grad(&x, &mut g_ref).unwrap();
                for isa in [Isa::Avx512, Isa::Avx2, Isa::Portable] {
                    let Ok(mut fast) = CpuF32::with_isa(pot, isa) else {
                        eprintln!("skipped: this CPU cannot run the {} kernel", isa.name());
                        continue;
                    };
                    assert_eq!(fast.isa(), isa, "asked for {}", isa.name());
                    let mut g = vec![0.0; x.len()];
                    let e = fast.energy_grad(&x, &mut g).unwrap();
                    let ge = rel_err(&g, &g_ref);
                    let ee = ((e - e_ref) / e_ref).abs();
                    let tol = (3.0 + alpha) * 2e-7;
                    assert!(
                        ge < tol && ee < tol,
                        "{} N={} {kind} α={alpha}: grad {ge:.2e} energy {ee:.2e}",
                        fast.name(),
                        set.len()
                    );
                }
            }
        }
    }
}
