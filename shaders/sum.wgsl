// Neumaier's compensated sum, the twin of src/sum.rs, on four lanes at once: add x to the
// running sum s, keeping the rounding error in c. The true sum is s + c.
fn neumaier_add(s: ptr<function, vec4<f32>>, c: ptr<function, vec4<f32>>, x: vec4<f32>) {
    let t = *s + x;
    *c = *c + select((x - t) + *s, (*s - t) + x, abs(*s) >= abs(x));
    *s = t;
}
