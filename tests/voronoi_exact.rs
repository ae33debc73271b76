//! Exact Voronoi counts: the hull by exact predicates, only edges of positive length, and
//! degenerate vertices, against a brute-force Voronoi diagram.

use glam::{DQuat, DVec3};
use rand::{Rng, SeedableRng};
use std::collections::BTreeMap;
use unisphere::generate;
use unisphere::measure::voronoi::{self, DefectClusters, Voronoi};

/// Voronoi by brute force, independent of any triangulation: every triple's circumcentre
/// (both signs) that no point is nearer to than the triple is a Voronoi vertex; vertices
/// closer than 1e-9 are one; two cells are neighbours when two distinct vertices both lie on
/// their common boundary. Returns each point's neighbour count, the degrees > 3 of the
/// vertices, and the neighbour pairs.
fn brute_force(p: &[DVec3]) -> (Vec<usize>, BTreeMap<usize, usize>, Vec<(usize, usize)>) {
    let n = p.len();
    let mut vertices: Vec<(DVec3, Vec<usize>)> = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            for k in j + 1..n {
                let normal = (p[j] - p[i]).cross(p[k] - p[i]);
                if normal.length() < 1e-12 {
                    continue;
                }
                for c in [normal.normalize(), -normal.normalize()] {
                    let best = p.iter().map(|q| q.dot(c)).fold(f64::NEG_INFINITY, f64::max);
                    if c.dot(p[i]) < best - 1e-12 {
                        continue;
                    }
                    if vertices.iter().any(|(v, _)| v.distance(c) < 1e-9) {
                        continue;
                    }
                    let on: Vec<usize> = (0..n).filter(|&m| p[m].dot(c) >= best - 1e-12).collect();
                    vertices.push((c, on));
                }
            }
        }
    }
    let mut degree = vec![0; n];
    let mut pairs = Vec::new();
    for a in 0..n {
        for b in a + 1..n {
            let shared = vertices
                .iter()
                .filter(|(_, on)| on.contains(&a) && on.contains(&b))
                .count();
            if shared >= 2 {
                degree[a] += 1;
                degree[b] += 1;
                pairs.push((a, b));
            }
        }
    }
    let mut degenerate = BTreeMap::new();
    for (_, on) in &vertices {
        if on.len() > 3 {
            *degenerate.entry(on.len()).or_insert(0) += 1;
        }
    }
    (degree, degenerate, pairs)
}

/// The defect clusters by flood fill from each unvisited defect over the neighbour `pairs`.
fn flood_clusters(degree: &[usize], pairs: &[(usize, usize)]) -> DefectClusters {
    let n = degree.len();
    let mut next: Vec<Vec<usize>> = vec![Vec::new(); n];
    for &(a, b) in pairs {
        next[a].push(b);
        next[b].push(a);
    }
    let mut seen = vec![false; n];
    let mut out = DefectClusters::default();
    for start in (0..n).filter(|&i| degree[i] != 6) {
        if seen[start] {
            continue;
        }
        seen[start] = true;
        let (mut stack, mut size, mut charge) = (vec![start], 0, 0i64);
        while let Some(i) = stack.pop() {
            size += 1;
            charge += 6 - degree[i] as i64;
            for &j in &next[i] {
                if degree[j] != 6 && !seen[j] {
                    seen[j] = true;
                    stack.push(j);
                }
            }
        }
        out.count += 1;
        *out.by_charge.entry(charge).or_insert(0) += 1;
        *out.by_size.entry(size).or_insert(0) += 1;
        out.largest = out.largest.max(size);
    }
    out
}

fn check_against_brute_force(name: &str, pts: &[DVec3]) -> Voronoi {
    let v = voronoi::voronoi(pts).unwrap_or_else(|e| panic!("{name}: {e}"));
    let (degree, degenerate, pairs) = brute_force(pts);
    assert_eq!(v.degree, degree, "{name}");
    assert_eq!(v.degenerate_vertices, degenerate, "{name}");
    assert_eq!(v.clusters, flood_clusters(&degree, &pairs), "{name}");
    // Σ(6 − k)V_k = 12 + 2 Σ_v (deg v − 3): 12 exactly when no vertex is degenerate.
    let excess: i64 = degenerate
        .iter()
        .map(|(d, c)| 2 * (*d as i64 - 3) * *c as i64)
        .sum();
    assert_eq!(v.euler_sum, 12 + excess, "{name}");
    v
}

fn rotation(rng: &mut impl Rng) -> DQuat {
    let axis = DVec3::new(
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
    );
    DQuat::from_axis_angle(
        axis.normalize(),
        rng.random_range(0.0..std::f64::consts::TAU),
    )
}

