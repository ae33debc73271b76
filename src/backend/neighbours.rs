//! Neighbour lists on the unit sphere: a 3D grid of cubic cells of side ≥ r_list over
//! [−1, 1]³ (only the cells the sphere crosses hold points), built into Verlet lists of
//! every pair closer than r_list = rc + skin. A list stays valid while no point has moved
//! more than skin/2 since it was built: then every pair now closer than rc was closer than
//! rc + skin at the build. [`NeighbourList::update`] rebuilds only when that fails.
//!
//! The points are kept in cell order (`order`): a row's neighbours sit in a few runs of
//! consecutive positions, so the kernels gather from cache instead of all of memory. Rows
//! are half lists: row p holds the positions q > p within r_list, so each pair is stored and
//! evaluated once (half the memory and the pair terms of full rows).

use rayon::prelude::*;

/// Cells per axis at most: bounds the grid's memory (160³ u32 counters, 16 MiB) when
/// r_list is tiny; cells are then larger than r_list, which stays correct.
const MAX_CELLS: usize = 160;
/// Rows built per parallel task.
const ROWS_PER_TASK: usize = 2048;

/// Verlet lists of the pairs closer than rc + skin, in cell order.
#[derive(Clone, Debug)]
pub struct NeighbourList {
    rc: f64,
    skin: f64,
    /// order[p] = the index of the point at cell-order position p.
    order: Vec<u32>,
    /// rank[i] = the position of point i (the inverse of `order`).
    rank: Vec<u32>,
    /// Row p holds positions nbrs[offsets[p]..offsets[p + 1]].
    offsets: Vec<usize>,
    nbrs: Vec<u32>,
    /// The points (flat, original order) at the last build.
    built_at: Vec<f64>,
    builds: usize,
}

impl NeighbourList {
    /// An empty list for cutoff `rc` and `skin` (chord lengths; rc > 0, skin ≥ 0, checked by
    /// the caller): the first [`update`](Self::update) builds it.
    pub fn new(rc: f64, skin: f64) -> NeighbourList {
        NeighbourList {
            rc,
            skin,
            order: Vec::new(),
            rank: Vec::new(),
            offsets: vec![0],
            nbrs: Vec::new(),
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

    /// The list radius rc + skin.
    pub fn r_list(&self) -> f64 {
        self.rc + self.skin
    }

    /// Builds done so far.
    pub fn builds(&self) -> usize {
        self.builds
    }

    /// Whether some point of `x` (flat, 3N) moved more than skin/2 since the last build (or
    /// there was none, or N changed).
    pub fn needs_rebuild(&self, x: &[f64]) -> bool {
        self.builds == 0 || moved_past(&self.built_at, x, self.skin)
    }

    /// Rebuilds where [`needs_rebuild`](Self::needs_rebuild); returns whether it did.
    pub fn update(&mut self, x: &[f64]) -> bool {
        if self.needs_rebuild(x) {
            self.build(x);
            true
        } else {
            false
        }
    }

    /// Builds the lists for the points `x` (flat, 3N, on or near the unit sphere).
    pub fn build(&mut self, x: &[f64]) {
        let n = x.len() / 3;
        let grid = CellGrid::new(x, self.r_list());
        let rl2 = self.r_list() * self.r_list();
        let chunks: Vec<(Vec<u32>, Vec<u32>)> = (0..n.div_ceil(ROWS_PER_TASK))
            .into_par_iter()
            .map(|t| {
                let rows = t * ROWS_PER_TASK..((t + 1) * ROWS_PER_TASK).min(n);
                let mut counts = Vec::with_capacity(rows.len());
                let mut out = Vec::new();
                for p in rows {
                    let before = out.len();
                    grid.for_each_near(p, |q, d2| {
                        if q > p && d2 < rl2 {
                            out.push(q as u32);
                        }
                    });
                    // Ascending positions: the gathers walk memory forwards.
                    out[before..].sort_unstable();
                    counts.push((out.len() - before) as u32);
                }
                (counts, out)
            })
            .collect();
        let mut offsets = Vec::with_capacity(n + 1);
        offsets.push(0usize);
        let total: usize = chunks.iter().map(|c| c.1.len()).sum();
        let mut nbrs = Vec::with_capacity(total);
        for (counts, out) in chunks {
            for c in counts {
                offsets.push(offsets.last().unwrap() + c as usize);
            }
            nbrs.extend_from_slice(&out);
        }
        self.order = grid.order;
        self.rank = grid.rank;
        self.offsets = offsets;
        self.nbrs = nbrs;
        self.built_at.clear();
        self.built_at.extend_from_slice(x);
        self.builds += 1;
    }

    /// Points in the list.
    pub fn len(&self) -> usize {
        self.order.len()
    }

    pub fn is_empty(&self) -> bool {
        self.order.is_empty()
    }

    /// order[p]: the point at cell-order position p.
    pub fn order(&self) -> &[u32] {
        &self.order
    }

    /// rank[i]: the cell-order position of point i.
    pub fn rank(&self) -> &[u32] {
        &self.rank
    }

    /// The positions q > p within r_list of position p (at the last build), ascending.
    pub fn row(&self, p: usize) -> &[u32] {
        &self.nbrs[self.offsets[p]..self.offsets[p + 1]]
    }

    /// The points within r_list of point i at the last build, as point indices, ascending
    /// (its own row and every row that holds it: O(entries), for tests).
    pub fn neighbours_of(&self, i: usize) -> Vec<usize> {
        let p = self.rank[i] as usize;
        let mut v: Vec<usize> = self
            .row(p)
            .iter()
            .map(|&q| self.order[q as usize] as usize)
            .collect();
        for o in 0..p {
            if self.row(o).binary_search(&(p as u32)).is_ok() {
                v.push(self.order[o] as usize);
            }
        }
        v.sort_unstable();
        v
    }

    /// Pairs in the lists (each once).
    pub fn entries(&self) -> usize {
        self.nbrs.len()
    }

    /// Bytes the lists hold (what grows with N·k).
    pub fn bytes(&self) -> usize {
        4 * (self.nbrs.len() + self.order.len() + self.rank.len())
            + 8 * (self.offsets.len() + self.built_at.len())
    }
}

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

#[cfg(test)]
mod tests {
    use super::*;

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
        let mut l = NeighbourList::new(rc, 0.0);
        l.build(&x);
        assert_eq!(l.neighbours_of(0), vec![1]);
        assert_eq!(l.neighbours_of(1), vec![0]);
        assert_eq!(l.neighbours_of(2), vec![3]);
        assert!(l.neighbours_of(4).is_empty());
    }
}
