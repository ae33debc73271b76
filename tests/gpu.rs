//! The GPU backend on a real Vulkan driver (Mesa lavapipe in CI) against the f64 reference.

use crate::common;

use common::{first_peak_std_over_mean, rel_err, run, stderr};
use unisphere::backend::gpu::{self, context::wgsl, GpuBackend, GpuOptions};
use unisphere::backend::{make, reference, Backend, BackendKind};
use unisphere::generate;
use unisphere::measure::energy::energy_and_min_distance;
use unisphere::optimize::{optimize, Method, Options, StopReason};
use unisphere::potential::{Kind, Potential};

const KINDS: [Kind; 4] = [Kind::V1, Kind::V2, Kind::V3, Kind::V4];

/// naga parses and validates every module as the device will compile it; no GPU needed.
#[test]
fn shaders_are_valid_wgsl() {
    for (name, src) in wgsl::modules() {
        let module = naga::front::wgsl::parse_str(&src)
            .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(&src)));
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::all(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("{name}: {e:?}"));
    }
}

/// potential.wgsl and src/potential.rs define the same V and dV/dr.
#[test]
fn wgsl_potential_equals_rust_potential() {
    let rs: Vec<f32> = (1..=200).map(|k| 0.01 * k as f32).collect();
    for kind in KINDS {
        for alpha in [1.0, 2.5, 6.0, 7.0, 12.0] {
            let pot = Potential::new(kind, Some(alpha), None, 1000).unwrap();
            let got = gpu::probe_potential(&pot, &rs, &GpuOptions::default()).unwrap();
            let beta = if matches!(kind, Kind::V2 | Kind::V4) {
                1.0 / pot.r0
            } else {
                0.0
            };
            for (&r, (v, dv)) in rs.iter().zip(got) {
                let (v_ref, dv_ref) = pot.value_slope(r as f64);
                // f32 rounding, amplified by the power (α) and by the exponent's argument (βr).
                let tol = (2.0 + alpha + beta * r as f64) * 3e-7;
                assert!(
                    ((v - v_ref) / v_ref).abs() < tol,
                    "{kind} α={alpha} r={r}: V {v} vs {v_ref}"
                );
                assert!(
                    ((dv - dv_ref) / dv_ref).abs() < tol,
                    "{kind} α={alpha} r={r}: V' {dv} vs {dv_ref}"
                );
            }
        }
    }
}

fn compare(set: &unisphere::PointSet, gpu: &mut dyn Backend, pot: Potential) -> (f64, f64) {
    let x = set.to_flat();
    let (mut g_ref, mut g) = (vec![0.0; x.len()], vec![0.0; x.len()]);
    let e_ref = reference::CpuF64Scalar::new(pot)
        .energy_grad(&x, &mut g_ref)
        .unwrap();
    let e = gpu.energy_grad(&x, &mut g).unwrap();
    (rel_err(&g, &g_ref), ((e - e_ref) / e_ref).abs())
}

/// Gradients to 1e-5 and energies to 1e-6 (relative) against cpu-f64, for every potential,
/// α ∈ {1, 2.5, 7, 12}, N ∈ {12, 100, 1000, 2053} (not multiples of the workgroup, so the last
/// tile of j-points is partial), seeded random and LP inputs. Large N: the next test.
#[test]
fn gpu_matches_cpu_f64() {
    let mut sets: Vec<_> = [12usize, 100, 1000, 2053]
        .iter()
        .map(|&n| generate::random(n, n as u64 + 5).unwrap())
        .collect();
    sets.push(generate::lp(3, 2).unwrap());
    sets.push(generate::lp(9, 4).unwrap());
    for set in &sets {
        for kind in KINDS {
            for alpha in [1.0, 2.5, 7.0, 12.0] {
                let pot = Potential::new(kind, Some(alpha), None, set.len()).unwrap();
                let mut g = GpuBackend::new(pot, &GpuOptions::default()).unwrap();
                let (ge, ee) = compare(set, &mut g, pot);
                assert!(
                    ge <= 1e-5 && ee <= 1e-6,
                    "N={} {kind} α={alpha}: grad {ge:.2e} energy {ee:.2e}",
                    set.len()
                );
            }
        }
    }
}

