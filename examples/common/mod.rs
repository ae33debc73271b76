//! What the far-field examples share.

/// `lp`: the LP set nearest n (the optimizer's starts); `random`: uniform (seed 7);
/// `clustered`: half uniform, half in a cap ([`unisphere::generate::clustered`], as the
/// far-field tests make it).
pub fn points(n: usize, set: &str) -> Vec<f64> {
    use unisphere::generate;
    match set {
        "lp" => {
            let (m, k) = generate::lp_nearest(n);
            generate::lp(m, k).unwrap().to_flat()
        }
        "random" => generate::random(n, 7).unwrap().to_flat(),
        "clustered" => generate::clustered(n, 11).unwrap().to_flat(),
        _ => panic!("{set}: lp, random or clustered"),
    }
}
