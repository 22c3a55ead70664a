"""The naive baselines the benchmarks (and a few tests) measure the core against.

Each does the obvious thing with no structure exploited: one scipy ConvexHull per
grasp, one cvxpy problem rebuilt per call. Nothing in graspq uses them.

>>> import numpy as np
>>> W = np.hstack([np.eye(3), -np.eye(3)])   # +-e_i: the nearest facet at 1/sqrt(3)
>>> round(float(epsilon_l1_baseline(W)[0]), 6)
0.57735
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np

from graspq.solvers.hull import hull_facets
from graspq.solvers.quality import epsilon_from_facets
from graspq.solvers.reference import solve


def epsilon_l1_baseline(W: np.ndarray) -> np.ndarray:
    """epsilon_L1 with one scipy ConvexHull per grasp and no screening, for W (D, M) or
    (N, D, M) -> (N,)."""
    W = W[None] if W.ndim == 2 else W
    return epsilon_from_facets([hull_facets(Wg.T, "qhull") for Wg in W])


def rebuilt_min_normal_force(G: np.ndarray, mu: np.ndarray, w: np.ndarray) -> float:
    """The min-normal-force SOCP for hard contacts, built again in cvxpy on every call:
    min sum f_n  s.t.  G f = -w,  ||f_t,i|| <= mu_i f_n,i."""
    k = len(mu)
    f = cp.Variable((k, 3))
    cons = [G @ cp.vec(f, order="C") == -w] + [cp.SOC(mu[i] * f[i, 2], f[i, :2]) for i in range(k)]
    prob = cp.Problem(cp.Minimize(cp.sum(f[:, 2])), cons)
    solve(prob)
    return float(prob.value)
