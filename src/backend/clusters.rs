//! Cluster pair lists, after GROMACS' nbnxm: the points in surface Hilbert order are cut
//! into clusters of [`CLUSTER`] consecutive points, and each cluster I lists the clusters
//! J ≥ I that held a point within rc + skin of one of I's at the last build. The SIMD
//! kernel ([`super::kernel::clusters_f64::cutoff_energy_grad`]) then evaluates I × J blocks with
//! contiguous vector loads instead of one gather per pair, and the lists hold one entry per
//! cluster pair (1/64 of a pair list's entries at best; `bytes` says what they hold).
//!
//! The price is the pairs of a block that lie beyond rc (masked in the kernel):
//! [`ClusterList::efficiency`] measures them. A list stays valid while no point has moved
//! more than skin/2 since the build ([`super::neighbours::moved_past`]).

use super::neighbours::moved_past;
use crate::grid::CellGrid;
use rayon::prelude::*;

/// Points per cluster: one AVX-512 vector of f64.
pub const CLUSTER: usize = 8;
/// Hilbert grid per cube face: 2^14 cells per axis (far below r0 up to N ≈ 10⁸), so that
/// face, curve distance and point index fit one u64 sort key.
const HILBERT_BITS: u32 = 14;

/// Position marking padding (no point) in [`ClusterList::order`].
pub const PADDING: u32 = u32::MAX;

/// Cluster pair lists for cutoff rc with a skin.
#[derive(Clone, Debug)]
pub struct ClusterList {
    rc: f64,
    skin: f64,
    n: usize,
    /// order[p]: the point at position p, or [`PADDING`]; cluster I holds positions
    /// CLUSTER·I .. CLUSTER·(I + 1). Each cube face's run is padded to whole clusters, so no
    /// cluster spans the jump between faces.
    order: Vec<u32>,
    /// Cluster I's partners: js[offsets[I]..offsets[I + 1]], ascending, the first is I.
    offsets: Vec<usize>,
    js: Vec<u32>,
    built_at: Vec<f64>,
    builds: usize,
}

impl ClusterList {
    /// An empty list for cutoff `rc` and `skin` (chords; rc > 0, skin ≥ 0, checked by the
    /// caller): the first [`update`](Self::update) builds it.
    pub fn new(rc: f64, skin: f64) -> ClusterList {
        ClusterList {
            rc,
            skin,
            n: 0,
            order: Vec::new(),
            offsets: vec![0],
            js: Vec::new(),
            built_at: Vec::new(),
            builds: 0,
        }
    }

    pub fn rc(&self) -> f64 {
        self.rc
    }

    pub fn skin(&self) -> f64 {
        self.skin
    }

    /// Builds done so far.
    pub fn builds(&self) -> usize {
        self.builds
    }

