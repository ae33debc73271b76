//! The Riemannian Hessian: analytic products against finite differences, Lanczos against
//! dense spectra, minima and a saddle.

use glam::DVec3;
use unisphere::backend::reference::CpuF64Scalar;
use unisphere::backend::Backend;
use unisphere::generate;
use unisphere::measure::energy::energy_and_min_distance;
use unisphere::optimize::hessian::{
    lowest_eigenvalues, rotation_modes, Hessian, HessianError, LanczosOptions,
};
use unisphere::optimize::{optimize, Options};
use unisphere::potential::{Kind, Potential};

type Matrix = Vec<Vec<f64>>;

/// Two orthonormal tangent vectors at x.
fn tangent_basis(x: DVec3) -> [DVec3; 2] {
    let a = if x.x.abs() < 0.9 { DVec3::X } else { DVec3::Y };
    let t1 = (a - a.dot(x) * x).normalize();
    [t1, x.cross(t1)]
}

/// P_i ∇_i E from the f64 reference backend.
fn riemannian_grad(pot: Potential, pts: &[DVec3]) -> Vec<DVec3> {
    let x: Vec<f64> = pts.iter().flat_map(|p| p.to_array()).collect();
    let mut g = vec![0.0; x.len()];
    CpuF64Scalar::new(pot).energy_grad(&x, &mut g).unwrap();
    pts.iter()
        .zip(g.chunks_exact(3))
        .map(|(&p, c)| {
            let v = DVec3::from_slice(c);
            v - v.dot(p) * p
        })
        .collect()
}

/// The Riemannian Hessian on the basis tangent_basis(x_i): central differences of the
/// Riemannian gradient along x_i ← normalize(x_i ± h t), projected onto T_x. For a
/// submanifold with the induced metric P·D(grad f)[t] is the Levi-Civita Hessian at any
/// point, critical or not, so this needs no symmetrization beyond O(h²).
fn fd_hessian(pot: Potential, pts: &[DVec3], h: f64) -> Matrix {
    let n = pts.len();
    let basis: Vec<[DVec3; 2]> = pts.iter().map(|&p| tangent_basis(p)).collect();
    let mut m = vec![vec![0.0; 2 * n]; 2 * n];
    for i in 0..n {
        for a in 0..2 {
            let mut plus = pts.to_vec();
            let mut minus = pts.to_vec();
            plus[i] = (pts[i] + h * basis[i][a]).normalize();
            minus[i] = (pts[i] - h * basis[i][a]).normalize();
            let (gp, gm) = (riemannian_grad(pot, &plus), riemannian_grad(pot, &minus));
            for j in 0..n {
                let dg = (gp[j] - gm[j]) / (2.0 * h);
                for b in 0..2 {
                    m[2 * j + b][2 * i + a] = basis[j][b].dot(dg);
                }
            }
        }
    }
    m
}

/// The analytic Hessian on the same basis, one product per column.
fn analytic_hessian(hess: &Hessian) -> Matrix {
    let pts = hess.points();
    let n = pts.len();
    let basis: Vec<[DVec3; 2]> = pts.iter().map(|&p| tangent_basis(p)).collect();
    let mut m = vec![vec![0.0; 2 * n]; 2 * n];
    let (mut v, mut out) = (vec![0.0; 3 * n], vec![0.0; 3 * n]);
    for i in 0..n {
        for a in 0..2 {
            v.iter_mut().for_each(|x| *x = 0.0);
            v[3 * i..3 * i + 3].copy_from_slice(&basis[i][a].to_array());
            hess.apply(&v, &mut out).unwrap();
            for j in 0..n {
                let o = DVec3::from_slice(&out[3 * j..3 * j + 3]);
                for b in 0..2 {
                    m[2 * j + b][2 * i + a] = basis[j][b].dot(o);
                }
            }
        }
    }
    m
}

/// The rotational modes in basis coordinates (orthonormal, since the basis is).
fn rotations_in_basis(pts: &[DVec3]) -> Matrix {
    rotation_modes(pts)
        .iter()
        .map(|r| {
            pts.iter()
                .enumerate()
                .flat_map(|(j, &p)| {
                    let rj = DVec3::from_slice(&r[3 * j..3 * j + 3]);
                    tangent_basis(p).map(|t| t.dot(rj))
                })
                .collect()
        })
        .collect()
}

