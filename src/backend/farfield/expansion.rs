//! Cartesian Taylor expansions of K(r) = c·r^(−α) = c·(r²)^(−ν), ν = α/2, for any α > 0:
//! one scheme for Coulomb, Riesz and V1/V3 alike.
//!
//! With u_n(v) = v^n/n! (multi-indices n, |n| ≤ p):
//! * multipole about c_S: μ_n = Σ_j q_j u_n(c_S − y_j), so φ(x) = Σ_n μ_n D^nK(x − c_S);
//! * local about c_T: φ(x) = Σ_k L_k u_k(x − c_T), L_k = Σ_{|n| ≤ p−|k|} μ_n D^{n+k}K(c_T − c_S);
//! * shifts: μ^P_b = Σ_{a≤b} μ^C_a u_{b−a}(c_P − c_C), L^C_a = Σ_{b≥a} L^P_b u_{b−a}(c_C − c_P).
//!
//! The derivatives D^mK(R) = m!·T_m(R) come from the recurrence of the Taylor coefficients
//! T_m = D^mK/m! of (R·R)^(−ν) (derived from (R·R)∇K = −2νRK by Leibniz' rule):
//! |m|·R²·T_m = −(2|m| + 2ν − 2) Σ_j R_j T_{m−e_j} − (|m| + 2ν − 2) Σ_j T_{m−2e_j}.

/// Lanes of one M2L batch (sources translated together).
pub const LANES: usize = 8;
pub type Lane = [f64; LANES];

/// A lane on a cache line of its own (a `Vec<Lane>` is only 8-byte aligned, and a 64-byte
/// load that straddles two lines costs two).
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C, align(64))]
struct Line(Lane);

/// Zeroed scratch lanes, each on its own cache line.
pub struct LaneBuf(Vec<Line>);

impl LaneBuf {
    pub fn zeroed(n: usize) -> LaneBuf {
        LaneBuf(vec![Line([0.0; LANES]); n])
    }
}

impl std::ops::Deref for LaneBuf {
    type Target = [Lane];
    fn deref(&self) -> &[Lane] {
        bytemuck::cast_slice(&self.0)
    }
}

impl std::ops::DerefMut for LaneBuf {
    fn deref_mut(&mut self) -> &mut [Lane] {
        bytemuck::cast_slice_mut(&mut self.0)
    }
}

/// Independent sums in the inner loops: a single chain waits on the adder's latency at
/// every term.
const CHAINS: usize = 4;

