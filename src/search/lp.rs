//! A small dense linear program: maximise c·x subject to A x ≤ b (b ≥ 0), 0 ≤ x ≤ u, by the
//! bounded-variable primal simplex on a full tableau.
//!
//! Written for the Tammes polish ([`super::tammes`]): a few hundred rows and columns, many
//! ties (every active pair of a max-min optimum binds at once), so degenerate pivots are
//! common. Dantzig's rule picks the entering column; after a run of degenerate pivots Bland's
//! rule takes over, which cannot cycle. b ≥ 0 makes the all-slack basis feasible, so no
//! phase one is needed.

/// The solution of [`maximize`].
#[derive(Clone, Debug)]
pub struct Solution {
    pub x: Vec<f64>,
    pub objective: f64,
    /// The row duals y ≥ 0 (c = Aᵀy + bound terms at an optimum).
    pub duals: Vec<f64>,
    pub pivots: usize,
    /// False when the pivot limit was reached first.
    pub optimal: bool,
}

/// Degenerate pivots in a row before Bland's rule takes over.
const BLAND_AFTER: usize = 30;

/// Maximises `c·x` subject to `a x ≤ b` (rows of `a`, each of `c.len()` entries), and
/// `0 ≤ x ≤ upper` (`f64::INFINITY` for none). Every `b` must be ≥ 0.
pub fn maximize(c: &[f64], a: &[Vec<f64>], b: &[f64], upper: &[f64]) -> Solution {
    let n = c.len();
    let m = a.len();
    debug_assert!(b.iter().all(|&v| v >= 0.0));
    let cols = n + m;
    // Tableau rows: B⁻¹[A I]; basic values beta; reduced costs d (for maximisation).
    let mut t: Vec<f64> = vec![0.0; m * cols];
    for (i, row) in a.iter().enumerate() {
        t[i * cols..i * cols + n].copy_from_slice(row);
        t[i * cols + n + i] = 1.0;
    }
    let mut beta: Vec<f64> = b.iter().map(|&v| v.max(0.0)).collect();
    let mut basis: Vec<usize> = (n..cols).collect();
    let mut d: Vec<f64> = c
        .iter()
        .copied()
        .chain(std::iter::repeat_n(0.0, m))
        .collect();
    let ub = |j: usize| if j < n { upper[j] } else { f64::INFINITY };
    // Nonbasic columns at their upper bound (the rest at 0).
    let mut at_upper = vec![false; cols];
    let mut is_basic = vec![false; cols];
    for &j in &basis {
        is_basic[j] = true;
    }
    let scale = c.iter().fold(1.0f64, |s, v| s.max(v.abs()));
    let d_eps = 1e-11 * scale;
    let piv_eps = 1e-10;
    let max_pivots = 50 * (m + n) + 1000;
    let (mut pivots, mut degenerate) = (0usize, 0usize);
    let mut optimal = false;
    while pivots < max_pivots {
        let bland = degenerate >= BLAND_AFTER;
        // Entering column: improves the objective by moving off its bound.
        let mut enter = None;
        let mut best = 0.0;
        for j in 0..cols {
            if is_basic[j] {
                continue;
            }
            let gain = if at_upper[j] { -d[j] } else { d[j] };
            if gain > d_eps {
                if bland {
                    enter = Some(j);
                    break;
                }
                if gain > best {
                    best = gain;
                    enter = Some(j);
                }
            }
        }
        let Some(j) = enter else {
            optimal = true;
            break;
        };
        let sigma = if at_upper[j] { -1.0 } else { 1.0 };
        // Ratio test: the basic variables move by −σ·t[i][j]·θ.
        let mut theta = ub(j);
        let mut leave: Option<(usize, bool)> = None; // (row, leaves at its upper bound)
        for i in 0..m {
            let rate = -sigma * t[i * cols + j];
            if rate.abs() <= piv_eps {
                continue;
            }
            let bi = basis[i];
            let (limit, to_upper) = if rate < 0.0 {
                (beta[i].max(0.0) / -rate, false)
            } else {
                let u = ub(bi);
                if u.is_infinite() {
                    continue;
                }
                ((u - beta[i]).max(0.0) / rate, true)
            };
            let better = match leave {
                None => limit < theta,
                // Ties go to the smaller basic index (Bland), or the larger pivot.
                Some((r, _)) => {
                    limit < theta - 1e-15
                        || (limit <= theta + 1e-15
                            && if bland {
                                bi < basis[r]
                            } else {
                                t[i * cols + j].abs() > t[r * cols + j].abs()
                            })
                }
            };
            if better {
                theta = limit;
                leave = Some((i, to_upper));
            }
        }
        if theta.is_infinite() {
            // Unbounded: cannot happen for the polish (u is capped by the rows); stop.
            break;
        }
        pivots += 1;
        degenerate = if theta <= 1e-14 { degenerate + 1 } else { 0 };
        for i in 0..m {
            beta[i] -= sigma * theta * t[i * cols + j];
        }
        let Some((r, to_upper)) = leave else {
            // The entering column reaches its other bound first: a bound flip.
            at_upper[j] = !at_upper[j];
            continue;
        };
        let entering_value = if at_upper[j] { ub(j) } else { 0.0 } + sigma * theta;
        let l = basis[r];
        is_basic[l] = false;
        at_upper[l] = to_upper;
        is_basic[j] = true;
        at_upper[j] = false;
        basis[r] = j;
        beta[r] = entering_value;
        let p = t[r * cols + j];
        let (before, rest) = t.split_at_mut(r * cols);
        let (row_r, after) = rest.split_at_mut(cols);
        for v in row_r.iter_mut() {
            *v /= p;
        }
        let update = |block: &mut [f64]| {
            for row in block.chunks_exact_mut(cols) {
                let f = row[j];
                if f != 0.0 {
                    for (v, &w) in row.iter_mut().zip(row_r.iter()) {
                        *v -= f * w;
                    }
                }
            }
        };
        update(before);
        update(after);
        let f = d[j];
        for (v, &w) in d.iter_mut().zip(row_r.iter()) {
            *v -= f * w;
        }
    }
    let mut x = vec![0.0; cols];
    for j in 0..cols {
        if !is_basic[j] && at_upper[j] {
            x[j] = ub(j);
        }
    }
    for (i, &bi) in basis.iter().enumerate() {
        x[bi] = beta[i];
    }
    x.truncate(n);
    let objective = c.iter().zip(&x).map(|(a, b)| a * b).sum();
    // The slack of row k has cost 0, so its reduced cost is −y_k.
    let duals = (0..m).map(|k| (-d[n + k]).max(0.0)).collect();
    Solution {
        x,
        objective,
        duals,
        pivots,
        optimal,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_textbook_lp() {
        // max 3x + 5y: x ≤ 4, 2y ≤ 12, 3x + 2y ≤ 18 → (2, 6), 36, duals (0, 1.5, 1).
        let s = maximize(
            &[3.0, 5.0],
            &[vec![1.0, 0.0], vec![0.0, 2.0], vec![3.0, 2.0]],
            &[4.0, 12.0, 18.0],
            &[f64::INFINITY; 2],
        );
        assert!(s.optimal);
        assert!((s.x[0] - 2.0).abs() < 1e-12 && (s.x[1] - 6.0).abs() < 1e-12);
        assert!((s.objective - 36.0).abs() < 1e-12);
        for (y, want) in s.duals.iter().zip([0.0, 1.5, 1.0]) {
            assert!((y - want).abs() < 1e-12, "{:?}", s.duals);
        }
    }

    #[test]
    fn upper_bounds_flip() {
        // max x + y: x + y ≤ 10, x ≤ 3, y ≤ 4 as bounds → 7.
        let s = maximize(&[1.0, 1.0], &[vec![1.0, 1.0]], &[10.0], &[3.0, 4.0]);
        assert!(s.optimal);
        assert!((s.objective - 7.0).abs() < 1e-12);
        assert_eq!(s.duals, vec![0.0]);
        // max t − x: t − x ≤ 0, t + x ≤ 2, x ≤ 5 → x = 1, t = 1... objective t − x is 0
        // everywhere on t = x; max t instead: t = 1 at x = 1.
        let s = maximize(
            &[1.0, 0.0],
            &[vec![1.0, -1.0], vec![1.0, 1.0]],
            &[0.0, 2.0],
            &[f64::INFINITY, 5.0],
        );
        assert!((s.objective - 1.0).abs() < 1e-12);
        assert!((s.x[1] - 1.0).abs() < 1e-12);
        assert!((s.duals[0] - 0.5).abs() < 1e-12 && (s.duals[1] - 0.5).abs() < 1e-12);
    }
}