/// Sorted eigenvalues of a symmetric matrix by cyclic Jacobi: independent of the library.
fn jacobi_eigenvalues(mut a: Matrix) -> Vec<f64> {
    let n = a.len();
    for _sweep in 0..100 {
        let off: f64 = (0..n)
            .flat_map(|p| (0..n).filter(move |&q| q != p).map(move |q| (p, q)))
            .map(|(p, q)| a[p][q] * a[p][q])
            .sum();
        let total: f64 = a.iter().flatten().map(|x| x * x).sum();
        if off <= 1e-30 * total {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                if a[p][q] == 0.0 {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for row in a.iter_mut() {
                    let (akp, akq) = (row[p], row[q]);
                    row[p] = c * akp - s * akq;
                    row[q] = s * akp + c * akq;
                }
                let (lo, hi) = a.split_at_mut(q);
                for (apk, aqk) in lo[p].iter_mut().zip(hi[0].iter_mut()) {
                    (*apk, *aqk) = (c * *apk - s * *aqk, s * *apk + c * *aqk);
                }
            }
        }
    }
    let mut d: Vec<f64> = (0..n).map(|i| a[i][i]).collect();
    d.sort_by(f64::total_cmp);
    d
}

fn symmetrized(m: &Matrix) -> Matrix {
    let n = m.len();
    (0..n)
        .map(|i| (0..n).map(|j| 0.5 * (m[i][j] + m[j][i])).collect())
        .collect()
}

