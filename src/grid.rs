//! The spatial index: points (on or near the unit sphere) sorted into a grid of cubic cells
//! over [−1, 1]³, so that every pair closer than the grid's reach lies in the same or
//! adjacent cells. The one index of the crate: the cluster pair lists and the cutoff bounds
//! (`backend::clusters`), gpu-cutoff's cell order, the f32 shift's closest pair, the
//! preconditioner's graph, the measures' pair search (`measure::distances`, the first peak)
//! and the Voronoi raster's nearest point (`report::plot`) all sort into it.
//!
//! Only occupied cells are stored (the sphere meets about 4.7·m² of the m³ cells): a table
//! of the m² columns (x, y) gives each column's occupied cells, ascending in z, and each
//! cell its run of positions. Points are held in cell order, ties by index, so the cells
//! (i, j, z0..=z1) of one column are one run of consecutive positions; the 27 cells around a
//! cell are 9 such runs.

use glam::DVec3;
use rayon::prelude::*;
use std::ops::Range;

/// Cells per axis at most: the column table holds m² + 1 counters (16 MiB at 2048), however
/// small the reach. Cells are then larger than the reach, which stays correct.
pub const MAX_CELLS: usize = 2048;

/// Points sorted into a grid of m³ cubic cells of side h = 2/m ≥ the reach over [−1, 1]³
/// (coordinates a rounding outside fall into the border cells).
#[derive(Clone, Debug)]
pub struct CellGrid {
    m: i64,
    h: f64,
    /// Column c = i·m + j holds the occupied cells columns[c]..columns[c + 1].
    columns: Vec<u32>,
    /// Per occupied cell, in cell order: its z index.
    cell_z: Vec<u32>,
    /// Occupied cell k holds positions cell_start[k]..cell_start[k + 1] (one entry more
    /// than there are occupied cells).
    cell_start: Vec<u32>,
    /// order[p]: the point at position p (cell order, ties by index).
    order: Vec<u32>,
    /// rank[i]: the position of point i.
    rank: Vec<u32>,
    /// The points in cell order.
    xs: Vec<[f64; 3]>,
}

impl CellGrid {
    /// The points `x` (flat, 3N) in cells of side ≥ `reach`, at most [`MAX_CELLS`] and about
    /// 4·√N per axis (smaller cells than that buy nothing on a sphere).
    pub fn new(x: &[f64], reach: f64) -> CellGrid {
        let n = x.len() / 3;
        CellGrid::with_max_cells(x, reach, default_max(n))
    }

    /// As [`new`](Self::new), for points held as vectors.
    pub fn of_points(points: &[DVec3], reach: f64) -> CellGrid {
        CellGrid::build(
            points.len(),
            |i| points[i].to_array(),
            reach,
            default_max(points.len()),
        )
    }

    /// As [`new`](Self::new) with at most `max_cells` cells per axis (≥ 1): where a dense
    /// table of the m³ cells is needed ([`dense_starts`](Self::dense_starts)).
    pub fn with_max_cells(x: &[f64], reach: f64, max_cells: usize) -> CellGrid {
        CellGrid::build(
            x.len() / 3,
            |i| [x[3 * i], x[3 * i + 1], x[3 * i + 2]],
            reach,
            max_cells,
        )
    }

