// The pair potential of src/potential.rs in the scaled form that the f32 kernels use:
//   V = scale · w,  w = (r0/r)^α · e^(−βr),  dV/dr / r = −scale · s,  s = w · (α/r² + β/r).
// `scale` is applied by the host in f64. A test holds this file equal to the Rust definition.

struct PotParams {
    r0: f32,
    alpha: f32,
    beta: f32,
    // −β·log2(e): e^(−βr) = 2^(r·beta_log2e)
    beta_log2e: f32,
    // α when it is an integer (1..64), else 0: integer powers multiply instead of exp2/log2.
    int_alpha: u32,
    use_exp: u32,
    _pad0: u32,
    _pad1: u32,
}

fn pow_int(q: f32, n: u32) -> f32 {
    var p = 1.0;
    var b = q;
    var e = n;
    loop {
        if e == 0u { break; }
        if (e & 1u) == 1u { p = p * b; }
        b = b * b;
        e = e >> 1u;
    }
    return p;
}

// (w, s) for a pair at squared distance r2, with y = 1/r.
fn pair_terms(r2: f32, y: f32, p: PotParams) -> vec2<f32> {
    let q = p.r0 * y;
    var w: f32;
    if p.int_alpha > 0u {
        w = pow_int(q, p.int_alpha);
    } else {
        w = exp2(p.alpha * log2(q));
    }
    let y2 = y * y;
    if p.use_exp == 1u {
        let r = r2 * y;
        w = w * exp2(r * p.beta_log2e);
        return vec2<f32>(w, w * (p.alpha * y2 + p.beta * y));
    }
    return vec2<f32>(w, w * p.alpha * y2);
}