/// At large N f32 summation error shows: one evaluation against cpu-f64 rows on 256
/// sampled points. N = 262 144 on a hardware GPU; on a software adapter (lavapipe, CI)
/// N = 17 000: past one j-chunk (16 384 columns), so each row is summed over two dispatches,
/// and its 2.9·10⁸ pair terms take half a minute there (32 768 took two minutes).
#[test]
fn gpu_large_n_matches_sampled_reference_rows() {
    let n = if common::software_gpu() {
        17_000
    } else {
        262_144
    };
    let set = generate::random(n, 77).unwrap();
    let x = set.to_flat();
    let pot = Potential::new(Kind::V3, Some(7.0), None, n).unwrap();
    let mut g = GpuBackend::new(pot, &GpuOptions::default()).unwrap();
    let mut grad = vec![0.0; x.len()];
    g.energy_grad(&x, &mut grad).unwrap();
    let err = common::sampled_row_error(&pot, &set, &grad);
    assert!(err <= 1e-5, "sampled gradient error {err:.2e}");
}

/// A whole optimization on the GPU (GD on the device, and L-BFGS driven from the host)
/// reaches cpu-f64's minimum, converged to gtol: energy to 1e-9, first-peak STD/mean to 2e-5.
#[test]
fn gpu_optimization_reaches_the_reference_minimum() {
    for (m, n) in [(2, 1), (3, 2)] {
        let set = generate::lp(m, n).unwrap();
        for (kind, alpha) in [(Kind::Coulomb, 1.0), (Kind::V3, 7.0)] {
            let pot = Potential::new(kind, Some(alpha), None, set.len()).unwrap();
            let opts = Options {
                max_steps: 20_000,
                ..Default::default()
            };
            let mut r = make(BackendKind::Reference, pot).unwrap();
            let ref_out = optimize(&set, r.as_mut(), &opts).unwrap();
            let (e_ref, _) = energy_and_min_distance(&pot, &ref_out.points.points);
            let peak_ref = first_peak_std_over_mean(&ref_out.points);
            for method in [Method::Gd, Method::Lbfgs] {
                let mut g = GpuBackend::new(pot, &GpuOptions::default()).unwrap();
                let out = optimize(
                    &set,
                    &mut g,
                    &Options {
                        method,
                        ..opts.clone()
                    },
                )
                .unwrap();
                // The f32 device phase, then the f64 polish on the host: converged for real.
                assert_eq!(
                    out.reason,
                    StopReason::Converged,
                    "LP({m},{n}) {kind} {method:?}: {:?}",
                    out.phases
                );
                assert!(out.grad <= 1e-6);
                let (e, _) = energy_and_min_distance(&pot, &out.points.points);
                let peak = first_peak_std_over_mean(&out.points);
                assert!(
                    ((e - e_ref) / e_ref).abs() < 1e-9,
                    "LP({m},{n}) {kind} {method:?}: {e} vs {e_ref}"
                );
                assert!(
                    (peak - peak_ref).abs() < 2e-5,
                    "LP({m},{n}) {kind} {method:?}: STD/mean {peak} vs {peak_ref}"
                );
            }
        }
    }
}

/// GD on the device reads back 16 bytes per trial step, and the point set once at the end
/// (the device phase alone: no f64 polish, whose error probe reads one gradient back).
#[test]
fn device_gd_does_not_read_points_back_per_step() {
    let set = generate::lp(5, 5).unwrap();
    let pot = Potential::new(Kind::V3, Some(7.0), None, set.len()).unwrap();
    let mut g = GpuBackend::new(pot, &GpuOptions::default()).unwrap();
    let out = optimize(
        &set,
        &mut g,
        &Options {
            method: Method::Gd,
            max_steps: 30,
            gtol: 0.0,
            polish: false,
            ..Default::default()
        },
    )
    .unwrap();
    let t = g.transfers();
    let n = set.len() as u64;
    // The points go up once (hi and lo); each trial step after the first evaluation writes
    // only its 16-byte StepParams.
    let trials = out.evaluations as u64 - 1;
    assert_eq!(t.uploads as u64, 2 + trials, "{t:?}");
    assert_eq!(t.upload_bytes, 32 * n + 16 * trials, "{t:?}");
    // One reduction per evaluation, then hi and lo of the final points.
    assert_eq!(t.readbacks, out.evaluations + 2, "{t:?}");
    assert_eq!(
        t.readback_bytes,
        16 * out.evaluations as u64 + 32 * n,
        "{t:?}"
    );
    assert!(out.steps >= 10);
}

