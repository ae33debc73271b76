//! Solid-harmonic multipole and local expansions of 1/r (Coulomb) of degree p.
//!
//! With P_n^m the associated Legendre functions without the Condon–Shortley phase,
//! * regular I_n^m(v) = r^n P_n^m(cos θ) e^{imφ} / (n+m)!,
//! * irregular O_n^m(v) = (n−m)! P_n^m(cos θ) e^{imφ} / r^{n+1},
//!
//! and X_n^{−m} = (−1)^m conj(X_n^m) for both, so only m ≥ 0 is stored. Both come from
//! three-term recurrences in Cartesian coordinates (no trigonometry):
//! * I_m^m = (x+iy)/(2m)·I_{m−1}^{m−1}, (n−m)(n+m)·I_n^m = (2n−1)z·I_{n−1}^m − r²·I_{n−2}^m;
//! * O_m^m = (2m−1)(x+iy)/r²·O_{m−1}^{m−1},
//!   r²·O_n^m = (2n−1)z·O_{n−1}^m − (n−1+m)(n−1−m)·O_{n−2}^m.
//!
//! The identities (each checked against direct sums in the tests):
//! * 1/|X − Y| = Σ_{n,m} conj(I_n^m(Y))·O_n^m(X) for |Y| < |X|;
//! * I_n^m(a + b) = Σ_{k,l} I_k^l(a)·I_{n−k}^{m−l}(b);
//! * O_n^m(X + u) = Σ_{k,l} (−1)^k conj(I_k^l(u))·O_{n+k}^{m+l}(X) for |u| < |X|.
//!
//! Hence, for unit charges at y_j about a source centre z_S and a target centre z_T:
//! * P2M: M_n^m = Σ_j conj(I_n^m(y_j − z_S)), and φ(x) = Σ M_n^m·O_n^m(x − z_S);
//! * M2M (child C to parent P, d = z_C − z_P): M'_n^m = Σ_{k,l} M_k^l·conj(I_{n−k}^{m−l}(d));
//! * M2L (R = z_T − z_S): L_k^l = (−1)^{k+l} Σ_{n ≤ p−k, m} M_n^m·O_{n+k}^{m−l}(R), and
//!   φ(x) = Σ L_k^l·I_k^l(x − z_T) (O(p⁴) as written, [`Harmonic::m2l_batch`]; O(p³) by
//!   rotating R to the z axis, [`Harmonic::rot_batch`], which the FMM runs);
//! * L2L (e = z_C − z_T): L'_k^l = Σ_{n ≥ k, m} L_n^m·I_{n−k}^{m−l}(e) (M2M and L2L
//!   O(p⁴) as written, [`Harmonic::m2m`] and [`Harmonic::l2l`], the tests' reference; the
//!   FMM runs them by rotation too, eight children a batch);
//! * L2P: φ as above and ∇φ = (Re G, −Im G, G_z) with G_z = Σ L_n^m I_{n−1}^m,
//!   G = Σ L_n^m I_{n−1}^{m−1} (the degree-1 terms of the local shifted to x).
//!
//! Unlike Cartesian Taylor terms these carry no traces to cancel: no rounding floor at large p.

use super::expansion::{madd, Lane, LANES};

/// Outputs per block of [`Harmonic::rotate_y`].
const ROT_BLOCK: usize = 4;

/// The first m of the imaginary parts' sums for parity class `s` = n + m' (mod 2): m ≥ 1
/// with m ≡ s + 1.
fn im_start(s: usize) -> usize {
    match (s + 1) % 2 {
        0 => 2,
        r => r,
    }
}

/// X_n^m ·= c_m + i·sign·s_m lane by lane, degrees ≤ p: a rotation about z (sign −1 for
/// the conjugate phase).
#[inline(always)]
fn twist(p: usize, c: &[Lane], s: &[Lane], sign: f64, xr: &mut [Lane], xi: &mut [Lane]) {
    for n in 0..=p {
        for m in 0..=n {
            let t = tri(n, m);
            for l in 0..LANES {
                let (c, s) = (c[m][l], sign * s[m][l]);
                let (a, b) = (xr[t][l], xi[t][l]);
                xr[t][l] = a * c - b * s;
                xi[t][l] = a * s + b * c;
            }
        }
    }
}

/// Index of (n, m ≥ 0) in the stored triangle.
#[inline(always)]
pub fn tri(n: usize, m: usize) -> usize {
    n * (n + 1) / 2 + m
}

/// Index of (n, −n ≤ m ≤ n) in a full square layout.
#[inline(always)]
fn sq(n: usize, m: isize) -> usize {
    (n * n + n) as usize + m as usize
}

/// Expansions of degree p: `len()` f64s each, the real parts of the stored triangle then
/// its imaginary parts.
#[derive(Clone, Debug)]
pub struct Harmonic {
    pub p: usize,
    /// Stored complex coefficients (m ≥ 0): (p+1)(p+2)/2.
    pub nc: usize,
    /// The rotation translations' tables (see [`Harmonic::rot_batch`]).
    rot: Rotation,
}

