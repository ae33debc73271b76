// Evaluates switch_terms on a list of distances, for the test that keeps switch.wgsl and
// `Cutoff::switch` in src/potential.rs in lockstep. Needs switch.wgsl in front of it.

@group(0) @binding(0) var<uniform> sw: SwitchParams;
@group(0) @binding(1) var<storage, read> r_in: array<f32>;
@group(0) @binding(2) var<storage, read_write> out: array<vec2<f32>>;

@compute @workgroup_size(64)
fn switch_probe(@builtin(global_invocation_id) gid: vec3<u32>) {
    let k = gid.x;
    if k >= arrayLength(&r_in) { return; }
    out[k] = switch_terms(r_in[k], sw);
}
