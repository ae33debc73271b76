// The pair potential of src/potential.rs in the scaled form that the f32 kernels use:
//   V = scale · w,  w = (unit/r)^α · 2^(−shift) · e^(−βr),  dV/dr / r = grad_factor · s,
//   s = w · (α/r² + β/r) when β ≠ 0,  s = w / r² when β = 0 (α is then in grad_factor),
// with `unit` the power of two nearest r0 (multiplying by it is exact) and `shift` an
// integer the host picks at large α so that the largest term fits f32 (0 on the integer
// path). `scale` and
// grad_factor are applied by the host in f64. PotParams mirrors F32Params in
// src/potential.rs; tests hold the layout and the values equal to the Rust definition.

struct PotParams {
    unit: f32,
    alpha: f32,
    beta: f32,
    // −β·log2(e): e^(−βr) = 2^(r·beta_log2e)
    beta_log2e: f32,
    // α when it is an integer (1..64), else 0: integer powers multiply instead of exp2/log2.
    int_alpha: u32,
    use_exp: u32,
    // w carries 2^(−shift): large α's terms, relative to the largest, stay in f32's range.
    shift: f32,
    _pad1: u32,
}

// q^n for n ≤ 63 by square-and-multiply, without a loop: lavapipe's shader compiler caps
// the iterations of each loop statement per invocation (65 535, counted over every entry),
// and a loop here would spend that budget inside the all-pairs loop.
fn pow_int(q: f32, n: u32) -> f32 {
    var p = select(1.0, q, (n & 1u) != 0u);
    var b = q;
    if n >= 2u { b = b * b; if (n & 2u) != 0u { p = p * b; } }
    if n >= 4u { b = b * b; if (n & 4u) != 0u { p = p * b; } }
    if n >= 8u { b = b * b; if (n & 8u) != 0u { p = p * b; } }
    if n >= 16u { b = b * b; if (n & 16u) != 0u { p = p * b; } }
    if n >= 32u { b = b * b; if (n & 32u) != 0u { p = p * b; } }
    return p;
}

// (w, s) for a pair at squared distance r2, with y = 1/r. Integer α powers the correctly
// rounded (unit/r)² = unit²/r2, so rounding is amplified by α/2, not α.
fn pair_terms(r2: f32, y: f32, p: PotParams) -> vec2<f32> {
    let y2 = 1.0 / r2;
    var w: f32;
    if p.int_alpha > 0u {
        w = pow_int(p.unit * p.unit * y2, p.int_alpha >> 1u);
        if (p.int_alpha & 1u) == 1u {
            w = w * (p.unit * y);
        }
    } else {
        // α·log2 q − shift rounded once, as the CPU kernel's fma.
        w = exp2(fma(p.alpha, log2(p.unit * y), -p.shift));
    }
    if p.use_exp == 1u {
        let r = r2 * y;
        w = w * exp2(r * p.beta_log2e);
        return vec2<f32>(w, w * (p.alpha * y2 + p.beta * y));
    }
    return vec2<f32>(w, w * y2);
}