    fn build(
        n: usize,
        at: impl Fn(usize) -> [f64; 3] + Sync,
        reach: f64,
        max_cells: usize,
    ) -> CellGrid {
        assert!(n <= u32::MAX as usize, "the grid indexes points by u32");
        let mut m = ((2.0 / reach).floor() as usize).clamp(1, max_cells.clamp(1, MAX_CELLS));
        // Side ≥ reach (2/reach may round up onto an integer), and m·h = 2 covers [−1, 1];
        // `coord`'s clamp only catches points a rounding outside.
        while m > 1 && 2.0 / (m as f64) < reach {
            m -= 1;
        }
        let h = 2.0 / m as f64;
        let mut grid = CellGrid {
            m: m as i64,
            h,
            columns: Vec::new(),
            cell_z: Vec::new(),
            cell_start: Vec::new(),
            order: Vec::new(),
            rank: Vec::new(),
            xs: Vec::new(),
        };
        // (column, z) of every point.
        let cells: Vec<[u32; 2]> = (0..n)
            .into_par_iter()
            .map(|i| {
                let c = grid.cell_of(at(i));
                [(c[0] * grid.m + c[1]) as u32, c[2] as u32]
            })
            .collect();
        // A counting sort by column (stable: ascending index within a column), then each
        // column's few points by (z, index).
        let mut count = vec![0u32; m * m + 1];
        for c in &cells {
            count[c[0] as usize + 1] += 1;
        }
        for k in 0..m * m {
            count[k + 1] += count[k];
        }
        let mut order = vec![0u32; n];
        {
            let mut fill = count.clone();
            for (i, c) in cells.iter().enumerate() {
                order[fill[c[0] as usize] as usize] = i as u32;
                fill[c[0] as usize] += 1;
            }
        }
        for col in count.windows(2) {
            let run = &mut order[col[0] as usize..col[1] as usize];
            if run.len() > 1 {
                run.sort_unstable_by_key(|&i| ((cells[i as usize][1] as u64) << 32) | i as u64);
            }
        }
        // The occupied cells, and per column how many.
        let mut columns = count;
        columns.iter_mut().for_each(|c| *c = 0);
        let mut last = None;
        for (p, &i) in order.iter().enumerate() {
            let c = cells[i as usize];
            if last != Some(c) {
                grid.cell_z.push(c[1]);
                grid.cell_start.push(p as u32);
                columns[c[0] as usize + 1] += 1;
                last = Some(c);
            }
        }
        grid.cell_start.push(n as u32);
        for k in 0..m * m {
            columns[k + 1] += columns[k];
        }
        grid.columns = columns;
        let mut rank = vec![0u32; n];
        for (p, &i) in order.iter().enumerate() {
            rank[i as usize] = p as u32;
        }
        grid.xs = order.par_iter().map(|&i| at(i as usize)).collect();
        grid.order = order;
        grid.rank = rank;
        grid
    }

    #[inline]
    fn coord(&self, c: f64) -> i64 {
        (((c + 1.0) / self.h).floor() as i64).clamp(0, self.m - 1)
    }

    #[inline]
    fn cell_of(&self, p: [f64; 3]) -> [i64; 3] {
        [self.coord(p[0]), self.coord(p[1]), self.coord(p[2])]
    }

    /// Points in the grid.
    pub fn len(&self) -> usize {
        self.order.len()
    }

    pub fn is_empty(&self) -> bool {
        self.order.is_empty()
    }

    /// Cells per axis, m: cell (i, j, k) has id (i·m + j)·m + k.
    pub fn cells_per_axis(&self) -> usize {
        self.m as usize
    }

    /// The cells' side, 2/m: at least the reach the grid was built for.
    pub fn side(&self) -> f64 {
        self.h
    }

    /// order()[p]: the point at position p (positions run in cell order, ties by index).
    pub fn order(&self) -> &[u32] {
        &self.order
    }

    /// The order, given away.
    pub fn into_order(self) -> Vec<u32> {
        self.order
    }

    /// rank()[i]: the position of point i.
    pub fn rank(&self) -> &[u32] {
        &self.rank
    }

    /// The point at position p.
    pub fn point(&self, p: usize) -> [f64; 3] {
        self.xs[p]
    }

    /// The id (i·m + j)·m + k of the cell that holds position p.
    pub fn cell_at(&self, p: usize) -> usize {
        let c = self.cell_of(self.xs[p]);
        ((c[0] * self.m + c[1]) * self.m + c[2]) as usize
    }

    /// The dense table of all m³ cells: cell k holds positions s[k]..s[k + 1] (m³ + 1
    /// entries; for a grid built with few cells per axis, as gpu-cutoff's).
    pub fn dense_starts(&self) -> Vec<u32> {
        let m = self.m as usize;
        let mut s = Vec::with_capacity(m * m * m + 1);
        for (col, cells) in self.columns.windows(2).enumerate() {
            for k in cells[0] as usize..cells[1] as usize {
                let id = col * m + self.cell_z[k] as usize;
                s.resize(id + 1, self.cell_start[k]);
            }
        }
        s.resize(m * m * m + 1, self.len() as u32);
        s
    }

    /// The positions in cells (i, j, z0..=z1) of one column (in range), consecutive.
    #[inline]
    fn run(&self, i: i64, j: i64, z0: i64, z1: i64) -> Range<usize> {
        let col = (i * self.m + j) as usize;
        let (a, b) = (self.columns[col] as usize, self.columns[col + 1] as usize);
        let zs = &self.cell_z[a..b];
        // Most columns meet the sphere in a few cells: a scan beats a binary search there.
        let (lo, hi) = if zs.len() <= 8 {
            let lo = zs.iter().take_while(|&&z| (z as i64) < z0).count();
            (
                lo,
                lo + zs[lo..].iter().take_while(|&&z| (z as i64) <= z1).count(),
            )
        } else {
            (
                zs.partition_point(|&z| (z as i64) < z0),
                zs.partition_point(|&z| (z as i64) <= z1),
            )
        };
        self.cell_start[a + lo] as usize..self.cell_start[a + hi] as usize
    }