/// a·b + c, fused where `F` (in a function compiled with FMA; elsewhere `mul_add` would be
/// a slow library call).
#[inline(always)]
pub fn madd<const F: bool>(a: f64, b: f64, c: f64) -> f64 {
    if F {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

const NONE: u16 = u16::MAX;

/// Up to [`CHAINS`] M2L outputs of one degree (see [`Tables::m2l`]).
#[derive(Clone)]
struct M2lBlock {
    ks: [u16; CHAINS],
    /// How many of `ks` are outputs (the rest repeat the last).
    live: usize,
    start: usize,
    len: usize,
}

fn degree(m: &[u8; 3]) -> usize {
    m.iter().map(|&v| v as usize).sum()
}

/// Index tables for order p.
#[derive(Clone)]
pub struct Tables {
    pub p: usize,
    /// Number of terms, (p+1)(p+2)(p+3)/6.
    pub nt: usize,
    pub mi: Vec<[u8; 3]>,
    /// u_n = u_{parent}·v[axis]/n[axis] (n ≥ 1).
    up: Vec<(u16, u8, f64)>,
    /// T recurrence: indices of m − e_j and m − 2e_j (NONE where negative), and the two
    /// coefficients without 1/R².
    rec: Vec<([u16; 3], [u16; 3], f64, f64)>,
    /// m! per index.
    fact: Vec<f64>,
    /// M2L in blocks of up to [`CHAINS`] outputs k of one degree g, which share their
    /// inputs: the n with |n| ≤ p − g, the first terms in order.
    m2l: Vec<M2lBlock>,
    /// Per block, from its `start`, for each of its n the indices of n + k (a padded
    /// block's spare columns repeat its last k).
    m2l_idx: Vec<[u16; CHAINS]>,
    /// M2M: for each b, (a, b − a) with a ≤ b.
    m2m: Grouped,
    /// L2L: for each a, (b, b − a) with b ≥ a.
    l2l: Grouped,
    /// Terms of degree < p; for each, the indices of j + e_x, j + e_y, j + e_z (the
    /// gradient of Σ_k L_k u_k is Σ_j L_{j+e_i} u_j).
    below: usize,
    plus: Vec<[u16; 3]>,
}

impl Tables {
    pub fn new(p: usize, nu: f64) -> Tables {
        assert!(p <= 30);
        let mut mi = Vec::new();
        for d in 0..=p {
            for a in (0..=d).rev() {
                for b in (0..=d - a).rev() {
                    mi.push([a as u8, b as u8, (d - a - b) as u8]);
                }
            }
        }
        let nt = mi.len();
        let side = p + 1;
        let mut lookup = vec![NONE; side * side * side];
        let key = |m: [i32; 3]| -> Option<usize> {
            if m.iter().any(|&v| v < 0) || m.iter().sum::<i32>() > p as i32 {
                None
            } else {
                Some((m[0] as usize * side + m[1] as usize) * side + m[2] as usize)
            }
        };
        for (i, m) in mi.iter().enumerate() {
            lookup[key(m.map(|v| v as i32)).unwrap()] = i as u16;
        }
        let idx = |m: [i32; 3]| key(m).map_or(NONE, |k| lookup[k]);
        let as_i = |m: [u8; 3]| m.map(|v| v as i32);
        let minus = |m: [i32; 3], j: usize, s: i32| {
            let mut m = m;
            m[j] -= s;
            m
        };
        let mut up = vec![(NONE, 0u8, 0.0)];
        let mut rec = vec![([NONE; 3], [NONE; 3], 0.0, 0.0)];
        let mut fact = vec![1.0];
        for m in &mi[1..] {
            let mm = as_i(*m);
            let axis = (0..3).find(|&j| m[j] > 0).unwrap();
            up.push((idx(minus(mm, axis, 1)), axis as u8, 1.0 / m[axis] as f64));
            let k = (mm[0] + mm[1] + mm[2]) as f64;
            rec.push((
                [0, 1, 2].map(|j| idx(minus(mm, j, 1))),
                [0, 1, 2].map(|j| idx(minus(mm, j, 2))),
                -(2.0 * k + 2.0 * nu - 2.0) / k,
                -(k + 2.0 * nu - 2.0) / k,
            ));
            fact.push(
                m.iter()
                    .map(|&v| (1..=v as u32).product::<u32>() as f64)
                    .product(),
            );
        }
        let (mut m2l, mut m2l_idx) = (Vec::new(), Vec::new());
        for g in 0..=p {
            let ks: Vec<usize> = (0..nt).filter(|&k| degree(&mi[k]) == g).collect();
            let inputs = (0..nt).filter(|&n| degree(&mi[n]) + g <= p).count();
            for block in ks.chunks(CHAINS) {
                let col = |j: usize| block[j.min(block.len() - 1)];
                m2l.push(M2lBlock {
                    ks: std::array::from_fn(|j| col(j) as u16),
                    live: block.len(),
                    start: m2l_idx.len(),
                    len: inputs,
                });
                for n in &mi[..inputs] {
                    m2l_idx.push(std::array::from_fn(|j| {
                        let k = &mi[col(j)];
                        idx([0, 1, 2].map(|c| n[c] as i32 + k[c] as i32))
                    }));
                }
            }
        }
        // The pairs a ≤ b (componentwise) grouped by b (M2M) or by a (L2L): for each, the
        // other side's index and that of b − a.
        let shifts = |by_b: bool| {
            let mut g = Grouped::default();
            for o in &mi {
                g.start.push(g.items.len() as u32);
                for (ii, i) in mi.iter().enumerate() {
                    let (a, b) = if by_b { (i, o) } else { (o, i) };
                    if (0..3).all(|j| a[j] <= b[j]) {
                        let d = idx([0, 1, 2].map(|j| b[j] as i32 - a[j] as i32));
                        g.items.push((ii as u16, d));
                    }
                }
            }
            g.start.push(g.items.len() as u32);
            g
        };
        let (m2m, l2l) = (shifts(true), shifts(false));
        let below = nt - (p + 1) * (p + 2) / 2;
        let plus = mi[..below]
            .iter()
            .map(|j| [0, 1, 2].map(|i| idx(minus(as_i(*j), i, -1))))
            .collect();
        Tables {
            p,
            nt,
            mi,
            up,
            rec,
            fact,
            m2l,
            m2l_idx,
            m2m,
            l2l,
            below,
            plus,
        }
    }

    /// u_n(v) = v^n/n! for every n, into `u` (nt).
    #[inline]
    pub fn powers(&self, v: [f64; 3], u: &mut [f64]) {
        u[0] = 1.0;
        for n in 1..self.nt {
            let (par, axis, inv) = self.up[n];
            u[n] = u[par as usize] * v[axis as usize] * inv;
        }
    }

    /// D^mK(R) for every m, 8 R's at once (lanes), K = c·(R·R)^(−ν), into `d` (nt).
    #[inline(always)]
    pub fn derivatives(&self, c: f64, nu: f64, r: &[Lane; 3], d: &mut [Lane]) {
        let mut f = [0.0; LANES];
        let mut inv_f = [0.0; LANES];
        for l in 0..LANES {
            f[l] = r[0][l] * r[0][l] + r[1][l] * r[1][l] + r[2][l] * r[2][l];
            inv_f[l] = 1.0 / f[l];
            d[0][l] = c * f[l].powf(-nu);
        }
        // The recurrence in T (= D/m!), then D = m!·T.
        for m in 1..self.nt {
            let (m1, m2, a, b) = self.rec[m];
            let mut s1 = [0.0; LANES];
            let mut s2 = [0.0; LANES];
            for j in 0..3 {
                if m1[j] != NONE {
                    let t = &d[m1[j] as usize];
                    for l in 0..LANES {
                        s1[l] += r[j][l] * t[l];
                    }
                }
                if m2[j] != NONE {
                    let t = &d[m2[j] as usize];
                    for l in 0..LANES {
                        s2[l] += t[l];
                    }
                }
            }
            let mut out = [0.0; LANES];
            for l in 0..LANES {
                out[l] = (a * s1[l] + b * s2[l]) * inv_f[l];
            }
            d[m] = out;
        }
        for (dm, f) in d.iter_mut().zip(&self.fact).skip(1) {
            for v in dm.iter_mut() {
                *v *= f;
            }
        }
    }

    /// u_n(v) = w·v^n/n! for every n, lane by lane, into `u` (nt): a weight of 0 makes a
    /// lane's terms all 0.
    #[inline(always)]
    pub fn powers_lanes(&self, w: &Lane, v: &[Lane; 3], u: &mut [Lane]) {
        u[0] = *w;
        for n in 1..self.nt {
            let (par, axis, inv) = self.up[n];
            let (a, x) = (u[par as usize], &v[axis as usize]);
            u[n] = std::array::from_fn(|l| a[l] * x[l] * inv);
        }
    }

    /// acc_k += Σ_n mu_n·D_{n+k} lane by lane (8 sources into one target): [`CHAINS`]
    /// outputs at a time share each mu_n's load, as independent sums; `F`: fused
    /// multiply-adds.
    #[inline(always)]
    pub fn m2l<const F: bool>(&self, mu: &[Lane], d: &[Lane], acc: &mut [Lane]) {
        for b in &self.m2l {
            let mut s = [[0.0; LANES]; CHAINS];
            for (mn, nk) in mu.iter().zip(&self.m2l_idx[b.start..b.start + b.len]) {
                for (sj, &i) in s.iter_mut().zip(nk) {
                    let dn = &d[i as usize];
                    for l in 0..LANES {
                        sj[l] = madd::<F>(mn[l], dn[l], sj[l]);
                    }
                }
            }
            for (sj, &k) in s.iter().zip(&b.ks).take(b.live) {
                let a = &mut acc[k as usize];
                for l in 0..LANES {
                    a[l] += sj[l];
                }
            }
        }
    }

    /// Multipole of child `mc` shifted by v = c_P − c_C, added to `mp`; `u` is scratch (nt).
    pub fn m2m(&self, mc: &[f64], v: [f64; 3], mp: &mut [f64], u: &mut [f64]) {
        self.powers(v, u);
        self.m2m.apply(mc, u, mp);
    }

    /// Local of the parent `lp` shifted by v = c_C − c_P, added to `lc`; `u` is scratch.
    pub fn l2l(&self, lp: &[f64], v: [f64; 3], lc: &mut [f64], u: &mut [f64]) {
        self.powers(v, u);
        self.l2l.apply(lp, u, lc);
    }

    /// Adds to `acc` (nt lanes) the powers u_n(c − y) of the points y at offsets `v` = y − c
    /// from the centre, lanes weighted by `w` (1 for a point, 0 for an empty lane); `u` is
    /// scratch (nt). The lanes' sum is a leaf's multipole.
    #[inline(always)]
    pub fn p2m_lanes(&self, w: &Lane, v: &[Lane; 3], acc: &mut [Lane], u: &mut [Lane]) {
        let neg = v.map(|c| c.map(|x| -x));
        self.powers_lanes(w, &neg, u);
        for (a, un) in acc.iter_mut().zip(u.iter()) {
            for l in 0..LANES {
                a[l] += un[l];
            }
        }
    }

    /// φ and ∇φ of the local `l` at 8 offsets v = x − c_T (lanes); `u` is scratch (nt).
    /// ∂/∂v_i Σ_k L_k u_k(v) = Σ_j L_{j+e_i} u_j(v) over the degrees below p: φ and the three
    /// components are four independent sums.
    #[inline(always)]
    pub fn l2p_lanes<const F: bool>(
        &self,
        l: &[f64],
        v: &[Lane; 3],
        u: &mut [Lane],
    ) -> (Lane, [Lane; 3]) {
        self.powers_lanes(&[1.0; LANES], v, u);
        let mut phi = [0.0; LANES];
        let mut g = [[0.0; LANES]; 3];
        for (j, uj) in u[..self.below].iter().enumerate() {
            let lp = self.plus[j].map(|i| l[i as usize]);
            for q in 0..LANES {
                phi[q] = madd::<F>(l[j], uj[q], phi[q]);
                for c in 0..3 {
                    g[c][q] = madd::<F>(lp[c], uj[q], g[c][q]);
                }
            }
        }
        for (lk, uk) in l[self.below..].iter().zip(&u[self.below..self.nt]) {
            for q in 0..LANES {
                phi[q] = madd::<F>(*lk, uk[q], phi[q]);
            }
        }
        (phi, g)
    }
}

/// A shift's terms, grouped by output: `items[start[o]..start[o + 1]]` are output o's
/// (input index, power index).
#[derive(Clone, Default)]
struct Grouped {
    items: Vec<(u16, u16)>,
    start: Vec<u32>,
}

impl Grouped {
    /// out_o += Σ input_i·u_d over output o's terms, in two interleaved sums (one scalar
    /// chain would wait on the adder).
    fn apply(&self, input: &[f64], u: &[f64], out: &mut [f64]) {
        for (o, y) in out.iter_mut().enumerate() {
            let terms = &self.items[self.start[o] as usize..self.start[o + 1] as usize];
            let mut s = [0.0; 2];
            for (t, &(i, d)) in terms.iter().enumerate() {
                s[t & 1] += input[i as usize] * u[d as usize];
            }
            *y += s[0] + s[1];
        }
    }
}
