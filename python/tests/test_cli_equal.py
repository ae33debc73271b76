"""Python results ≡ command-line results for the same case: points bit for bit, measures
equal (the JSON the CLI prints, number for number)."""

import json

import numpy as np
import pytest

import unisphere


def same_bits(a: np.ndarray, b: np.ndarray) -> None:
    assert a.dtype == np.float64 and b.dtype == np.float64
    assert a.shape == b.shape
    assert a.tobytes() == b.tobytes(), f"max |a − b| = {np.abs(a - b).max()}"


GENERATORS = [
    (lambda: unisphere.lp(3, 1), ["lp", "--m", 3, "--n", 1]),
    (lambda: unisphere.lp(5, 0), ["lp", "--m", 5, "--n", 0]),
    (lambda: unisphere.pcs(21), ["pcs", "--n", 21]),
    (lambda: unisphere.healpix(8), ["healpix", "--nside", 8]),
    (lambda: unisphere.healpix(8, nested=True), ["healpix", "--nside", 8, "--nested"]),
    (lambda: unisphere.ieap(5), ["ieap", "--res", 5]),
    (lambda: unisphere.spiral(777), ["spiral", "--count", 777]),
    (lambda: unisphere.fibonacci(501), ["fibonacci", "--count", 501]),
    (lambda: unisphere.random(300, seed=42), ["random", "--count", 300, "--seed", 42]),
    (lambda: unisphere.random(300), ["random", "--count", 300]),
]


@pytest.mark.parametrize("make,args", GENERATORS, ids=[" ".join(map(str, a)) for _, a in GENERATORS])
def test_generators_equal_cli(cli, tmp_path, make, args):
    out = tmp_path / "g.npy"
    cli("generate", *args, "-o", out)
    same_bits(make(), np.load(out))


OPTIMIZE_CASES = [
    dict(potential="v3", alpha=7.0, method="lbfgs", backend="cpu-f64-simd"),
    dict(potential="coulomb", alpha=None, method="lbfgs", backend="cpu-f64"),
    dict(potential="v2", alpha=5.0, method="gd", backend="cpu-f64-simd", max_steps=40),
    dict(potential="riesz", alpha=2.0, method="lbfgs", backend="cpu", r0=None),
]


@pytest.mark.parametrize("case", OPTIMIZE_CASES, ids=lambda c: f"{c['potential']}-{c['method']}-{c['backend']}")
def test_optimize_equals_cli(cli, tmp_path, case):
    start = unisphere.random(150, seed=7)
    np.save(tmp_path / "start.npy", start)
    args = ["optimize", "-i", tmp_path / "start.npy", "-o", tmp_path / "out.npy", "-q", "--json",
            "-p", case["potential"], "--method", case["method"], "--backend", case["backend"]]
    if case["alpha"] is not None:
        args += ["-a", case["alpha"]]
    max_steps = case.get("max_steps", 10_000)
    args += ["--max-steps", max_steps]
    summary = json.loads(cli(*args).stdout)
    res = unisphere.optimize(start, potential=case["potential"], alpha=case["alpha"],
                             method=case["method"], backend=case["backend"], max_steps=max_steps)
    same_bits(res.points, np.load(tmp_path / "out.npy"))
    assert res.energy == summary["energy_backend"]
    assert res.grad == summary["grad"]
    assert res.steps == summary["steps"]
    assert res.evaluations == summary["evaluations"]
    assert res.stop == summary["stop"]
    if "max_steps" in case:
        assert res.stop == "max-steps" and res.steps == max_steps
    else:
        assert res.converged and res.grad <= 1e-6
    # The backend's energy equals the f64 reference to rounding.
    assert res.energy == pytest.approx(unisphere.energy(res.points, case["potential"], case["alpha"]), rel=1e-12)


