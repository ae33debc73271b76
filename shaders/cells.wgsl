// Cutoff energy and gradient over points sorted by cell: the twin of backend::cutoff,
// E_c = Σ_{i<j} V(r)·S(r) with V from potential.wgsl and S from switch.wgsl. One invocation
// per position p in cell order; cells are cubes of side ≥ rc, so p's neighbours lie in the
// 27 cells around its own, read as 9 runs of z-consecutive cells (cell_start[k] is the
// first position of cell k). Rows are full: each pair is evaluated from both sides and
// nothing is scattered (no atomics); the host halves the sum of the row energies.
// rows[p] = (Σ s_c·(x_p − x_q), Σ w_c) in the scaled units of potential.wgsl (the host
// multiplies by grad_factor and scale); counts[p] = (pairs within rc, candidates).
// Coordinates are double-f32 (hi + lo) as in forces.wgsl, so differences of nearby points
// keep f64-like accuracy.
// A row's candidates are numbered 0.. over its runs in order; one dispatch takes those in
// [win.x, win.y) and, when win.z = 1, adds to the rows instead of overwriting them. The host
// sizes the windows so that the inner loop runs at most win.y − win.x ≤ 16 384 times per
// invocation (lavapipe caps a loop at ~65 535) and checks the candidate counts it gets back.
// Needs potential.wgsl, sum.wgsl and switch.wgsl in front of it.

struct CellParams {
    n: u32,
    // cells per axis
    m: u32,
    // workgroups along x: the dispatch is 2D when N/WG exceeds 65 535
    groups_x: u32,
    _pad0: u32,
    rc2: f32,
    rs2: f32,
    // −scale/grad_factor: 1 when β ≠ 0, else 1/α. V_c'/r = grad_factor·(s·S − q·w·S'/r).
    q: f32,
    _pad1: f32,
    sw: SwitchParams,
}

@group(0) @binding(0) var<uniform> pot: PotParams;
@group(0) @binding(1) var<uniform> cp: CellParams;
@group(0) @binding(2) var<storage, read> pos_hi: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> pos_lo: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> cell_of: array<u32>;
@group(0) @binding(5) var<storage, read> cell_start: array<u32>;
@group(0) @binding(6) var<storage, read_write> rows: array<vec4<f32>>;
@group(0) @binding(7) var<storage, read_write> counts: array<vec2<u32>>;
@group(0) @binding(8) var<uniform> win: vec4<u32>;

override WG: u32 = 64u;

@compute @workgroup_size(WG)
fn cells(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let p = (wid.y * cp.groups_x + wid.x) * WG + lid.x;
    if p >= cp.n {
        return;
    }
    let xh = pos_hi[p].xyz;
    let xl = pos_lo[p].xyz;
    let m = cp.m;
    let c = cell_of[p];
    let cz = c % m;
    let cy = (c / m) % m;
    let cx = c / (m * m);
    let z0 = select(cz - 1u, 0u, cz == 0u);
    let z1 = min(cz + 1u, m - 1u);
    // (Σ s_c·d, Σ w_c) and its compensation.
    var acc = vec4<f32>(0.0);
    var comp = vec4<f32>(0.0);
    var near = 0u;
    // Candidates in the runs before this one.
    var base = 0u;
    for (var k = 0u; k < 9u; k = k + 1u) {
        let ix = i32(cx) + i32(k / 3u) - 1;
        let iy = i32(cy) + i32(k % 3u) - 1;
        if ix < 0 || iy < 0 || ix >= i32(m) || iy >= i32(m) {
            continue;
        }
        let column = (u32(ix) * m + u32(iy)) * m;
        let a = cell_start[column + z0];
        let len = cell_start[column + z1 + 1u] - a;
        let j1 = min(win.y, base + len);
        for (var j = max(win.x, base); j < j1; j = j + 1u) {
            let q = a + (j - base);
            if q == p {
                continue;
            }
            let d = (xh - pos_hi[q].xyz) + (xl - pos_lo[q].xyz);
            let r2 = dot(d, d);
            if r2 >= cp.rc2 {
                continue;
            }
            near = near + 1u;
            let y = inverseSqrt(r2);
            var ws = pair_terms(r2, y, pot);
            if r2 > cp.rs2 {
                let sw = switch_terms(r2 * y, cp.sw);
                ws = vec2<f32>(ws.x * sw.x, ws.y * sw.x - cp.q * ws.x * sw.y * y);
            }
            neumaier_add(&acc, &comp, vec4<f32>(ws.y * d, ws.x));
        }
        base = base + len;
    }
    var out = acc + comp;
    if win.z == 1u {
        out = out + rows[p];
        near = near + counts[p].x;
    }
    rows[p] = out;
    counts[p] = vec2<u32>(near, base);
}