/// Tables of the O(p³) translations by rotation (Greengard–Rokhlin's point-and-shoot with
/// the fixed 90° rotation of Pinchon–Hoggan), in scaled coefficients with
/// s_n^m = (−1)^m·√((n−m)!(n+m)!): s_n^m·M_n^m for multipoles (which go as conj I) and
/// L_n^m/s_n^m for locals (which pair with I). In both a rotation of the frame about y by β
/// acts on degree n by the plain Wigner matrix d^n(β) and one about z by γ multiplies the
/// m coefficient by e^{−imγ}.
#[derive(Clone, Debug)]
struct Rotation {
    /// Folded weights of d(π/2) (`[0]`) and d(−π/2) = d(π/2)ᵀ (`[1]`) on the stored
    /// triangle, in [`Harmonic::rotate_y`]'s order: half the terms vanish by parity.
    w: [Vec<f64>; 2],
    /// (−1)^{k+l}·(n+k)!/(a_k^l·a_n^l) with a_n^m = |s_n^m|: the z-axis M2L in scaled
    /// coefficients, at [(l·(p+1) + k)·(p+1) + n].
    tr: Vec<f64>,
    /// s_n^m by stored index.
    scale: Vec<f64>,
    /// |s_n^m/s_k^m|/(n−k)! at [(m·(p+1) + n)·(p+1) + k], k ≤ n (times δ^(n−k)): M2M along
    /// z from degree k to n in multipoles' scaled coefficients (s·M), and L2L from degree n
    /// to k in locals' (L/s).
    shift: Vec<f64>,
}

/// What [`Harmonic::rot_batch`] does between its rotations: the translation along z.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shift {
    /// Multipole at the source centre to local at the target centre, offset R = z_T − z_S.
    M2L,
    /// Multipole at a child's centre to its parent's, offset d = z_C − z_P.
    M2M,
    /// Local at a parent's centre to its child's, offset e = z_C − z_P.
    L2L,
}

/// C(n, k) exactly.
fn binom(n: i64, k: i64) -> i128 {
    if k < 0 || k > n {
        return 0;
    }
    let k = k.min(n - k);
    let mut c: i128 = 1;
    for i in 0..k {
        c = c * (n - i) as i128 / (i + 1) as i128;
    }
    c
}

fn factorial(n: usize) -> f64 {
    (1..=n).map(|k| k as f64).product()
}

/// The Wigner d^j_{m'm}(π/2): Wigner's sum at β = π/2 is 2^{−j}·√((j+m')!(j−m')!/
/// ((j+m)!(j−m)!))·Σ_k (−1)^{k−m+m'} C(j+m, k)·C(j−m, k−m+m'), whose integer sum is exact
/// in i128 for j ≤ 40 (no cancellation).
pub fn wigner_d_half(j: i64, mp: i64, m: i64) -> f64 {
    assert!(j <= 40 && mp.abs() <= j && m.abs() <= j);
    let mut s: i128 = 0;
    for k in 0.max(m - mp)..=(j + m).min(j - mp) {
        let t = binom(j + m, k) * binom(j - m, k - m + mp);
        if (k - m + mp) % 2 == 0 {
            s += t;
        } else {
            s -= t;
        }
    }
    let f = |v: i64| factorial(v as usize);
    let ratio = (f(j + mp) / f(j + m)) * (f(j - mp) / f(j - m));
    (s as f64) * ratio.sqrt() * 0.5f64.powi(j as i32)
}

impl Rotation {
    fn new(p: usize) -> Rotation {
        let d = |t: usize, n: usize, mp: i64, m: i64| {
            if t == 0 {
                wigner_d_half(n as i64, mp, m)
            } else {
                wigner_d_half(n as i64, m, mp)
            }
        };
        // The folded weights of output m' from input m: X^{−m} = (−1)^m conj X^m.
        let folded = |t: usize, n: usize, mp: usize, m: usize| {
            let (mpi, mi) = (mp as i64, m as i64);
            let sign = if m % 2 == 0 { 1.0 } else { -1.0 };
            if m == 0 {
                (d(t, n, mpi, 0), 0.0)
            } else {
                (
                    d(t, n, mpi, mi) + sign * d(t, n, mpi, -mi),
                    d(t, n, mpi, mi) - sign * d(t, n, mpi, -mi),
                )
            }
        };
        let w = [0, 1].map(|t| {
            let mut w = Vec::new();
            for n in 0..=p {
                // The vanishing parity, checked (to the rounding of the factorial ratios):
                // Re needs m ≡ n + m' (mod 2), Im the other m ≥ 1.
                for mp in 0..=n {
                    for m in 0..=n {
                        let (re, im) = folded(t, n, mp, m);
                        let zero = if (n + mp + m) % 2 == 0 { im } else { re };
                        assert!(zero.abs() < 1e-13, "d^{n}(π/2) parity: {zero:e}");
                    }
                }
                // Blocks of ROT_BLOCK outputs m' = g, g + 2, … (one parity g: the same m's),
                // per m the block's weights side by side (0 past m' = n).
                for g in 0..2 {
                    for mp0 in (g..=n).step_by(2 * ROT_BLOCK) {
                        let outs = |m: usize, part: usize| {
                            (0..ROT_BLOCK).map(move |j| {
                                let mp = mp0 + 2 * j;
                                if mp > n {
                                    0.0
                                } else if part == 0 {
                                    folded(t, n, mp, m).0
                                } else {
                                    folded(t, n, mp, m).1
                                }
                            })
                        };
                        for m in ((n + g) % 2..=n).step_by(2) {
                            w.extend(outs(m, 0));
                        }
                        for m in (im_start(n + g)..=n).step_by(2) {
                            w.extend(outs(m, 1));
                        }
                    }
                }
            }
            w
        });
        let a = |n: usize, m: usize| (factorial(n - m) * factorial(n + m)).sqrt();
        let q = p + 1;
        let mut tr = vec![0.0; q * q * q];
        for l in 0..=p {
            for k in l..=p {
                for n in l..=p {
                    let sign = if (k + l) % 2 == 0 { 1.0 } else { -1.0 };
                    tr[(l * q + k) * q + n] = sign * factorial(n + k) / (a(k, l) * a(n, l));
                }
            }
        }
        let mut scale = vec![0.0; (p + 1) * (p + 2) / 2];
        for n in 0..=p {
            for m in 0..=n {
                let sign = if m % 2 == 0 { 1.0 } else { -1.0 };
                scale[tri(n, m)] = sign * a(n, m);
            }
        }
        let mut shift = vec![0.0; q * q * q];
        for m in 0..=p {
            for n in m..=p {
                for k in m..=n {
                    shift[(m * q + n) * q + k] = a(n, m) / (a(k, m) * factorial(n - k));
                }
            }
        }
        Rotation {
            w,
            tr,
            scale,
            shift,
        }
    }
}

