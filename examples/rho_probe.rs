use unisphere::backend::clusters::ClusterList;
fn main() {
    let m: u32 = std::env::args().nth(1).unwrap().parse().unwrap();
    let set = unisphere::generate::lp(m, m).unwrap();
    let x = set.to_flat();
    let n = set.len();
    let r0 = (16.0 * std::f64::consts::PI / 12f64.sqrt() / n as f64).sqrt();
    let mut l = ClusterList::new(15.0 * r0, r0);
    l.build(&x);
    let o = l.order();
    let mut rho: Vec<f64> = (0..n.div_ceil(8))
        .map(|c| {
            let idx: Vec<usize> = (c * 8..((c + 1) * 8).min(n))
                .map(|p| o[p] as usize)
                .collect();
            let mut cen = [0.0; 3];
            for &i in &idx {
                for k in 0..3 {
                    cen[k] += x[3 * i + k] / idx.len() as f64;
                }
            }
            idx.iter()
                .map(|&i| ((0..3).map(|k| (x[3 * i + k] - cen[k]).powi(2)).sum::<f64>()).sqrt())
                .fold(0.0, f64::max)
                / r0
        })
        .collect();
    rho.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let q = |f: f64| rho[((rho.len() - 1) as f64 * f) as usize];
    println!(
        "N={n} rho/r0: p50 {:.2} p90 {:.2} p99 {:.2} p99.9 {:.2} max {:.2}",
        q(0.5),
        q(0.9),
        q(0.99),
        q(0.999),
        q(1.0)
    );
}
