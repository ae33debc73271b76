//! Full-range histograms of pair distances by the kinds of the two ends (the paper's
//! stacked g(r) by type): ordered-pair counts, not densities.

use super::TypedHistogram;
use glam::DVec3;
use rayon::prelude::*;

/// Ordered-pair counts of |x_i − x_j| in `bins` equal bins over [lo, hi] (pairs outside are
/// not counted, up to rounding: an antipodal pair's 2 + 1 ulp counts in [0, 2]), split by
/// whether each end is a defect.
pub fn typed_counts(
    pts: &[DVec3],
    defect: &[bool],
    (lo, hi): (f64, f64),
    bins: usize,
) -> TypedHistogram {
    let n = pts.len();
    let bins = bins.max(1);
    let width = (hi - lo) / bins as f64;
    let (from, to) = (
        lo - 4.0 * f64::EPSILON * lo.abs(),
        hi + 4.0 * f64::EPSILON * hi.abs(),
    );
    let counts = (0..n)
        .into_par_iter()
        .fold(
            || vec![0usize; 3 * bins],
            |mut h, i| {
                for j in i + 1..n {
                    let d = pts[i].distance(pts[j]);
                    if !(d >= from && d <= to) || width <= 0.0 {
                        continue;
                    }
                    let bin = (((d - lo).max(0.0) / width) as usize).min(bins - 1);
                    let kind = defect[i] as usize + defect[j] as usize;
                    // Each unordered pair stands for two ordered ones.
                    h[kind * bins + bin] += 2;
                }
                h
            },
        )
        .reduce(
            || vec![0usize; 3 * bins],
            |a, b| a.iter().zip(&b).map(|(x, y)| x + y).collect(),
        );
    TypedHistogram {
        edges: (0..=bins).map(|k| lo + width * k as f64).collect(),
        normal_normal: counts[..bins].to_vec(),
        normal_defect: counts[bins..2 * bins].to_vec(),
        defect_defect: counts[2 * bins..].to_vec(),
    }
}

impl TypedHistogram {
    /// CSV: bin edges and the three counts per bin.
    pub fn write_csv(&self, w: &mut dyn std::io::Write) -> std::io::Result<()> {
        writeln!(w, "r_lo,r_hi,normal_normal,normal_defect,defect_defect")?;
        for k in 0..self.normal_normal.len() {
            writeln!(
                w,
                "{},{},{},{},{}",
                self.edges[k],
                self.edges[k + 1],
                self.normal_normal[k],
                self.normal_defect[k],
                self.defect_defect[k]
            )?;
        }
        Ok(())
    }
}