fn cube() -> Vec<DVec3> {
    let mut c = Vec::new();
    for x in [-1.0, 1.0] {
        for y in [-1.0, 1.0] {
            for z in [-1.0, 1.0] {
                c.push(DVec3::new(x, y, z).normalize());
            }
        }
    }
    c
}

fn octahedron() -> Vec<DVec3> {
    vec![
        DVec3::X,
        -DVec3::X,
        DVec3::Y,
        -DVec3::Y,
        DVec3::Z,
        -DVec3::Z,
    ]
}

#[test]
fn the_cube_reported_v4_4_v5_4_but_its_cells_are_triangles() {
    let v = check_against_brute_force("cube", &cube());
    // Each vertex's cell is bounded by the centres of its three faces: three neighbours,
    // the cube-edge-adjacent vertices; the six face centres are vertices of degree 4.
    assert_eq!(v.counts, [(3, 8)].into());
    assert_eq!(v.degenerate_vertices, [(4, 6)].into());
    let c = cube();
    for i in 0..8 {
        let adjacent = (0..8)
            .filter(|&j| j != i && (c[i] - c[j]).length() < 1.2)
            .count();
        assert_eq!(v.degree[i], adjacent);
    }
    // Rotated (coordinates no longer exactly coplanar): the same cells.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    for _ in 0..50 {
        let q = rotation(&mut rng);
        let r: Vec<DVec3> = cube().iter().map(|&p| q * p).collect();
        let v = voronoi::voronoi(&r).unwrap();
        assert_eq!(v.counts, [(3, 8)].into());
        assert_eq!(v.degenerate_vertex_count, 6);
    }
}

#[test]
fn small_random_and_symmetric_sets_equal_the_brute_force_voronoi() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(42);
    let mut checked = 0;
    // Random sets, N = 4 … 24.
    for k in 0..3000 {
        let n = 4 + k % 21;
        let set = generate::random(n, 1000 + k as u64).unwrap();
        check_against_brute_force(&format!("random N={n} #{k}"), &set.points);
        checked += 1;
    }
    // Sets inside a cap (all in one hemisphere, or a smaller cap): the hull then has faces
    // whose plane passes near or beyond the centre.
    for k in 0..400 {
        let n = 4 + k % 17;
        let cap: f64 = [0.3, 1.0, 1.5, 1.57][k % 4];
        let pts: Vec<DVec3> = (0..n)
            .map(|_| {
                let z = rng.random_range(cap.cos()..1.0);
                let phi = rng.random_range(0.0..std::f64::consts::TAU);
                let s = (1.0 - z * z).sqrt();
                DVec3::new(s * phi.cos(), s * phi.sin(), z)
            })
            .collect();
        check_against_brute_force(&format!("cap {cap} N={n} #{k}"), &pts);
        checked += 1;
    }
    // Symmetric sets, exactly co-circular quadruples included, rotated and permuted, and
    // random subsets of them.
    let mut symmetric: Vec<(String, Vec<DVec3>)> = vec![
        ("cube".into(), cube()),
        ("octahedron".into(), octahedron()),
        (
            "square pyramid".into(),
            vec![DVec3::X, -DVec3::X, DVec3::Y, -DVec3::Y, DVec3::Z],
        ),
        ("cube+octahedron".into(), [cube(), octahedron()].concat()),
    ];
    for (m, n) in [(1, 0), (1, 1), (2, 0)] {
        symmetric.push((format!("LP({m},{n})"), generate::lp(m, n).unwrap().points));
    }
    symmetric.push((
        "HEALPix 1".into(),
        generate::healpix(1, false).unwrap().points,
    ));
    symmetric.push((
        "HEALPix 2".into(),
        generate::healpix(2, false).unwrap().points,
    ));
    for n in 2..=5 {
        symmetric.push((format!("PCS {n}"), generate::pcs(n).unwrap().points));
    }
    for (name, pts) in &symmetric {
        if pts.len() < 4 {
            continue;
        }
        let v0 = check_against_brute_force(name, pts);
        for t in 0..20 {
            let q = rotation(&mut rng);
            let mut order: Vec<usize> = (0..pts.len()).collect();
            for i in (1..order.len()).rev() {
                order.swap(i, rng.random_range(0..=i));
            }
            let moved: Vec<DVec3> = order.iter().map(|&i| q * pts[i]).collect();
            let v = check_against_brute_force(&format!("{name} moved #{t}"), &moved);
            assert_eq!(v.counts, v0.counts, "{name}");
            assert_eq!(v.degenerate_vertices, v0.degenerate_vertices, "{name}");
            // A random subset (at least 4 points, not all on one circle).
            if pts.len() > 6 {
                let keep = rng.random_range(5..=pts.len().min(24));
                let sub: Vec<DVec3> = moved[..keep].to_vec();
                if voronoi::voronoi(&sub).is_ok() {
                    check_against_brute_force(&format!("{name} subset {keep}"), &sub);
                }
            }
            checked += 1;
        }
    }
    assert!(checked > 3000, "{checked}");
}