impl Harmonic {
    pub fn new(p: usize) -> Harmonic {
        assert!((1..=40).contains(&p));
        Harmonic {
            p,
            nc: (p + 1) * (p + 2) / 2,
            rot: Rotation::new(p),
        }
    }

    /// f64s per expansion.
    pub fn len(&self) -> usize {
        2 * self.nc
    }

    pub fn is_empty(&self) -> bool {
        false
    }

    /// I_n^m(v) for n ≤ `p`, m ≥ 0, into `re` and `im` (each ≥ tri(p, p) + 1).
    #[inline]
    pub fn regular(p: usize, v: [f64; 3], re: &mut [f64], im: &mut [f64]) {
        let [x, y, z] = v;
        let r2 = x * x + y * y + z * z;
        re[0] = 1.0;
        im[0] = 0.0;
        for m in 1..=p {
            let (a, b) = (tri(m - 1, m - 1), tri(m, m));
            let s = 1.0 / (2 * m) as f64;
            re[b] = (re[a] * x - im[a] * y) * s;
            im[b] = (re[a] * y + im[a] * x) * s;
        }
        for m in 0..p {
            for n in m + 1..=p {
                let inv = 1.0 / ((n - m) * (n + m)) as f64;
                let a = tri(n - 1, m);
                let c = (2 * n - 1) as f64 * z;
                let (mut vr, mut vi) = (c * re[a], c * im[a]);
                if n >= m + 2 {
                    let b = tri(n - 2, m);
                    vr -= r2 * re[b];
                    vi -= r2 * im[b];
                }
                re[tri(n, m)] = vr * inv;
                im[tri(n, m)] = vi * inv;
            }
        }
    }

    /// [`Harmonic::regular`] at `LANES` offsets at once, each lane the same operations in
    /// the same order (the same bits), I_0^0 = `w` (1 for a point, 0 for a padding lane).
    #[inline(always)]
    pub fn regular_lanes(p: usize, v: &[Lane; 3], w: &Lane, re: &mut [Lane], im: &mut [Lane]) {
        let [x, y, z] = v;
        let r2: Lane = std::array::from_fn(|l| x[l] * x[l] + y[l] * y[l] + z[l] * z[l]);
        re[0] = *w;
        im[0] = [0.0; LANES];
        for m in 1..=p {
            let (a, b) = (tri(m - 1, m - 1), tri(m, m));
            let s = 1.0 / (2 * m) as f64;
            let (ar, ai) = (re[a], im[a]);
            re[b] = std::array::from_fn(|l| (ar[l] * x[l] - ai[l] * y[l]) * s);
            im[b] = std::array::from_fn(|l| (ar[l] * y[l] + ai[l] * x[l]) * s);
        }
        for m in 0..p {
            for n in m + 1..=p {
                let inv = 1.0 / ((n - m) * (n + m)) as f64;
                let a = tri(n - 1, m);
                let c = (2 * n - 1) as f64;
                let (ar, ai) = (re[a], im[a]);
                let (mut vr, mut vi): (Lane, Lane) = (
                    std::array::from_fn(|l| c * z[l] * ar[l]),
                    std::array::from_fn(|l| c * z[l] * ai[l]),
                );
                if n >= m + 2 {
                    let b = tri(n - 2, m);
                    for l in 0..LANES {
                        vr[l] -= r2[l] * re[b][l];
                        vi[l] -= r2[l] * im[b][l];
                    }
                }
                re[tri(n, m)] = vr.map(|v| v * inv);
                im[tri(n, m)] = vi.map(|v| v * inv);
            }
        }
    }

    /// Scratch `Lane`s for [`Harmonic::p2m_lanes`] and [`Harmonic::l2p_lanes`].
    pub fn lanes_scratch(&self) -> usize {
        2 * self.nc
    }

    /// Adds the multipoles of unit charges at the offsets `v` (lanes `..count`; the others
    /// ignored) in lane order: the same sums as [`Harmonic::p2m`] point by point.
    #[inline(always)]
    pub fn p2m_lanes(&self, v: &[Lane; 3], count: usize, mom: &mut [f64], scratch: &mut [Lane]) {
        let nc = self.nc;
        let (re, im) = scratch.split_at_mut(nc);
        let w: Lane = std::array::from_fn(|l| if l < count { 1.0 } else { 0.0 });
        Harmonic::regular_lanes(self.p, v, &w, re, im);
        for t in 0..nc {
            for l in 0..count {
                mom[t] += re[t][l];
                mom[nc + t] -= im[t][l];
            }
        }
    }

