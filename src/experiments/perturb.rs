//! The paper's stability test (Sec. 4.6): independent Gaussian noise of zero mean and
//! standard deviation S·r0 on each Cartesian coordinate of each point, then the point is
//! projected back on the sphere. r0 = √(16η/N) is the characteristic spacing; the paper
//! uses S = 0.05.

use crate::error::{Error, Result, Setting};
use crate::potential::default_r0;
use crate::PointSet;
use glam::DVec3;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

/// The displacements before projection: `n` vectors of i.i.d. N(0, sigma²) coordinates,
/// reproducible from `seed`.
pub fn displacements(n: usize, sigma: f64, seed: u64) -> Result<Vec<DVec3>> {
    let normal = Normal::new(0.0, sigma).map_err(|_| Error::Setting {
        name: Setting::Sigma,
        rule: "must be a finite number ≥ 0",
        value: sigma.to_string(),
    })?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    Ok((0..n)
        .map(|_| {
            DVec3::new(
                normal.sample(&mut rng),
                normal.sample(&mut rng),
                normal.sample(&mut rng),
            )
        })
        .collect())
}

/// `set` with noise of standard deviation `s`·r0 per coordinate, projected back on the
/// sphere.
pub fn perturb(set: &PointSet, s: f64, seed: u64) -> Result<PointSet> {
    if !(s.is_finite() && s >= 0.0) {
        return Err(Error::Setting {
            name: Setting::Sigma,
            rule: "must be a finite number ≥ 0",
            value: s.to_string(),
        });
    }
    let n = set.len();
    let d = displacements(n, s * default_r0(n), seed)?;
    let points: Vec<DVec3> = set
        .points
        .iter()
        .zip(&d)
        .map(|(&p, &e)| (p + e).normalize())
        .collect();
    // A displacement that lands on the origin (probability 0 for S ≪ 1) has no direction.
    if points.iter().any(|p| !p.is_finite()) {
        return Err(Error::Setting {
            name: Setting::Sigma,
            rule: "is too large: a perturbed point reached the sphere's centre",
            value: s.to_string(),
        });
    }
    Ok(PointSet::new(points))
}