def as_lists(value):
    if isinstance(value, dict):
        return {k: as_lists(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return [None if (isinstance(x, float) and np.isnan(x)) else x for x in value.tolist()]
    if isinstance(value, list):
        return [as_lists(x) for x in value]
    return value


@pytest.mark.parametrize("extra", [[], ["--lmax", 12, "--caps", 300, "--seed", 5, "--riesz", 2.5, "-p", "v3", "-a", 6]])
def test_measure_equals_cli(cli, tmp_path, extra):
    pts = unisphere.optimize(unisphere.lp(3, 2), backend="cpu-f64-simd").points
    np.save(tmp_path / "p.npy", pts)
    expected = json.loads(cli("measure", "-i", tmp_path / "p.npy", "--json", *extra).stdout)
    kw = {}
    if extra:
        kw = dict(lmax=12, caps=300, seed=5, riesz=2.5, potential="v3", alpha=6.0)
    got = unisphere.measure(pts, **kw)
    assert set(got) == set(expected)
    # S(ℓ) and the Legendre cap variance are summed by rayon's fold/reduce, whose order
    # follows the work stealing: the CLI itself differs from run to run by ~1e-17 there
    # (a few ulp). Those two are compared to 1e-15; everything else bit for bit.
    varying = [("structure_factor", "s"), ("cap_variance", "legendre")]
    plain, want = as_lists(got), json.loads(json.dumps(expected))
    for k, sub in varying:
        if k in want:
            np.testing.assert_allclose(plain[k].pop(sub), want[k].pop(sub), rtol=0, atol=1e-15)
    assert plain == want
    text = json.loads(unisphere.measure(pts, as_json=True, **kw))
    for k, sub in varying:
        if k in text:
            np.testing.assert_allclose(text[k].pop(sub), got[k][sub], rtol=0, atol=1e-15)
    assert text == want
    # Lists of numbers came back as arrays.
    assert isinstance(got["voronoi"]["defects"], np.ndarray)
    assert got["voronoi"]["defects"].dtype == np.int64
    if extra:
        assert isinstance(got["structure_factor"]["s"], np.ndarray)
        assert got["structure_factor"]["s"].dtype == np.float64


def test_devices_equal_cli(cli):
    expected = json.loads(cli("devices", "--json").stdout)["adapters"]
    assert unisphere.devices() == expected


def test_measure_qmc_keys_equal_cli(cli, tmp_path):
    # Issue 22: covering radius, mesh ratio, cap discrepancy, wce (H^{3/2} and --wce-s),
    # the sum of distances and Riesz s < 0, bit for bit with the CLI.
    pts = unisphere.random(300, seed=4)
    np.save(tmp_path / "p.npy", pts)
    expected = json.loads(
        cli("measure", "-i", tmp_path / "p.npy", "--json", "--wce-s", 1.25, "--riesz", -1).stdout
    )
    got = unisphere.measure(pts, wce_s=1.25, riesz=-1.0)
    for key in ["covering_radius", "mesh_ratio", "cap_discrepancy_l2", "wce"]:
        assert key in got
    assert as_lists(got) == json.loads(json.dumps(expected))
    assert [w["s"] for w in got["wce"]] == [1.5, 1.25]
    assert got["cap_discrepancy_l2"] == got["wce"][0]["value"] / 2
    assert got["energy"]["riesz"] == got["energy"]["distance_sum"]
    assert set(got["covering_radius"]) == {"chord", "angle_deg", "at"}
    with pytest.raises(ValueError, match="between 1 and 2"):
        unisphere.measure(pts, wce_s=2.0)


@pytest.fixture(scope="module")
def lp30_cutoff_run(cli, tmp_path_factory):
    """`unisphere run lp --m 30 --n 30 --cutoff auto` (V3 α = 7, N = 27002): its points and
    summary."""
    out = tmp_path_factory.mktemp("lp30") / "lp30.npy"
    p = cli("run", "lp", "--m", 30, "--n", 30, "--cutoff", "auto", "-o", out, "-q", "--json")
    return out, json.loads(p.stdout)


def test_optimize_cutoff_auto_equals_cli_run(lp30_cutoff_run):
    # Issue 17: Python reaches the cutoff through the library's plan layer, as the CLI does:
    # the same evaluator, the same points and energy, bit for bit.
    out, summary = lp30_cutoff_run
    res = unisphere.optimize(unisphere.lp(30, 30), potential="v3", alpha=7.0, cutoff="auto")
    same_bits(res.points, np.load(out))
    assert res.energy == summary["energy_backend"]
    assert (res.steps, res.evaluations, res.stop) == (summary["steps"], summary["evaluations"], summary["stop"])
    assert res.backend == summary["backend"] and res.backend.startswith("cpu-f64-cutoff")
    assert res.sum["sum"] == "cutoff" and res.sum["auto"] and not res.sum["gpu"]
    assert res.sum["rc_r0"] == summary["cutoff"]["rc_r0"]
    assert res.sum["tol"] == summary["cutoff"]["tol"] == 1e-7
    assert res.sum["start"] == summary["cutoff"]["start"]
    assert res.converged


@pytest.mark.parametrize("cutoff,flag", [("auto", "auto"), (4.0, "4")])
def test_measure_cutoff_equals_cli(cli, lp30_cutoff_run, cutoff, flag):
    out, _ = lp30_cutoff_run
    expected = json.loads(
        cli("measure", "-i", out, "--json", "-p", "v3", "-a", 7, "--cutoff", flag).stdout
    )
    got = unisphere.measure(np.load(out), potential="v3", alpha=7.0, cutoff=cutoff)
    assert as_lists(got) == json.loads(json.dumps(expected))
    assert got["cutoff"]["rc_r0"] == (4.0 if flag == "4" else expected["cutoff"]["rc_r0"])
    assert got["energy"]["potential"] == expected["energy"]["potential"]


def test_optimize_precondition_and_far_field_equal_cli(cli, tmp_path):
    start = unisphere.random(200, seed=9)
    np.save(tmp_path / "s.npy", start)
    for kw, flags in [
        (dict(precondition="always"), ["--precondition", "always"]),
        (dict(potential="coulomb", far_field=True, fmm_tol=1e-6), ["-p", "coulomb", "--far-field", "--fmm-tol", "1e-6"]),
    ]:
        summary = json.loads(
            cli("optimize", "-i", tmp_path / "s.npy", "-o", tmp_path / "o.npy", "-q", "--json", *flags).stdout
        )
        res = unisphere.optimize(start, **kw)
        same_bits(res.points, np.load(tmp_path / "o.npy"))
        assert res.energy == summary["energy_backend"]
        if "far_field" in kw:
            assert res.sum["sum"] == "far-field" and res.sum["tol"] == 1e-6
            assert res.sum["start"] == summary["far_field"]["start"]
            assert res.sum["start"]["rel_tangential"] <= 1e-6
        else:
            assert res.sum == {"sum": "all-pairs", "reason": None}


def test_plan_errors_are_value_errors():
    pts = unisphere.random(100, seed=2)
    with pytest.raises(ValueError, match="expected auto, none or a number"):
        unisphere.optimize(pts, cutoff="sometimes")
    with pytest.raises(ValueError, match="precondition must be auto, always or never"):
        unisphere.optimize(pts, precondition="yes")
    with pytest.raises(ValueError, match="long-range"):
        unisphere.optimize(pts, far_field=True)
    with pytest.raises(ValueError, match="fmm_tol goes with far_field"):
        unisphere.optimize(pts, fmm_tol=1e-6)
    with pytest.raises(ValueError, match="cutoff"):
        unisphere.optimize(pts, cutoff=4.0, backend="cpu")