    /// [`Harmonic::l2p`] of the local `l` at `LANES` offsets at once (each lane the same
    /// sums in the same order): (φ, ∇φ) per lane.
    #[inline(always)]
    pub fn l2p_lanes(&self, l: &[f64], u: &[Lane; 3], scratch: &mut [Lane]) -> (Lane, [Lane; 3]) {
        let (p, nc) = (self.p, self.nc);
        let (ire, iim) = scratch.split_at_mut(nc);
        Harmonic::regular_lanes(p, u, &[1.0; LANES], ire, iim);
        let (lr, li) = l.split_at(nc);
        let zero = [0.0; LANES];
        let (mut phi, mut gz, mut gr, mut gi) = (zero, zero, zero, zero);
        for n in 0..=p {
            let t0 = tri(n, 0);
            let mut s = zero;
            for m in 1..=n {
                let t = t0 + m;
                for k in 0..LANES {
                    s[k] += lr[t] * ire[t][k] - li[t] * iim[t][k];
                }
            }
            for k in 0..LANES {
                phi[k] += lr[t0] * ire[t0][k];
                phi[k] += 2.0 * s[k];
            }
            if n == 0 {
                continue;
            }
            let u0 = tri(n - 1, 0);
            let mut s = zero;
            for m in 1..n {
                for k in 0..LANES {
                    s[k] += lr[t0 + m] * ire[u0 + m][k] - li[t0 + m] * iim[u0 + m][k];
                }
            }
            for k in 0..LANES {
                gz[k] += lr[t0] * ire[u0][k];
                gz[k] += 2.0 * s[k];
            }
            // G's terms m = 2 − n ..= n, as `get` unfolds them: L_n^m by (−1)^m·conj(L_n^{−m})
            // for m < 0, I_{n−1}^{m−1} by (−1)^{m−1}·conj(I_{n−1}^{1−m}) for m < 1.
            for m in 2 - n as isize..=n as isize {
                let (ar, ai) = get(lr, li, n, m);
                let q = tri(n - 1, (m - 1).unsigned_abs());
                let (sr, si) = if m >= 1 {
                    (1.0, 1.0)
                } else if (m - 1) % 2 == 0 {
                    (1.0, -1.0)
                } else {
                    (-1.0, 1.0)
                };
                for k in 0..LANES {
                    let (br, bi) = (sr * ire[q][k], si * iim[q][k]);
                    gr[k] += ar * br - ai * bi;
                    gi[k] += ar * bi + ai * br;
                }
            }
        }
        (phi, [gr, gi.map(|g| -g), gz])
    }

    /// O_n^m(v) for n ≤ `p`, m ≥ 0 (v ≠ 0).
    pub fn irregular(p: usize, v: [f64; 3], re: &mut [f64], im: &mut [f64]) {
        let [x, y, z] = v;
        let r2 = x * x + y * y + z * z;
        let inv_r2 = 1.0 / r2;
        re[0] = r2.sqrt().recip();
        im[0] = 0.0;
        for m in 1..=p {
            let (a, b) = (tri(m - 1, m - 1), tri(m, m));
            let s = (2 * m - 1) as f64 * inv_r2;
            re[b] = (re[a] * x - im[a] * y) * s;
            im[b] = (re[a] * y + im[a] * x) * s;
        }
        for m in 0..p {
            for n in m + 1..=p {
                let a = tri(n - 1, m);
                let c = (2 * n - 1) as f64 * z;
                let (mut vr, mut vi) = (c * re[a], c * im[a]);
                if n >= m + 2 {
                    let b = tri(n - 2, m);
                    let d = ((n - 1 + m) * (n - 1 - m)) as f64;
                    vr -= d * re[b];
                    vi -= d * im[b];
                }
                re[tri(n, m)] = vr * inv_r2;
                im[tri(n, m)] = vi * inv_r2;
            }
        }
    }

    /// Adds the multipole of a unit charge at offset v = y − z_S.
    pub fn p2m(&self, v: [f64; 3], mom: &mut [f64], scratch: &mut [f64]) {
        let nc = self.nc;
        let (re, im) = scratch.split_at_mut(nc);
        Harmonic::regular(self.p, v, re, im);
        for t in 0..nc {
            mom[t] += re[t];
            mom[nc + t] -= im[t];
        }
    }

    /// Writes the stored expansion (re, im) into the full layout (fr, fi), degrees ≤ p.
    fn full(&self, re: &[f64], im: &[f64], fr: &mut [f64], fi: &mut [f64]) {
        for n in 0..=self.p {
            for m in -(n as isize)..=n as isize {
                let (a, b) = get(re, im, n, m);
                fr[sq(n, m)] = a;
                fi[sq(n, m)] = b;
            }
        }
    }

    /// Scratch f64s for [`Harmonic::m2m`] and [`Harmonic::l2l`].
    pub fn shift_scratch(&self) -> usize {
        2 * self.nc + 4 * self.full_len()
    }

    /// Adds the child's multipole `mc` shifted by d = z_C − z_P to `mp`; `scratch` holds
    /// [`Harmonic::shift_scratch`] f64s.
    pub fn m2m(&self, mc: &[f64], d: [f64; 3], mp: &mut [f64], scratch: &mut [f64]) {
        let (p, nc, nf) = (self.p, self.nc, self.full_len());
        let (ire, rest) = scratch.split_at_mut(nc);
        let (iim, rest) = rest.split_at_mut(nc);
        let (ir, rest) = rest.split_at_mut(nf);
        let (ii, rest) = rest.split_at_mut(nf);
        let (mr, rest) = rest.split_at_mut(nf);
        let (mi, _) = rest.split_at_mut(nf);
        Harmonic::regular(p, d, ire, iim);
        self.full(ire, iim, ir, ii);
        self.full(&mc[..nc], &mc[nc..], mr, mi);
        for n in 0..=p {
            for m in 0..=n as isize {
                let (mut sr, mut si) = (0.0, 0.0);
                for k in 0..=n {
                    // |l| ≤ k and |m − l| ≤ n − k.
                    let j = (n - k) as isize;
                    let (lo, hi) = ((-(k as isize)).max(m - j), (k as isize).min(m + j));
                    for l in lo..=hi {
                        let (ar, ai) = (mr[sq(k, l)], mi[sq(k, l)]);
                        // conj(I_{n−k}^{m−l}(d))
                        let q = sq(n - k, m - l);
                        let (br, bi) = (ir[q], -ii[q]);
                        sr += ar * br - ai * bi;
                        si += ar * bi + ai * br;
                    }
                }
                let t = tri(n, m as usize);
                mp[t] += sr;
                mp[nc + t] += si;
            }
        }
    }

