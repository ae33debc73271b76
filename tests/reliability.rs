//! The hostile cases of issue 12, each named after the bug it was: panics, size guards,
//! formats, the command line's gaps, and parsers fed garbage.

use crate::common;

use common::{bin, run, stderr, stdout, tmp};
use glam::DVec3;
use rand::{Rng, SeedableRng};
use std::f64::consts::PI;
use std::io::Write;
use std::process::Stdio;
use std::time::{Duration, Instant};
use unisphere::measure::{self, Options, Progress, Stage};
use unisphere::points::Format;
use unisphere::{backend, generate, optimize, PointSet};

fn write_csv(dir: &tempfile::TempDir, name: &str, pts: &[DVec3]) -> String {
    let path = tmp(dir, name);
    PointSet::from_directions(pts.iter().copied())
        .write(&path)
        .unwrap();
    path.to_str().unwrap().to_string()
}

fn square_pyramid() -> Vec<DVec3> {
    vec![DVec3::X, -DVec3::X, DVec3::Y, -DVec3::Y, DVec3::Z]
}

/// The polyhedra of the issue (unnormalized; callers normalize).
fn polyhedra() -> Vec<(&'static str, Vec<DVec3>)> {
    let phi = (1.0 + 5f64.sqrt()) / 2.0;
    let signs = [-1.0, 1.0];
    let mut cube = Vec::new();
    for x in signs {
        for y in signs {
            for z in signs {
                cube.push(DVec3::new(x, y, z));
            }
        }
    }
    let mut ico = Vec::new();
    for a in signs {
        for b in signs {
            ico.push(DVec3::new(0.0, a, b * phi));
            ico.push(DVec3::new(a, b * phi, 0.0));
            ico.push(DVec3::new(b * phi, 0.0, a));
        }
    }
    let mut dodeca = cube.clone();
    for a in signs {
        for b in signs {
            dodeca.push(DVec3::new(0.0, a / phi, b * phi));
            dodeca.push(DVec3::new(a / phi, b * phi, 0.0));
            dodeca.push(DVec3::new(b * phi, 0.0, a / phi));
        }
    }
    vec![
        (
            "tetrahedron",
            vec![
                DVec3::new(1.0, 1.0, 1.0),
                DVec3::new(1.0, -1.0, -1.0),
                DVec3::new(-1.0, 1.0, -1.0),
                DVec3::new(-1.0, -1.0, 1.0),
            ],
        ),
        (
            "octahedron",
            vec![
                DVec3::X,
                -DVec3::X,
                DVec3::Y,
                -DVec3::Y,
                DVec3::Z,
                -DVec3::Z,
            ],
        ),
        ("cube", cube),
        ("square pyramid", square_pyramid()),
        ("icosahedron", ico),
        ("dodecahedron", dodeca),
    ]
}

