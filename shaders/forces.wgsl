// All-pairs forces, one invocation per point i, j-points staged through workgroup memory in
// tiles of WG. Coordinates are double-f32 (hi + lo) so differences of nearby points keep
// f64-like accuracy. grad[i] = (Σ_j s·(x_i − x_j), Σ_j w): multiply the xyz by the host's
// grad_factor for ∇E and the w by scale/2 for the row's share of E. Tile partial sums are
// added into compensated (Neumaier, sum.wgsl) row sums. One dispatch covers the j in [chunk.x, chunk.y) and, when
// chunk.z = 1, adds to grad instead of overwriting it: the host splits j into chunks so no
// invocation loops more than 65 535 times (lavapipe's cap) and no dispatch runs for long.
// Needs potential.wgsl and sum.wgsl in front of it.

@group(0) @binding(0) var<uniform> pot: PotParams;
@group(0) @binding(1) var<uniform> n_points: vec4<u32>;
@group(0) @binding(2) var<storage, read> pos_hi: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> pos_lo: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> grad: array<vec4<f32>>;
@group(0) @binding(5) var<uniform> chunk: vec4<u32>;

override WG: u32 = 64u;
const TILE_MAX: u32 = 256u;
var<workgroup> tile_hi: array<vec4<f32>, TILE_MAX>;
var<workgroup> tile_lo: array<vec4<f32>, TILE_MAX>;

@compute @workgroup_size(WG)
fn forces(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let n = n_points.x;
    let i = gid.x;
    let ic = min(i, n - 1u);
    let xi_h = pos_hi[ic].xyz;
    let xi_l = pos_lo[ic].xyz;
    // (Σ s·d, Σ w) and its compensation.
    var acc = vec4<f32>(0.0);
    var comp = vec4<f32>(0.0);
    for (var t = chunk.x; t < chunk.y; t = t + WG) {
        let j = min(t + lid.x, n - 1u);
        tile_hi[lid.x] = pos_hi[j];
        tile_lo[lid.x] = pos_lo[j];
        workgroupBarrier();
        let count = min(WG, chunk.y - t);
        var pe = 0.0;
        var pg = vec3<f32>(0.0);
        for (var k = 0u; k < count; k = k + 1u) {
            if t + k == i { continue; }
            let d = (xi_h - tile_hi[k].xyz) + (xi_l - tile_lo[k].xyz);
            let r2 = dot(d, d);
            let ws = pair_terms(r2, inverseSqrt(r2), pot);
            pe = pe + ws.x;
            pg = pg + ws.y * d;
        }
        neumaier_add(&acc, &comp, vec4<f32>(pg, pe));
        workgroupBarrier();
    }
    if i < n {
        var out = acc + comp;
        if chunk.z == 1u {
            out = out + grad[i];
        }
        grad[i] = out;
    }
}
