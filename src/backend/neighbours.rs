//! Neighbour search on the unit sphere: a 3D grid of cubic cells of side ≥ a reach over
//! [−1, 1]³ (only the cells the sphere crosses hold points), so every pair closer than the
//! reach lies in the same or adjacent cells; and the staleness test of Verlet lists with a
//! skin ([`moved_past`]). The cluster pair lists ([`super::clusters`]) and the cutoff bound
//! evaluations are built on them.

use rayon::prelude::*;

/// Cells per axis at most: bounds the grid's memory (160³ u32 counters, 16 MiB) when the
/// reach is tiny; cells are then larger than the reach, which stays correct.
const MAX_CELLS: usize = 160;
/// Whether some point of `x` (flat, 3N) is more than skin/2 from where `built_at` had it,
/// or N changed: the test that a Verlet list built at `built_at` has gone stale.
pub fn moved_past(built_at: &[f64], x: &[f64], skin: f64) -> bool {
    if built_at.len() != x.len() {
        return true;
    }
    let lim = 0.25 * skin * skin;
    x.par_chunks(3 * 1024)
        .zip(built_at.par_chunks(3 * 1024))
        .any(|(a, b)| {
            a.chunks_exact(3).zip(b.chunks_exact(3)).any(|(p, q)| {
                let d = [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
                d[0] * d[0] + d[1] * d[1] + d[2] * d[2] > lim
            })
        })
}

/// Points sorted into a 3D grid of cubic cells of side ≥ `reach` over [−1, 1]³: every pair
/// closer than `reach` lies in the same or adjacent cells.
pub struct CellGrid {
    m: i64,
    h: f64,
    /// Cell k holds positions start[k]..start[k + 1].
    start: Vec<u32>,
    pub order: Vec<u32>,
    pub rank: Vec<u32>,
    /// The points in cell order.
    pub xs: Vec<[f64; 3]>,
}

impl CellGrid {
    pub fn new(x: &[f64], reach: f64) -> CellGrid {
        let n = x.len() / 3;
        let m = ((2.0 / reach).floor() as usize).clamp(1, MAX_CELLS);
        // Side ≥ reach, and m·h = 2 covers [−1, 1]; `coord`'s clamp only catches points a
        // rounding outside.
        let h = 2.0 / m as f64;
        let mi = m as i64;
        let mut grid = CellGrid {
            m: mi,
            h,
            start: vec![0u32; m * m * m + 1],
            order: vec![0u32; n],
            rank: vec![0u32; n],
            xs: Vec::with_capacity(n),
        };
        // Counting sort of the points by cell.
        let ids: Vec<u32> = x
            .par_chunks_exact(3)
            .map(|p| grid.id(grid.cell_of(p)) as u32)
            .collect();
        for &c in &ids {
            grid.start[c as usize + 1] += 1;
        }
        for k in 0..m * m * m {
            grid.start[k + 1] += grid.start[k];
        }
        let mut fill = grid.start.clone();
        for (i, &c) in ids.iter().enumerate() {
            grid.order[fill[c as usize] as usize] = i as u32;
            fill[c as usize] += 1;
        }
        for (p, &i) in grid.order.iter().enumerate() {
            grid.rank[i as usize] = p as u32;
        }
        let xs = grid
            .order
            .iter()
            .map(|&i| {
                let k = 3 * i as usize;
                [x[k], x[k + 1], x[k + 2]]
            })
            .collect();
        grid.xs = xs;
        grid
    }

    #[inline]
    fn coord(&self, c: f64) -> i64 {
        (((c + 1.0) / self.h).floor() as i64).clamp(0, self.m - 1)
    }

    #[inline]
    fn cell_of(&self, p: &[f64]) -> [i64; 3] {
        [self.coord(p[0]), self.coord(p[1]), self.coord(p[2])]
    }

    #[inline]
    fn id(&self, c: [i64; 3]) -> usize {
        ((c[0] * self.m + c[1]) * self.m + c[2]) as usize
    }

    /// Cells per axis: cell (i, j, k) has id (i·m + j)·m + k.
    pub fn cells_per_axis(&self) -> usize {
        self.m as usize
    }

    /// Cell k holds positions starts()[k]..starts()[k + 1] (m³ + 1 entries).
    pub fn starts(&self) -> &[u32] {
        &self.start
    }

    /// The id of the cell that holds position p.
    pub fn cell_at(&self, p: usize) -> u32 {
        self.id(self.cell_of(&self.xs[p])) as u32
    }

    /// Calls f(q, |x_p − x_q|²) for every position q ≠ p in the 27 cells around p's.
    #[inline]
    pub fn for_each_near(&self, p: usize, mut f: impl FnMut(usize, f64)) {
        let xp = self.xs[p];
        let c = self.cell_of(&xp);
        for dx in -1..=1 {
            for dy in -1..=1 {
                // The z-neighbours are consecutive cells: one run of positions.
                let (cx, cy) = (c[0] + dx, c[1] + dy);
                if cx < 0 || cx >= self.m || cy < 0 || cy >= self.m {
                    continue;
                }
                let z0 = (c[2] - 1).max(0);
                let z1 = (c[2] + 1).min(self.m - 1);
                let (a, b) = (self.id([cx, cy, z0]), self.id([cx, cy, z1]) + 1);
                for q in self.start[a] as usize..self.start[b] as usize {
                    if q != p {
                        let xq = self.xs[q];
                        let d = [xp[0] - xq[0], xp[1] - xq[1], xp[2] - xq[2]];
                        f(q, d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
                    }
                }
            }
        }
    }
}

/// The smallest distance between two of the unit vectors `x` (flat, 3N; ∞ below two
/// points): what the f32 kernels' shift is chosen from at large α. A cell grid of reach
/// 2·r0 (N points on the sphere always have a pair closer than ≈ 1.05·r0, Tammes' bound), so
/// O(N); all pairs where the grid finds none.
pub fn min_distance(x: &[f64]) -> f64 {
    let n = x.len() / 3;
    let brute = || {
        (0..n)
            .into_par_iter()
            .map(|i| {
                let p = &x[3 * i..3 * i + 3];
                (i + 1..n)
                    .map(|j| {
                        let q = &x[3 * j..3 * j + 3];
                        let d = [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
                        d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
                    })
                    .fold(f64::INFINITY, f64::min)
            })
            .reduce(|| f64::INFINITY, f64::min)
            .sqrt()
    };
    if n <= 512 {
        return brute();
    }
    let reach = (2.0 * crate::potential::default_r0(n)).min(2.0);
    let grid = CellGrid::new(x, reach);
    let d2 = (0..n)
        .into_par_iter()
        .map(|p| {
            let mut m = f64::INFINITY;
            grid.for_each_near(p, |_, d2| m = m.min(d2));
            m
        })
        .reduce(|| f64::INFINITY, f64::min);
    if d2 < reach * reach {
        d2.sqrt()
    } else {
        brute()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The pairs `for_each_near` reports closer than `reach`, as point indices.
    fn near(x: &[f64], reach: f64, i: usize) -> Vec<usize> {
        let g = CellGrid::new(x, reach);
        let mut v = Vec::new();
        g.for_each_near(g.rank[i] as usize, |q, d2| {
            if d2 < reach * reach {
                v.push(g.order[q] as usize);
            }
        });
        v.sort_unstable();
        v
    }

    #[test]
    fn finds_pairs_across_seams_and_the_poles() {
        // Two points either side of the x = 0 seam at the north pole, and a pair straddling
        // a cell boundary in y at the equator.
        let rc = 0.1;
        let mut x = Vec::new();
        for p in [
            [0.01, 0.0, 1.0],
            [-0.01, 0.0, 1.0],
            [1.0, 0.049, 0.0],
            [1.0, -0.049, 0.0],
            [0.0, 0.0, -1.0],
        ] {
            let v = glam::DVec3::from_array(p).normalize();
            x.extend_from_slice(&v.to_array());
        }
        assert_eq!(near(&x, rc, 0), vec![1]);
        assert_eq!(near(&x, rc, 1), vec![0]);
        assert_eq!(near(&x, rc, 2), vec![3]);
        assert!(near(&x, rc, 4).is_empty());
    }
}