/// The counts of one set, its points permuted and the sphere rotated.
fn invariant_counts(name: &str, pts: &[DVec3], seed: u64) -> Voronoi {
    let v0 = voronoi::voronoi(pts).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    for t in 0..6 {
        let q = rotation(&mut rng);
        let mut order: Vec<usize> = (0..pts.len()).collect();
        for i in (1..order.len()).rev() {
            order.swap(i, rng.random_range(0..=i));
        }
        let moved: Vec<DVec3> = order.iter().map(|&i| q * pts[i]).collect();
        let v = voronoi::voronoi(&moved).unwrap();
        assert_eq!(v.counts, v0.counts, "{name} #{t}");
        assert_eq!(v.degenerate_vertices, v0.degenerate_vertices, "{name} #{t}");
        // Each point keeps its count.
        for (k, &i) in order.iter().enumerate() {
            assert_eq!(v.degree[k], v0.degree[i], "{name} #{t} point {i}");
        }
    }
    v0
}

#[test]
fn healpix_and_pcs_counts_depended_on_tie_breaking() {
    let hp = generate::healpix(8, false).unwrap();
    let v = invariant_counts("HEALPix 8", &hp.points, 3);
    // The 58 exactly co-circular quadruples of HEALPix nside 8 are 58 vertices of degree 4.
    assert_eq!(v.degenerate_vertices, [(4, 58)].into());
    assert_eq!(v.euler_sum, 12 + 2 * 58);
    assert_eq!(v.counts.values().sum::<usize>(), 768);
    let nested = generate::healpix(8, true).unwrap();
    assert_eq!(voronoi::voronoi(&nested.points).unwrap().counts, v.counts);
    let pcs = generate::pcs(21).unwrap();
    let v = invariant_counts("PCS 21", &pcs.points, 4);
    assert!(v.degenerate_vertex_count > 0);
    let excess: i64 = v
        .degenerate_vertices
        .iter()
        .map(|(d, c)| 2 * (*d as i64 - 3) * *c as i64)
        .sum();
    assert_eq!(v.euler_sum, 12 + excess);
    // LP sets have none: 12 five-fold cells, the rest six-fold, whatever the orientation.
    for (m, n) in [(4, 2), (10, 0), (7, 7)] {
        let lp = generate::lp(m, n).unwrap();
        let v = invariant_counts("LP", &lp.points, 5);
        assert_eq!(
            v.counts,
            [(5, 12), (6, lp.len() - 12)].into(),
            "LP({m},{n})"
        );
        assert_eq!(v.degenerate_vertex_count, 0);
    }
}

#[test]
fn points_on_one_circle_are_an_error_not_a_panic() {
    let ring: Vec<DVec3> = (0..8)
        .map(|k| {
            let t = k as f64 * std::f64::consts::TAU / 8.0;
            DVec3::new(t.cos(), t.sin(), 0.0)
        })
        .collect();
    assert!(voronoi::voronoi(&ring).is_err());
    assert!(voronoi::voronoi(&ring[..3]).is_err());
}

#[test]
fn defect_clusters_add_up_to_the_defects_and_their_charge_to_twelve() {
    // Random sets at sizes the brute force cannot reach: the clusters partition the defects
    // and their charges add up to Σ(6 − k)V_k; the flood fill over the hull's faces agrees.
    for (n, seed) in [(500, 1), (3000, 2)] {
        let set = generate::random(n, seed).unwrap();
        let c = voronoi::cells(&set.points).unwrap();
        let v = &c.voronoi;
        let pairs: Vec<(usize, usize)> = c
            .triangles
            .iter()
            .flat_map(|t| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])])
            .map(|(a, b)| (a as usize, b as usize))
            .collect();
        assert_eq!(v.clusters, flood_clusters(&v.degree, &pairs), "random {n}");
        let sizes: usize = v.clusters.by_size.iter().map(|(s, k)| s * k).sum();
        let charge: i64 = v
            .clusters
            .by_charge
            .iter()
            .map(|(q, k)| q * *k as i64)
            .sum();
        assert_eq!(sizes, v.defects.len());
        assert_eq!(charge, v.euler_sum);
        assert_eq!(v.clusters.count, v.clusters.by_size.values().sum::<usize>());
        assert!(
            v.clusters.largest > 2,
            "random sets have long defect chains"
        );
    }
}