#[test]
fn too_many_points_fail_before_any_work() {
    let pot = Potential::new(Kind::V3, Some(7.0), None, 1000).unwrap();
    let g = GpuBackend::new(pot, &GpuOptions::default()).unwrap();
    let max = g.info().max_points as usize;
    assert!(g.check_fits(max).is_ok());
    let e = g.check_fits(max + 1).unwrap_err().to_string();
    assert!(e.contains("do not fit") && e.contains("cpu backend"), "{e}");
}

#[test]
fn gpu_errors_are_clear_and_do_not_hang() {
    // An adapter that does not exist.
    let o = run(&[
        "run",
        "lp",
        "--m",
        "2",
        "-p",
        "coulomb",
        "--backend",
        "gpu",
        "--adapter",
        "no-such-gpu",
        "-q",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("no GPU adapter named like `no-such-gpu`"),
        "{}",
        stderr(&o)
    );
    // No Vulkan driver at all: the message names the package to install.
    let o = common::bin()
        .args([
            "run",
            "lp",
            "--m",
            "2",
            "-p",
            "coulomb",
            "--backend",
            "gpu",
            "-q",
        ])
        .env("VK_ICD_FILENAMES", "/nonexistent.json")
        .env("VK_DRIVER_FILES", "/nonexistent.json")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("mesa-vulkan-drivers"), "{}", stderr(&o));
    // `auto` without a hardware GPU falls back to the CPU.
    let o = run(&["run", "lp", "--m", "2", "-p", "coulomb", "--json", "-q"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let backend = v["backend"].as_str().unwrap();
    assert!(
        backend.starts_with("cpu") || !backend.contains("llvmpipe"),
        "{backend}"
    );
    // (The poll timeout, UNISPHERE_GPU_TIMEOUT, cannot be tested deterministically here:
    // lavapipe sometimes finishes a submission before the first poll.)
}

/// `bench --json`: one row per backend and N with the documented keys, CPU and GPU side by side.
#[test]
fn bench_json_has_the_documented_keys() {
    let o = run(&[
        "bench",
        "--backends",
        "cpu-f64,cpu,gpu",
        "--n",
        "300,700",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let rows = v["results"].as_array().unwrap();
    assert_eq!(rows.len(), 6);
    for r in rows {
        for key in [
            "backend",
            "device",
            "n",
            "potential",
            "alpha",
            "pairs_per_second",
            "seconds_per_eval",
            "precision",
        ] {
            assert!(r.get(key).is_some(), "missing {key} in {r}");
        }
        let (n, s) = (
            r["n"].as_f64().unwrap(),
            r["seconds_per_eval"].as_f64().unwrap(),
        );
        let pps = r["pairs_per_second"].as_f64().unwrap();
        assert!(s > 0.0 && ((pps - n * (n - 1.0) / 2.0 / s) / pps).abs() < 1e-9);
    }
    let backends: Vec<&str> = rows
        .iter()
        .map(|r| r["backend"].as_str().unwrap())
        .collect();
    // `cpu-f64` is the reference's old name: accepted, and reported by its name.
    assert_eq!(
        backends,
        ["reference", "reference", "cpu", "cpu", "gpu", "gpu"]
    );
    let precisions: Vec<&str> = rows
        .iter()
        .map(|r| r["precision"].as_str().unwrap())
        .collect();
    assert_eq!(precisions, ["f64", "f64", "f32", "f32", "f32", "f32"]);
}

/// The WGSL structs the host fills have the Rust structs' sizes and member offsets (naga's
/// reflection of the shaders, no GPU needed).
#[test]
fn wgsl_structs_match_rust_layouts() {
    use unisphere::potential::F32Params;
    let check = |module: &str, name: &str, size: usize, offsets: &[u32]| {
        let (got_size, got) = common::wgsl_layout(module, name);
        assert_eq!(got_size, size, "{module}: {name} size");
        assert_eq!(got, offsets, "{module}: {name} offsets");
    };
    let f = F32Params {
        unit: 0.0,
        alpha: 0.0,
        beta: 0.0,
        beta_log2e: 0.0,
        int_alpha: 0,
        use_exp: 0,
        shift: 0.0,
        _pad: 0,
    };
    let base = &f as *const F32Params as usize;
    let off = |p: *const u8| (p as usize - base) as u32;
    let rust_offsets = [
        off(&f.unit as *const f32 as *const u8),
        off(&f.alpha as *const f32 as *const u8),
        off(&f.beta as *const f32 as *const u8),
        off(&f.beta_log2e as *const f32 as *const u8),
        off(&f.int_alpha as *const u32 as *const u8),
        off(&f.use_exp as *const u32 as *const u8),
        off(&f.shift as *const f32 as *const u8),
        off(&f._pad as *const u32 as *const u8),
    ];
    for module in ["forces", "probe"] {
        check(
            module,
            "PotParams",
            std::mem::size_of::<F32Params>(),
            &rust_offsets,
        );
    }
    check(
        "step",
        "StepParams",
        std::mem::size_of::<gpu::StepParams>(),
        &[0, 4, 8, 12],
    );
}

/// vello's rule: every shader stage has a CPU twin. One GD trial on the device (step.wgsl,
/// forces.wgsl, reduce.wgsl) equals the host engine's trial (sphere.rs, cpu-f64) from the
/// same seeded random start: energy, relative gradient, max gradient and the moved points.
#[test]
fn device_gd_trial_equals_host_trial() {
    use unisphere::backend::{GdEngine, HostEngine};
    for (kind, alpha) in [(Kind::V3, 7.0), (Kind::V4, 6.0), (Kind::Coulomb, 1.0)] {
        let set = generate::random(700, 11).unwrap();
        let x = set.to_flat();
        let pot = Potential::new(kind, Some(alpha), None, set.len()).unwrap();
        let mut g = GpuBackend::new(pot, &GpuOptions::default()).unwrap();
        let mut dev = g.device_gd(&x).unwrap();
        let mut r = reference::CpuF64Scalar::new(pot);
        let mut host = HostEngine::new(&mut r, x.clone()).unwrap();
        let (d0, h0) = (dev.current(), host.current());
        // f32 pair terms: the probe test's per-term bound, (2 + α + βr)·3e-7, doubled for
        // the sums. A random set's energy is dominated by its closest pairs, so no averaging.
        let tol = 2.0 * (2.0 + alpha + 1.0) * 3e-7;
        assert!(((d0.energy - h0.energy) / h0.energy).abs() < tol, "{kind}");
        // A step that moves the fastest point a tenth of the spacing, as GD's first one.
        let eta = 0.1 * pot.r0 / h0.max_grad;
        let (d, h) = (dev.trial(eta).unwrap(), host.trial(eta).unwrap());
        let rel = |a: f64, b: f64| ((a - b) / b).abs();
        assert!(
            rel(d.energy, h.energy) < tol,
            "{kind}: E {} vs {}",
            d.energy,
            h.energy
        );
        assert!(rel(d.rel_grad, h.rel_grad) < 1e-3, "{kind}: {d:?} vs {h:?}");
        assert!(rel(d.max_grad, h.max_grad) < 1e-3, "{kind}: {d:?} vs {h:?}");
        dev.accept();
        host.accept();
        let (pd, ph) = (dev.points().unwrap(), host.points().unwrap());
        // The move itself is η·∇E ≈ 0.1 r0; the positions agree to f32 rounding of the move.
        let max_diff = pd
            .iter()
            .zip(&ph)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(
            max_diff < 1e-6 * pot.r0,
            "{kind}: points differ by {max_diff:e}"
        );
        assert!(
            rel_err(&pd, &x) > 1e-5,
            "{kind}: the trial did not move the points"
        );
    }
}