fn max_abs_diff(a: &Matrix, b: &Matrix) -> f64 {
    a.iter()
        .flatten()
        .zip(b.iter().flatten())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Spectrum of the Hessian with the rotations projected out: Pc M Pc with the rotational
/// directions shifted above everything, so the lowest 2N − 3 are the ones Lanczos sees.
fn rotation_free_spectrum(m: &Matrix, pts: &[DVec3]) -> Vec<f64> {
    let n = m.len();
    let rot = rotations_in_basis(pts);
    let proj = |v: &mut Vec<f64>| {
        for r in &rot {
            let c: f64 = r.iter().zip(v.iter()).map(|(a, b)| a * b).sum();
            v.iter_mut().zip(r).for_each(|(x, y)| *x -= c * y);
        }
    };
    // Columns of M Pc, then rows: Pc M Pc.
    let mut a = m.clone();
    for row in a.iter_mut() {
        proj(row); // row of M Pc (M symmetric, Pc symmetric)
    }
    let mut cols: Matrix = (0..n).map(|j| (0..n).map(|i| a[i][j]).collect()).collect();
    for c in cols.iter_mut() {
        proj(c);
    }
    let shift = 10.0 * m.iter().flatten().map(|x| x.abs()).fold(0.0, f64::max) * n as f64;
    let mut b: Matrix = (0..n)
        .map(|i| (0..n).map(|j| cols[j][i]).collect())
        .collect();
    for r in &rot {
        for i in 0..n {
            for j in 0..n {
                b[i][j] += shift * r[i] * r[j];
            }
        }
    }
    let mut d = jacobi_eigenvalues(symmetrized(&b));
    d.truncate(n - rot.len());
    d
}

fn v3(n: usize) -> Potential {
    Potential::new(Kind::V3, Some(7.0), None, n).unwrap()
}

fn optimized(pts: &[DVec3], pot: Potential) -> Vec<DVec3> {
    let set = unisphere::PointSet::new(pts.to_vec());
    let out = optimize(&set, &mut CpuF64Scalar::new(pot), &Options::default()).unwrap();
    out.points.points
}

#[test]
fn hessian_products_match_finite_differences_and_lanczos_matches_dense() {
    let lp = generate::lp(2, 1).unwrap().points;
    let rnd = generate::random(30, 7).unwrap().points;
    let cases = [
        ("LP(2,1)", lp.clone(), v3(lp.len())),
        ("LP(2,1)", lp.clone(), Potential::coulomb()),
        ("random(30)", rnd.clone(), v3(rnd.len())),
        ("random(30)", rnd.clone(), Potential::coulomb()),
    ];
    let opts = LanczosOptions::default();
    let k = 6;
    for (name, start, pot) in cases {
        for at_minimum in [false, true] {
            let pts = if at_minimum {
                optimized(&start, pot)
            } else {
                start.clone()
            };
            let label = format!("{name} {pot} {}", if at_minimum { "min" } else { "raw" });
            let hess = Hessian::new(&pts, &pot).unwrap();
            let an = analytic_hessian(&hess);
            let dense = jacobi_eigenvalues(symmetrized(&an));
            let scale = dense.iter().fold(0.0f64, |s, x| s.max(x.abs()));
            // The analytic operator is symmetric by construction: check it is.
            let asym_an = max_abs_diff(&an, &symmetrized(&an)) / scale;
            assert!(asym_an < 1e-12, "{label}: analytic asymmetry {asym_an:e}");

            let fd = fd_hessian(pot, &pts, 1e-5);
            let asym_fd = max_abs_diff(&fd, &symmetrized(&fd)) / scale;
            let entry = max_abs_diff(&fd, &an) / scale;
            let fd_eigs = jacobi_eigenvalues(symmetrized(&fd));
            let eig = dense
                .iter()
                .zip(&fd_eigs)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
                / scale;
            eprintln!(
                "{label}: ‖H‖ {scale:.4e}; FD vs analytic: entries {entry:.1e}, \
                 eigenvalues {eig:.1e}; FD asymmetry {asym_fd:.1e}"
            );
            assert!(entry < 1e-6, "{label}: FD entries differ by {entry:e}");
            assert!(eig < 1e-6, "{label}: FD eigenvalues differ by {eig:e}");
            assert!(asym_fd < 1e-6, "{label}: FD Hessian asymmetric {asym_fd:e}");

            let free = rotation_free_spectrum(&an, &pts);
            let rep = lowest_eigenvalues(&pts, &pot, k, &opts).unwrap();
            assert!(rep.converged, "{label}: Lanczos did not converge");
            assert_eq!(rep.eigenvalues.len(), k);
            let lz = rep
                .eigenvalues
                .iter()
                .zip(&free)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
                / scale;
            eprintln!(
                "{label}: Lanczos lowest {:?} vs dense {:?}: {lz:.1e} ({} steps, {} runs)",
                &rep.eigenvalues[..3],
                &free[..3],
                rep.iterations,
                rep.runs
            );
            // Both are exact up to rounding: hold Lanczos to its own tolerance.
            assert!(lz < opts.tol, "{label}: Lanczos vs dense {lz:e}");
            // At a minimum the rotations are exact zero modes of the full Hessian.
            if at_minimum {
                let zeros = dense.iter().filter(|l| l.abs() < 1e-6 * scale).count();
                assert!(zeros >= 3, "{label}: {zeros} zero modes at the minimum");
            }
        }
    }
}

/// ‖Hess[ω × x]‖ / (‖H‖ ‖ω × x‖), the worst over ω = e_x, e_y, e_z.
fn rotation_residual(hess: &Hessian, norm: f64) -> f64 {
    let pts = hess.points();
    let mut out = vec![0.0; 3 * pts.len()];
    [DVec3::X, DVec3::Y, DVec3::Z]
        .iter()
        .map(|&w| {
            let v: Vec<f64> = pts.iter().flat_map(|&x| w.cross(x).to_array()).collect();
            hess.apply(&v, &mut out).unwrap();
            let nv = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            out.iter().map(|x| x * x).sum::<f64>().sqrt() / (norm * nv)
        })
        .fold(0.0, f64::max)
}

#[test]
fn optimized_lp_sets_are_minima_under_v3() {
    for (m, n) in [(3, 3), (5, 0)] {
        let start = generate::lp(m, n).unwrap().points;
        let pot = v3(start.len());
        let pts = optimized(&start, pot);
        let rep = lowest_eigenvalues(&pts, &pot, 4, &LanczosOptions::default()).unwrap();
        let hess = Hessian::new(&pts, &pot).unwrap();
        let rot = rotation_residual(&hess, rep.norm);
        let rot_start = rotation_residual(&Hessian::new(&start, &pot).unwrap(), rep.norm);
        eprintln!(
            "LP({m},{n}) N={}: lowest {:?} (‖H‖ {:.4e}, λ_min/‖H‖ {:.2e}), residuals {:?}, \
             {} steps, {} runs; rotation residual {rot:.1e} (unoptimized {rot_start:.1e})",
            pts.len(),
            rep.eigenvalues,
            rep.norm,
            rep.eigenvalues[0] / rep.norm,
            rep.residuals,
            rep.iterations,
            rep.runs
        );
        assert!(rep.converged);
        assert!(
            rep.eigenvalues[0] > 0.0,
            "LP({m},{n}): {:?}",
            rep.eigenvalues
        );
        assert!(rep.is_minimum && rep.negative == 0);
        assert!(
            rot < 1e-6,
            "LP({m},{n}): rotations are not zero modes: {rot:e}"
        );
    }
}

fn dense_spectrum(pts: &[DVec3], pot: Potential) -> Vec<f64> {
    rotation_free_spectrum(&analytic_hessian(&Hessian::new(pts, &pot).unwrap()), pts)
}

#[test]
fn the_square_is_a_saddle_and_the_tetrahedron_a_minimum_under_coulomb() {
    let pot = Potential::coulomb();
    let opts = LanczosOptions::default();

    let square = vec![
        DVec3::new(1.0, 0.0, 0.0),
        DVec3::new(0.0, 1.0, 0.0),
        DVec3::new(-1.0, 0.0, 0.0),
        DVec3::new(0.0, -1.0, 0.0),
    ];
    let (e, _) = energy_and_min_distance(&pot, &square);
    assert!((e - 3.828_427_124_746_19).abs() < 1e-14, "square E = {e}");
    let g = riemannian_grad(pot, &square);
    assert!(
        g.iter().all(|v| v.length() < 1e-14),
        "square is not critical"
    );
    let rep = lowest_eigenvalues(&square, &pot, 5, &opts).unwrap();
    let dense = dense_spectrum(&square, pot);
    eprintln!(
        "square: {:?} (dense {dense:?}), {} runs",
        rep.eigenvalues, rep.runs
    );
    assert!(rep.converged && !rep.is_minimum);
    assert!(rep.eigenvalues[0] < 0.0);
    assert_eq!(rep.negative, 1);
    for (a, b) in rep.eigenvalues.iter().zip(&dense) {
        assert!((a - b).abs() < 1e-8 * rep.norm, "{a} vs {b}");
    }
    // The descent direction lifts alternate points off the equator: toward the tetrahedron.
    let v = &rep.lowest_vector;
    let out_of_plane: f64 = (0..4).map(|i| v[3 * i + 2].powi(2)).sum();
    assert!(out_of_plane > 1.0 - 1e-10, "out of plane {out_of_plane}");
    let sign = v[2].signum();
    for i in 0..4 {
        let want = sign * if i % 2 == 0 { 0.5 } else { -0.5 };
        assert!(
            (v[3 * i + 2] - want).abs() < 1e-6,
            "z_{i} = {}",
            v[3 * i + 2]
        );
    }

    let s = 1.0 / 3f64.sqrt();
    let tetra = vec![
        DVec3::new(s, s, s),
        DVec3::new(s, -s, -s),
        DVec3::new(-s, s, -s),
        DVec3::new(-s, -s, s),
    ];
    let (e, _) = energy_and_min_distance(&pot, &tetra);
    assert!((e - 3.674234614174767).abs() < 1e-14, "tetrahedron E = {e}");
    let rep = lowest_eigenvalues(&tetra, &pot, 5, &opts).unwrap();
    let dense = dense_spectrum(&tetra, pot);
    eprintln!(
        "tetrahedron: {:?} (dense {dense:?}), {} runs",
        rep.eigenvalues, rep.runs
    );
    assert!(rep.converged && rep.is_minimum && rep.negative == 0);
    assert_eq!(rep.eigenvalues.len(), 5);
    assert!(rep.eigenvalues.iter().all(|&l| l > 0.0));
    // Td splits the 5 modes 2 + 3: the restarts must find every copy.
    for (a, b) in rep.eigenvalues.iter().zip(&dense) {
        assert!((a - b).abs() < 1e-8 * rep.norm, "{a} vs {b}");
    }
}

#[test]
fn bad_input_is_an_error() {
    let pot = Potential::coulomb();
    let opts = LanczosOptions::default();
    let two = vec![DVec3::X, -DVec3::X];
    assert_eq!(
        lowest_eigenvalues(&two, &pot, 1, &opts).unwrap_err(),
        HessianError::TooFewPoints(2)
    );
    let pts = generate::random(10, 1).unwrap().points;
    assert_eq!(
        lowest_eigenvalues(&pts, &pot, 0, &opts).unwrap_err(),
        HessianError::ZeroK
    );
    assert_eq!(
        lowest_eigenvalues(&pts, &pot, 18, &opts).unwrap_err(),
        HessianError::TooManyEigenvalues { k: 18, dim: 17 }
    );
    let mut off = pts.clone();
    off[3] *= 1.1;
    assert_eq!(
        lowest_eigenvalues(&off, &pot, 1, &opts).unwrap_err(),
        HessianError::NotOnSphere(3)
    );
    let mut dup = pts.clone();
    dup[4] = dup[5];
    assert!(matches!(
        lowest_eigenvalues(&dup, &pot, 1, &opts).unwrap_err(),
        HessianError::NotFinite(_)
    ));
}

/// Timings at the paper's sizes: `cargo test --release --test hessian -- --ignored
/// --nocapture` (LP(20,0) takes minutes on 2 cores).
#[test]
#[ignore]
fn measure_lanczos_at_lp_minima() {
    use std::time::Instant;
    let sizes: Vec<(u32, u32)> = match std::env::var("HESSIAN_LP") {
        Ok(s) => s
            .split(',')
            .map(|mn| {
                let (m, n) = mn.split_once(':').expect("m:n");
                (m.parse().unwrap(), n.parse().unwrap())
            })
            .collect(),
        Err(_) => vec![(10, 10), (20, 0)],
    };
    for (m, n) in sizes {
        let start = generate::lp(m, n).unwrap();
        let pot = v3(start.len());
        let t = Instant::now();
        let out = optimize(&start, &mut CpuF64Scalar::new(pot), &Options::default()).unwrap();
        eprintln!(
            "LP({m},{n}) N={}: optimized in {:.1} s ({} evaluations, {:?}, grad {:.1e})",
            start.len(),
            t.elapsed().as_secs_f64(),
            out.evaluations,
            out.reason,
            out.grad
        );
        let pts = out.points.points;
        let hess = Hessian::new(&pts, &pot).unwrap();
        let v: Vec<f64> = rotation_modes(&pts)[0].clone();
        let mut w = vec![0.0; v.len()];
        let t = Instant::now();
        for _ in 0..5 {
            hess.apply(&v, &mut w).unwrap();
        }
        eprintln!("  one product: {:.3} s", t.elapsed().as_secs_f64() / 5.0);
        let ks: Vec<usize> = std::env::var("HESSIAN_K")
            .map(|s| s.split(',').map(|k| k.parse().unwrap()).collect())
            .unwrap_or(vec![1, 4]);
        for &k in &ks {
            for tol in [1e-6, 1e-8] {
                let opts = LanczosOptions {
                    tol,
                    ..LanczosOptions::default()
                };
                let t = Instant::now();
                let rep =
                    unisphere::optimize::hessian::lowest_eigenvalues_of(&hess, k, &opts).unwrap();
                eprintln!(
                    "  k={k} tol={tol:e}: {:.1} s, {} steps in {} runs, converged {}, \
                     minimum {}, λ {:?}, ‖H‖ {:.4e}, λ_min/‖H‖ {:.3e}, residuals/‖H‖ {:?}",
                    t.elapsed().as_secs_f64(),
                    rep.iterations,
                    rep.runs,
                    rep.converged,
                    rep.is_minimum,
                    rep.eigenvalues,
                    rep.norm,
                    rep.eigenvalues[0] / rep.norm,
                    rep.residuals
                        .iter()
                        .map(|r| format!("{:.1e}", r / rep.norm))
                        .collect::<Vec<_>>()
                );
            }
        }
    }
}
