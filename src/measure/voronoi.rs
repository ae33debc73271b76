//! Voronoi neighbours: the spherical Delaunay triangulation (the convex hull of the points)
//! from a planar one. The sphere is rotated so one point sits at the north pole and the
//! others are projected stereographically from it; circles map to circles, so the planar
//! Delaunay triangulation (delaunator, robust orientation tests) is the spherical one, and
//! the planar hull's vertices are the pole's neighbours.
//!
//! Highly symmetric sets (LP) have exactly co-circular quadruples, where both diagonals
//! are Delaunay and floating point picks one at random. Such ties are settled the same way
//! every time: the shorter diagonal is kept (the one a hexagonal lattice has).

use crate::error::{Error, Result};
use glam::{DQuat, DVec3};
use std::collections::BTreeMap;

#[derive(Clone, Debug, serde::Serialize)]
pub struct Voronoi {
    /// V_k: how many points have k neighbours, keyed by k.
    pub counts: BTreeMap<usize, usize>,
    /// Indices of the points with k ≠ 6.
    pub defects: Vec<usize>,
    /// Σ_k (6 − k) V_k: 12 for any triangulation of the sphere.
    pub euler_sum: i64,
    #[serde(skip)]
    pub degree: Vec<usize>,
}

/// Relative size below which four points count as co-circular.
const COCIRCULAR: f64 = 1e-10;

pub fn voronoi(pts: &[DVec3]) -> Result<Voronoi> {
    let n = pts.len();
    if n < 4 {
        return Err(Error::TooFewPoints {
            what: "Voronoi neighbours",
            min: 4,
            got: n,
        });
    }
    let pole = pts[0];
    let rot = DQuat::from_rotation_arc(pole, DVec3::Z);
    let planar: Vec<delaunator::Point> = pts[1..]
        .iter()
        .map(|&p| {
            let q = rot * p;
            let s = 1.0 - q.z;
            delaunator::Point {
                x: q.x / s,
                y: q.y / s,
            }
        })
        .collect();
    let t = delaunator::triangulate(&planar);
    if t.triangles.is_empty() || t.triangles.len() / 3 != 2 * n - 4 - t.hull.len() {
        return Err(Error::Triangulation);
    }
    let id = |k: usize| k + 1; // planar index → point index
    let mut degree = vec![0usize; n];
    for e in 0..t.triangles.len() {
        // Each interior edge appears as two half-edges; count it once, and hull edges once.
        let twin = t.halfedges[e];
        if twin == delaunator::EMPTY || e < twin {
            degree[id(t.triangles[e])] += 1;
            degree[id(t.triangles[next(e)])] += 1;
        }
    }
    for &h in &t.hull {
        degree[0] += 1;
        degree[id(h)] += 1;
    }
    settle_ties(pts, &t, &mut degree);
    let mut counts = BTreeMap::new();
    for &d in &degree {
        *counts.entry(d).or_insert(0) += 1;
    }
    let defects = (0..n).filter(|&i| degree[i] != 6).collect();
    let euler_sum = degree.iter().map(|&d| 6 - d as i64).sum();
    Ok(Voronoi {
        counts,
        defects,
        euler_sum,
        degree,
    })
}

fn next(e: usize) -> usize {
    if e % 3 == 2 {
        e - 2
    } else {
        e + 1
    }
}
fn prev(e: usize) -> usize {
    if e.is_multiple_of(3) {
        e + 2
    } else {
        e - 1
    }
}

/// For each interior edge (a, b) whose quadrilateral (a, b, c, d) is co-circular on the
/// sphere (the four points coplanar), keep the shorter diagonal: flipping (a,b) → (c,d)
/// moves one neighbour from a and b to c and d. Quadrilaterals that share a triangle with
/// an earlier flip are left as they are.
fn settle_ties(pts: &[DVec3], t: &delaunator::Triangulation, degree: &mut [usize]) {
    let p = |k: usize| pts[k + 1];
    let mut touched = vec![false; t.triangles.len() / 3];
    for e in 0..t.triangles.len() {
        let f = t.halfedges[e];
        if f == delaunator::EMPTY || e > f || touched[e / 3] || touched[f / 3] {
            continue;
        }
        let (a, b, c, d) = (
            t.triangles[e],
            t.triangles[next(e)],
            t.triangles[prev(e)],
            t.triangles[prev(f)],
        );
        let (pa, pb, pc, pd) = (p(a), p(b), p(c), p(d));
        let vol = (pb - pa).cross(pc - pa).dot(pd - pa);
        let scale = (pb - pa).length() * (pc - pa).length() * (pd - pa).length();
        if vol.abs() <= COCIRCULAR * scale && pc.distance(pd) < pa.distance(pb) * (1.0 - 1e-12) {
            degree[a + 1] -= 1;
            degree[b + 1] -= 1;
            degree[c + 1] += 1;
            degree[d + 1] += 1;
            touched[e / 3] = true;
            touched[f / 3] = true;
        }
    }
}