    /// Adds the parent's local `lp` shifted by e = z_C − z_T to `lc`; `scratch` holds
    /// [`Harmonic::shift_scratch`] f64s.
    pub fn l2l(&self, lp: &[f64], e: [f64; 3], lc: &mut [f64], scratch: &mut [f64]) {
        let (p, nc, nf) = (self.p, self.nc, self.full_len());
        let (ire, rest) = scratch.split_at_mut(nc);
        let (iim, rest) = rest.split_at_mut(nc);
        let (ir, rest) = rest.split_at_mut(nf);
        let (ii, rest) = rest.split_at_mut(nf);
        let (lr, rest) = rest.split_at_mut(nf);
        let (li, _) = rest.split_at_mut(nf);
        Harmonic::regular(p, e, ire, iim);
        self.full(ire, iim, ir, ii);
        self.full(&lp[..nc], &lp[nc..], lr, li);
        for k in 0..=p {
            for l in 0..=k as isize {
                let (mut sr, mut si) = (0.0, 0.0);
                for n in k..=p {
                    // |m| ≤ n and |m − l| ≤ n − k.
                    let j = (n - k) as isize;
                    let (lo, hi) = ((-(n as isize)).max(l - j), (n as isize).min(l + j));
                    for m in lo..=hi {
                        let (ar, ai) = (lr[sq(n, m)], li[sq(n, m)]);
                        let q = sq(n - k, m - l);
                        let (br, bi) = (ir[q], ii[q]);
                        sr += ar * br - ai * bi;
                        si += ar * bi + ai * br;
                    }
                }
                let t = tri(k, l as usize);
                lc[t] += sr;
                lc[nc + t] += si;
            }
        }
    }

    /// φ and ∇φ of the local `l` at offset u = x − z_T (before the kernel's constant).
    #[inline]
    pub fn l2p(&self, l: &[f64], u: [f64; 3], scratch: &mut [f64]) -> (f64, [f64; 3]) {
        let (p, nc) = (self.p, self.nc);
        let (ire, iim) = scratch.split_at_mut(nc);
        Harmonic::regular(p, u, ire, iim);
        let (lr, li) = l.split_at(nc);
        // φ = Σ_n L_n^0 I_n^0 + 2 Re Σ_{m>0} L_n^m I_n^m.
        let mut phi = 0.0;
        // G_z = Σ_{n ≥ 1} L_n^0 I_{n−1}^0 + 2 Re Σ_{0<m<n} L_n^m I_{n−1}^m.
        let mut gz = 0.0;
        // G = Σ_{n ≥ 1} Σ_{m=−n}^{n} L_n^m I_{n−1}^{m−1}.
        let (mut gr, mut gi) = (0.0, 0.0);
        for n in 0..=p {
            let t0 = tri(n, 0);
            phi += lr[t0] * ire[t0];
            let mut s = 0.0;
            for m in 1..=n {
                let t = t0 + m;
                s += lr[t] * ire[t] - li[t] * iim[t];
            }
            phi += 2.0 * s;
            if n == 0 {
                continue;
            }
            let u0 = tri(n - 1, 0);
            gz += lr[t0] * ire[u0];
            let mut s = 0.0;
            for m in 1..n {
                s += lr[t0 + m] * ire[u0 + m] - li[t0 + m] * iim[u0 + m];
            }
            gz += 2.0 * s;
            for m in 2 - n as isize..=n as isize {
                let (ar, ai) = get(lr, li, n, m);
                let (br, bi) = get(ire, iim, n - 1, m - 1);
                gr += ar * br - ai * bi;
                gi += ar * bi + ai * br;
            }
        }
        (phi, [gr, -gi, gz])
    }

    /// Scratch (Lane vectors) for [`Harmonic::m2l_batch`]: the sources' multipoles and
    /// their O's in full (n, −n..n) layout, re and im.
    pub fn full_len(&self) -> usize {
        (self.p + 1) * (self.p + 1)
    }

    /// Writes a stored expansion `mom` into lane `lane` of the full layout (mr, mi).
    pub fn spread(&self, mom: &[f64], lane: usize, mr: &mut [Lane], mi: &mut [Lane]) {
        let (re, im) = mom.split_at(self.nc);
        for n in 0..=self.p {
            for m in -(n as isize)..=n as isize {
                let (a, b) = get(re, im, n, m);
                mr[sq(n, m)][lane] = a;
                mi[sq(n, m)][lane] = b;
            }
        }
    }

