// One projected gradient-descent move: x ← (x + η·P_x g)/|…| with g = grad.xyz = −∇E/scale
// and η the host's step times scale. Positions stay double-f32: the move is added to lo,
// the division by the norm keeps its exact residual (fma), and a final two-sum renormalizes.

struct StepParams {
    n: u32,
    eta: f32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> sp: StepParams;
@group(0) @binding(1) var<storage, read> hi_in: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> lo_in: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> grad: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> hi_out: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read_write> lo_out: array<vec4<f32>>;

override WG: u32 = 64u;

@compute @workgroup_size(WG)
fn step(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if i >= sp.n { return; }
    let h = hi_in[i].xyz;
    let g = grad[i].xyz;
    let t = g - dot(g, h) * h;
    let l = lo_in[i].xyz + sp.eta * t;
    let nrm = length(h + l);
    let qh = h / nrm;
    // h/nrm = qh + (h − qh·nrm)/nrm exactly up to the fma's rounding.
    let res = fma(-qh, vec3<f32>(nrm), h);
    let ql = (res + l) / nrm;
    let s = qh + ql;
    hi_out[i] = vec4<f32>(s, 1.0);
    lo_out[i] = vec4<f32>((qh - s) + ql, 0.0);
}
