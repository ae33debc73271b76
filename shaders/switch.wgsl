// The smooth truncation of src/potential.rs (`Cutoff::switch`), in f32: S = 1 up to rs, 0
// from rc, and between them S = 1 − P(t), P(t) = t⁴(35 − 84t + 70t² − 20t³),
// t = (r − rs)/(rc − rs), with dS/dr = −140 t³(1 − t)³/(rc − rs). P(t) + P(1 − t) = 1, so
// past the middle S = P(u), u = (rc − r)/(rc − rs): f32 then keeps S's relative accuracy
// where S is small instead of cancelling 1 − P(t) ≈ 1 − 1. r − rs and rc − r are exact in
// f32 (Sterbenz: rc/rs = 1/0.7 < 2), so t and u carry two roundings each.

struct SwitchParams {
    rs: f32,
    rc: f32,
    // 1/(rc − rs)
    inv_width: f32,
    _pad: f32,
}

fn switch_poly(t: f32) -> f32 {
    let t2 = t * t;
    return t2 * t2 * (35.0 + t * (-84.0 + t * (70.0 - 20.0 * t)));
}

// (S, dS/dr) at r.
fn switch_terms(r: f32, c: SwitchParams) -> vec2<f32> {
    if r <= c.rs {
        return vec2<f32>(1.0, 0.0);
    }
    if r >= c.rc {
        return vec2<f32>(0.0, 0.0);
    }
    let t = (r - c.rs) * c.inv_width;
    let u = (c.rc - r) * c.inv_width;
    let s = select(switch_poly(u), 1.0 - switch_poly(t), t <= 0.5);
    let tu = t * u;
    return vec2<f32>(s, -140.0 * tu * tu * tu * c.inv_width);
}
