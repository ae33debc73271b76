//! Points uniform on the sphere: normalized standard-normal vectors from a seeded ChaCha RNG.

use crate::error::GenerateError;
use crate::points::PointSet;
use glam::DVec3;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

pub fn random(count: usize, seed: u64) -> Result<PointSet, GenerateError> {
    if count < 1 {
        return Err(GenerateError::TooSmall {
            family: "random",
            param: "the point count",
            min: 1,
            got: count,
        });
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut points = Vec::with_capacity(count);
    while points.len() < count {
        let v = DVec3::new(
            StandardNormal.sample(&mut rng),
            StandardNormal.sample(&mut rng),
            StandardNormal.sample(&mut rng),
        );
        let r = v.length();
        if r > 1e-6 {
            points.push(v / r);
        }
    }
    Ok(PointSet::new(points))
}
