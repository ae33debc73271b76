//! `reference` (formerly `cpu-f64`, still accepted): the scalar f64 reference backend. Straight all-pairs sums in f64, compensated, one
//! row per point (each pair is evaluated from both sides, so rows are independent).

use super::{Backend, Precision};
use crate::error::Result;
use crate::potential::Potential;
use crate::sum::NeumaierSum;
use glam::DVec3;
use rayon::prelude::*;

pub struct CpuF64Scalar {
    pub pot: Potential,
    stop: crate::stop::StopFlag,
}

impl CpuF64Scalar {
    pub fn new(pot: Potential) -> CpuF64Scalar {
        CpuF64Scalar {
            pot,
            stop: Default::default(),
        }
    }
}

/// Row i of the all-pairs sum: Σ_{j≠i} V(r_ij) and Σ_{j≠i} V'(r_ij) (x_i − x_j)/r_ij.
pub fn row(pot: &Potential, pts: &[DVec3], i: usize) -> (f64, DVec3) {
    let (pair, xi) = (pot.pair(), pts[i]);
    let mut e = NeumaierSum::default();
    let (mut gx, mut gy, mut gz) = (
        NeumaierSum::default(),
        NeumaierSum::default(),
        NeumaierSum::default(),
    );
    for (j, &xj) in pts.iter().enumerate() {
        if j == i {
            continue;
        }
        let d = xi - xj;
        let r = d.length();
        let (v, dv) = pair.value_slope(r);
        e.add(v);
        let s = dv / r;
        gx.add(s * d.x);
        gy.add(s * d.y);
        gz.add(s * d.z);
    }
    (e.value(), DVec3::new(gx.value(), gy.value(), gz.value()))
}

impl Backend for CpuF64Scalar {
    fn name(&self) -> String {
        "reference".into()
    }

    fn energy_grad(&mut self, x: &[f64], grad: &mut [f64]) -> Result<f64> {
        let pts: Vec<DVec3> = x.chunks_exact(3).map(DVec3::from_slice).collect();
        let rows: Vec<f64> = grad
            .par_chunks_mut(3)
            .enumerate()
            .map(|(i, g)| {
                // A row is N pair terms (ms at 10⁵): polled once per row.
                if self.stop.is_set() {
                    return 0.0;
                }
                let (e, gi) = row(&self.pot, &pts, i);
                g.copy_from_slice(&gi.to_array());
                e
            })
            .collect();
        if self.stop.is_set() {
            return Err(crate::error::Error::Interrupted);
        }
        Ok(0.5 * rows.into_iter().sum::<NeumaierSum>().value())
    }

    fn set_stop(&mut self, stop: crate::stop::StopFlag) {
        self.stop = stop;
    }

    fn stop_flag(&self) -> crate::stop::StopFlag {
        self.stop.clone()
    }

    fn precision(&self) -> f64 {
        1e-14
    }

    fn potential(&self) -> Potential {
        self.pot
    }

    fn pair_precision(&self) -> Precision {
        Precision::F64
    }
}