#[test]
fn measure_of_the_square_pyramid_panicked_in_the_first_peak() {
    let dir = tempfile::tempdir().unwrap();
    let f = write_csv(&dir, "pyr.csv", &square_pyramid());
    let o = run(&["measure", "-i", &f, "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    // 10 pairs: 8 edges of length √2, 2 diagonals of length 2; the first peak takes the
    // 3(N − 2) = 9 smallest: 8 × √2 and one 2.
    let mean = (8.0 * 2f64.sqrt() + 2.0) / 9.0;
    assert!((v["first_peak"]["mean"].as_f64().unwrap() - mean).abs() < 1e-15);
    assert_eq!(v["first_peak"]["max"].as_f64().unwrap(), 2.0);
    // Cells: the apex borders all four, each base point the apex and its two base
    // neighbours; the base square is one Voronoi vertex (−z) where four cells meet.
    assert_eq!(v["voronoi"]["counts"], serde_json::json!({"3": 4, "4": 1}));
    assert_eq!(v["voronoi"]["degenerate_vertex_count"], 1);
    assert_eq!(
        v["voronoi"]["degenerate_vertices"],
        serde_json::json!({"4": 1})
    );
    assert!(v["separation"]["R"].is_null());
}

#[test]
fn small_sets_and_polyhedra_never_panic_in_measure_optimize_or_run() {
    let mut sets: Vec<(String, PointSet)> = polyhedra()
        .into_iter()
        .map(|(name, p)| (name.to_string(), PointSet::from_directions(p)))
        .collect();
    for n in 4..=20 {
        sets.push((
            format!("random {n}"),
            generate::random(n, n as u64).unwrap(),
        ));
        sets.push((format!("spiral {n}"), generate::spiral(n).unwrap()));
        sets.push((format!("fibonacci {n}"), generate::fibonacci(n).unwrap()));
    }
    for (name, set) in &sets {
        for nu in [1, 5, 100] {
            let o = Options {
                nu,
                lmax: Some(8),
                caps: Some(50),
                riesz: Some(2.0),
                ..Options::default()
            };
            let r = measure::measure(set, &o).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(
                r.voronoi.counts.values().sum::<usize>(),
                set.len(),
                "{name}"
            );
        }
        let pot = unisphere::potential::Potential::new(
            unisphere::potential::Kind::Coulomb,
            None,
            None,
            set.len(),
        )
        .unwrap();
        for method in [optimize::Method::Lbfgs, optimize::Method::Gd] {
            let mut b = backend::make(backend::BackendKind::Reference, pot).unwrap();
            let opts = optimize::Options {
                method,
                max_steps: 2000,
                ..Default::default()
            };
            let out = optimize::optimize(set, b.as_mut(), &opts)
                .unwrap_or_else(|e| panic!("{name} {method:?}: {e}"));
            assert_eq!(out.points.len(), set.len());
        }
    }
    // The CLI on the smallest sizes, end to end.
    let dir = tempfile::tempdir().unwrap();
    for count in ["4", "5", "7", "13"] {
        let out = tmp(&dir, &format!("r{count}.csv"));
        let o = run(&[
            "run",
            "random",
            "--count",
            count,
            "-o",
            out.to_str().unwrap(),
            "-p",
            "coulomb",
            "-q",
        ]);
        assert!(o.status.success(), "{count}: {}", stderr(&o));
        let o = run(&["measure", "-i", out.to_str().unwrap()]);
        assert!(o.status.success(), "{count}: {}", stderr(&o));
    }
    for (name, p) in polyhedra() {
        let f = write_csv(&dir, "poly.csv", &p);
        let o = run(&["optimize", "-i", &f, "-p", "coulomb", "-q"]);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        let o = run(&["measure", "-i", &f]);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        assert!(!stderr(&o).contains("panicked"));
    }
}

#[test]
fn measure_into_a_closed_pipe_panicked_with_broken_pipe() {
    let dir = tempfile::tempdir().unwrap();
    let path = tmp(&dir, "lp.csv");
    generate::lp(3, 0).unwrap().write(&path).unwrap();
    // Like `| head -0`: the reading end is closed before anything is printed.
    let mut child = bin()
        .args(["measure", "-i", path.to_str().unwrap(), "--lmax", "20"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let err = stderr(&o);
    assert!(err.is_empty(), "not quiet: {err}");
    use std::os::unix::process::ExitStatusExt;
    assert!(
        o.status.success() || o.status.signal() == Some(libc::SIGPIPE),
        "{:?}",
        o.status
    );
}

/// Runs the binary and returns (exited with 0, stdout, stderr, the child's own CPU time in
/// seconds: user + system, from wait4), which a loaded machine or the other tests of this
/// binary do not stretch as they stretch the wall clock.
fn run_cpu_timed(args: &[&str]) -> (bool, String, String, f64) {
    use std::io::Read;
    let mut child = bin()
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("binary runs");
    let (out, err) = (child.stdout.take().unwrap(), child.stderr.take().unwrap());
    let read = |mut r: Box<dyn Read + Send>| {
        std::thread::spawn(move || {
            let mut s = String::new();
            r.read_to_string(&mut s).map(|_| s)
        })
    };
    let (out, err) = (read(Box::new(out)), read(Box::new(err)));
    let pid = child.id() as libc::pid_t;
    let (mut status, mut usage) = (0, unsafe { std::mem::zeroed::<libc::rusage>() });
    // SAFETY: waits for our own child, which `child` never waits for afterwards.
    assert_eq!(unsafe { libc::wait4(pid, &mut status, 0, &mut usage) }, pid);
    let (out, err) = (out.join().unwrap().unwrap(), err.join().unwrap().unwrap());
    let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    let cpu = secs(usage.ru_utime) + secs(usage.ru_stime);
    let ok = libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0;
    (ok, out, err, cpu)
}

/// Runs and asserts it is refused before any work (within a second of its own CPU time),
/// returning stderr.
fn refuses_fast(args: &[&str]) -> String {
    let (ok, _, err, cpu) = run_cpu_timed(args);
    assert!(!ok, "{args:?} was not refused");
    assert!(cpu < 1.0, "{args:?} took {cpu:.2} s of CPU time");
    err
}

#[test]
fn generate_lp_m_100000_was_oom_killed() {
    let err = refuses_fast(&["generate", "lp", "--m", "100000", "-o", "/tmp/never.csv"]);
    assert!(
        err.contains("100000000002 points") && err.contains("--max-memory"),
        "{err}"
    );
    // The limit is the flag's when given: 12 · 512² points fit 1 GiB, 12 · 4096² do not.
    let err = refuses_fast(&[
        "generate",
        "healpix",
        "--nside",
        "4096",
        "--max-memory",
        "1G",
    ]);
    assert!(
        err.contains("201326592 points") && err.contains("1.0 GiB"),
        "{err}"
    );
    let o = run(&["generate", "healpix", "--nside", "64", "--max-memory", "1G"]);
    assert!(o.status.success(), "{}", stderr(&o));
    // u32::MAX must be refused, not overflow.
    let err = refuses_fast(&["generate", "lp", "--m", "4294967295"]);
    assert!(err.contains("memory"), "{err}");
}

#[test]
fn generate_list_of_a_trillion_was_oom_killed() {
    // Within a second of its own CPU time: it computes the candidates, it builds no set.
    let (ok, out, err, cpu) = run_cpu_timed(&["generate", "--list", "1000000000000", "--json"]);
    assert!(cpu < 1.0, "{cpu:.2} s of CPU time");
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let target = 1_000_000_000_000u64;
    let c = v["candidates"].as_array().unwrap();
    // Each family's pair brackets the target, and each N is what its parameters give.
    for family in ["lp", "pcs", "healpix", "ieap"] {
        let ns: Vec<u64> = c
            .iter()
            .filter(|x| x["method"] == family)
            .map(|x| x["n"].as_u64().unwrap())
            .collect();
        assert_eq!(ns.len(), 2, "{family}: {ns:?}");
        assert!(ns[0] <= target && ns[1] > target, "{family}: {ns:?}");
    }
    for x in c.iter().filter(|x| x["method"] == "lp") {
        let p: Vec<u64> = x["params"]
            .as_str()
            .unwrap()
            .split_whitespace()
            .filter_map(|w| w.parse().ok())
            .collect();
        let (m, n) = (p[0], p[1]);
        assert_eq!(x["n"].as_u64().unwrap(), 10 * (m * m + m * n + n * n) + 2);
    }
    for x in c.iter().filter(|x| x["method"] == "healpix") {
        let k: u64 = x["params"].as_str().unwrap()[8..].trim().parse().unwrap();
        assert_eq!(x["n"].as_u64().unwrap(), 12 * k * k);
    }
    // Brute force over every LP size up to a smaller target agrees with the bracket.
    let target = 123_457usize;
    let mut all: Vec<usize> = (1..200u32)
        .flat_map(|m| (0..=m).map(move |n| generate::lp_count(m, n)))
        .collect();
    all.sort();
    let below = *all.iter().filter(|&&c| c <= target).max().unwrap();
    let above = *all.iter().filter(|&&c| c > target).min().unwrap();
    let lp: Vec<usize> = generate::candidates(target)
        .iter()
        .filter(|c| c.method == "lp")
        .map(|c| c.n)
        .collect();
    assert_eq!(lp, vec![below, above]);
}

/// A .npy header declaring `n` rows of float64 triples, the data a sparse hole: a guard that
/// reads the data first would find zero vectors, not the size.
fn sparse_npy(path: &std::path::Path, n: u64) {
    let dict = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': ({n}, 3), }}");
    let mut header = dict.into_bytes();
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(b' ');
    }
    header.push(b'\n');
    let mut f = std::fs::File::create(path).unwrap();
    f.write_all(b"\x93NUMPY\x01\x00").unwrap();
    f.write_all(&(header.len() as u16).to_le_bytes()).unwrap();
    f.write_all(&header).unwrap();
    let len = 10 + header.len() as u64 + n * 24;
    f.set_len(len).unwrap();
}

#[test]
fn optimize_of_ten_million_points_on_the_gpu_computed_the_start_energy_first() {
    let dir = tempfile::tempdir().unwrap();
    let path = tmp(&dir, "r10m.npy");
    sparse_npy(&path, 10_000_000);
    let p = path.to_str().unwrap();
    // (The memory limit lifted, so that the GPU's own limit is what refuses.)
    let err = refuses_fast(&[
        "optimize",
        "-i",
        p,
        "--backend",
        "gpu",
        "-q",
        "--max-memory",
        "1T",
    ]);
    assert!(
        err.contains("do not fit this GPU") && err.contains("at most") && err.contains("--backend"),
        "{err}"
    );
    let err = refuses_fast(&["optimize", "-i", p, "--max-memory", "2G", "-q"]);
    assert!(
        err.contains("10000000 points") && err.contains("--max-memory"),
        "{err}"
    );
    let err = refuses_fast(&["measure", "-i", p, "--max-memory", "2G"]);
    assert!(err.contains("--max-memory"), "{err}");
    // run checks the size from the generator's closed form, before generating.
    let err = refuses_fast(&[
        "run",
        "healpix",
        "--nside",
        "1000",
        "--backend",
        "gpu",
        "-q",
        "--max-memory",
        "1T",
    ]);
    assert!(err.contains("do not fit this GPU"), "{err}");
}

#[test]
fn error_messages_printed_the_path_twice() {
    let o = run(&["measure", "-i", "out.foo"]);
    let err = stderr(&o);
    assert_eq!(err.matches("out.foo").count(), 1, "{err}");
    assert!(err.contains("extension"), "{err}");
    let o = run(&["generate", "lp", "--m", "2", "-o", "out.foo"]);
    let err = stderr(&o);
    assert_eq!(err.matches("out.foo").count(), 1, "{err}");
}

#[test]
fn dat_files_were_silently_read_as_xyz() {
    let dir = tempfile::tempdir().unwrap();
    let path = tmp(&dir, "p.dat");
    std::fs::write(&path, "1 0 0\n0 1 0\n0 0 1\n-1 0 0\n").unwrap();
    let e = PointSet::read(&path).unwrap_err().to_string();
    assert!(e.contains(".dat") && e.contains(".xyz"), "{e}");
    // With the format given, it reads.
    let (set, _) = PointSet::read_as(&path, Some(Format::Xyz)).unwrap();
    assert_eq!(set.len(), 4);
    let o = run(&["measure", "-i", path.to_str().unwrap(), "--format", "xyz"]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn an_output_path_that_is_a_directory_got_unknown_extension() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let o = run(&["generate", "lp", "--m", "2", "-o", d]);
    let err = stderr(&o);
    assert!(
        !o.status.success() && err.contains("is a directory"),
        "{err}"
    );
    assert!(!err.contains("extension"), "{err}");
    // optimize refuses before it optimizes.
    let input = tmp(&dir, "in.csv");
    generate::random(50, 1).unwrap().write(&input).unwrap();
    let err = refuses_fast(&["optimize", "-i", input.to_str().unwrap(), "-o", d]);
    assert!(err.contains("is a directory"), "{err}");
    let e = generate::random(5, 1)
        .unwrap()
        .write(dir.path())
        .unwrap_err()
        .to_string();
    assert!(e.contains("is a directory"), "{e}");
}

#[test]
fn there_was_no_stdin_input() {
    let set = generate::random(100, 4).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let file = tmp(&dir, "p.csv");
    set.write(&file).unwrap();
    let text = std::fs::read(&file).unwrap();
    let via_stdin = |args: &[&str]| {
        let mut child = bin()
            .args(args)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // Feed stdin from a thread: a command that refuses its arguments exits
        // before reading, and its closed pipe (EPIPE) is not the test's failure.
        let mut stdin = child.stdin.take().unwrap();
        let text = text.clone();
        let feeder = std::thread::spawn(move || match stdin.write_all(&text) {
            Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => {}
            r => r.unwrap(),
        });
        let out = child.wait_with_output().unwrap();
        feeder.join().unwrap();
        out
    };
    let o = via_stdin(&["measure", "-i", "-", "--format", "csv", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let from_file = run(&["measure", "-i", file.to_str().unwrap(), "--json"]);
    assert_eq!(stdout(&o), stdout(&from_file));
    let o = via_stdin(&["measure", "-i", "-"]);
    assert!(
        !o.status.success() && stderr(&o).contains("format"),
        "{}",
        stderr(&o)
    );
    // optimize from stdin to stdout: a pipe end to end.
    let o = via_stdin(&[
        "optimize", "-i", "-", "--format", "csv", "-o", "-", "-p", "coulomb", "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (back, _) = PointSet::parse(&o.stdout, Format::Csv).unwrap();
    assert_eq!(back.len(), 100);
}

#[test]
fn molecular_xyz_was_rejected() {
    let dir = tempfile::tempdir().unwrap();
    // As the Cambridge Cluster Database writes them: count, comment, `symbol x y z`.
    let path = tmp(&dir, "LJ6.xyz");
    std::fs::write(
        &path,
        "6\nLJ6 octahedron, energy -12.712062\nLJ 1.0 0 0\nLJ -1 0 0\nLJ 0 1 0\n\
         LJ 0 -1 0\nLJ 0 0 1.0\nLJ 0 0 -1\n",
    )
    .unwrap();
    let (set, _) = PointSet::read(&path).unwrap();
    assert_eq!(set.points[4], DVec3::Z);
    assert_eq!(set.len(), 6);
    // Off-sphere clusters are normalized, as for any format.
    std::fs::write(&path, "4\n\nAr 2 2 2\nAr 2 -2 -2\nAr -2 2 -2\nAr -2 -2 2\n").unwrap();
    let (set, report) = PointSet::read(&path).unwrap();
    assert_eq!(report.normalized, 4);
    assert!((set.points[0] - DVec3::ONE / 3f64.sqrt()).length() < 1e-15);
    // Written and read back bit for bit; the 3-column form still is the .xyz default.
    let set = generate::random(64, 9).unwrap();
    let mol = tmp(&dir, "m.xyz");
    set.write_as(&mol, Some(Format::XyzMolecular)).unwrap();
    let text = std::fs::read_to_string(&mol).unwrap();
    assert!(text.starts_with("64\n") && text.lines().nth(2).unwrap().starts_with("X "));
    assert!(PointSet::read(&mol).unwrap().0 == set);
    let plain = tmp(&dir, "p.xyz");
    set.write(&plain).unwrap();
    let first = std::fs::read_to_string(&plain).unwrap();
    assert_eq!(first.lines().next().unwrap().split_whitespace().count(), 3);
    assert!(PointSet::read(&plain).unwrap().0 == set);
    // Bad counts say what is wrong.
    std::fs::write(&path, "5\ncomment\nH 1 0 0\nH 0 1 0\n").unwrap();
    let e = PointSet::read(&path).unwrap_err().to_string();
    assert!(e.contains("says 5 points") && e.contains("has 2"), "{e}");
    std::fs::write(&path, "1\nc\nH 1 0 0\nH 0 1 0\n").unwrap();
    let e = PointSet::read(&path).unwrap_err().to_string();
    assert!(e.contains("LJ6.xyz:4") && e.contains("frames"), "{e}");
    // The CLI writes it too.
    let out = tmp(&dir, "ico.xyz");
    let o = run(&[
        "generate",
        "lp",
        "--m",
        "1",
        "-o",
        out.to_str().unwrap(),
        "--output-format",
        "xyz-molecular",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::read_to_string(&out).unwrap().starts_with("12\n"));
}

#[test]
fn spherical_coordinates_follow_healpy() {
    let dir = tempfile::tempdir().unwrap();
    // healpy.pix2ang(1, 0) = (acos(2/3), π/4): HEALPix nside 1, pixel 0 in RING order.
    let hp = generate::healpix(1, false).unwrap();
    let path = tmp(&dir, "hp.csv");
    hp.write_as(&path, Some(Format::ThetaPhi)).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("theta,phi"));
    let first: Vec<f64> = lines
        .next()
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    assert!(
        (first[0] - (2.0f64 / 3.0).acos()).abs() < 1e-15,
        "{first:?}"
    );
    assert!((first[1] - PI / 4.0).abs() < 1e-15, "{first:?}");
    // φ in [0, 2π) as healpy returns it, and read back to the same vectors.
    let set = generate::random(500, 2).unwrap();
    for (format, header) in [(Format::ThetaPhi, "theta,phi"), (Format::LonLat, "lon,lat")] {
        set.write_as(&path, Some(format)).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.starts_with(header));
        if format == Format::ThetaPhi {
            for l in text.lines().skip(1) {
                let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
                assert!((0.0..=PI).contains(&v[0]) && (0.0..2.0 * PI).contains(&v[1]));
            }
        }
        // Trigonometry both ways: a few ulp, not bit for bit.
        let (back, _) = PointSet::read(&path).unwrap();
        for (a, b) in back.points.iter().zip(&set.points) {
            assert!(a.distance(*b) < 2e-15, "{format:?}: {a} vs {b}");
        }
    }
    // Closed forms: lon 90°, lat 0° is +y; lat 90° is +z; θ = π/2, φ = π is −x.
    std::fs::write(&path, "lon,lat\n90,0\n0,90\n").unwrap();
    let (s, _) = PointSet::read(&path).unwrap();
    assert!(s.points[0].distance(DVec3::Y) < 1e-16 && s.points[1].distance(DVec3::Z) < 1e-16);
    std::fs::write(
        &path,
        "theta,phi\n1.5707963267948966,3.141592653589793\n0,0\n",
    )
    .unwrap();
    let (s, _) = PointSet::read(&path).unwrap();
    assert!(s.points[0].distance(-DVec3::X) < 1e-15);
    // Degrees given as radians are caught.
    std::fs::write(&path, "theta,phi\n90,45\n").unwrap();
    let e = PointSet::read(&path).unwrap_err().to_string();
    assert!(e.contains("hp.csv:2") && e.contains("[0, π]"), "{e}");
}

#[test]
fn nu_0_and_caps_0_gave_nulls_and_negative_riesz_a_parse_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = tmp(&dir, "lp.csv");
    generate::lp(2, 0).unwrap().write(&path).unwrap();
    let p = path.to_str().unwrap();
    for (args, want) in [
        (vec!["--nu", "0"], "--nu must be ≥ 1, got 0"),
        (vec!["--caps", "0"], "--caps must be ≥ 1, got 0"),
        // s < 0 and s = 0 (the log energy) are measured since issue 22.
        (
            vec!["--riesz", "nan"],
            "--riesz must be a finite number (s < 0: Σ r^|s|; 0: the log energy), got NaN",
        ),
    ] {
        let mut a = vec!["measure", "-i", p];
        a.extend(&args);
        let o = run(&a);
        assert_eq!(o.status.code(), Some(1), "{args:?}");
        assert!(stderr(&o).contains(want), "{args:?}: {}", stderr(&o));
    }
}

#[test]
fn optimize_and_run_did_not_say_what_they_wrote() {
    let dir = tempfile::tempdir().unwrap();
    let out = tmp(&dir, "o.npy");
    let o = run(&[
        "run",
        "lp",
        "--m",
        "2",
        "-o",
        out.to_str().unwrap(),
        "-p",
        "v3",
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains(&format!("wrote 42 points to {}", out.display())),
        "{}",
        stderr(&o)
    );
    let again = tmp(&dir, "o2.json");
    let o = run(&[
        "optimize",
        "-i",
        out.to_str().unwrap(),
        "-o",
        again.to_str().unwrap(),
        "-q",
    ]);
    assert!(
        stderr(&o).contains(&format!("wrote 42 points to {}", again.display())),
        "{}",
        stderr(&o)
    );
}

#[derive(Default)]
struct Recorder {
    events: Vec<(Stage, u64, u64)>,
    stop_after_blocks: Option<usize>,
}

impl Progress for Recorder {
    fn on_progress(&mut self, stage: Stage, done: u64, total: u64) {
        self.events.push((stage, done, total));
    }
    fn stop_requested(&self) -> bool {
        self.stop_after_blocks.is_some_and(|k| {
            self.events
                .iter()
                .filter(|e| e.0 == Stage::Energies && e.1 > 0)
                .count()
                >= k
        })
    }
}

#[test]
fn a_long_measure_showed_no_progress() {
    let set = generate::random(3000, 8).unwrap();
    let o = Options {
        lmax: Some(4),
        caps: Some(10),
        ..Options::default()
    };
    let mut rec = Recorder::default();
    let report = measure::measure_observed(&set, &o, &mut rec).unwrap();
    let stages: Vec<Stage> = rec
        .events
        .iter()
        .filter(|e| e.1 == 0)
        .map(|e| e.0)
        .collect();
    assert_eq!(
        stages,
        [
            Stage::Pairs,
            Stage::Voronoi,
            Stage::Energies,
            Stage::Distances,
            Stage::StructureFactor,
            Stage::CapVariance
        ]
    );
    // The energies advance block by block to every pair, never backwards.
    let blocks: Vec<(u64, u64)> = rec
        .events
        .iter()
        .filter(|e| e.0 == Stage::Energies && e.1 > 0)
        .map(|e| (e.1, e.2))
        .collect();
    let pairs = 3000 * 2999 / 2;
    assert!(blocks.len() >= 32, "{}", blocks.len());
    assert!(blocks.windows(2).all(|w| w[0].0 < w[1].0));
    assert_eq!(*blocks.last().unwrap(), (pairs, pairs));
    // The blocked sum equals a plain one.
    let plain: f64 = {
        let mut e = 0.0;
        for i in 0..set.len() {
            for j in i + 1..set.len() {
                e += 1.0 / set.points[i].distance(set.points[j]);
            }
        }
        e
    };
    assert!((report.energy.coulomb.unwrap() - plain).abs() < 1e-9 * plain);
    // A stop request ends it with Interrupted, after the blocks already asked for.
    let mut rec = Recorder {
        stop_after_blocks: Some(3),
        ..Default::default()
    };
    let e = measure::measure_observed(&set, &o, &mut rec).unwrap_err();
    assert!(matches!(e, unisphere::Error::Interrupted), "{e}");
    let done = rec
        .events
        .iter()
        .filter(|e| e.0 == Stage::Energies && e.1 > 0)
        .count();
    assert_eq!(done, 3);
}

/// Random bytes, and valid files mutated: every parser returns an error or points, and
/// never panics.
#[test]
fn every_parser_survives_random_bytes_and_mutated_files() {
    let set = generate::random(20, 1).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mut valid: Vec<(Format, Vec<u8>)> = Vec::new();
    for (format, name) in [
        (Format::Csv, "a.csv"),
        (Format::ThetaPhi, "b.csv"),
        (Format::LonLat, "c.csv"),
        (Format::Xyz, "d.xyz"),
        (Format::XyzMolecular, "e.xyz"),
        (Format::Npy, "f.npy"),
        (Format::Json, "g.json"),
    ] {
        let path = tmp(&dir, name);
        set.write_as(&path, Some(format)).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        // The unmutated file reads back.
        assert_eq!(
            PointSet::parse(&bytes, format).unwrap().0.len(),
            20,
            "{format:?}"
        );
        valid.push((format, bytes));
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2026);
    let tokens: [&[u8]; 12] = [
        b",",
        b"\n",
        b" ",
        b"nan",
        b"-inf",
        b"1e308",
        b"99999999999999999999",
        b"x,y,z",
        b"theta,phi",
        b"[",
        b"\"points\"",
        b"\x93NUMPY",
    ];
    let (mut ok, mut err) = (0, 0);
    for round in 0..4000 {
        let (format, base) = &valid[round % valid.len()];
        let mut bytes = base.clone();
        match rng.random_range(0..6) {
            0 => {
                let len = rng.random_range(0..200);
                bytes = (0..len).map(|_| rng.random()).collect();
            }
            1 => {
                let cut = rng.random_range(0..=bytes.len());
                bytes.truncate(cut);
            }
            2 => {
                for _ in 0..rng.random_range(1..8) {
                    let i = rng.random_range(0..bytes.len());
                    bytes[i] = rng.random();
                }
            }
            3 => {
                let t = tokens[rng.random_range(0..tokens.len())];
                let i = rng.random_range(0..=bytes.len());
                bytes.splice(i..i, t.iter().copied());
            }
            4 => {
                let i = rng.random_range(0..bytes.len());
                let j = rng.random_range(i..=bytes.len().min(i + 40));
                bytes.drain(i..j);
            }
            _ => {
                // The npy header's shape or the molecular count made to lie.
                let text = String::from_utf8_lossy(&bytes).into_owned();
                bytes = text
                    .replacen("(20, 3)", "(4000000000000, 3)", 1)
                    .replacen("20\n", "1000000000000\n", 1)
                    .into_bytes();
            }
        }
        // Every format's parser gets every mutant, not only its own format's.
        for f in [*format, valid[rng.random_range(0..valid.len())].0] {
            match PointSet::parse(&bytes, f) {
                Ok(_) => ok += 1,
                Err((_, e)) => {
                    assert!(!e.to_string().is_empty());
                    err += 1;
                }
            }
        }
    }
    // Both outcomes happen: the mutations are neither all harmless nor all fatal.
    assert!(ok > 100 && err > 1000, "ok {ok}, err {err}");
}

#[test]
fn the_readme_never_said_how_to_put_unisphere_on_the_path() {
    let readme =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
    // Right after the two commands at the top: the code block closes, then the install line.
    let after_block = readme.split("```").nth(2).expect("a code block at the top");
    let first = after_block.lines().find(|l| !l.trim().is_empty()).unwrap();
    assert!(first.contains("cargo install --path ."), "{first}");
}

// ---------------------------------------------------------------------------------------
// Issue 21, the second round: one test per class, each on variants of its reproduction.

/// The points of a CSV text (as `generate` writes it).
fn parse_csv_text(text: &str) -> PointSet {
    PointSet::parse(text.as_bytes(), Format::Csv)
        .expect("a valid CSV point file")
        .0
}

/// Class 1: outputs that are not regular files (a device, a FIFO with a reader, a symlink,
/// /dev/fd/N from a shell's `>(…)` or `3>file`) are written in place or through to their
/// target, never replaced by a regular file.
#[test]
fn class1_outputs_that_are_not_regular_files_are_written_in_place_or_through() {
    use std::os::unix::fs::FileTypeExt;
    let dir = tempfile::tempdir().unwrap();
    // /dev/null stays the device.
    let o = run(&[
        "generate",
        "random",
        "--count",
        "300",
        "--seed",
        "4",
        "-o",
        "/dev/null",
        "--output-format",
        "csv",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let m = std::fs::metadata("/dev/null").unwrap();
    assert!(m.file_type().is_char_device(), "/dev/null was replaced");
    // /dev/full: a device whose writes fail says so, and stays a device; the points are
    // rescued in the working folder (a temporary one here, never the checkout).
    let o = bin()
        .current_dir(dir.path())
        .args([
            "generate",
            "random",
            "--count",
            "300",
            "-o",
            "/dev/full",
            "--output-format",
            "csv",
        ])
        .output()
        .unwrap();
    assert!(!o.status.success(), "writing to /dev/full cannot succeed");
    let rescued = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with("full.rescued-"))
        .count();
    assert_eq!(rescued, 1, "{}", stderr(&o));
    assert!(std::fs::metadata("/dev/full")
        .unwrap()
        .file_type()
        .is_char_device());

    // A FIFO with a reader: the reader gets every point, the FIFO stays a FIFO.
    let fifo = tmp(&dir, "pipe");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    // SAFETY: mkfifo on a fresh path in our temporary folder.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o644) }, 0);
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || std::fs::read_to_string(fifo).unwrap())
    };
    let o = run(&[
        "generate",
        "spiral",
        "--count",
        "500",
        "-o",
        fifo.to_str().unwrap(),
        "--output-format",
        "csv",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let got = parse_csv_text(&reader.join().unwrap());
    assert_eq!(
        got,
        generate::spiral(500).unwrap(),
        "the reader got other points"
    );
    assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo());

    // A symlink: the target is written (replaced atomically), the link kept; a relative
    // dangling link creates its target; `optimize` as well as `generate`.
    let target = tmp(&dir, "target.csv");
    std::fs::write(&target, "old content\n").unwrap();
    let link = tmp(&dir, "link.csv");
    std::os::unix::fs::symlink(&target, &link).unwrap();
    let o = run(&[
        "generate",
        "fibonacci",
        "--count",
        "200",
        "-o",
        link.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    assert_eq!(
        PointSet::read(&target).unwrap().0,
        generate::fibonacci(200).unwrap()
    );
    std::fs::create_dir(dir.path().join("sub")).unwrap();
    let dangling = tmp(&dir, "dangling.npy");
    std::os::unix::fs::symlink("sub/made.npy", &dangling).unwrap();
    let start = write_csv(&dir, "start.csv", &generate::spiral(60).unwrap().points);
    let o = run(&[
        "optimize",
        "-i",
        &start,
        "-o",
        dangling.to_str().unwrap(),
        "-q",
        "--max-steps",
        "5",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::symlink_metadata(&dangling)
        .unwrap()
        .file_type()
        .is_symlink());
    assert_eq!(
        PointSet::read(&dir.path().join("sub/made.npy"))
            .unwrap()
            .0
            .len(),
        60
    );

    // /dev/fd/N: a shell's process substitution and a redirected descriptor.
    let exe = env!("CARGO_BIN_EXE_unisphere");
    let sub = tmp(&dir, "sub.csv");
    let fd3 = tmp(&dir, "fd3.csv");
    let script = format!(
        "'{exe}' generate spiral --count 120 --output-format csv -o >(cat > '{}') && \
         '{exe}' generate random --count 80 --seed 9 --output-format csv -o /dev/fd/3 3>'{}'; \
         s=$?; wait; exit $s",
        sub.display(),
        fd3.display()
    );
    let o = std::process::Command::new("bash")
        .args(["-c", &script])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    // The substitution's cat may finish just after bash: give it a moment.
    let t = Instant::now();
    while PointSet::read(&sub).map(|s| s.0.len()).ok() != Some(120) && t.elapsed().as_secs() < 10 {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert_eq!(
        PointSet::read(&sub).unwrap().0,
        generate::spiral(120).unwrap()
    );
    assert_eq!(
        PointSet::read(&fd3).unwrap().0,
        generate::random(80, 9).unwrap()
    );
}

/// Class 2: an output that cannot be written is refused before any work (-o, --trace),
/// and one that fails at the end loses nothing: the points go to a rescue file whose path
/// is printed, and the other outputs are still written.
#[test]
fn class2_finished_work_survives_an_output_that_cannot_be_written() {
    let dir = tempfile::tempdir().unwrap();
    let start = write_csv(&dir, "s.csv", &generate::spiral(80).unwrap().points);
    let good = tmp(&dir, "good.npy");
    let trace = tmp(&dir, "trace.csv");
    // /proc takes no new files, even from root: refused at once, before the run.
    for (out, tr) in [
        ("/proc/o.npy", trace.to_str().unwrap()),
        (good.to_str().unwrap(), "/proc/t.csv"),
    ] {
        let t = Instant::now();
        let o = run(&["optimize", "-i", &start, "-o", out, "--trace", tr, "-q"]);
        let err = stderr(&o);
        assert!(!o.status.success(), "{err}");
        assert!(err.contains("cannot be written"), "{err}");
        assert!(err.contains("/proc/"), "{err}");
        assert!(!good.exists() && !trace.exists(), "nothing may be written");
        assert!(t.elapsed() < Duration::from_secs(20));
    }
    // `run` and `generate` check -o before generating as well.
    let o = run(&["run", "spiral", "--count", "50", "-o", "/proc/x.csv", "-q"]);
    assert!(!o.status.success() && stderr(&o).contains("cannot be written"));

    // A write that fails only at the end (/dev/full opens fine): the points are rescued in
    // the working folder, the trace is still written, and the exit code says it failed.
    let o = bin()
        .current_dir(dir.path())
        .args([
            "optimize",
            "-i",
            &start,
            "-o",
            "/dev/full",
            "--output-format",
            "npy",
            "--trace",
            trace.to_str().unwrap(),
            "-q",
            "--max-steps",
            "50",
        ])
        .output()
        .unwrap();
    let err = stderr(&o);
    assert!(!o.status.success(), "{err}");
    let rescued: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.to_string_lossy().contains(".rescued-"))
        .collect();
    assert_eq!(rescued.len(), 1, "{err}");
    let name = rescued[0].file_name().unwrap().to_str().unwrap();
    assert!(err.contains(name), "the rescue file is not named: {err}");
    let (pts, _) = PointSet::read(&rescued[0]).unwrap();
    assert_eq!(pts.len(), 80);
    // They are the run's result: the same as a run written normally.
    let o = run(&[
        "optimize",
        "-i",
        &start,
        "-o",
        good.to_str().unwrap(),
        "-q",
        "--max-steps",
        "50",
    ]);
    assert!(o.status.success());
    assert_eq!(pts, PointSet::read(&good).unwrap().0);
    let trace_text = std::fs::read_to_string(&trace).unwrap();
    assert!(trace_text.starts_with("step,energy"), "{trace_text}");
}

/// A small sweep into `table` with extra flags; returns the output.
fn sweep_lp(table: &std::path::Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "sweep",
        "lp",
        "--mn",
        "3:2",
        "-p",
        "v3",
        "-a",
        "5",
        "-q",
        "-j",
        "1",
        "-o",
        table.to_str().unwrap(),
    ];
    args.extend(extra);
    run(&args)
}

/// Class 3: a resume with a setting that changes the row (--gtol, --max-steps, --nu) is
/// refused and names the setting, or with --rerun-stale reruns those rows, which then
/// equal a fresh table's.
#[test]
fn class3_resume_refuses_or_reruns_rows_made_with_other_settings() {
    let dir = tempfile::tempdir().unwrap();
    for (first, flag) in [
        (vec!["--gtol", "1e-3"], "--gtol"),
        (vec!["--max-steps", "3"], "--max-steps"),
        (vec!["--nu", "40"], "--nu"),
    ] {
        let t = tmp(&dir, &format!("h{}.csv", flag.trim_start_matches('-')));
        let o = sweep_lp(&t, &first);
        assert!(o.status.success(), "{}", stderr(&o));
        // The same command resumes: nothing to run.
        let o = sweep_lp(&t, &first);
        assert!(o.status.success() && stderr(&o).contains("1 of 1 cases already done"));
        // Without the setting: refused, naming it; the table is untouched.
        let before = std::fs::read_to_string(&t).unwrap();
        let o = sweep_lp(&t, &[]);
        let err = stderr(&o);
        assert!(!o.status.success(), "{flag}: {err}");
        assert!(err.contains(flag) && err.contains("--rerun-stale"), "{err}");
        assert_eq!(std::fs::read_to_string(&t).unwrap(), before);
        // --rerun-stale: the row is made again with the defaults, as a fresh table's.
        let o = sweep_lp(&t, &["--rerun-stale"]);
        assert!(o.status.success(), "{}", stderr(&o));
        let rows = unisphere::experiments::table::read(&t).unwrap();
        let fresh_path = tmp(&dir, &format!("fresh{}.csv", flag.trim_start_matches('-')));
        assert!(sweep_lp(&fresh_path, &[]).status.success());
        let fresh = unisphere::experiments::table::read(&fresh_path).unwrap();
        assert_eq!(rows.len(), 1);
        assert_eq!(
            unisphere::experiments::sweep::Row {
                seconds: 0.0,
                ..rows[0].clone()
            },
            unisphere::experiments::sweep::Row {
                seconds: 0.0,
                ..fresh[0].clone()
            }
        );
        assert_eq!(rows[0].gtol, optimize::DEFAULT_GTOL);
        assert_eq!((rows[0].max_steps, rows[0].nu), (10_000, 100));
    }
}

/// Class 4: two sweeps on one table: the second refuses at once while the first holds the
/// table's lock, and every case is in the table once.
#[test]
fn class4_two_sweeps_on_one_table_never_duplicate_rows() {
    let dir = tempfile::tempdir().unwrap();
    let t = tmp(&dir, "t.csv");
    let ts = t.to_str().unwrap();
    let args = [
        "sweep",
        "lp",
        "--mn",
        "4:3,4:4,5:4",
        "-p",
        "v3,v2",
        "-a",
        "4,6",
        "-q",
        "-j",
        "1",
        "-o",
        ts,
    ];
    let mut first = bin().args(args).stderr(Stdio::piped()).spawn().unwrap();
    // Once the first has opened the table (its header is there), start the second.
    let t0 = Instant::now();
    while !std::fs::read_to_string(&t).is_ok_and(|s| s.starts_with("family,")) {
        assert!(t0.elapsed() < Duration::from_secs(60));
        std::thread::sleep(Duration::from_millis(5));
    }
    let second = run(&args);
    let still_running = first.try_wait().unwrap().is_none();
    let status = first.wait().unwrap();
    assert!(status.success());
    if still_running {
        let err = stderr(&second);
        assert!(!second.status.success(), "{err}");
        assert!(err.contains("in use by another sweep"), "{err}");
    }
    let rows = unisphere::experiments::table::read(&t).unwrap();
    let keys: std::collections::HashSet<String> = rows.iter().map(|r| r.key()).collect();
    assert_eq!(rows.len(), 12, "every case once");
    assert_eq!(keys.len(), rows.len(), "a case is in the table twice");
    // The lock ends with its sweep: a third run resumes and finds everything done.
    let o = run(&args);
    assert!(o.status.success() && stderr(&o).contains("12 of 12 cases already done"));
}

/// Σ_{i<j} (u/r)^α e^(−βr) by brute force in logarithms: exp(L) · Σ exp(l_ij − L), L the
/// largest l_ij = α ln(u/r) − βr (independent of the library's evaluation).
fn log_sum_energy(pts: &[DVec3], u: f64, alpha: f64, beta: f64) -> f64 {
    let mut l = Vec::new();
    for i in 0..pts.len() {
        for j in i + 1..pts.len() {
            let r = pts[i].distance(pts[j]);
            l.push(alpha * (u / r).ln() - beta * r);
        }
    }
    let big = l.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let s: f64 = l.iter().map(|v| (v - big).exp()).sum();
    big.exp() * s
}

/// Class 5: large α. Energies a f64 can hold are computed (library measure, every f64
/// backend, the CLI's measure and run), for V3 and V4, integer and fractional α, on
/// several sets, and the optimizer lowers them.
#[test]
fn class5_large_alpha_energies_are_finite_where_the_sum_is() {
    use unisphere::potential::{Kind, Potential};
    let lp = generate::lp(5, 5).unwrap();
    let sp = generate::spiral(300).unwrap();
    for (set, kind, alpha) in [
        (&lp, Kind::V3, 1000.0),
        (&lp, Kind::V3, 320.0),
        (&sp, Kind::V3, 513.5),
        (&sp, Kind::V4, 700.0),
        (&lp, Kind::V4, 1200.0),
    ] {
        let pot = Potential::new(kind, Some(alpha), None, set.len()).unwrap();
        let beta = pot.beta();
        let exact = log_sum_energy(&set.points, pot.r0, alpha, beta);
        assert!(
            exact.is_finite() && exact > 1e30,
            "{kind} α={alpha}: {exact}"
        );
        let (e, _) = measure::energy::energy_and_min_distance(&pot, &set.points);
        assert!(
            ((e - exact) / exact).abs() < 1e-9,
            "{kind} α={alpha}: measure {e:e} vs {exact:e}"
        );
        let x = set.to_flat();
        for kind_b in [
            backend::BackendKind::Reference,
            backend::BackendKind::CpuF64Simd,
        ] {
            let mut b = backend::make(kind_b, pot).unwrap();
            let mut g = vec![0.0; x.len()];
            let eb = b.energy_grad(&x, &mut g).unwrap();
            assert!(
                ((eb - exact) / exact).abs() < 1e-9 && g.iter().all(|v| v.is_finite()),
                "{kind} α={alpha} {}: {eb:e} vs {exact:e}",
                kind_b.name()
            );
        }
    }
    // The reproduction and a variant through the command line: run optimizes, and the
    // energies it reports are the brute-force ones of its own output.
    let dir = tempfile::tempdir().unwrap();
    for (alpha, m) in [("1000", "5"), ("450", "4")] {
        let out = tmp(&dir, &format!("a{alpha}.npy"));
        let o = run(&[
            "run",
            "lp",
            "--m",
            m,
            "--n",
            m,
            "-p",
            "v3",
            "-a",
            alpha,
            "--max-steps",
            "30",
            "--json",
            "-q",
            "-o",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "α = {alpha}: {}", stderr(&o));
        let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
        let (e, e0) = (
            v["energy"].as_f64().unwrap(),
            v["energy_start"].as_f64().unwrap(),
        );
        let pts = PointSet::read(&out).unwrap().0;
        let a: f64 = alpha.parse().unwrap();
        let r0 = unisphere::potential::default_r0(pts.len());
        let exact = log_sum_energy(&pts.points, r0, a, 0.0);
        assert!(((e - exact) / exact).abs() < 1e-9, "{e:e} vs {exact:e}");
        assert!(
            e < e0 && e0.is_finite(),
            "α = {alpha}: {e:e} ≥ start {e0:e}"
        );
        let o = run(&[
            "measure",
            "-i",
            out.to_str().unwrap(),
            "-p",
            "v3",
            "-a",
            alpha,
            "--json",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
        let em = v["energy"]["potential"].as_f64().unwrap_or(f64::NAN);
        assert!(
            ((em - exact) / exact).abs() < 1e-9,
            "measure: {em:e} vs {exact:e}"
        );
    }
}

/// Class 8: messages that name the cause (the CLI items; Python's are in python/tests).
#[test]
fn class8_messages_name_the_cause() {
    let dir = tempfile::tempdir().unwrap();
    // A UTF-8 BOM before the header (CSV and whitespace XYZ).
    let bom = tmp(&dir, "bom.csv");
    std::fs::write(&bom, "\u{feff}x,y,z\n1,0,0\n0,1,0\n0,0,1\n-1,0,0\n").unwrap();
    assert_eq!(PointSet::read(&bom).unwrap().0.len(), 4);
    let bomx = tmp(&dir, "bom.xyz");
    std::fs::write(&bomx, "\u{feff}1 0 0\n0 1 0\n0 0 1\n").unwrap();
    assert_eq!(PointSet::read(&bomx).unwrap().0.len(), 3);
    // float16 and int32 .npy: the dtype is named, not a size.
    for (descr, item) in [("<f2", 2usize), ("<i4", 4)] {
        let header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': (20, 3), }}");
        let mut h = header.into_bytes();
        while (10 + h.len() + 1) % 64 != 0 {
            h.push(b' ');
        }
        h.push(b'\n');
        let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
        bytes.extend((h.len() as u16).to_le_bytes());
        bytes.extend(h);
        bytes.extend(vec![0u8; 60 * item]);
        let p = tmp(&dir, &format!("h{item}.npy"));
        std::fs::write(&p, bytes).unwrap();
        let e = PointSet::read(&p).unwrap_err().to_string();
        assert!(e.contains(descr) && e.contains("not supported"), "{e}");
    }
    // An empty (0, 3) .npy: optimize names the file.
    let empty = tmp(&dir, "empty.npy");
    PointSet::default().write(&empty).ok();
    if !empty.exists() {
        let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
        let mut h = b"{'descr': '<f8', 'fortran_order': False, 'shape': (0, 3), }".to_vec();
        while (10 + h.len() + 1) % 64 != 0 {
            h.push(b' ');
        }
        h.push(b'\n');
        bytes.extend((h.len() as u16).to_le_bytes());
        bytes.extend(h);
        std::fs::write(&empty, bytes).unwrap();
    }
    let o = run(&["optimize", "-i", empty.to_str().unwrap(), "-q"]);
    let err = stderr(&o);
    assert!(
        !o.status.success() && err.contains("empty.npy") && !err.contains("r0 ="),
        "{err}"
    );
    // JSON whose n disagrees with its points.
    let js = tmp(&dir, "n.json");
    std::fs::write(
        &js,
        r#"{"n": 5, "points": [[1,0,0],[0,1,0],[0,0,1],[-1,0,0]]}"#,
    )
    .unwrap();
    let e = PointSet::read(&js).unwrap_err().to_string();
    assert!(e.contains("\"n\" says 5") && e.contains("holds 4"), "{e}");
    // fit on a table with a column missing names the column, and no advice to write.
    let t = tmp(&dir, "t.csv");
    assert!(sweep_lp(&t, &[]).status.success());
    let text = std::fs::read_to_string(&t).unwrap();
    let cut: Vec<String> = text
        .lines()
        .map(|l| l.split(',').filter(|_| true).collect::<Vec<_>>())
        .map(|f| {
            let mut f = f;
            f.remove(15); // energy... whichever: the 16th column
            f.join(",")
        })
        .collect();
    let removed = unisphere::experiments::table::COLUMNS[15];
    std::fs::write(&t, cut.join("\n") + "\n").unwrap();
    let o = run(&["fit", "-i", t.to_str().unwrap()]);
    let err = stderr(&o);
    assert!(!o.status.success() && err.contains(removed), "{err}");
    assert!(!err.contains("write to a new file"), "{err}");
    // paper --out FILE.
    let file = tmp(&dir, "afile");
    std::fs::write(&file, "x").unwrap();
    let o = run(&["paper", "--out", file.to_str().unwrap(), "-q"]);
    let err = stderr(&o);
    assert!(
        !o.status.success() && err.contains("is a file, not a folder"),
        "{err}"
    );
    assert!(!err.contains("os error 20): Not a directory"), "{err}");
    // WGPU_BACKEND with a bad value is named.
    let o = bin()
        .env("WGPU_BACKEND", "garbage")
        .arg("devices")
        .output()
        .unwrap();
    assert!(
        stderr(&o).contains("WGPU_BACKEND=\"garbage\""),
        "{}",
        stderr(&o)
    );
    // --restarts beyond reason is refused before work.
    let start = write_csv(&dir, "s.csv", &generate::spiral(40).unwrap().points);
    let o = run(&["optimize", "-i", &start, "--restarts", "1000000000", "-q"]);
    assert!(!o.status.success() && stderr(&o).contains("--restarts must be between"));
    // The "not converged" hint does not suggest the method already in use.
    let o = run(&["optimize", "-i", &start, "--max-steps", "1", "-q"]);
    let err = stderr(&o);
    assert!(
        err.contains("raise --max-steps") && !err.contains("use --method lbfgs"),
        "{err}"
    );
    let o = run(&[
        "optimize",
        "-i",
        &start,
        "--max-steps",
        "1",
        "--method",
        "gd",
        "-q",
    ]);
    assert!(stderr(&o).contains("use --method lbfgs"));
    // A start on a saddle (points on one great circle: zero gradient) says it may be one.
    let circle: Vec<DVec3> = (0..24)
        .map(|k| {
            let t = 2.0 * PI * k as f64 / 24.0;
            DVec3::new(t.cos(), t.sin(), 0.0)
        })
        .collect();
    let c = write_csv(&dir, "circle.csv", &circle);
    // measure on a great circle: distances and energies, and why Voronoi is skipped.
    let o = run(&["measure", "-i", &c, "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert!(v["voronoi"]["skipped"]
        .as_str()
        .unwrap()
        .contains("great circle"));
    let chord = 2.0 * (PI / 24.0).sin();
    let dmin = v["energy"]["min_distance"].as_f64().unwrap();
    assert!((dmin - chord).abs() < 1e-12, "{v}");
    assert!(v["energy"]["coulomb"].as_f64().unwrap().is_finite());
    let o = run(&["optimize", "-i", &c, "-q"]);
    let err = stderr(&o);
    assert!(
        o.status.success() && err.contains("may be a saddle") && err.contains("--hessian"),
        "{err}"
    );
}

/// Class 9: merging an incomplete set of shards names the missing cases and their shard
/// and fails unless --allow-missing; K may be $SLURM_ARRAY_TASK_COUNT; --jobs follows
/// SLURM_CPUS_PER_TASK.
#[test]
fn class9_merge_names_missing_cases_and_slurm_settings_are_taken() {
    let dir = tempfile::tempdir().unwrap();
    let grid = [
        "sweep", "lp", "--mn", "2:1,3:2", "-p", "v3", "-a", "3,6", "-q",
    ];
    let part = |i: usize| tmp(&dir, &format!("part-{i}.csv"));
    for i in [1, 2] {
        let p = part(i);
        let shard = format!("{i}/$SLURM_ARRAY_TASK_COUNT");
        let mut args = grid.to_vec();
        args.extend(["--shard", &shard, "-o", p.to_str().unwrap()]);
        let o = bin()
            .args(&args)
            .env("SLURM_ARRAY_TASK_COUNT", "3")
            .env("SLURM_CPUS_PER_TASK", "1")
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(stderr(&o).contains("--jobs 1: from SLURM_CPUS_PER_TASK=1"));
    }
    let all = tmp(&dir, "all.csv");
    let merge = |extra: &[&str]| {
        let mut a = vec![
            "sweep".to_string(),
            "merge".into(),
            part(1).display().to_string(),
            part(2).display().to_string(),
            "-o".into(),
            all.display().to_string(),
        ];
        a.extend(extra.iter().map(|s| s.to_string()));
        bin().args(&a).output().unwrap()
    };
    // 4 cases, shard 3/3 holds case #2 only.
    let o = merge(&[]);
    let err = stderr(&o);
    assert!(!o.status.success(), "{err}");
    assert!(
        err.contains("1 of 4 cases") && err.contains("#2 (shard 3/3)"),
        "{err}"
    );
    assert!(!all.exists());
    let o = merge(&["--allow-missing"]);
    assert!(o.status.success() && stderr(&o).contains("#2 (shard 3/3)"));
    assert_eq!(unisphere::experiments::table::read(&all).unwrap().len(), 3);
    // With the last shard the merge is whole, and equals one unsharded run.
    let p3 = part(3);
    let mut args = grid.to_vec();
    args.extend(["--shard", "3/3", "-o", p3.to_str().unwrap()]);
    assert!(run(&args).status.success());
    let mut a: Vec<String> = vec!["sweep".into(), "merge".into()];
    a.extend((1..=3).map(|i| part(i).display().to_string()));
    a.extend(["-o".into(), all.display().to_string()]);
    let o = bin().args(&a).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let merged = unisphere::experiments::table::read(&all).unwrap();
    let single = tmp(&dir, "single.csv");
    let mut args = grid.to_vec();
    args.extend(["-o", single.to_str().unwrap()]);
    assert!(run(&args).status.success());
    let one = unisphere::experiments::table::read(&single).unwrap();
    assert_eq!(merged.len(), 4);
    let strip = |r: &unisphere::experiments::sweep::Row| unisphere::experiments::sweep::Row {
        seconds: 0.0,
        ..r.clone()
    };
    let mut one_sorted = one.clone();
    unisphere::experiments::table::sort(&mut one_sorted);
    assert_eq!(
        merged.iter().map(strip).collect::<Vec<_>>(),
        one_sorted.iter().map(strip).collect::<Vec<_>>()
    );
}

/// Class 7: a run that will take long says so: before it starts, that all pairs at this N
/// are slow and (for a short-ranged potential only) that --cutoff auto is the far faster
/// choice; after its first step, the time per step and to the step limit.
#[test]
fn class7_long_runs_say_how_long_and_name_the_faster_choice() {
    use std::io::{BufRead, BufReader};
    let dir = tempfile::tempdir().unwrap();
    let input = tmp(&dir, "r50k.npy");
    generate::random(50_000, 2).unwrap().write(&input).unwrap();
    for (pot, alpha, short) in [("v3", "7", true), ("v1", "2", false)] {
        let mut child = bin()
            .args([
                "optimize",
                "-i",
                input.to_str().unwrap(),
                "-p",
                pot,
                "-a",
                alpha,
                "-q",
                "--backend",
                "cpu-f64-simd",
                "-o",
                tmp(&dir, "o.npy").to_str().unwrap(),
            ])
            .stderr(Stdio::piped())
            .stdout(Stdio::null())
            .spawn()
            .unwrap();
        let mut lines = Vec::new();
        let mut reader = BufReader::new(child.stderr.take().unwrap());
        let t = Instant::now();
        let mut line = String::new();
        while reader.read_line(&mut line).unwrap() > 0 {
            lines.push(std::mem::take(&mut line));
            if lines.last().unwrap().contains("per step (") || t.elapsed().as_secs() > 120 {
                break;
            }
        }
        // SAFETY: kill(2) on our own child.
        unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
        let _ = child.wait();
        let text = lines.concat();
        assert!(
            text.contains("N = 50000") && text.contains("all pairs"),
            "{text}"
        );
        assert_eq!(text.contains("--cutoff auto"), short, "{pot}: {text}");
        let est = lines
            .iter()
            .find(|l| l.contains("per step ("))
            .expect("no estimate");
        // "note: 2.1 s per step …: up to 5.8 h to --max-steps 10000": the two agree.
        let secs = |s: &str| -> f64 {
            let mut it = s.split_whitespace();
            let v: f64 = it.next().unwrap().parse().unwrap();
            v * match it.next().unwrap() {
                "ms" => 1e-3,
                "s" => 1.0,
                "min" => 60.0,
                "h" => 3600.0,
                _ => 86400.0,
            }
        };
        let head = est.split(" per step").next().unwrap();
        let toks: Vec<&str> = head.split_whitespace().collect();
        let per = secs(&toks[toks.len() - 2..].join(" "));
        let left = secs(est.split("up to ").nth(1).unwrap());
        assert!(per > 0.0 && est.contains("--max-steps 10000"), "{est}");
        eprintln!("{pot}: {est}");
        assert!((left / (per * 9999.0) - 1.0).abs() < 0.1, "{est}");
    }
}

/// ‖a − b‖/‖b‖ computed on b's scale (large-α gradients reach 1e199: their squares overflow).
fn rel_err_scaled(a: &[f64], b: &[f64]) -> f64 {
    let m = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let a: Vec<f64> = a.iter().map(|v| v / m).collect();
    let b: Vec<f64> = b.iter().map(|v| v / m).collect();
    common::rel_err(&a, &b)
}

/// LP(m, n) with every point moved by a seeded random tangent step of up to `jitter`·r0:
/// seeded random inputs whose closest pairs are not the lattice's.
fn jittered_lp(m: u32, n: u32, jitter: f64, seed: u64) -> PointSet {
    let mut set = generate::lp(m, n).unwrap();
    let r0 = unisphere::potential::default_r0(set.len());
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    for p in set.points.iter_mut() {
        let d = DVec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        *p = (*p + jitter * r0 * d).normalize();
    }
    set
}

/// The large-α sets: (name, set, potential, α). Every energy is finite in f64 (checked
/// against the log-sum brute force) and far outside f32's range.
fn large_alpha_cases() -> Vec<(String, PointSet, unisphere::potential::Kind, f64)> {
    use unisphere::potential::Kind;
    let lp = generate::lp(5, 5).unwrap();
    let sp = generate::spiral(300).unwrap();
    let j1 = jittered_lp(6, 5, 0.1, 21);
    let j2 = jittered_lp(5, 4, 0.15, 5);
    let random = generate::random(300, 17).unwrap();
    vec![
        ("lp(5,5)".into(), lp.clone(), Kind::V3, 1000.0),
        ("lp(5,5)".into(), lp.clone(), Kind::V3, 320.0),
        ("spiral(300)".into(), sp.clone(), Kind::V4, 700.0),
        ("spiral(300)".into(), sp, Kind::V3, 513.5),
        ("jittered lp(6,5)".into(), j1.clone(), Kind::V3, 320.0),
        ("jittered lp(6,5)".into(), j1, Kind::V3, 1000.0),
        ("jittered lp(5,4)".into(), j2.clone(), Kind::V4, 700.0),
        // Riesz s = 250 (V1): r^−250 itself, no r0 to scale by.
        ("lp(5,5)".into(), lp, Kind::V1, 250.0),
        // Integer α, whose kernels multiply: random points have close pairs, so that
        // (r0/r)^α passes f32's range far below α = 64.
        ("random(300)".into(), random.clone(), Kind::V3, 40.0),
        ("random(300)".into(), random.clone(), Kind::V3, 64.0),
        ("random(300)".into(), random, Kind::V4, 48.0),
    ]
}

/// Class 5 on the f32 kernels: the cpu kernel and the GPU's all-pairs and cutoff shaders
/// (lavapipe) give the f64 energy and gradient at α = 320…1200, and at integer α = 40–64 on
/// random points, where (r0/r)^α leaves f32's range, to f32's resolution at that α (a pair
/// term carries ~α·1e-7), without the cpu kernel's f64 fallback.
#[test]
fn class5_large_alpha_on_the_f32_kernels() {
    use backend::gpu::{cutoff::GpuCutoff, GpuBackend, GpuOptions};
    use backend::Backend;
    use unisphere::potential::Potential;
    let gpu_opts = GpuOptions::default();
    for (name, set, kind, alpha) in large_alpha_cases() {
        let pot = Potential::new(kind, Some(alpha), None, set.len()).unwrap();
        let u = if kind == unisphere::potential::Kind::V1 {
            1.0
        } else {
            pot.r0
        };
        let exact = log_sum_energy(&set.points, u, alpha, pot.beta());
        assert!(
            exact.is_finite() && exact > 1e40,
            "{name} {kind} α={alpha}: {exact:e}"
        );
        let x = set.to_flat();
        let mut g_ref = vec![0.0; x.len()];
        let e_ref = backend::reference::CpuF64Scalar::new(pot)
            .energy_grad(&x, &mut g_ref)
            .unwrap();
        assert!(((e_ref - exact) / exact).abs() < 1e-9, "{name}: reference");
        // f32 pair terms: the probe test's per-term bound, (2 + α + βr)·3e-7, twice.
        let tol = (2.0 + alpha + 2.0) * 6e-7;
        let check = |what: &str, e: f64, g: &[f64]| {
            let (de, dg) = (((e - e_ref) / e_ref).abs(), rel_err_scaled(g, &g_ref));
            assert!(
                de < tol && dg < tol,
                "{name} {kind} α={alpha} {what}: energy {e:e} vs {e_ref:e} ({de:.1e}), \
                 gradient {dg:.1e} (tolerance {tol:.1e})"
            );
        };
        let mut cpu = backend::cpu_f32::CpuF32::new(pot);
        let mut g = vec![0.0; x.len()];
        let e = cpu.energy_grad(&x, &mut g).unwrap();
        check("cpu", e, &g);
        assert_eq!(
            cpu.f64_fallbacks(),
            0,
            "{name}: the cpu kernel fell back to f64"
        );
        let mut gpu = GpuBackend::new(pot, &gpu_opts).unwrap();
        let e = gpu.energy_grad(&x, &mut g).unwrap();
        check("gpu", e, &g);
        // Cutoff past the diameter: every pair, so the same energy (no tail).
        let mut gc = GpuCutoff::new(pot, 2.5, 0.0, &gpu_opts).unwrap();
        let e = gc.energy_grad(&x, &mut g).unwrap();
        check("gpu-cutoff", e, &g);
    }
}

/// Class 5 through the optimizer on f32: `cpu` and `gpu` runs at α = 320 and 1000 work
/// (their f32 phase on the shifted terms, the polish in f64): they converge (gtol met in
/// f64), lower the energy, and report the brute-force energy of their own output. (Large α
/// has many minima close together: an f32 phase may settle in another one than an f64
/// run, so the minima are not compared.)
#[test]
fn class5_large_alpha_f32_runs_reach_a_minimum() {
    use backend::BackendKind;
    use unisphere::potential::{Kind, Potential};
    for (set, alpha) in [
        (jittered_lp(3, 2, 0.1, 8), 320.0),
        (jittered_lp(3, 3, 0.1, 3), 1000.0),
    ] {
        let pot = Potential::new(Kind::V3, Some(alpha), None, set.len()).unwrap();
        let e_start = log_sum_energy(&set.points, pot.r0, alpha, 0.0);
        let opts = optimize::Options {
            max_steps: 20_000,
            ..Default::default()
        };
        for kind in [BackendKind::Cpu, BackendKind::Gpu] {
            let mut b = backend::make(kind, pot).unwrap();
            let t = Instant::now();
            let out = optimize::optimize(&set, b.as_mut(), &opts).unwrap();
            eprintln!(
                "N={} α={alpha} {}: {:?} after {} steps ({:?}), E {:e} from {e_start:e}",
                set.len(),
                kind.name(),
                out.reason,
                out.steps,
                t.elapsed(),
                out.energy
            );
            assert_eq!(
                out.reason,
                optimize::StopReason::Converged,
                "{} α={alpha}",
                kind.name()
            );
            let exact = log_sum_energy(&out.points.points, pot.r0, alpha, 0.0);
            // A run that met gtol in f32 reports the f32 energy (to ~α·1e-7), a polished one
            // the f64 energy.
            let last = out.phases.last().unwrap().precision;
            let tol = if last == backend::Precision::F32 {
                (4.0 + alpha) * 6e-7
            } else {
                1e-9
            };
            assert!(
                ((out.energy - exact) / exact).abs() < tol,
                "{} α={alpha}: reported {:e}, brute force {exact:e}; phases {:?}",
                kind.name(),
                out.energy,
                out.phases
            );
            assert!(out.energy < e_start / 10.0);
        }
    }
}

/// Class 5, cpu-f64-simd's sum: energies between ~1e158 and 1e308 whose terms (unit/r)^α
/// were V·(unit/r0)^α and overflowed (LP(8, 6): r0/unit = 0.79; spiral(300): 0.88).
#[test]
fn class5_cpu_f64_simd_sums_energies_past_1e158() {
    use backend::Backend;
    use unisphere::potential::{Kind, Potential};
    let lp = generate::lp(8, 6).unwrap();
    let sp = generate::spiral(300).unwrap();
    for (set, kind, alpha) in [
        (&lp, Kind::V3, 1300.0),
        (&lp, Kind::V3, 1600.0),
        (&sp, Kind::V3, 1000.0),
        (&sp, Kind::V4, 1050.0),
    ] {
        let pot = Potential::new(kind, Some(alpha), None, set.len()).unwrap();
        let exact = log_sum_energy(&set.points, pot.r0, alpha, pot.beta());
        assert!(
            exact > 1e158 && exact.is_finite(),
            "{kind} α={alpha}: {exact:e}"
        );
        let x = set.to_flat();
        let mut b = backend::cpu_f64_simd::CpuF64Simd::new(pot);
        let mut g = vec![0.0; x.len()];
        let e = b.energy_grad(&x, &mut g).unwrap();
        let mut g_ref = vec![0.0; x.len()];
        backend::reference::CpuF64Scalar::new(pot)
            .energy_grad(&x, &mut g_ref)
            .unwrap();
        assert!(
            ((e - exact) / exact).abs() < 1e-9,
            "{kind} α={alpha}: {e:e} vs {exact:e}"
        );
        assert!(
            rel_err_scaled(&g, &g_ref) < 1e-9,
            "{kind} α={alpha}: gradient"
        );
    }
}

/// The `.rescued-` files in `dir`.
fn rescued_in(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.to_string_lossy().contains(".rescued-"))
        .collect()
}

/// Class 2 for `generate`, `plot` and `paper`: outputs checked before any work (a place
/// that takes no file is refused at once, nothing written), and a write that fails only at
/// the end (a symlink to /dev/full opens fine) leaves the result in a rescue file that the
/// error names, the other outputs still written, exit code 1.
#[test]
fn class2_generate_plot_and_paper_outputs_are_checked_and_rescued() {
    let dir = tempfile::tempdir().unwrap();
    let pts = write_csv(&dir, "p.csv", &generate::spiral(200).unwrap().points);
    // Refused before any work.
    for args in [
        vec!["generate", "random", "--count", "1000", "-o", "/proc/g.csv"],
        vec!["plot", "voronoi", "-i", &pts, "-o", "/proc/v.png"],
        vec!["plot", "distances", "-i", &pts, "-o", "/proc/d.svg"],
        vec!["paper", "--out", "/proc/paper-out", "-q"],
    ] {
        let t = Instant::now();
        let o = run(&args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(
            err.contains("/proc/") && err.contains("choose another place"),
            "{args:?}: {err}"
        );
        assert!(
            t.elapsed() < Duration::from_secs(5),
            "{args:?}: not refused at once"
        );
    }
    // `plot distances` checks its sibling outputs too: a missing folder for none of them,
    // but a sibling that cannot be written (a directory in its place).
    let d = tmp(&dir, "d.png");
    std::fs::create_dir(tmp(&dir, "d-types.png")).unwrap();
    let o = run(&["plot", "distances", "-i", &pts, "-o", d.to_str().unwrap()]);
    assert!(
        !o.status.success() && stderr(&o).contains("d-types.png"),
        "{}",
        stderr(&o)
    );
    assert!(!d.exists(), "nothing drawn before the check");

    // Failing at the end: generate.
    let full = tmp(&dir, "full.csv");
    std::os::unix::fs::symlink("/dev/full", &full).unwrap();
    let o = bin()
        .current_dir(dir.path())
        .args(["generate", "random", "--count", "500", "--seed", "4", "-o"])
        .arg(&full)
        .output()
        .unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let r = rescued_in(dir.path());
    assert_eq!(r.len(), 1, "{err}");
    let name = r[0].file_name().unwrap().to_str().unwrap().to_string();
    assert!(name.starts_with("full.rescued-") && name.ends_with(".csv"));
    assert!(err.contains(&name), "the rescue file is not named: {err}");
    let (got, _) = PointSet::read(&r[0]).unwrap();
    assert!(
        got == generate::random(500, 4).unwrap(),
        "the rescued points are the result"
    );
    std::fs::remove_file(&r[0]).unwrap();

    // plot distances: the first figure rescued, its two siblings written where they belong.
    let fig = tmp(&dir, "fig.svg");
    std::os::unix::fs::symlink("/dev/full", &fig).unwrap();
    let o = bin()
        .current_dir(dir.path())
        .args(["plot", "distances", "-i", &pts, "-o"])
        .arg(&fig)
        .output()
        .unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let r = rescued_in(dir.path());
    assert_eq!(r.len(), 1, "{err}");
    let name = r[0].file_name().unwrap().to_str().unwrap().to_string();
    assert!(
        name.starts_with("fig.rescued-") && name.ends_with(".svg") && err.contains(&name),
        "{err}"
    );
    let svg = std::fs::read_to_string(&r[0]).unwrap();
    assert!(
        svg.starts_with("<svg") || svg.contains("<svg"),
        "a whole figure"
    );
    for sib in ["fig-types.svg", "fig-random.svg"] {
        assert!(
            std::fs::read_to_string(tmp(&dir, sib))
                .unwrap()
                .contains("</svg>"),
            "{sib}"
        );
    }
    std::fs::remove_file(&r[0]).unwrap();

    // paper: data.json fails at the end; the sweep tables are kept and the error says so.
    let out = tmp(&dir, "paper");
    std::fs::create_dir(&out).unwrap();
    std::os::unix::fs::symlink("/dev/full", out.join("data.json")).unwrap();
    let o = run(&[
        "paper",
        "--out",
        out.to_str().unwrap(),
        "--scale",
        "test",
        "-q",
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("data.json") && err.contains("rerun the same command"),
        "{err}"
    );
    let tables: Vec<_> = std::fs::read_dir(out.join("tables")).unwrap().collect();
    assert!(!tables.is_empty(), "the sweep tables are kept");
    assert!(
        !out.join("index.md").exists(),
        "nothing after the failed write"
    );
}
