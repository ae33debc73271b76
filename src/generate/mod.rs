//! Point-set generators of the paper, all deterministic and computed in f64.

mod healpix;
pub mod icosahedron;
pub mod ieap;
mod lp;
mod pcs;
mod random;
mod spiral;

pub use healpix::{healpix, healpix_count, nest2ring, ring2vec};
pub use ieap::{ieap, ieap_count};
pub use lp::{lp, lp_count, lp_nearest};
pub use pcs::{pcs, pcs_count};
pub use random::random;
pub use spiral::{fibonacci, spiral};

/// The point counts an exact family can make near a target N (for `generate --list`).
#[derive(Clone, Debug, serde::Serialize)]
pub struct Candidate {
    pub method: &'static str,
    pub params: String,
    pub n: usize,
}

/// For each exact family, the sizes nearest `target` from below and above.
pub fn candidates(target: usize) -> Vec<Candidate> {
    let mut out = Vec::new();
    let mut lps: Vec<(usize, u32, u32)> = (1..=((target as f64 / 10.0).sqrt() as u32 + 2))
        .flat_map(|m| (0..=m).map(move |n| (lp_count(m, n), m, n)))
        .collect();
    lps.sort();
    push_nearest(
        &mut out,
        "lp",
        target,
        lps.iter().map(|&(c, m, n)| (c, format!("--m {m} --n {n}"))),
    );
    let limit = |f: &dyn Fn(u32) -> usize| {
        (1u32..)
            .take_while(|&k| f(k) <= target.max(1) * 4 + 100)
            .collect::<Vec<_>>()
    };
    push_nearest(
        &mut out,
        "pcs",
        target,
        limit(&|k| pcs_count(k.max(2)))
            .into_iter()
            .filter(|&k| k >= 2)
            .map(|k| (pcs_count(k), format!("--n {k}"))),
    );
    push_nearest(
        &mut out,
        "healpix",
        target,
        limit(&healpix_count)
            .into_iter()
            .map(|k| (healpix_count(k), format!("--nside {k}"))),
    );
    push_nearest(
        &mut out,
        "ieap",
        target,
        limit(&ieap_count)
            .into_iter()
            .map(|k| (ieap_count(k), format!("--res {k}"))),
    );
    out
}

fn push_nearest(
    out: &mut Vec<Candidate>,
    method: &'static str,
    target: usize,
    sizes: impl Iterator<Item = (usize, String)>,
) {
    let sizes: Vec<(usize, String)> = sizes.collect();
    let below = sizes
        .iter()
        .filter(|(c, _)| *c <= target)
        .max_by_key(|(c, _)| *c);
    let above = sizes
        .iter()
        .filter(|(c, _)| *c > target)
        .min_by_key(|(c, _)| *c);
    for (n, params) in below.into_iter().chain(above) {
        out.push(Candidate {
            method,
            params: params.clone(),
            n: *n,
        });
    }
}