    /// Calls f(q, |x_p − x_q|²) for every position q ≠ p in the 27 cells around p's (every
    /// point closer than the reach among them), in cell order.
    #[inline]
    pub fn for_each_near(&self, p: usize, mut f: impl FnMut(usize, f64)) {
        let xp = self.xs[p];
        let c = self.cell_of(xp);
        let (z0, z1) = ((c[2] - 1).max(0), (c[2] + 1).min(self.m - 1));
        for cx in (c[0] - 1).max(0)..=(c[0] + 1).min(self.m - 1) {
            for cy in (c[1] - 1).max(0)..=(c[1] + 1).min(self.m - 1) {
                // The z-neighbours are consecutive cells: one run of positions.
                for q in self.run(cx, cy, z0, z1) {
                    if q != p {
                        let xq = self.xs[q];
                        let d = [xp[0] - xq[0], xp[1] - xq[1], xp[2] - xq[2]];
                        f(q, d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
                    }
                }
            }
        }
    }

    /// Every unordered pair of points closer than `r` (at most the cells' side, or any r
    /// with one cell), as (|x_i − x_j|², i, j) with point indices i < j, ordered by (i, j):
    /// the same list whatever the grid's cells.
    pub fn pairs_within(&self, r: f64) -> Vec<(f64, u32, u32)> {
        assert!(
            r <= self.h || self.m == 1,
            "pairs within {r} need cells of side ≥ {r}, not {}",
            self.h
        );
        let r2 = r * r;
        (0..self.len())
            .into_par_iter()
            .flat_map_iter(|i| {
                let mut out = Vec::new();
                self.for_each_near(self.rank[i] as usize, |q, d2| {
                    let j = self.order[q];
                    if j as usize > i && d2 < r2 {
                        out.push((d2, i as u32, j));
                    }
                });
                out.sort_unstable_by_key(|p| p.2);
                out.into_iter()
            })
            .collect()
    }

    /// The point nearest to `q` (by chord; the lowest index among equals), None for an empty
    /// grid. Exact, by a ring search: after the cells within Chebyshev distance k of q's
    /// cell are searched, every point closer than k·h to q has been seen (a coordinate gap
    /// < k·h moves the cell index by ≤ k, clamping included), so a best distance below k·h
    /// is final.
    pub fn nearest(&self, q: [f64; 3]) -> Option<usize> {
        if self.is_empty() {
            return None;
        }
        let c = self.cell_of(q);
        let m = self.m;
        let mut best = (f64::INFINITY, u32::MAX);
        let visit = |best: &mut (f64, u32), run: Range<usize>| {
            for p in run {
                let x = self.xs[p];
                let d = [x[0] - q[0], x[1] - q[1], x[2] - q[2]];
                let d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                let i = self.order[p];
                if d2 < best.0 || (d2 == best.0 && i < best.1) {
                    *best = (d2, i);
                }
            }
        };
        for k in 0..=m {
            // The shell of cells at Chebyshev distance exactly k.
            let (z0, z1) = ((c[2] - k).max(0), (c[2] + k).min(m - 1));
            for i in (c[0] - k).max(0)..=(c[0] + k).min(m - 1) {
                for j in (c[1] - k).max(0)..=(c[1] + k).min(m - 1) {
                    if (i - c[0]).abs() == k || (j - c[1]).abs() == k {
                        visit(&mut best, self.run(i, j, z0, z1));
                    } else {
                        // Inside the shell's i–j window only its two z faces are new.
                        for l in [c[2] - k, c[2] + k] {
                            if (0..m).contains(&l) {
                                visit(&mut best, self.run(i, j, l, l));
                            }
                        }
                    }
                }
            }
            let reach = k as f64 * self.h;
            if k >= 1 && best.0 < reach * reach {
                break;
            }
        }
        Some(best.1 as usize)
    }
}

/// About 4·√N cells per axis (at least 16): cells far below the spacing of N points only
/// cost the column table.
fn default_max(n: usize) -> usize {
    ((4.0 * (n as f64).sqrt()).ceil() as usize).clamp(16, MAX_CELLS)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::StandardNormal;

    fn flat(points: &[DVec3]) -> Vec<f64> {
        points.iter().flat_map(|p| p.to_array()).collect()
    }

    /// Seeded unit vectors, a quarter of them moved onto cell borders of a grid with `m`
    /// cells per axis (one coordinate a multiple of 2/m − 1, the rest renormalised; some
    /// then off the sphere by a rounding).
    fn points(n: usize, m: usize, seed: u64) -> Vec<DVec3> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let h = 2.0 / m.max(1) as f64;
        (0..n)
            .map(|i| {
                // Gaussian directions are uniform on the sphere.
                let g: [f64; 3] = std::array::from_fn(|_| rng.sample(StandardNormal));
                let v = DVec3::from_array(g).normalize();
                if i % 4 != 0 {
                    return v;
                }
                // A coordinate on a border: k·h − 1 for the k nearest it.
                let axis = i / 4 % 3;
                let mut a = v.to_array();
                let b = ((a[axis] + 1.0) / h).round() * h - 1.0;
                a[axis] = b.clamp(-1.0, 1.0);
                let rest = (1.0 - a[axis] * a[axis]).max(0.0).sqrt();
                let (u, w) = ((axis + 1) % 3, (axis + 2) % 3);
                let s = (a[u] * a[u] + a[w] * a[w]).sqrt();
                if s > 0.0 {
                    a[u] *= rest / s;
                    a[w] *= rest / s;
                }
                DVec3::from_array(a)
            })
            .collect()
    }

