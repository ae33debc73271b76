"""Bad arrays raise ValueError in the command line's words; float32 and strided arrays are
accepted and give what their float64 contiguous copies give."""

import re
import warnings

import numpy as np
import pytest

import unisphere


def cli_message(cli, tmp_path, arr) -> str:
    """What the CLI says about `arr` saved as .npy, without the `error: PATH: ` prefix."""
    path = tmp_path / "bad.npy"
    np.save(path, arr)
    p = cli("measure", "-i", path, check=False)
    assert p.returncode != 0
    line = next(l for l in p.stderr.splitlines() if str(path) in l)
    return line.split(f"{path}: ", 1)[1]


def good():
    return unisphere.random(50, seed=1)


def with_row(k, row):
    a = good()
    a[k] = row
    return a


BAD = {
    "nan": with_row(3, [np.nan, 0.0, 1.0]),
    "inf": with_row(7, [0.0, np.inf, 1.0]),
    "zero": with_row(4, [0.0, 0.0, 0.0]),
    "duplicate": with_row(9, good()[2]),
    "near duplicate": with_row(9, good()[2] + 1e-14),
    "shape (50, 2)": good()[:, :2].copy(),
    "shape (150,)": good().ravel(),
    "shape (2, 50, 3)": np.stack([good(), good()]),
    "int64": np.ones((4, 3), dtype=np.int64),
    "complex": good().astype(np.complex128),
}


@pytest.mark.parametrize("name", list(BAD))
@pytest.mark.parametrize("func", ["optimize", "measure", "energy", "check_points"])
def test_bad_points_raise_cli_words(cli, tmp_path, name, func):
    arr = BAD[name]
    expected = cli_message(cli, tmp_path, arr)
    with pytest.raises(ValueError) as e:
        getattr(unisphere, func)(arr)
    assert str(e.value) == f"points: {expected}"


def test_messages_name_the_point():
    with pytest.raises(ValueError, match=r"^points: point 3: coordinates must be finite"):
        unisphere.measure(BAD["nan"])
    with pytest.raises(ValueError, match=r"^points: points 2 and 9 are duplicates"):
        unisphere.measure(BAD["duplicate"])


def test_empty_and_too_few():
    with pytest.raises(ValueError, match="no points"):
        unisphere.measure(np.empty((0, 3)))
    with pytest.raises(ValueError, match="optimization needs at least 2 points, got 1"):
        unisphere.optimize(np.array([[0.0, 0.0, 1.0]]))


def test_float32_and_strided_accepted():
    base = unisphere.random(80, seed=3)
    f32 = base.astype(np.float32)
    # The float32 values widened exactly: the same result as their float64 copy.
    # float32 rounding puts them off the sphere by more than 1e-9: normalized, with a warning.
    with pytest.warns(UserWarning, match="normalized 77 points"):
        r32 = unisphere.optimize(f32, backend="cpu-f64", max_steps=30)
    with pytest.warns(UserWarning, match="normalized 77 points"):
        r64 = unisphere.optimize(f32.astype(np.float64), backend="cpu-f64", max_steps=30)
    assert r32.points.tobytes() == r64.points.tobytes()
    # Every other row of a bigger array, a Fortran-ordered copy and a transposed view.
    big = unisphere.random(160, seed=4)
    views = [big[::2], np.asfortranarray(base), np.ascontiguousarray(base.T).T]
    copies = [big[::2].copy(), base.copy(), base.copy()]
    for v, c in zip(views, copies):
        assert not v.flags.c_contiguous
        assert unisphere.measure(v, as_json=True) == unisphere.measure(c, as_json=True)
        assert unisphere.energy(v) == unisphere.energy(c)
    # Nested lists work too.
    assert unisphere.energy(base.tolist()) == unisphere.energy(base)


def test_off_sphere_points_are_normalized_with_a_warning():
    base = unisphere.fibonacci(40)
    scaled = base.copy()
    scaled[:5] *= 3.0
    with pytest.warns(UserWarning, match=r"normalized 5 points that were off the unit sphere by more than 1e-9"):
        checked = unisphere.check_points(scaled)
    np.testing.assert_allclose(checked, base, rtol=0, atol=4e-16)
    # Points on the sphere pass untouched and silently.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert unisphere.check_points(base).tobytes() == base.tobytes()


def test_bad_settings_raise_value_error_in_library_words():
    pts = unisphere.random(20, seed=2)
    cases = [
        (dict(gtol=-1.0), "gtol must be a finite number ≥ 0, got -1"),
        (dict(restarts=0), "restarts must be ≥ 1, got 0"),
        (dict(alpha=-2.0), "α must be a finite number > 0, got -2"),
        (dict(potential="riesz"), "Riesz"),
        (dict(potential="coulomb", alpha=3.0), "coulomb"),
        (dict(r0=0.0), "r0"),
        (dict(potential="v9"), "potential must be one of v1, v2, v3, v4, coulomb, riesz"),
        (dict(method="newton"), "method must be lbfgs or gd"),
        (dict(backend="tpu"), "backend must be one of auto, cpu, reference (or cpu-f64), cpu-f64-simd, gpu"),
    ]
    for kw, words in cases:
        with pytest.raises(ValueError, match=re.escape(words)):
            unisphere.optimize(pts, **kw)
    with pytest.raises(ValueError, match=re.escape("LP(m, n) needs m ≥ 1 and 0 ≤ n ≤ m, got m = 2, n = 3")):
        unisphere.lp(2, 3)
    with pytest.raises(ValueError, match="power of 2"):
        unisphere.healpix(6, nested=True)
    with pytest.raises(OverflowError):
        unisphere.lp(-1, 0)


def test_class8_negative_max_steps_is_a_value_error():
    """Issue 21, class 8: max_steps=-1 is a ValueError in words, not an OverflowError."""
    pts = unisphere.random(20, seed=2)
    with pytest.raises(ValueError, match=re.escape("max_steps must be a whole number ≥ 0, got -1")):
        unisphere.optimize(pts, max_steps=-1)


def test_class8_gpu_probe_prints_no_xdg_noise():
    """Issue 21, class 8: backend="auto" probes the GPU without Mesa's XDG_RUNTIME_DIR line."""
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != "XDG_RUNTIME_DIR"}
    code = "import unisphere; unisphere.optimize(unisphere.random(30, seed=1), backend='auto', max_steps=2)"
    p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert "XDG_RUNTIME_DIR" not in p.stderr, p.stderr
