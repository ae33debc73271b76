//! Tegmark's icosahedron-based equal-area pixelization (ApJ 470, L81, 1996): N = 40n(n−1)+12
//! pixel centres. Each face carries a regular triangular grid with 2n−1 intervals per edge
//! (2n centres along an edge, corners included), laid out in a flat equilateral triangle; an
//! area-preserving map takes the flat triangle onto the spherical face, so every flat pixel
//! (a hexagon of the grid) becomes a spherical pixel of the same area. The 12 corner pixels
//! are pentagons of 5/6 that area, as in Tegmark's construction.
//!
//! The map works on each sixth of a face (the right triangle centre – edge midpoint –
//! corner) in gnomonic coordinates (X, Y) on the plane tangent at the face centre, Y the
//! depth towards the edge: the flat depth v ∈ [0, 1] picks the gnomonic line Y whose
//! spherical sub-triangle has area v²·π/30, and the flat fraction t = u/(√3 v) along the
//! row picks X with the same fraction of the line's spherical density ∫(1+x²+Y²)^(−3/2) dx.
//! Both steps have closed forms, and their Jacobian is constant (tested numerically).

use super::icosahedron::{vertex_key, Icosahedron, VertexKey};
use crate::error::GenerateError;
use crate::points::PointSet;
use glam::{DVec2, DVec3};
use std::collections::BTreeMap;
use std::f64::consts::PI;

pub fn ieap_count(n: u32) -> usize {
    // Saturating: huge n must be refused, not overflow.
    let n = n as usize;
    n.saturating_mul(n.saturating_sub(1))
        .saturating_mul(40)
        .saturating_add(12)
}

/// The flat face: equilateral, inradius 1, corners up, lower left, lower right (CCW).
const SQRT3: f64 = 1.732_050_807_568_877_2;
pub const FLAT_CORNERS: [DVec2; 3] = [
    DVec2::new(0.0, 2.0),
    DVec2::new(-SQRT3, -1.0),
    DVec2::new(SQRT3, -1.0),
];
/// Area of the flat face (side 2√3).
pub const FLAT_AREA: f64 = 3.0 * SQRT3;

/// The map of one face: tangent frame at its centre, x/y axes matching the flat layout.
pub struct FaceMap {
    centre: DVec3,
    ex: DVec3,
    ey: DVec3,
}

impl FaceMap {
    pub fn new(corners: [DVec3; 3]) -> FaceMap {
        let centre = (corners[0] + corners[1] + corners[2]).normalize();
        let gnomonic = |v: DVec3| v / v.dot(centre) - centre;
        let ey = gnomonic(corners[0]).normalize();
        let ex = ey.cross(centre);
        debug_assert!(
            gnomonic(corners[1]).dot(ex) < 0.0,
            "faces must be counter-clockwise"
        );
        FaceMap { centre, ex, ey }
    }

    /// The point on the sphere of flat point `p` (inside the flat face).
    pub fn map(&self, p: DVec2) -> DVec3 {
        let g = flat_to_gnomonic(p);
        (self.centre + g.x * self.ex + g.y * self.ey).normalize()
    }
}

/// The equal-area map of the face, in the face's gnomonic coordinates: the point is moved
/// into the canonical sixth (depth towards the bottom edge, x ≥ 0), mapped, and moved back.
fn flat_to_gnomonic(p: DVec2) -> DVec2 {
    // Directions from the centre to the three edge midpoints; the bottom edge's is −y.
    let mids = [0.0f64, 2.0 * PI / 3.0, -2.0 * PI / 3.0]
        .map(|a| DVec2::from_angle(a).rotate(DVec2::new(0.0, -1.0)));
    let k = (0..3)
        .max_by(|&a, &b| p.dot(mids[a]).total_cmp(&p.dot(mids[b])))
        .unwrap_or(0);
    let rot = DVec2::from_angle([0.0, 2.0 * PI / 3.0, -2.0 * PI / 3.0][k]);
    let q = DVec2::new(rot.x, -rot.y).rotate(p); // rotate back to the bottom sixth
    let v = -q.y;
    if v <= 0.0 {
        return DVec2::ZERO;
    }
    let (x, y) = sixth_map(q.x.abs() / (SQRT3 * v), v);
    rot.rotate(DVec2::new(x.copysign(q.x), -y))
}

/// Canonical sixth: flat fraction t ∈ [0,1] along the row at flat depth v ∈ [0,1] →
/// gnomonic (X, Y), both ≥ 0.
fn sixth_map(t: f64, v: f64) -> (f64, f64) {
    // The spherical right triangle with corners (0,0), (0,Y), (√3Y,Y) has angles π/3, π/2
    // and γ with sin γ = √(1+4Y²) / (2√(1+Y²)); its area is γ − π/6. Solve for Y.
    let gamma = PI / 6.0 + v * v * PI / 30.0;
    let (s, c) = gamma.sin_cos();
    let y = ((4.0 * s * s - 1.0) / (4.0 * c * c)).sqrt();
    // ∫₀^X (1+x²+Y²)^(−3/2) dx = X / ((1+Y²)√(1+X²+Y²)); its share of the row is t.
    let q = t * SQRT3 * y / (1.0 + 4.0 * y * y).sqrt();
    let x = q * (1.0 + y * y).sqrt() / (1.0 - q * q).sqrt();
    (x, y)
}

/// IEAP at resolution n ≥ 1.
pub fn ieap(n: u32) -> Result<PointSet, GenerateError> {
    if n < 1 {
        return Err(GenerateError::TooSmall {
            family: "IEAP",
            param: "resolution n",
            min: 1,
            got: 0,
        });
    }
    if n > 4096 {
        return Err(GenerateError::TooLarge {
            family: "IEAP",
            param: "resolution n",
            max: 4096,
            got: n as usize,
        });
    }
    let nu = 2 * n as i64 - 1;
    let ico = Icosahedron::new();
    let mut points: BTreeMap<VertexKey, DVec3> = BTreeMap::new();
    for &face in &ico.faces {
        let map = FaceMap::new(face.map(|v| ico.vertices[v]));
        for w1 in 0..=nu {
            for w2 in 0..=nu - w1 {
                let w = [nu - w1 - w2, w1, w2];
                points.entry(vertex_key(face, w)).or_insert_with(|| {
                    let p = (FLAT_CORNERS[0] * w[0] as f64
                        + FLAT_CORNERS[1] * w[1] as f64
                        + FLAT_CORNERS[2] * w[2] as f64)
                        / nu as f64;
                    map.map(p)
                });
            }
        }
    }
    let set = PointSet::new(points.into_values().collect());
    debug_assert_eq!(set.len(), ieap_count(n));
    Ok(set)
}