    fn brute_nearest(points: &[DVec3], q: DVec3) -> usize {
        let mut best = (f64::INFINITY, usize::MAX);
        for (i, p) in points.iter().enumerate() {
            let d = p.to_array();
            let d = [d[0] - q.x, d[1] - q.y, d[2] - q.z];
            let d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
            if d2 < best.0 {
                best = (d2, i);
            }
        }
        best.1
    }

    #[test]
    fn nearest_is_the_brute_force_nearest() {
        for (n, reach) in [(1, 0.5), (7, 0.3), (300, 0.2), (2000, 0.05), (2000, 2.0)] {
            let pts = points(n, (2.0 / reach) as usize, n as u64);
            let grid = CellGrid::of_points(&pts, reach);
            let m = grid.cells_per_axis();
            let mut rng = ChaCha8Rng::seed_from_u64(99);
            // Queries: on the sphere, on cell borders, at the points themselves, and off
            // the sphere (inside and beyond [−1, 1]³).
            let mut queries: Vec<DVec3> = points(500, m, 5);
            queries.extend(pts.iter().take(100));
            for _ in 0..100 {
                let s = rng.random_range(0.0..1.3);
                queries.push(
                    s * DVec3::new(
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                    ),
                );
            }
            for q in queries {
                assert_eq!(
                    grid.nearest(q.to_array()),
                    Some(brute_nearest(&pts, q)),
                    "N = {n}, reach {reach}, q = {q}"
                );
            }
        }
        assert_eq!(CellGrid::of_points(&[], 0.1).nearest([0.0, 0.0, 1.0]), None);
    }

    #[test]
    fn a_column_of_many_cells_is_searched_as_the_others() {
        // Points along the z axis (off the sphere: the index does not need unit vectors), so
        // one column holds every cell, beyond the short scan.
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let pts: Vec<DVec3> = (0..400)
            .map(|_| {
                DVec3::new(
                    rng.random_range(-0.01..0.01),
                    rng.random_range(-0.01..0.01),
                    rng.random_range(-1.0..1.0),
                )
            })
            .collect();
        let r = 0.02;
        let grid = CellGrid::of_points(&pts, r);
        let want: Vec<(u32, u32)> = (0..pts.len())
            .flat_map(|i| (i + 1..pts.len()).map(move |j| (i, j)))
            .filter(|&(i, j)| pts[i].distance_squared(pts[j]) < r * r)
            .map(|(i, j)| (i as u32, j as u32))
            .collect();
        let got: Vec<(u32, u32)> = grid.pairs_within(r).iter().map(|p| (p.1, p.2)).collect();
        assert_eq!(got, want);
        for k in 0..200 {
            let q = DVec3::new(0.005, -0.003, -1.0 + k as f64 / 100.0);
            assert_eq!(grid.nearest(q.to_array()), Some(brute_nearest(&pts, q)));
        }
    }

