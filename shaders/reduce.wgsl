// Reductions that let the host read a few bytes per step instead of the point set.
// reduce_points: per workgroup of 256 points, the pairwise sums of the row energies and of
// |grad|, and the largest tangential |grad| (grad projected off x_i), into partial[wg].
// reduce_partials: one workgroup folds all partials into result[0], the energies with a
// compensated sum (sum.wgsl in front of this file).

@group(0) @binding(0) var<uniform> n_points: vec4<u32>;
@group(0) @binding(1) var<storage, read> grad: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> pos_hi: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> partial: array<vec4<f32>>;

const RW: u32 = 256u;
var<workgroup> s_e: array<f32, RW>;
var<workgroup> s_g: array<f32, RW>;
var<workgroup> s_t: array<f32, RW>;

// Folds each lane's (energy, |grad|, tangential |grad|) over the workgroup: sums, sums, max.
fn fold(lid: u32, e: f32, gn: f32, tn: f32) -> vec3<f32> {
    s_e[lid] = e;
    s_g[lid] = gn;
    s_t[lid] = tn;
    workgroupBarrier();
    for (var stride = RW / 2u; stride > 0u; stride = stride / 2u) {
        if lid < stride {
            s_e[lid] = s_e[lid] + s_e[lid + stride];
            s_g[lid] = s_g[lid] + s_g[lid + stride];
            s_t[lid] = max(s_t[lid], s_t[lid + stride]);
        }
        workgroupBarrier();
    }
    return vec3<f32>(s_e[0], s_g[0], s_t[0]);
}

// |v| without overflow: gradients of nearly coincident points reach 1e22, whose square
// leaves f32's range.
fn safe_length(v: vec3<f32>) -> f32 {
    let m = max(abs(v.x), max(abs(v.y), abs(v.z)));
    if m == 0.0 { return 0.0; }
    return m * length(v / m);
}

@compute @workgroup_size(256)
fn reduce_points(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let i = gid.x;
    var e = 0.0;
    var gn = 0.0;
    var tn = 0.0;
    if i < n_points.x {
        let v = grad[i];
        let x = pos_hi[i].xyz;
        e = v.w;
        gn = safe_length(v.xyz);
        tn = safe_length(v.xyz - dot(v.xyz, x) * x);
    }
    let total = fold(lid.x, e, gn, tn);
    if lid.x == 0u {
        partial[wid.x] = vec4<f32>(total, 0.0);
    }
}

@group(0) @binding(4) var<storage, read_write> result: array<vec4<f32>>;

@compute @workgroup_size(256)
fn reduce_partials(@builtin(local_invocation_id) lid: vec3<u32>) {
    let count = n_points.y;
    var e = vec4<f32>(0.0);
    var ec = vec4<f32>(0.0);
    var gn = 0.0;
    var tn = 0.0;
    for (var k = lid.x; k < count; k = k + RW) {
        let p = partial[k];
        neumaier_add(&e, &ec, vec4<f32>(p.x, 0.0, 0.0, 0.0));
        gn = gn + p.y;
        tn = max(tn, p.z);
    }
    let total = fold(lid.x, e.x + ec.x, gn, tn);
    if lid.x == 0u {
        result[0] = vec4<f32>(total, 0.0);
    }
}
