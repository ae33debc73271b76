//! Cluster pair lists, after GROMACS' nbnxm: the points in Morton (Z-curve) order are cut
//! into clusters of [`CLUSTER`] consecutive points, and each cluster I lists the clusters
//! J ≥ I that held a point within rc + skin of one of I's at the last build. The SIMD
//! kernel ([`super::simd64::cutoff_energy_grad`]) then evaluates I × J blocks with
//! contiguous vector loads instead of one gather per pair, and the lists hold one entry per
//! cluster pair (1/64 of a pair list's entries: ~25 MB at N = 10⁶, rc = 15 r0).
//!
//! The price is the pairs of a block that lie beyond rc (masked in the kernel):
//! [`ClusterList::efficiency`] measures them. A list stays valid while no point has moved
//! more than skin/2 since the build ([`super::neighbours::moved_past`]).

use super::neighbours::{moved_past, CellGrid};
use rayon::prelude::*;

/// Points per cluster: one AVX-512 vector of f64.
pub const CLUSTER: usize = 8;
/// Clusters built per parallel task.
const CLUSTERS_PER_TASK: usize = 256;
/// Morton grid: 2^10 cells per axis over [−1, 1]³ (cells of 0.002, below r0 up to N ≈ 10⁷).
const MORTON_BITS: u32 = 10;

/// Cluster pair lists for cutoff rc with a skin.
#[derive(Clone, Debug)]
pub struct ClusterList {
    rc: f64,
    skin: f64,
    /// order[p]: the point at position p (Morton order); cluster I holds positions
    /// CLUSTER·I .. CLUSTER·(I + 1), the last one padded beyond N.
    order: Vec<u32>,
    /// Cluster I's partners: js[offsets[I]..offsets[I + 1]], ascending, each ≥ I.
    offsets: Vec<usize>,
    js: Vec<u32>,
    /// Ordered point pairs within rc + skin at the build (for the efficiency).
    pairs_in_reach: usize,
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
            order: Vec::new(),
            offsets: vec![0],
            js: Vec::new(),
            pairs_in_reach: 0,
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
        self.order.len()
    }

    pub fn is_empty(&self) -> bool {
        self.order.is_empty()
    }

    /// Clusters (the last may be partly padding).
    pub fn clusters(&self) -> usize {
        self.offsets.len() - 1
    }

    /// order[p]: the point at position p.
    pub fn order(&self) -> &[u32] {
        &self.order
    }

    /// The clusters J ≥ I that cluster I is paired with.
    pub fn partners(&self, i: usize) -> &[u32] {
        &self.js[self.offsets[i]..self.offsets[i + 1]]
    }

    /// Cluster pairs in the lists.
    pub fn cluster_pairs(&self) -> usize {
        self.js.len()
    }

    /// Ordered point pairs within rc + skin at the last build, per point (the neighbour
    /// count k of the cost O(N·k)).
    pub fn neighbours(&self) -> f64 {
        self.pairs_in_reach as f64 / self.len().max(1) as f64
    }

    /// Of the point pairs the kernel evaluates (CLUSTER² per cluster pair, half on the
    /// diagonal), the fraction within rc + skin at the build: how much of the SIMD work
    /// counts.
    pub fn efficiency(&self) -> f64 {
        let diagonal = self.clusters();
        let blocks = self.js.len() - diagonal;
        let lanes = (CLUSTER * CLUSTER) as f64 * (blocks as f64 + 0.5 * diagonal as f64);
        0.5 * self.pairs_in_reach as f64 / lanes.max(1.0)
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

    /// Builds the lists for the points `x` (flat, 3N, on or near the unit sphere).
    pub fn build(&mut self, x: &[f64]) {
        let n = x.len() / 3;
        self.order = morton_order(x);
        let nc = n.div_ceil(CLUSTER);
        // Point → cluster, and the point grid (cells ≥ rc + skin) to find the partners.
        let mut cluster_of = vec![0u32; n];
        for (p, &i) in self.order.iter().enumerate() {
            cluster_of[i as usize] = (p / CLUSTER) as u32;
        }
        let reach = self.rc + self.skin;
        let grid = CellGrid::new(x, reach);
        let r2 = reach * reach;
        let order = &self.order;
        let parts: Vec<(Vec<u32>, Vec<u32>, usize)> = (0..nc.div_ceil(CLUSTERS_PER_TASK))
            .into_par_iter()
            .map(|t| {
                let (mut counts, mut out, mut pairs) = (Vec::new(), Vec::new(), 0usize);
                let mut seen = Vec::new();
                for c in t * CLUSTERS_PER_TASK..((t + 1) * CLUSTERS_PER_TASK).min(nc) {
                    seen.clear();
                    seen.push(c as u32);
                    for &i in &order[c * CLUSTER..((c + 1) * CLUSTER).min(n)] {
                        grid.for_each_near(grid.rank[i as usize] as usize, |q, d2| {
                            if d2 < r2 {
                                pairs += 1;
                                let j = cluster_of[grid.order[q] as usize];
                                if j as usize > c {
                                    seen.push(j);
                                }
                            }
                        });
                    }
                    seen.sort_unstable();
                    seen.dedup();
                    counts.push(seen.len() as u32);
                    out.extend_from_slice(&seen);
                }
                (counts, out, pairs)
            })
            .collect();
        self.offsets.clear();
        self.offsets.push(0);
        self.js.clear();
        self.pairs_in_reach = 0;
        for (counts, out, pairs) in parts {
            for c in counts {
                self.offsets.push(self.offsets.last().unwrap() + c as usize);
            }
            self.js.extend_from_slice(&out);
            self.pairs_in_reach += pairs;
        }
        self.built_at.clear();
        self.built_at.extend_from_slice(x);
        self.builds += 1;
    }
}

/// The point indices sorted by the Morton code of their cell (ties by index): nearby
/// points get nearby positions, so clusters of consecutive positions are compact.
fn morton_order(x: &[f64]) -> Vec<u32> {
    let cells = (1u32 << MORTON_BITS) as f64;
    let max = (1u32 << MORTON_BITS) - 1;
    let mut keys: Vec<u64> = x
        .par_chunks_exact(3)
        .enumerate()
        .map(|(i, p)| {
            let q = |c: f64| (((c + 1.0) * 0.5 * cells) as i64).clamp(0, max as i64) as u32;
            let code = spread(q(p[0])) | spread(q(p[1])) << 1 | spread(q(p[2])) << 2;
            (code << 32) | i as u64
        })
        .collect();
    keys.par_sort_unstable();
    keys.into_iter().map(|k| k as u32).collect()
}

/// The 10 low bits of `v` spread to every third bit.
fn spread(v: u32) -> u64 {
    let mut x = v as u64 & 0x3ff;
    x = (x | x << 16) & 0x0300_00ff;
    x = (x | x << 8) & 0x0300_f00f;
    x = (x | x << 4) & 0x030c_30c3;
    x = (x | x << 2) & 0x0924_9249;
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_interleaves() {
        for v in [0u32, 1, 2, 3, 5, 0x155, 0x3ff] {
            let want: u64 = (0..10).map(|b| ((v as u64 >> b) & 1) << (3 * b)).sum();
            assert_eq!(spread(v), want, "{v:#x}");
        }
    }
}