    #[test]
    fn nearest_takes_the_lowest_index_among_equals() {
        // Four points at the same distance from the pole, in different cells.
        let pts = [
            DVec3::new(0.0, 0.6, 0.8),
            DVec3::new(0.6, 0.0, 0.8),
            DVec3::new(-0.6, 0.0, 0.8),
            DVec3::new(0.0, -0.6, 0.8),
        ];
        for reach in [0.1, 0.5, 2.0] {
            let grid = CellGrid::of_points(&pts, reach);
            assert_eq!(grid.nearest([0.0, 0.0, 1.0]), Some(0));
            let rev: Vec<DVec3> = pts.iter().rev().copied().collect();
            let grid = CellGrid::of_points(&rev, reach);
            assert_eq!(grid.nearest([0.0, 0.0, 1.0]), Some(0));
        }
    }

    #[test]
    fn pairs_within_are_the_brute_force_pairs() {
        for (n, r) in [(2, 1.5), (40, 2.5), (500, 0.3), (3000, 0.04), (3000, 0.1)] {
            let pts = points(n, (2.0 / r) as usize, 3 + n as u64);
            let x = flat(&pts);
            let mut want = Vec::new();
            for i in 0..n {
                for j in i + 1..n {
                    let (a, b) = (&x[3 * i..3 * i + 3], &x[3 * j..3 * j + 3]);
                    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
                    let d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                    if d2 < r * r {
                        want.push((d2, i as u32, j as u32));
                    }
                }
            }
            // The same list, bit for bit and in order, whatever the cells.
            for reach in [r, 1.5 * r, 2.0 * r] {
                for grid in [
                    CellGrid::new(&x, reach),
                    CellGrid::of_points(&pts, reach),
                    CellGrid::with_max_cells(&x, reach, 3),
                ] {
                    let got = grid.pairs_within(r);
                    assert_eq!(got.len(), want.len(), "N = {n}, r {r}, reach {reach}");
                    for (g, w) in got.iter().zip(&want) {
                        assert_eq!((g.0.to_bits(), g.1, g.2), (w.0.to_bits(), w.1, w.2));
                    }
                }
            }
        }
    }

    #[test]
    fn for_each_near_sees_every_close_pair_once() {
        let pts = points(2000, 25, 11);
        let x = flat(&pts);
        let reach = 0.08;
        let grid = CellGrid::new(&x, reach);
        assert!(grid.side() >= reach);
        for i in 0..pts.len() {
            let mut got = Vec::new();
            grid.for_each_near(grid.rank()[i] as usize, |q, d2| {
                assert_eq!(grid.point(q), pts[grid.order()[q] as usize].to_array());
                if d2 < reach * reach {
                    got.push(grid.order()[q] as usize);
                }
            });
            let n_got = got.len();
            got.sort_unstable();
            got.dedup();
            assert_eq!(n_got, got.len(), "a point seen twice");
            let want: Vec<usize> = (0..pts.len())
                .filter(|&j| j != i && pts[i].distance_squared(pts[j]) < reach * reach)
                .collect();
            assert_eq!(got, want, "point {i}");
        }
    }

    #[test]
    fn dense_starts_and_cell_ids_agree_with_the_order() {
        let pts = points(3000, 20, 4);
        let x = flat(&pts);
        let grid = CellGrid::with_max_cells(&x, 0.1, 160);
        let m = grid.cells_per_axis();
        let s = grid.dense_starts();
        assert_eq!(s.len(), m * m * m + 1);
        assert_eq!(s[m * m * m] as usize, pts.len());
        for p in 0..grid.len() {
            let k = grid.cell_at(p);
            assert!((s[k] as usize..s[k + 1] as usize).contains(&p));
            assert_eq!(grid.rank()[grid.order()[p] as usize] as usize, p);
            if p > 0 {
                // Cell order, ties by index.
                let (a, b) = (grid.cell_at(p - 1), k);
                assert!(a < b || (a == b && grid.order()[p - 1] < grid.order()[p]));
            }
        }
        // Capped: at most 3 cells per axis whatever the reach.
        assert_eq!(CellGrid::with_max_cells(&x, 1e-9, 3).cells_per_axis(), 3);
        assert_eq!(CellGrid::new(&x, 0.0).cells_per_axis(), default_max(3000));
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
            let v = DVec3::from_array(p).normalize();
            x.extend_from_slice(&v.to_array());
        }
        let pairs: Vec<(u32, u32)> = CellGrid::new(&x, rc)
            .pairs_within(rc)
            .into_iter()
            .map(|p| (p.1, p.2))
            .collect();
        assert_eq!(pairs, vec![(0, 1), (2, 3)]);
    }
}
