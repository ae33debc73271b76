"""Independent checks: energies by brute force in numpy, S(ℓ)-free Voronoi degrees by
scipy's SphericalVoronoi, HEALPix centres by healpy (optional; skipped when absent)."""

import numpy as np
import pytest

import unisphere

ETA = np.pi / np.sqrt(12.0)


def brute_energy(pts, v):
    d = np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=-1)
    iu = np.triu_indices(len(pts), 1)
    return float(np.sum(v(d[iu])))


@pytest.mark.parametrize("potential,alpha", [("v1", 3.0), ("v2", 5.0), ("v3", 7.0), ("v4", 6.0), ("coulomb", None), ("riesz", 2.5)])
def test_energy_equals_brute_force(potential, alpha):
    pts = unisphere.random(300, seed=9)
    n = len(pts)
    r0 = np.sqrt(16 * ETA / n)
    v = {
        "v1": lambda r: r ** -alpha,
        "v2": lambda r: np.exp(-r / r0) * r ** -alpha,
        "v3": lambda r: (r0 / r) ** alpha,
        "v4": lambda r: (r0 / r) ** alpha * np.exp(-r / r0),
        "coulomb": lambda r: 1.0 / r,
        "riesz": lambda r: r ** -alpha,
    }[potential]
    assert unisphere.energy(pts, potential, alpha) == pytest.approx(brute_energy(pts, v), rel=1e-11)
    # An explicit r0.
    if potential in ("v3", "v4"):
        v2 = {"v3": lambda r: (0.3 / r) ** alpha, "v4": lambda r: (0.3 / r) ** alpha * np.exp(-r / 0.3)}[potential]
        assert unisphere.energy(pts, potential, alpha, r0=0.3) == pytest.approx(brute_energy(pts, v2), rel=1e-11)


def test_optimize_lowers_the_energy_to_a_stationary_point():
    start = unisphere.fibonacci(200)
    res = unisphere.optimize(start, potential="coulomb", backend="cpu-f64", trace=True)
    assert res.converged
    e = brute_energy(res.points, lambda r: 1.0 / r)
    assert res.energy == pytest.approx(e, rel=1e-12)
    assert e < brute_energy(start, lambda r: 1.0 / r)
    # The tangential Coulomb force, computed here, is tiny relative to the mean force.
    x = res.points
    diff = x[:, None, :] - x[None, :, :]
    d = np.linalg.norm(diff, axis=-1)
    np.fill_diagonal(d, np.inf)
    g = -np.sum(diff / d[..., None] ** 3, axis=1)
    gt = g - np.sum(g * x, axis=1)[:, None] * x
    rel = np.linalg.norm(gt, axis=1).max() / np.linalg.norm(g, axis=1).mean()
    assert rel <= 1e-6
    assert rel == pytest.approx(res.grad, rel=1e-3)
    # The trace: one row per accepted step, energies falling, the last one the result's.
    t = res.trace
    assert set(t) == {"step", "energy", "grad", "step_size", "evaluations", "seconds"}
    assert len(t["step"]) == res.steps + 1
    assert t["energy"][-1] == res.energy
    assert np.all(np.diff(t["energy"]) <= 0)


def test_voronoi_degrees_equal_scipy():
    sv = pytest.importorskip("scipy.spatial", reason="scipy is not installed: the SphericalVoronoi cross-check is skipped")
    # A non-degenerate set: random points, slightly relaxed (no four co-circular points).
    pts = unisphere.optimize(unisphere.random(400, seed=21), potential="coulomb", max_steps=20, backend="cpu-f64").points
    v = sv.SphericalVoronoi(pts, radius=1.0, center=np.zeros(3), threshold=1e-9)
    degrees = np.array([len(r) for r in v.regions])
    r = unisphere.measure(pts)
    counts = {str(k): int(c) for k, c in zip(*np.unique(degrees, return_counts=True))}
    assert r["voronoi"]["counts"] == counts
    assert r["voronoi"]["defects"].tolist() == np.flatnonzero(degrees != 6).tolist()
    assert r["voronoi"]["euler_sum"] == int(np.sum(6 - degrees))


@pytest.mark.parametrize("nside,nested", [(1, False), (4, False), (16, True), (5, False)])
def test_healpix_equals_healpy(nside, nested):
    hp = pytest.importorskip("healpy", reason="healpy is not installed: the pix2vec cross-check is skipped")
    x, y, z = hp.pix2vec(nside, np.arange(12 * nside * nside), nest=nested)
    np.testing.assert_allclose(unisphere.healpix(nside, nested), np.stack([x, y, z], axis=1), rtol=0, atol=1e-15)


def test_reference_backend_answers_to_its_old_name():
    # `reference` is the scalar f64 backend; `cpu-f64`, its old name, is the same backend.
    start = unisphere.random(120, seed=4)
    a = unisphere.optimize(start, potential="v3", alpha=7.0, max_steps=15, backend="reference")
    b = unisphere.optimize(start, potential="v3", alpha=7.0, max_steps=15, backend="cpu-f64")
    assert a.energy == b.energy
    assert np.array_equal(a.points, b.points)
    with pytest.raises(ValueError, match="reference"):
        unisphere.optimize(start, backend="cpu-f65")
