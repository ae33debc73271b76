//! Times the spatial index's users on LP(m,m) and a random set of the same N: the cluster
//! pair lists' build (rc = 5 r0, skin 0.5 r0), the first-peak pair search
//! (`smallest_pairs` for n* pairs), the f32 shift's closest pair, the preconditioner's
//! graph and a 900-pixel Voronoi raster; each with a checksum of its result, so two builds
//! can be compared bit for bit. Best of REPS, wall and CPU seconds (on a loaded machine
//! compare CPU seconds with `RAYON_NUM_THREADS=1`):
//!
//! `cargo run --release --example grid_bench -- REPS M1 M2 …`
use std::hash::{Hash, Hasher};
use std::time::Instant;
use unisphere::backend::clusters::ClusterList;
use unisphere::measure::distances;

/// The best wall and CPU seconds (this process, all threads) of `reps` calls of `f`, and its
/// last result.
fn best<T>(reps: usize, mut f: impl FnMut() -> T) -> ((f64, f64), T) {
    let mut out = None;
    let (mut wall, mut cpu) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..reps {
        let (t, c) = (Instant::now(), cpu_seconds());
        let r = f();
        wall = wall.min(t.elapsed().as_secs_f64());
        cpu = cpu.min(cpu_seconds() - c);
        out = Some(r);
    }
    ((wall, cpu), out.unwrap())
}

/// CPU seconds of this process, all threads.
fn cpu_seconds() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes the timespec it is given.
    unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

fn hash(f: impl FnOnce(&mut std::collections::hash_map::DefaultHasher)) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    f(&mut h);
    h.finish()
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let reps: usize = args[0].parse().expect("REPS");
    println!("set,n,what,wall_s,cpu_s,checksum");
    for m in args[1..].iter().map(|s| s.parse::<u32>().expect("M")) {
        let lp = unisphere::generate::lp(m, m).unwrap();
        let n = lp.len();
        let random = unisphere::generate::random(n, 7).unwrap();
        for (name, set) in [("lp", &lp), ("random", &random)] {
            let x = set.to_flat();
            let r0 = unisphere::potential::default_r0(n);
            let row = |what: &str, (wall, cpu): (f64, f64), c: u64| {
                println!("{name},{n},{what},{wall:.4},{cpu:.4},{c:016x}")
            };
            let (t, list) = best(reps, || {
                let mut l = ClusterList::new(5.0 * r0, 0.5 * r0);
                l.build(&x);
                l
            });
            let c = hash(|h| {
                for i in 0..list.clusters() {
                    list.partners(i).hash(h);
                }
            });
            row("cluster_lists", t, c);
            let need = distances::pairs_needed(n, 100);
            let (t, pairs) = best(reps, || distances::smallest_pairs(&set.points, need));
            let c = hash(|h| {
                for p in &pairs {
                    (p.0.to_bits(), p.1, p.2).hash(h)
                }
            });
            row("first_peak_pairs", t, c);
            let (t, d) = best(reps, || unisphere::backend::neighbours::min_distance(&x));
            row("min_distance", t, d.to_bits());
            let (t, lap) = best(reps, || {
                unisphere::optimize::precondition::Laplacian::new(&x, r0, 7.0)
            });
            let mut z = vec![0.0; x.len()];
            lap.solve(&x, &mut z);
            let c = hash(|h| z.iter().for_each(|v| v.to_bits().hash(h)));
            row("precondition_graph", t, c);
            let view = glam::DVec3::new(0.3, -0.5, 0.8);
            let (t, hemi) = best(reps, || {
                unisphere::report::plot::rasterise_hemisphere(&set.points, view, 900).unwrap()
            });
            let c = hash(|h| {
                for py in 0..900 {
                    for px in 0..900 {
                        hemi.cell(px, py).hash(h)
                    }
                }
            });
            row("voronoi_raster_900", t, c);
            let (t, pw) = best(reps, || distances::pairs_within(&set.points, 2.5 * r0));
            let c = hash(|h| {
                for p in &pw {
                    (p.0.to_bits(), p.1, p.2).hash(h)
                }
            });
            row("pairs_within_2.5r0(as listed)", t, c);
            let mut sorted = pw.clone();
            sorted.sort_by(|a, b| (a.1, a.2).cmp(&(b.1, b.2)));
            let c = hash(|h| {
                for p in &sorted {
                    (p.0.to_bits(), p.1, p.2).hash(h)
                }
            });
            row("pairs_within_2.5r0(as a set)", t, c);
        }
    }
}
