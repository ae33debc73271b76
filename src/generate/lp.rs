//! Icosadeltahedral Lattice Points LP(m, n) (Altschuler et al. 1997; the paper's LP):
//! the Eisenstein lattice k + lζ, ζ = e^{iπ/3}, inside the triangle 0, m+nζ, mζ+nζ²,
//! mapped onto each icosahedron face and projected centrally onto the sphere.

use super::icosahedron::{vertex_key, Icosahedron, VertexKey};
use crate::error::GenerateError;
use crate::points::PointSet;
use glam::DVec3;
use std::collections::BTreeSet;

/// N = 10(m² + mn + n²) + 2.
/// Saturates at `usize::MAX` instead of overflowing (m up to u32::MAX).
pub fn lp_count(m: u32, n: u32) -> usize {
    let (m, n) = (m as u128, n as u128);
    let c = 10 * (m * m + m * n + n * n) + 2;
    usize::try_from(c).unwrap_or(usize::MAX)
}

/// (N, m, n).
pub(crate) type LpSize = (usize, u32, u32);

/// For each m ≥ 1 up to where LP(m, 0) passes `target`: the (m, n) with the largest N ≤
/// target and the smallest N > target (N grows with n at fixed m, so each is a binary
/// search): O(√target · log target), no table of all sizes.
pub(crate) fn lp_bracket(target: usize) -> (Option<LpSize>, Option<LpSize>) {
    let (mut below, mut above): (Option<LpSize>, Option<LpSize>) = (None, None);
    let mut m = 1u32;
    loop {
        // Largest n in 0..=m with count ≤ target, if any.
        let (mut lo, mut hi) = (0u32, m + 1); // answer in [lo, hi): count(lo) ≤ target?
        if lp_count(m, 0) <= target {
            while hi - lo > 1 {
                let mid = lo + (hi - lo) / 2;
                if lp_count(m, mid) <= target {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            let c = lp_count(m, lo);
            if below.is_none_or(|b| c > b.0) {
                below = Some((c, m, lo));
            }
            if hi <= m {
                let c = lp_count(m, hi);
                if above.is_none_or(|a| c < a.0) {
                    above = Some((c, m, hi));
                }
            }
        } else {
            let c = lp_count(m, 0);
            if above.is_none_or(|a| c < a.0) {
                above = Some((c, m, 0));
            }
            return (below, above);
        }
        m += 1;
    }
}

/// Lattice points LP(m, n), m ≥ n ≥ 0, m ≥ 1.
pub fn lp(m: u32, n: u32) -> Result<PointSet, GenerateError> {
    if m < 1 || n > m {
        return Err(GenerateError::Lp { m, n });
    }
    let (mi, ni) = (m as i64, n as i64);
    let d = mi * mi + mi * ni + ni * ni;
    // z = k + lζ has barycentric coordinates (d − a − b, a, b)/d on (0, w1, w2), where
    // z·conj(w1) = a + bζ: a = k(m+n) + ln, b = lm − kn (all integers, so the test is exact).
    let mut weights = Vec::new();
    for k in -ni..=mi {
        for l in 0..=mi + ni {
            let a = k * (mi + ni) + l * ni;
            let b = l * mi - k * ni;
            if a >= 0 && b >= 0 && a + b <= d {
                weights.push([d - a - b, a, b]);
            }
        }
    }
    let ico = Icosahedron::new();
    // The face lattice is invariant under the rotation cycling its corners, and two faces
    // glued with consistent orientation continue each other's lattice, so any
    // counter-clockwise corner order works.
    let keys: BTreeSet<VertexKey> = ico
        .faces
        .iter()
        .flat_map(|&f| weights.iter().map(move |&w| vertex_key(f, w)))
        .collect();
    let points = keys.iter().map(|key| {
        key.iter()
            .fold(DVec3::ZERO, |acc, &(v, w)| acc + ico.vertices[v] * w as f64)
    });
    let set = PointSet::from_directions(points);
    debug_assert_eq!(set.len(), lp_count(m, n));
    Ok(set)
}

/// The (m, n) whose N is closest to `target` (ties: the more symmetric, smaller m − n).
pub fn lp_nearest(target: usize) -> (u32, u32) {
    let mut best = (1, 0);
    let mut best_key = (usize::MAX, u32::MAX);
    // Only the sizes next to the target can be nearest: at each m, the n on either side of
    // it (binary search, as N grows with n), up to the m whose LP(m, 0) passes it.
    let mut m = 1u32;
    loop {
        let (mut lo, mut hi) = (0u32, m);
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            if lp_count(m, mid) < target {
                lo = mid + 1;
            } else {
                hi = mid;
            }
        }
        for n in [lo.saturating_sub(1), lo] {
            let key = (lp_count(m, n).abs_diff(target), m - n);
            if key < best_key {
                best_key = key;
                best = (m, n);
            }
        }
        if lp_count(m, 0) > target.max(12) {
            return best;
        }
        m += 1;
    }
}
