// Evaluates pair_terms on a list of distances, for the test that keeps potential.wgsl and
// src/potential.rs in lockstep. Needs potential.wgsl in front of it.

@group(0) @binding(0) var<uniform> pot: PotParams;
@group(0) @binding(1) var<storage, read> r_in: array<f32>;
@group(0) @binding(2) var<storage, read_write> out: array<vec2<f32>>;

@compute @workgroup_size(64)
fn probe(@builtin(global_invocation_id) gid: vec3<u32>) {
    let k = gid.x;
    if k >= arrayLength(&r_in) { return; }
    let r = r_in[k];
    out[k] = pair_terms(r * r, 1.0 / r, pot);
}
