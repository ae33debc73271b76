//! Polar Coordinates Subdivision (Katanforoush & Shahshahani 2003), as the paper states it:
//! latitudes φ_j = π(j/n − 1/2), j = 1…n−1 (no poles), n_j = ⌊1/2 + √3 n cos φ_j⌋ points
//! at θ_k = 2πk/n_j, odd j shifted by π/n_j.

use crate::error::GenerateError;
use crate::points::PointSet;
use glam::DVec3;
use std::f64::consts::PI;

pub fn pcs(n: u32) -> Result<PointSet, GenerateError> {
    if n < 2 {
        return Err(GenerateError::TooSmall {
            family: "PCS",
            param: "n",
            min: 2,
            got: n as usize,
        });
    }
    let mut points = Vec::new();
    for j in 1..n {
        let phi = PI * (j as f64 / n as f64 - 0.5);
        let nj = (0.5 + 3f64.sqrt() * n as f64 * phi.cos()).floor() as u32;
        let shift = if j % 2 == 1 { PI / nj as f64 } else { 0.0 };
        for k in 0..nj {
            let theta = 2.0 * PI * k as f64 / nj as f64 + shift;
            points.push(DVec3::new(
                phi.cos() * theta.cos(),
                phi.cos() * theta.sin(),
                phi.sin(),
            ));
        }
    }
    Ok(PointSet::new(points))
}

pub fn pcs_count(n: u32) -> usize {
    (1..n)
        .map(|j| {
            let phi = PI * (j as f64 / n as f64 - 0.5);
            (0.5 + 3f64.sqrt() * n as f64 * phi.cos()).floor() as usize
        })
        .sum()
}