    /// M2L of one batch of `LANES` sources (multipoles spread into `mr`, `mi`; offsets
    /// R = z_T − z_S per lane, nonzero), to degree `p` ≤ self.p (terms n + k ≤ p),
    /// accumulated lane by lane into the stored-layout `acc_r`, `acc_i` (nc each).
    /// `or_`, `oi` are scratch (full_len each).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn m2l_batch(
        &self,
        p: usize,
        r: &[Lane; 3],
        mr: &[Lane],
        mi: &[Lane],
        or_: &mut [Lane],
        oi: &mut [Lane],
        acc_r: &mut [Lane],
        acc_i: &mut [Lane],
    ) {
        debug_assert!(p <= self.p);
        // O_n^m(R) per lane, m ≥ 0 by the recurrence, straight into the full layout.
        let mut r2 = [0.0; LANES];
        let mut inv_r2 = [0.0; LANES];
        for l in 0..LANES {
            r2[l] = r[0][l] * r[0][l] + r[1][l] * r[1][l] + r[2][l] * r[2][l];
            inv_r2[l] = 1.0 / r2[l];
            or_[0][l] = r2[l].sqrt().recip();
            oi[0][l] = 0.0;
        }
        for m in 1..=p {
            let (a, b) = (sq(m - 1, (m - 1) as isize), sq(m, m as isize));
            let s = (2 * m - 1) as f64;
            for l in 0..LANES {
                let (ar, ai) = (or_[a][l], oi[a][l]);
                or_[b][l] = (ar * r[0][l] - ai * r[1][l]) * s * inv_r2[l];
                oi[b][l] = (ar * r[1][l] + ai * r[0][l]) * s * inv_r2[l];
            }
        }
        for m in 0..p {
            for n in m + 1..=p {
                let a = sq(n - 1, m as isize);
                let t = sq(n, m as isize);
                let c = (2 * n - 1) as f64;
                if n >= m + 2 {
                    let b = sq(n - 2, m as isize);
                    let d = ((n - 1 + m) * (n - 1 - m)) as f64;
                    for l in 0..LANES {
                        let z = c * r[2][l];
                        or_[t][l] = (z * or_[a][l] - d * or_[b][l]) * inv_r2[l];
                        oi[t][l] = (z * oi[a][l] - d * oi[b][l]) * inv_r2[l];
                    }
                } else {
                    for l in 0..LANES {
                        let z = c * r[2][l];
                        or_[t][l] = z * or_[a][l] * inv_r2[l];
                        oi[t][l] = z * oi[a][l] * inv_r2[l];
                    }
                }
            }
        }
        for n in 1..=p {
            for m in 1..=n {
                let s = if m % 2 == 0 { 1.0 } else { -1.0 };
                let (a, b) = (sq(n, m as isize), sq(n, -(m as isize)));
                for l in 0..LANES {
                    or_[b][l] = s * or_[a][l];
                    oi[b][l] = -s * oi[a][l];
                }
            }
        }
        // L_k^l = (−1)^{k+l} Σ_{n ≤ p−k} Σ_m M_n^m O_{n+k}^{m−l}: m runs contiguously in both.
        for k in 0..=p {
            for lo in 0..=k {
                let mut sr = [0.0; LANES];
                let mut si = [0.0; LANES];
                for n in 0..=p - k {
                    let j = n + k;
                    let ma = n * n;
                    let oa = j * j + j - lo - n;
                    let len = 2 * n + 1;
                    let (mrn, min) = (&mr[ma..ma + len], &mi[ma..ma + len]);
                    let (orn, oin) = (&or_[oa..oa + len], &oi[oa..oa + len]);
                    for q in 0..len {
                        let (a, b, c, d) = (&mrn[q], &min[q], &orn[q], &oin[q]);
                        for l in 0..LANES {
                            sr[l] += a[l] * c[l] - b[l] * d[l];
                            si[l] += a[l] * d[l] + b[l] * c[l];
                        }
                    }
                }
                let t = tri(k, lo);
                let s = if (k + lo) % 2 == 0 { 1.0 } else { -1.0 };
                for l in 0..LANES {
                    acc_r[t][l] += s * sr[l];
                    acc_i[t][l] += s * si[l];
                }
            }
        }
    }
}

impl Harmonic {
    /// Scratch (Lane vectors) for [`Harmonic::rot_batch`].
    pub fn rot_scratch(&self) -> usize {
        2 * self.nc + 6 * (self.p + 2)
    }

    /// s_n^m (see [`Rotation`]) by stored index.
    pub fn rot_scale(&self) -> &[f64] {
        &self.rot.scale
    }

    /// Writes the stored multipole `mom` times s_n^m (the multipoles' scaled coefficients,
    /// see [`Harmonic::rot_batch`]) into lane `lane` of the stored layout (xr, xi).
    #[inline(always)]
    pub fn spread_scaled(&self, mom: &[f64], lane: usize, xr: &mut [Lane], xi: &mut [Lane]) {
        let (re, im) = mom.split_at(self.nc);
        for t in 0..self.nc {
            let s = self.rot.scale[t];
            xr[t][lane] = s * re[t];
            xi[t][lane] = s * im[t];
        }
    }

    /// Writes the stored local `loc` divided by s_n^m (the locals' scaled coefficients,
    /// see [`Harmonic::rot_batch`]) into lane `lane` of the stored layout (xr, xi).
    #[inline(always)]
    pub fn spread_local(&self, loc: &[f64], lane: usize, xr: &mut [Lane], xi: &mut [Lane]) {
        let (re, im) = loc.split_at(self.nc);
        for t in 0..self.nc {
            let s = self.rot.scale[t];
            xr[t][lane] = re[t] / s;
            xi[t][lane] = im[t] / s;
        }
    }

