"""Baseline for BENCHMARKS.md: numpy + scipy L-BFGS on the same problem as
`unisphere optimize -i START -p v3 -a 7`, stopped by the same rule (max tangential gradient
over mean gradient norm <= gtol), with E(y_i/|y_i|) minimized over unconstrained y.

    unisphere generate lp --m 16 --n 0 -o lp16.npy
    python3 benches/scipy_lbfgs.py lp16.npy [gtol]
"""
import sys
import time

import numpy as np
from scipy.optimize import minimize

x0 = np.load(sys.argv[1])
gtol = float(sys.argv[2]) if len(sys.argv) > 2 else 1e-6
n = len(x0)
alpha = 7.0
r0 = np.sqrt(16 * (np.pi / np.sqrt(12)) / n)
iu = np.triu_indices(n, 1)


def energy_grad(y):
    y = y.reshape(n, 3)
    ln = np.linalg.norm(y, axis=1, keepdims=True)
    x = y / ln
    d = x[:, None, :] - x[None, :, :]
    r = np.sqrt((d * d).sum(-1))
    np.fill_diagonal(r, 1.0)
    v = (r0 / r) ** alpha
    np.fill_diagonal(v, 0.0)
    e = v[iu].sum()
    s = -alpha * v / (r * r)  # dV/dr / r
    g = (s[:, :, None] * d).sum(1)  # Euclidean gradient at x
    radial = (g * x).sum(1, keepdims=True)
    gt = g - radial * x
    rel = np.linalg.norm(gt, axis=1).max() / np.linalg.norm(g, axis=1).mean()
    return e, (gt / ln).ravel(), rel


class Converged(Exception):
    pass


state = {"rel": None, "evals": 0}


def fun(y):
    e, g, rel = energy_grad(y)
    state["evals"] += 1
    state["rel"] = rel
    if rel <= gtol:
        state["y"] = y.copy()
        raise Converged
    return e, g


t = time.perf_counter()
try:
    res = minimize(fun, x0.ravel(), jac=True, method="L-BFGS-B",
                   options={"maxiter": 100000, "gtol": 0, "ftol": 0, "maxcor": 8})
    y = res.x
except Converged:
    y = state["y"]
secs = time.perf_counter() - t
e, _, rel = energy_grad(y)
print(f"scipy L-BFGS-B N={n}: {secs:.2f} s, {state['evals']} evaluations, "
      f"rel. gradient {rel:.2e}, E = {e:.12e}")
