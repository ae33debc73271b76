"""sweep, fit and paper_fits ≡ `unisphere sweep` and `unisphere fit`; fits recover known
parameters."""

import json

import numpy as np
import pytest

import unisphere

from test_cli_equal import as_lists



def cli_rows(cli, tmp_path, *args):
    out = tmp_path / "t.jsonl"
    cli("sweep", *args, "-o", out, "-j", 1, "-q", "--backend", "cpu-f64-simd")
    return out, [json.loads(l) for l in out.read_text().splitlines() if l.strip()]


def without_time(row):
    return {k: v for k, v in row.items() if k != "seconds"}


def test_sweep_equals_cli(cli, tmp_path):
    _, expected = cli_rows(cli, tmp_path, "lp", "--mn", "2:1,3:2", "-p", "v3,coulomb", "-a", "5,7", "--noise", "0,0.05", "--repeats", 2)
    got = unisphere.sweep([("lp", 2, 1), ("lp", 3, 2)], ["v3", "coulomb"], [5, 7], noises=[0, 0.05], repeats=2, backend="cpu-f64-simd", points=True)
    assert len(got) == len(expected) == 2 * (2 + 1) * 2 * 2
    key = lambda r: (r["m"], r["n"], r["potential"], r["alpha"], r["noise"], r["repeat"])
    expected = sorted(expected, key=key)
    got = sorted(got, key=key)
    for g, e in zip(got, expected):
        pts = g.pop("points")
        assert without_time(g) == without_time(e)
        # The kept points are the optimized set the row measures.
        assert pts.shape == (g["n_points"], 3)
        assert unisphere.energy(pts, g["potential"], g["alpha"]) == pytest.approx(g["energy"], rel=1e-12)


def test_paper_fits_equal_cli(cli, tmp_path):
    table, _ = cli_rows(cli, tmp_path, "lp", "--mn", "2:1,2:2,3:2,3:3", "-p", "v3", "-a", "1:6:1")
    expected = json.loads(cli("fit", "-i", table, "--json").stdout)
    rows = [json.loads(l) for l in table.read_text().splitlines() if l.strip()]
    got = unisphere.paper_fits(rows)
    assert as_lists(got) == expected
    assert len(expected["alpha_sigmoid"]) == 4


def test_fit_recovers_known_parameters():
    n = np.array([200.0, 500, 1000, 2000, 5000])
    f = unisphere.fit("inverse-sqrt", n, 0.01 + 0.3 / np.sqrt(n))
    assert f["names"] == ["a", "c"]
    np.testing.assert_allclose(f["params"], [0.01, 0.3], rtol=1e-10)
    alpha = np.linspace(1, 10, 10)
    A, B, C = 3.0, 0.02, 0.005
    y = C + B * (1 - 1 / (1 + np.exp(-(alpha - A))))
    s = unisphere.fit("sigmoid", alpha, y)
    np.testing.assert_allclose(s["params"], [A, B, C], rtol=1e-7)
    assert s["rss"] < 1e-20 and s["dof"] == 7
    with pytest.raises(ValueError, match="at least"):
        unisphere.fit("sigmoid", [1.0, 2.0], [1.0, 2.0])
    with pytest.raises(ValueError, match="model must be"):
        unisphere.fit("cubic", [1.0], [1.0])
    with pytest.raises(ValueError, match="same length"):
        unisphere.fit("sigmoid", [1.0, 2.0, 3.0], [1.0])


def test_sweep_bad_input():
    with pytest.raises(ValueError, match="is not a size"):
        unisphere.sweep([("hexagons", 4)])
    with pytest.raises(ValueError, match="LP"):
        unisphere.sweep([("lp", 2, 3)], backend="cpu-f64")
    with pytest.raises(ValueError, match="potential must be one of"):
        unisphere.sweep([("lp", 2, 1)], potentials=["v7"])
