//! Spiral point sets. `spiral` is the generalized spiral of Rakhmanov, Saff & Zhou (1994):
//! our stand-in for Mathematica's SpherePoints, whose algorithm is not published.
//! `fibonacci` is the golden-angle lattice.

use crate::error::GenerateError;
use crate::points::PointSet;
use glam::DVec3;
use std::f64::consts::PI;

fn from_z_phi(z: f64, phi: f64) -> DVec3 {
    let s = (1.0 - z * z).max(0.0).sqrt();
    DVec3::new(s * phi.cos(), s * phi.sin(), z)
}

/// h_k = −1 + 2(k−1)/(N−1), φ_k = φ_{k−1} + 3.6/√N /√(1 − h_k²), φ_1 = φ_N = 0.
pub fn spiral(count: usize) -> Result<PointSet, GenerateError> {
    if count < 2 {
        return Err(GenerateError::TooSmall {
            family: "spiral",
            param: "the point count",
            min: 2,
            got: count,
        });
    }
    let n = count as f64;
    let mut phi = 0.0f64;
    let points = (1..=count)
        .map(|k| {
            let h = -1.0 + 2.0 * (k - 1) as f64 / (n - 1.0);
            if k == 1 || k == count {
                phi = 0.0;
            } else {
                phi = (phi + 3.6 / n.sqrt() / (1.0 - h * h).sqrt()) % (2.0 * PI);
            }
            from_z_phi(h, phi)
        })
        .collect();
    Ok(PointSet::new(points))
}

/// z_k = 1 − (2k+1)/N, φ_k = 2πk/ϕ² (the golden angle).
pub fn fibonacci(count: usize) -> Result<PointSet, GenerateError> {
    if count < 1 {
        return Err(GenerateError::TooSmall {
            family: "fibonacci",
            param: "the point count",
            min: 1,
            got: count,
        });
    }
    let golden_angle = PI * (3.0 - 5f64.sqrt());
    let points = (0..count)
        .map(|k| {
            let z = 1.0 - (2 * k + 1) as f64 / count as f64;
            from_z_phi(z, (golden_angle * k as f64) % (2.0 * PI))
        })
        .collect();
    Ok(PointSet::new(points))
}