    /// y = d(±π/2)·x on degrees ≤ p (`t` = 0: +π/2, 1: −π/2), stored layout, conjugate-
    /// symmetric vectors (X^{−m} = (−1)^m conj X^m folded into the weights). Outputs in
    /// blocks of [`ROT_BLOCK`], so that the sums are independent chains (one chain was
    /// bound by the adder's latency); `F`: fused multiply-adds (the ISA has them).
    #[inline(always)]
    fn rotate_y<const F: bool>(
        &self,
        t: usize,
        p: usize,
        xr: &[Lane],
        xi: &[Lane],
        yr: &mut [Lane],
        yi: &mut [Lane],
    ) {
        let w = &self.rot.w[t];
        let mut idx = 0;
        for n in 0..=p {
            let b = tri(n, 0);
            for g in 0..2 {
                for mp0 in (g..=n).step_by(2 * ROT_BLOCK) {
                    let outs = ((n - mp0) / 2 + 1).min(ROT_BLOCK);
                    for (x, y, m0) in [(xr, &mut *yr, (n + g) % 2), (xi, &mut *yi, im_start(n + g))]
                    {
                        let mut acc = [[0.0; LANES]; ROT_BLOCK];
                        // The m's of this block, their weights side by side.
                        let terms = if m0 > n { 0 } else { (n - m0) / 2 + 1 };
                        let ws = &w[idx..idx + terms * ROT_BLOCK];
                        idx += terms * ROT_BLOCK;
                        let xs = &x[b..b + n + 1];
                        for (i, c) in ws.chunks_exact(ROT_BLOCK).enumerate() {
                            let xm = &xs[m0 + 2 * i];
                            for j in 0..ROT_BLOCK {
                                for l in 0..LANES {
                                    acc[j][l] = madd::<F>(c[j], xm[l], acc[j][l]);
                                }
                            }
                        }
                        for (j, a) in acc.iter().enumerate().take(outs) {
                            y[b + mp0 + 2 * j] = *a;
                        }
                    }
                }
            }
        }
    }

