//! HEALPix pixel centres (Górski et al. 2005), 12·nside² points, RING order by default or
//! NESTED. The formulas are those of the HEALPix C++ library (`pix2loc`), so the centres
//! equal healpy's `pix2vec(nside, range(npix))`.

use crate::error::GenerateError;
use crate::points::PointSet;
use glam::DVec3;
use std::f64::consts::PI;

/// Saturates at `usize::MAX` instead of overflowing.
pub fn healpix_count(nside: u32) -> usize {
    (nside as usize)
        .saturating_mul(nside as usize)
        .saturating_mul(12)
}

pub fn healpix(nside: u32, nested: bool) -> Result<PointSet, GenerateError> {
    if nside < 1 {
        return Err(GenerateError::TooSmall {
            family: "HEALPix",
            param: "nside",
            min: 1,
            got: 0,
        });
    }
    if nested && !nside.is_power_of_two() {
        return Err(GenerateError::NestedNside(nside));
    }
    if nside > 1 << 13 {
        return Err(GenerateError::TooLarge {
            family: "HEALPix (805 M points)",
            param: "nside",
            max: 1 << 13,
            got: nside as usize,
        });
    }
    let npix = healpix_count(nside) as u64;
    let points = (0..npix)
        .map(|p| {
            let ring = if nested {
                nest2ring(nside as u64, p)
            } else {
                p
            };
            ring2vec(nside as u64, ring)
        })
        .collect();
    Ok(PointSet::new(points))
}

fn isqrt(v: u64) -> u64 {
    let mut r = (v as f64).sqrt() as u64;
    while r * r > v {
        r -= 1;
    }
    while (r + 1) * (r + 1) <= v {
        r += 1;
    }
    r
}

/// Centre of RING pixel `p`: z and φ from the ring index and the position in the ring.
pub fn ring2vec(nside: u64, p: u64) -> DVec3 {
    let npix = 12 * nside * nside;
    let ncap = 2 * nside * (nside - 1);
    let nsf = nside as f64;
    let (z, sth, phi);
    if p < ncap {
        // North polar cap: ring i has 4i pixels.
        let iring = (1 + isqrt(1 + 2 * p)) >> 1;
        let iphi = p + 1 - 2 * iring * (iring - 1);
        let tmp = (iring * iring) as f64 / (3.0 * nsf * nsf);
        z = 1.0 - tmp;
        sth = (tmp * (2.0 - tmp)).sqrt();
        phi = (iphi as f64 - 0.5) * PI / (2.0 * iring as f64);
    } else if p < npix - ncap {
        // Equatorial belt: 4·nside pixels per ring, odd rings shifted by half a pixel.
        let ip = p - ncap;
        let iring = ip / (4 * nside) + nside;
        let iphi = ip % (4 * nside) + 1;
        let fodd = if (iring + nside) & 1 == 1 { 1.0 } else { 0.5 };
        z = (2.0 * nsf - iring as f64) * 2.0 / (3.0 * nsf);
        sth = ((1.0 - z) * (1.0 + z)).sqrt();
        phi = (iphi as f64 - fodd) * PI / (2.0 * nsf);
    } else {
        // South polar cap, mirror of the north.
        let ip = npix - p;
        let iring = (1 + isqrt(2 * ip - 1)) >> 1;
        let iphi = 4 * iring + 1 - (ip - 2 * iring * (iring - 1));
        let tmp = (iring * iring) as f64 / (3.0 * nsf * nsf);
        z = tmp - 1.0;
        sth = (tmp * (2.0 - tmp)).sqrt();
        phi = (iphi as f64 - 0.5) * PI / (2.0 * iring as f64);
    }
    DVec3::new(sth * phi.cos(), sth * phi.sin(), z)
}

/// Every other bit of `v`, starting with bit 0 (de-interleaves a Morton code).
fn compress_bits(v: u64) -> u64 {
    let mut out = 0;
    for b in 0..32 {
        out |= ((v >> (2 * b)) & 1) << b;
    }
    out
}

/// NESTED index → RING index, through (face, ix, iy).
pub fn nest2ring(nside: u64, p: u64) -> u64 {
    const JRLL: [u64; 12] = [2, 2, 2, 2, 3, 3, 3, 3, 4, 4, 4, 4];
    const JPLL: [i64; 12] = [1, 3, 5, 7, 0, 2, 4, 6, 1, 3, 5, 7];
    let npface = nside * nside;
    let npix = 12 * npface;
    let ncap = 2 * nside * (nside - 1);
    let face = (p / npface) as usize;
    let ipf = p % npface;
    let (ix, iy) = (compress_bits(ipf), compress_bits(ipf >> 1));
    let nl4 = 4 * nside as i64;
    let jr = (JRLL[face] * nside) as i64 - ix as i64 - iy as i64 - 1;
    let ns = nside as i64;
    let (nr, n_before, kshift) = if jr < ns {
        (jr, 2 * jr * (jr - 1), 0)
    } else if jr > 3 * ns {
        let nr = nl4 - jr;
        (nr, npix as i64 - 2 * (nr + 1) * nr, 0)
    } else {
        (ns, ncap as i64 + (jr - ns) * nl4, (jr - ns) & 1)
    };
    let mut jp = (JPLL[face] * nr + ix as i64 - iy as i64 + 1 + kshift) / 2;
    if jp > nl4 {
        jp -= nl4;
    }
    if jp < 1 {
        jp += nl4;
    }
    (n_before + jp - 1) as u64
}