    /// Points in the list.
    pub fn len(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Clusters (CLUSTER positions each, some of them padding).
    pub fn clusters(&self) -> usize {
        self.offsets.len() - 1
    }

    /// order[p]: the point at position p, or [`PADDING`].
    pub fn order(&self) -> &[u32] {
        &self.order
    }

    /// The clusters J ≥ I that cluster I is paired with (the first is I).
    pub fn partners(&self, i: usize) -> &[u32] {
        &self.js[self.offsets[i]..self.offsets[i + 1]]
    }

    /// Cluster pairs in the lists.
    pub fn cluster_pairs(&self) -> usize {
        self.js.len()
    }

    /// Points within rc + skin of a point for a uniform density, (N − 1)(rc + skin)²/4 (the
    /// cap of chord r holds the fraction r²/4 of the sphere): the k of the cost O(N·k).
    pub fn neighbours(&self) -> f64 {
        let r = self.rc + self.skin;
        (self.n.max(1) - 1) as f64 * r * r / 4.0
    }

    /// Of the pairs the kernel evaluates (CLUSTER² per cluster pair, about half on the
    /// diagonal), the fraction within rc + skin for a uniform density: how much of the SIMD
    /// work counts.
    pub fn efficiency(&self) -> f64 {
        let diagonal = self.clusters();
        let blocks = self.js.len() - diagonal;
        let lanes = (CLUSTER * CLUSTER) as f64 * (blocks as f64 + 0.5 * diagonal as f64);
        0.5 * self.n as f64 * self.neighbours() / lanes.max(1.0)
    }

    /// Bytes the lists hold.
    pub fn bytes(&self) -> usize {
        4 * (self.order.len() + self.js.len()) + 8 * (self.offsets.len() + self.built_at.len())
    }

    /// Rebuilds where some point of `x` moved more than skin/2 since the last build (or
    /// there was none, or N changed); returns whether it did.
    pub fn update(&mut self, x: &[f64]) -> bool {
        if self.builds > 0 && !moved_past(&self.built_at, x, self.skin) {
            return false;
        }
        self.build(x);
        true
    }

    /// Builds the lists for the points `x` (flat, 3N, on or near the unit sphere): I and J
    /// are partners when their bounding boxes are closer than rc + skin (so every pair of
    /// points that close is in a block; the kernel drops the pairs beyond rc).
    pub fn build(&mut self, x: &[f64]) {
        self.n = x.len() / 3;
        self.order = surface_order(x);
        let nc = self.order.len() / CLUSTER;
        let boxes: Vec<[[f64; 3]; 2]> = self
            .order
            .par_chunks_exact(CLUSTER)
            .map(|c| {
                let mut b = [[f64::INFINITY; 3], [f64::NEG_INFINITY; 3]];
                for &i in c.iter().filter(|&&i| i != PADDING) {
                    for k in 0..3 {
                        let v = x[3 * i as usize + k];
                        b[0][k] = b[0][k].min(v);
                        b[1][k] = b[1][k].max(v);
                    }
                }
                b
            })
            .collect();
        // Boxes within reach have centres within reach + the larger diagonal. The grid is
        // sized by a typical diagonal (a few sparse clusters, e.g. of a face with only a
        // handful of points, would make every cell hold everything); clusters with a larger
        // box are paired with all others by brute force.
        let diags: Vec<f64> = boxes
            .iter()
            .map(|b| {
                (0..3)
                    .map(|k| (b[1][k] - b[0][k]).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .collect();
        let mut sorted = diags.clone();
        sorted.sort_by(f64::total_cmp);
        let cap = sorted[(sorted.len() - 1) * 99 / 100];
        let reach = self.rc + self.skin;
        let centres: Vec<f64> = boxes
            .iter()
            .flat_map(|b| (0..3).map(move |k| 0.5 * (b[0][k] + b[1][k])))
            .collect();
        let grid = CellGrid::new(&centres, reach + cap);
        let (r2, c2) = (reach * reach, (reach + cap) * (reach + cap));
        let near = |c: usize, j: usize| box_distance2(&boxes[c], &boxes[j]) < r2;
        let big: Vec<usize> = (0..nc).filter(|&c| diags[c] > cap).collect();
        let mut rows: Vec<Vec<u32>> = (0..nc)
            .into_par_iter()
            .map(|c| {
                let mut out = vec![c as u32];
                grid.for_each_near(grid.rank()[c] as usize, |q, d2| {
                    let j = grid.order()[q] as usize;
                    if j > c && d2 < c2 && near(c, j) {
                        out.push(j as u32);
                    }
                });
                out
            })
            .collect();
        let extra: Vec<(usize, u32)> = big
            .par_iter()
            .flat_map_iter(|&b| {
                (0..nc)
                    .filter(move |&j| j != b && near(b, j))
                    .map(move |j| (b.min(j), b.max(j) as u32))
            })
            .collect();
        for (c, j) in extra {
            rows[c].push(j);
        }
        rows.par_iter_mut().for_each(|r| {
            r.sort_unstable();
            r.dedup();
        });
        self.offsets.clear();
        self.offsets.push(0);
        self.js.clear();
        for r in rows {
            self.js.extend_from_slice(&r);
            self.offsets.push(self.js.len());
        }
        self.built_at.clear();
        self.built_at.extend_from_slice(x);
        self.builds += 1;
    }
}

/// The squared distance between two boxes (0 where they overlap).
fn box_distance2(a: &[[f64; 3]; 2], b: &[[f64; 3]; 2]) -> f64 {
    (0..3)
        .map(|k| {
            let gap = (a[0][k] - b[1][k]).max(b[0][k] - a[1][k]).max(0.0);
            gap * gap
        })
        .sum()
}

/// The point indices sorted along a Hilbert curve on each face of the cube the sphere is
/// projected onto (gnomonic; faces in turn, ties by index; each face padded to whole
/// clusters with [`PADDING`]). The curve only ever steps to an
/// adjacent cell, so clusters of consecutive positions are compact patches, not the split
/// runs a 3D Morton order gives on a surface (measured, LP(58,58): median cluster radius
/// 1.3 r0 here vs 2.5 r0, 99th percentile 2.4 r0 vs 18 r0).
fn surface_order(x: &[f64]) -> Vec<u32> {
    let cells = (1u32 << HILBERT_BITS) as f64;
    let top = (1i64 << HILBERT_BITS) - 1;
    let mut keys: Vec<u64> = x
        .par_chunks_exact(3)
        .enumerate()
        .map(|(i, p)| {
            let a = [p[0].abs(), p[1].abs(), p[2].abs()];
            let axis = if a[0] >= a[1] && a[0] >= a[2] {
                0
            } else if a[1] >= a[2] {
                1
            } else {
                2
            };
            let face = 2 * axis as u64 + (p[axis] < 0.0) as u64;
            let (u, v) = (p[(axis + 1) % 3] / a[axis], p[(axis + 2) % 3] / a[axis]);
            let q = |c: f64| (((c + 1.0) * 0.5 * cells) as i64).clamp(0, top) as u32;
            let d = hilbert(q(u), q(v));
            (((face << (2 * HILBERT_BITS)) | d) << 32) | i as u64
        })
        .collect();
    keys.par_sort_unstable();
    // Each face's run padded to whole clusters.
    let mut order = Vec::with_capacity(keys.len() + 6 * CLUSTER);
    let mut face = None;
    for k in keys {
        let f = k >> (32 + 2 * HILBERT_BITS);
        if face.is_some_and(|g| g != f) {
            order.resize(order.len().div_ceil(CLUSTER) * CLUSTER, PADDING);
        }
        face = Some(f);
        order.push(k as u32);
    }
    order.resize(order.len().div_ceil(CLUSTER) * CLUSTER, PADDING);
    order
}

/// The distance along the Hilbert curve of cell (x, y) in a 2^HILBERT_BITS grid (the
/// classic rotate-and-reflect walk from the top bit down).
fn hilbert(mut x: u32, mut y: u32) -> u64 {
    let n = 1u32 << HILBERT_BITS;
    let mut d = 0u64;
    let mut s = n / 2;
    while s > 0 {
        let rx = (x & s > 0) as u32;
        let ry = (y & s > 0) as u32;
        d += s as u64 * s as u64 * ((3 * rx) ^ ry) as u64;
        // Rotate the quadrant so the sub-curve starts where the last one ended.
        if ry == 0 {
            if rx == 1 {
                x = n - 1 - x;
                y = n - 1 - y;
            }
            std::mem::swap(&mut x, &mut y);
        }
        s /= 2;
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hilbert_steps_to_adjacent_cells() {
        // The curve's first quarter of quarters… down to a 256 × 256 corner: every distance
        // 0..65 536 once, each step to an adjacent cell.
        let mut at = vec![None; 1 << 16];
        for x in 0..256u32 {
            for y in 0..256u32 {
                let d = hilbert(x, y) as usize;
                assert!(d < at.len() && at[d].is_none(), "({x}, {y}) → {d}");
                at[d] = Some((x, y));
            }
        }
        let at: Vec<(u32, u32)> = at.into_iter().map(Option::unwrap).collect();
        for w in at.windows(2) {
            let step = w[0].0.abs_diff(w[1].0) + w[0].1.abs_diff(w[1].1);
            assert_eq!(step, 1, "{:?} → {:?}", w[0], w[1]);
        }
    }
}