    /// A translation of one batch of `LANES` expansions by rotation, O(p³). Expansions are
    /// in scaled coefficients, in which rotations act by plain Wigner matrices: multipoles
    /// as s_n^m·M_n^m ([`Harmonic::spread_scaled`]), locals as L_n^m/s_n^m
    /// ([`Harmonic::spread_local`]); s_n^m is [`Harmonic::rot_scale`]. The input in `xr`,
    /// `xi` (destroyed), offsets `r` per lane (see [`Shift`]; zero only for M2M and L2L,
    /// where it is the identity), to degree `p` ≤ self.p (for M2L terms n + k ≤ p, as
    /// [`Harmonic::m2l_batch`]). Adds the scaled result (a local for M2L and L2L, a
    /// multipole for M2M) to `acc_r`, `acc_i` lane by lane. `scratch` holds
    /// [`Harmonic::rot_scratch`] Lanes.
    ///
    /// The frame rotation Q = R_y(−β)·R_z(−α) (α, β: r's azimuth and polar angle) takes r
    /// to |r|·ẑ; with R_y(−β) = R_z(−π/2)·R_y(−π/2)·R_z(−β)·R_y(π/2)·R_z(π/2) only d(±π/2)
    /// is needed (the outer R_z(∓π/2) cancel across the z-axis translation, which commutes
    /// with rotations about z). Along z (I_j^i(δẑ) = δ_{i0}·δ^j/j!, O_j^i(δẑ) =
    /// δ_{i0}·j!/δ^{j+1}):
    /// * M2L: L_k^l = (−1)^{k+l} Σ_n M_n^l·(n+k)!/r^{n+k+1};
    /// * M2M: M'_n^m = Σ_{k ≤ n} M_k^m·δ^{n−k}/(n−k)!;
    /// * L2L: L'_k^l = Σ_{n ≥ k} L_n^l·δ^{n−k}/(n−k)!.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn rot_batch<const F: bool>(
        &self,
        op: Shift,
        p: usize,
        r: &[Lane; 3],
        xr: &mut [Lane],
        xi: &mut [Lane],
        scratch: &mut [Lane],
        acc_r: &mut [Lane],
        acc_i: &mut [Lane],
    ) {
        debug_assert!(p <= self.p);
        let nc = self.nc;
        let q = self.p + 2;
        let (yr, rest) = scratch.split_at_mut(nc);
        let (yi, rest) = rest.split_at_mut(nc);
        let (ear, rest) = rest.split_at_mut(q);
        let (eai, rest) = rest.split_at_mut(q);
        let (ebr, rest) = rest.split_at_mut(q);
        let (ebi, rest) = rest.split_at_mut(q);
        let (rp, rest) = rest.split_at_mut(q);
        let (dp, _) = rest.split_at_mut(q);
        // e^{imα}, e^{imβ}, r^{−n} (M2L) and δ^n (M2M, L2L) per lane.
        let (mut ca, mut sa, mut cb, mut sb, mut ir, mut rr) = (
            [0.0; LANES],
            [0.0; LANES],
            [0.0; LANES],
            [0.0; LANES],
            [0.0; LANES],
            [0.0; LANES],
        );
        for l in 0..LANES {
            let rho2 = r[0][l] * r[0][l] + r[1][l] * r[1][l];
            rr[l] = (rho2 + r[2][l] * r[2][l]).sqrt();
            let rho = rho2.sqrt();
            // A zero offset (a child with its parent's points): no rotation, δ = 0.
            ir[l] = if rr[l] > 0.0 { 1.0 / rr[l] } else { 0.0 };
            let inv_rho = if rho > 0.0 { 1.0 / rho } else { 0.0 };
            ca[l] = if rho > 0.0 { r[0][l] * inv_rho } else { 1.0 };
            sa[l] = r[1][l] * inv_rho;
            cb[l] = if rr[l] > 0.0 { r[2][l] * ir[l] } else { 1.0 };
            sb[l] = rho * ir[l];
        }
        ear[0] = [1.0; LANES];
        eai[0] = [0.0; LANES];
        ebr[0] = [1.0; LANES];
        ebi[0] = [0.0; LANES];
        rp[0] = [1.0; LANES];
        dp[0] = [1.0; LANES];
        for m in 1..=p + 1 {
            for l in 0..LANES {
                let (a, b) = (ear[m - 1][l], eai[m - 1][l]);
                ear[m][l] = a * ca[l] - b * sa[l];
                eai[m][l] = a * sa[l] + b * ca[l];
                let (a, b) = (ebr[m - 1][l], ebi[m - 1][l]);
                ebr[m][l] = a * cb[l] - b * sb[l];
                ebi[m][l] = a * sb[l] + b * cb[l];
                rp[m][l] = rp[m - 1][l] * ir[l];
                dp[m][l] = dp[m - 1][l] * rr[l];
            }
        }
        // R_z(π/2 − α): X^m ·= (−i)^m·e^{imα} (the factor made once per m, not per term:
        // a branch on m in the lane loop kept it from vectorizing).
        for m in 0..=p {
            for l in 0..LANES {
                let (c, s) = (ear[m][l], eai[m][l]);
                (ear[m][l], eai[m][l]) = match m % 4 {
                    0 => (c, s),
                    1 => (s, -c),
                    2 => (-c, -s),
                    _ => (-s, c),
                };
            }
        }
        twist(p, ear, eai, 1.0, xr, xi);
        self.rotate_y::<F>(0, p, xr, xi, yr, yi);
        // R_z(−β): X^m ·= e^{imβ}, and the z-axis M2L's r^{−n}.
        for (n, rn) in rp.iter().enumerate().take(p + 1) {
            let rn = if op == Shift::M2L { *rn } else { [1.0; LANES] };
            for m in 0..=n {
                let t = tri(n, m);
                for l in 0..LANES {
                    let (c, s) = (ebr[m][l] * rn[l], ebi[m][l] * rn[l]);
                    let (a, b) = (yr[t][l], yi[t][l]);
                    yr[t][l] = a * c - b * s;
                    yi[t][l] = a * s + b * c;
                }
            }
        }
        self.rotate_y::<F>(1, p, yr, yi, xr, xi);
        match op {
            Shift::M2L => self.along_z_m2l::<F>(p, rp, xr, xi, yr, yi),
            Shift::M2M | Shift::L2L => self.along_z_shift::<F>(op, p, dp, xr, xi, yr, yi),
        }
        self.rotate_y::<F>(0, p, yr, yi, xr, xi);
        // R_z(β): X^m ·= e^{−imβ}.
        twist(p, ebr, ebi, -1.0, xr, xi);
        self.rotate_y::<F>(1, p, xr, xi, yr, yi);
        // R_z(α − π/2): X^m ·= i^m·e^{−imα}, the conjugate of the first factor, accumulated.
        for n in 0..=p {
            for m in 0..=n {
                let t = tri(n, m);
                for l in 0..LANES {
                    let (c, s) = (ear[m][l], -eai[m][l]);
                    let (a, b) = (yr[t][l], yi[t][l]);
                    acc_r[t][l] += a * c - b * s;
                    acc_i[t][l] += a * s + b * c;
                }
            }
        }
    }

    /// The M2L along z (see [`Harmonic::rot_batch`]), x already times r^{−n}.
    #[inline(always)]
    fn along_z_m2l<const F: bool>(
        &self,
        p: usize,
        rp: &[Lane],
        xr: &[Lane],
        xi: &[Lane],
        yr: &mut [Lane],
        yi: &mut [Lane],
    ) {
        // Along z: y_k^l = r^{−k−1} Σ_{n=l}^{p−k} tr(n, k, l)·x_n^l.
        let qq = self.p + 1;
        for l in 0..=p {
            for k in l..=p {
                let (mut sr, mut si) = ([0.0; LANES], [0.0; LANES]);
                let row = &self.rot.tr[(l * qq + k) * qq..(l * qq + k + 1) * qq];
                for n in l..=p - k {
                    let c = row[n];
                    let (a, b) = (&xr[tri(n, l)], &xi[tri(n, l)]);
                    for j in 0..LANES {
                        sr[j] = madd::<F>(c, a[j], sr[j]);
                        si[j] = madd::<F>(c, b[j], si[j]);
                    }
                }
                let t = tri(k, l);
                for j in 0..LANES {
                    let f = rp[k + 1][j];
                    yr[t][j] = sr[j] * f;
                    yi[t][j] = si[j] * f;
                }
            }
        }
    }

    /// M2M or L2L along z by δ (δ^j in `dp`), see [`Harmonic::rot_batch`].
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn along_z_shift<const F: bool>(
        &self,
        op: Shift,
        p: usize,
        dp: &[Lane],
        xr: &[Lane],
        xi: &[Lane],
        yr: &mut [Lane],
        yi: &mut [Lane],
    ) {
        let q = self.p + 1;
        let up = op == Shift::M2M;
        for m in 0..=p {
            for n in m..=p {
                // Output degree n from k = m..n (M2M) or k = n..p (L2L).
                let (lo, hi) = if up { (m, n) } else { (n, p) };
                let (mut sr, mut si) = ([0.0; LANES], [0.0; LANES]);
                for k in lo..=hi {
                    let (a, b) = (&xr[tri(k, m)], &xi[tri(k, m)]);
                    let d = &dp[k.abs_diff(n)];
                    let w = if up {
                        self.rot.shift[(m * q + n) * q + k]
                    } else {
                        self.rot.shift[(m * q + k) * q + n]
                    };
                    for j in 0..LANES {
                        let c = w * d[j];
                        sr[j] = madd::<F>(c, a[j], sr[j]);
                        si[j] = madd::<F>(c, b[j], si[j]);
                    }
                }
                let t = tri(n, m);
                yr[t] = sr;
                yi[t] = si;
            }
        }
    }
}

/// X_n^m from the stored triangle, any −n ≤ m ≤ n.
#[inline(always)]
fn get(re: &[f64], im: &[f64], n: usize, m: isize) -> (f64, f64) {
    let t = tri(n, m.unsigned_abs());
    if m >= 0 {
        (re[t], im[t])
    } else if m % 2 == 0 {
        (re[t], -im[t])
    } else {
        (-re[t], im[t])
    }
}
