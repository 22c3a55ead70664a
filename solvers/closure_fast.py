"""The fast closure tests: the positive-span LP on HiGHS, the exact-cone SOCP on Clarabel.

Both test rank first (a wrench set that spans fewer than D dimensions is never closed,
whatever a margin would say) and then solve one program per grasp; the readable cvxpy
programs of the same tests are in :mod:`solvers.reference`, and :mod:`solvers.dispatch`
picks one or the other.

>>> W = np.hstack([np.eye(2), -np.eye(2)])  # +-x, +-y: the origin strictly inside
>>> margin, certificate, status = positive_span_lp(W)
>>> status, round(margin, 9), certificate
('optimal', 1.0, None)
"""

from __future__ import annotations

import numpy as np

from graspq.limits import DEFAULTS

from .backends.clarabel_backend import solve_clarabel
from .backends.highs_backend import INF, solve_lp
from .closure_result import CLOSURE_TOL, ClosureResult, blank_closure, closure_result, cone_certificate, cone_span
from .contacts import Grasp
from .force_programs import forces_program, structure_program
from .grasp_map import force_layout, grasp_map, left_null_vector, numerical_rank


def positive_span_lp(W: np.ndarray, time_limit: float = DEFAULTS.solver_time_limit_s):
    """Does the column set W (D, M) contain the origin strictly inside its convex hull?

    LP (HiGHS):  max t  s.t.  W (mu + t 1) = 0,  1^T mu + M t <= 1,  mu, t >= 0.
    Then lambda = mu + t 1 is a combination with every weight >= t summing to zero.
    Returns ``(margin = M t*, certificate d or None, status)``; d satisfies
    ``d . w_j >= 0`` for every column when the margin is zero.
    """
    D, M = W.shape
    A = np.zeros((D + 1, M + 1))
    A[:D, :M] = W
    A[:D, M] = W.sum(axis=1)
    A[D, :M] = 1.0
    A[D, M] = M
    c = np.zeros(M + 1)
    c[M] = -1.0
    lo = np.r_[np.zeros(D), -INF]
    hi = np.r_[np.zeros(D), 1.0]
    status, x, duals, _, _ = solve_lp(c, A, lo, hi, np.zeros(M + 1), np.full(M + 1, INF), time_limit)
    if status != "optimal":
        return np.nan, None, status
    margin = float(M * x[M])
    if margin > CLOSURE_TOL:
        return margin, None, status
    return max(margin, 0.0), separating_direction(W, duals[:D]), status


def separating_direction(W: np.ndarray, y: np.ndarray) -> np.ndarray | None:
    """Normalise ``+-y`` into d with ``d . w_j >= 0`` for all columns, if either sign works."""
    norm = np.linalg.norm(y)
    if not np.isfinite(norm) or norm == 0:
        return None
    y = y / norm
    scale = max(np.abs(W).max(), 1.0)
    for d in (-y, y):
        if (d @ W).min() >= -1e-7 * scale:
            return d
    return None


def linear_closure_highs(grasp: Grasp, W: np.ndarray, time_limit: float = DEFAULTS.solver_time_limit_s) -> ClosureResult:
    """Rank test, then the positive-span LP, on the wrench sets W (D, M) or (N, D, M)."""
    W = W[None] if W.ndim == 2 else W
    N, D, _ = W.shape
    rank = numerical_rank(W) if N else np.zeros(0, int)
    closed, margin, cert, status = blank_closure(N, D)
    for g in range(N):
        if rank[g] < D:
            cert[g] = np.linalg.svd(W[g])[0][:, -1]
            continue
        mg, d, st = positive_span_lp(W[g], time_limit)
        status[g] = st
        margin[g] = mg
        closed[g] = st == "optimal" and mg > CLOSURE_TOL
        if d is not None:
            cert[g] = d
    return closure_result(grasp, closed, margin, rank, cert, status)


def exact_closure_clarabel(grasp: Grasp, tol: float, time_limit: float = DEFAULTS.solver_time_limit_s) -> ClosureResult:
    """Rank test of the exact cones' span, then the closure SOCP (Clarabel, set up once
    per problem structure): max s s.t. G f = 0, every contact margin >= s >= 0, f_n <= 1."""
    G = grasp_map(grasp)
    G = G[None] if G.ndim == 2 else G
    N, D, _ = G.shape
    layout = force_layout(grasp.models, grasp.dim)
    key = ("closure", grasp.models, grasp.dim)
    structure = lambda: structure_program(layout, D, "closure", True, "exact", 8)  # noqa: E731
    rank = np.array([numerical_rank(cone_span(grasp, g, G[g])) for g in range(N)], dtype=int)
    closed, margin, cert, status = blank_closure(N, D)
    for g in range(N):
        if rank[g] < D:
            cert[g] = left_null_vector(cone_span(grasp, g, G[g]))
            continue
        prog = forces_program(G[g], layout, grasp.friction[g], grasp.torsion[g],
                              float(grasp.torque_scale[g]), np.zeros(D), "closure", 1.0)
        sol = solve_clarabel(prog, key, structure, time_limit)
        status[g] = sol.status
        if sol.status != "optimal":
            margin[g] = np.nan
            continue
        margin[g] = max(float(sol.x[-1]), 0.0)
        closed[g] = margin[g] > tol
        if not closed[g]:
            d = cone_certificate(grasp, g, G[g], sol.y)
            if d is not None:
                cert[g] = d
    return closure_result(grasp, closed, margin, rank, cert, status)
