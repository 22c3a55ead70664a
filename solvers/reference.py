"""Reference formulations in cvxpy: every problem written as it reads on paper.

These are slower than the fast paths (cvxpy rebuilds and canonicalises each problem)
and exist to be read and to check the fast paths against; callers may also select
them with ``backend="cvxpy"`` (:mod:`solvers.dispatch`). They share nothing with the
fast paths but the grasp map, the primitive wrenches and the closure result with its
certificates (:mod:`solvers.closure_result`), and solve LPs with an interior-point
method where the fast path uses simplex. Every program is solved by :func:`solve`.
"""

from __future__ import annotations

import time

import cvxpy as cp
import numpy as np

from graspq.errors import InvalidInput
from graspq.limits import DEFAULTS

from .closure_result import blank_closure, closure_result, cone_certificate, cone_span
from .cones import frictionless_wrenches, primitive_wrenches
from .contacts import ContactModel, Grasp
from .grasp_map import force_layout, grasp_map, left_null_vector, numerical_rank
from .load_programs import LoadProblem
from .program import Solution

SOLVER = "CLARABEL"
SOLVER_OPTIONS = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10, "tol_ktratio": 1e-8}
_STATUS = {cp.OPTIMAL: "optimal", cp.OPTIMAL_INACCURATE: "optimal",
           cp.INFEASIBLE: "infeasible", cp.INFEASIBLE_INACCURATE: "infeasible",
           cp.UNBOUNDED: "unbounded", cp.UNBOUNDED_INACCURATE: "unbounded"}


def solve(prob: cp.Problem) -> tuple[str, float, str]:
    """Solve with the reference settings and time it: ``(status, ms, detail)``.

    ``status`` is GraspQ's (optimal, infeasible, unbounded, numerical_failure); a solver
    that raises gives ``numerical_failure`` with its message as ``detail`` (cvxpy's
    SolverError is an answer, not an error), otherwise ``detail`` is cvxpy's status.

    >>> x = cp.Variable()
    >>> status, ms, detail = solve(cp.Problem(cp.Minimize(x), [x >= 2]))
    >>> status, round(float(x.value), 6), detail
    ('optimal', 2.0, 'optimal')
    """
    t0 = time.perf_counter()
    try:
        prob.solve(solver=SOLVER, **SOLVER_OPTIONS)
    except cp.error.SolverError as exc:
        return "numerical_failure", (time.perf_counter() - t0) * 1e3, str(exc)
    return _STATUS.get(prob.status, "numerical_failure"), (time.perf_counter() - t0) * 1e3, prob.status


def _one_map(grasp: Grasp, g: int, G: np.ndarray | None) -> np.ndarray:
    """G (D, n_f) of grasp g: the given one, else its grasp map."""
    if G is not None:
        return G
    G = grasp_map(grasp)
    return G if G.ndim == 2 else G[g]


def _cone_constraints(f, layout, mu, gamma, rho, s, cone: str, m: int):
    """Friction-cone constraints on the stacked contact forces f with slip margin s:
    every contact holds with its normal force lowered by s."""
    cons = []
    for i, model in enumerate(layout.models):
        fn = f[layout.normal(i)]
        cons.append(fn >= s)
        if model is ContactModel.FRICTIONLESS:
            continue
        ft = f[layout.tangential(i)]
        if layout.dim == 2:
            cons.append(cp.abs(ft) <= mu[i] * (fn - s))
        elif cone == "exact":
            cons.append(cp.SOC(mu[i] * (fn - s), ft))
        else:
            shrink = np.cos(np.pi / m) if cone == "inscribed" else 1.0
            angles = (2 * np.arange(m) + 1) * np.pi / m
            facet_normals = np.stack([np.cos(angles), np.sin(angles)], axis=1)
            cons.append(facet_normals @ ft <= mu[i] * shrink * (fn - s))
        if model is ContactModel.SOFT:
            cons.append(cp.abs(f[layout.torsion(i)]) <= gamma[i] * (fn - s))
    return cons


def optimal_forces_cvxpy(grasp: Grasp, g: int, w: np.ndarray, objective: str,
                         f_max: float | None, cone: str = "exact", m: int = DEFAULTS.cone_edges,
                         env: np.ndarray | None = None, joint_torques: np.ndarray | None = None,
                         torque_limits: np.ndarray | None = None, G: np.ndarray | None = None) -> Solution:
    """Contact forces with G f = -w in the cones, optimal for ``objective`` (w scaled; G the
    grasp's map unless given, as the conditioned one of :mod:`solvers.frames`).

    With ``env`` = J_f^T (D, n_e): G f + J_f^T sigma = -w, sigma >= 0 (x = [f, s?, sigma]).
    With ``joint_torques`` = J_h^T (n_q, n_f) and ``torque_limits`` (n_q,): |J_h^T f| <= tau_max.
    """
    G = _one_map(grasp, g, G)
    layout = force_layout(grasp.models, grasp.dim)
    k = grasp.num_contacts
    f = cp.Variable(layout.size)
    fn = cp.hstack([f[layout.normal(i)] for i in range(k)])
    margin = objective == "max_margin"
    s = cp.Variable() if margin else 0.0
    sigma = None if env is None else cp.Variable(env.shape[1], nonneg=True)
    equilibrium = (G @ f == -w) if env is None else (G @ f + env @ sigma == -w)
    cons = [equilibrium] + _cone_constraints(f, layout, grasp.friction[g], grasp.torsion[g],
                                             float(grasp.torque_scale[g]), s, cone, m)
    if f_max is not None:
        cons.append(fn <= np.broadcast_to(f_max, (k,)))
    if joint_torques is not None:
        cons.append(cp.abs(joint_torques @ f) <= torque_limits)
    if margin:
        cons.append(s >= 0)
        goal = cp.Maximize(s)
    elif objective == "min_normal_sum":
        goal = cp.Minimize(cp.sum(fn))
    elif objective == "min_max_normal":
        goal = cp.Minimize(cp.max(fn))
    elif objective == "min_norm":
        weights = np.ones(layout.size)
        for i in range(k):
            if layout.torsion(i) is not None:
                weights[layout.torsion(i)] = 1.0 / grasp.torque_scale[g]
        goal = cp.Minimize(cp.sum_squares(cp.multiply(weights, f)))
    else:
        raise InvalidInput("objective", "unknown_objective", f"unknown objective {objective!r}")
    prob = cp.Problem(goal, cons)
    status, ms, detail = solve(prob)
    if status == "numerical_failure":
        return Solution(status, None, None, np.nan, ms, detail)
    if status != "optimal":
        y = None if equilibrium.dual_value is None else -np.asarray(equilibrium.dual_value)
        return Solution(status, None, y, np.inf if status == "infeasible" else np.nan, ms, detail)
    x = np.asarray(f.value)
    if margin:
        x = np.r_[x, float(s.value)]
    if sigma is not None:
        x = np.r_[x, np.asarray(sigma.value)]
    return Solution("optimal", x, None, float(prob.value), ms, detail)


def torque_scaling_cvxpy(grasp: Grasp, g: int, w: np.ndarray, joint_torques: np.ndarray,
                         torque_limits: np.ndarray, f_max=None, cone: str = "exact", m: int = DEFAULTS.cone_edges,
                         env: np.ndarray | None = None, G: np.ndarray | None = None) -> Solution:
    """min t  s.t.  G f (+ J_f^T sigma) = -w,  f in the cones,  sigma >= 0,
    |J_h^T f| <= t tau_max  (x = [f, t, sigma])."""
    G = _one_map(grasp, g, G)
    layout = force_layout(grasp.models, grasp.dim)
    k = grasp.num_contacts
    f, t = cp.Variable(layout.size), cp.Variable()
    sigma = None if env is None else cp.Variable(env.shape[1], nonneg=True)
    supplied = G @ f if sigma is None else G @ f + env @ sigma
    cons = [supplied == -w, cp.abs(joint_torques @ f) <= t * torque_limits] + _cone_constraints(
        f, layout, grasp.friction[g], grasp.torsion[g], float(grasp.torque_scale[g]), 0.0, cone, m)
    if f_max is not None:
        cons.append(cp.hstack([f[layout.normal(i)] for i in range(k)]) <= np.broadcast_to(f_max, (k,)))
    prob = cp.Problem(cp.Minimize(t), cons)
    status, ms, detail = solve(prob)
    if status != "optimal":
        return Solution(status, None, None, np.inf if status == "infeasible" else np.nan, ms, detail)
    x = np.r_[np.asarray(f.value), float(t.value)]
    if sigma is not None:
        x = np.r_[x, np.asarray(sigma.value)]
    return Solution("optimal", x, None, float(t.value), ms, detail)


def max_load_cvxpy(grasp: Grasp, g: int, w0: np.ndarray, w1: np.ndarray, f_max, cone: str = "exact",
                   m: int = DEFAULTS.cone_edges, env: np.ndarray | None = None, joint_torques: np.ndarray | None = None,
                   torque_limits: np.ndarray | None = None, G: np.ndarray | None = None) -> Solution:
    """max s  s.t.  G f (+ J_f^T sigma) = -(w0 + s w1),  f in the cones,  f_n <= f_max,
    sigma >= 0 (w0, w1 scaled), and |J_h^T f| <= tau_max when ``joint_torques`` = J_h^T
    (n_q, n_f) and ``torque_limits`` are given. x = [f, s, sigma]; the objective value is s."""
    G = _one_map(grasp, g, G)
    layout = force_layout(grasp.models, grasp.dim)
    k = grasp.num_contacts
    f = cp.Variable(layout.size)
    s = cp.Variable()
    fn = cp.hstack([f[layout.normal(i)] for i in range(k)])
    hand = G @ f
    sigma = None if env is None else cp.Variable(env.shape[1], nonneg=True)
    supplied = hand if sigma is None else hand + env @ sigma
    cons = [supplied == -(w0 + s * w1), fn <= np.broadcast_to(f_max, (k,))]
    cons += _cone_constraints(f, layout, grasp.friction[g], grasp.torsion[g],
                              float(grasp.torque_scale[g]), 0.0, cone, m)
    if joint_torques is not None:
        cons.append(cp.abs(joint_torques @ f) <= torque_limits)
    prob = cp.Problem(cp.Maximize(s), cons)
    status, ms, detail = solve(prob)
    if status != "optimal":
        return Solution(status, None, None, np.nan, ms, detail)
    x = np.r_[np.asarray(f.value), float(s.value)]
    if sigma is not None:
        x = np.r_[x, np.asarray(sigma.value)]
    return Solution("optimal", x, None, float(s.value), ms, detail)


def force_closure_exact_cvxpy(grasp: Grasp, tol: float):
    """max s  s.t.  G f = 0,  f_i - s inside cone_i,  0 <= s,  f_n <= 1."""
    G_all = grasp_map(grasp)
    G_all = G_all[None] if G_all.ndim == 2 else G_all
    N, D, _ = G_all.shape
    layout = force_layout(grasp.models, grasp.dim)
    closed, margin, cert, status = blank_closure(N, D)
    rank = np.array([np.linalg.matrix_rank(cone_span(grasp, g, G_all[g])) for g in range(N)])
    for g in range(N):
        G = G_all[g]
        if rank[g] < D:
            cert[g] = left_null_vector(cone_span(grasp, g, G))
            continue
        f = cp.Variable(layout.size)
        s = cp.Variable()
        internal = G @ f == 0
        fn = cp.hstack([f[layout.normal(i)] for i in range(grasp.num_contacts)])
        cons = [internal, s >= 0, fn <= 1] + _cone_constraints(
            f, layout, grasp.friction[g], grasp.torsion[g], float(grasp.torque_scale[g]), s, "exact", 8)
        status[g], _, _ = solve(cp.Problem(cp.Maximize(s), cons))
        margin[g] = max(float(s.value), 0.0) if s.value is not None else np.nan
        closed[g] = margin[g] > tol
        if not closed[g] and internal.dual_value is not None:
            d = cone_certificate(grasp, g, G, np.asarray(internal.dual_value))
            if d is not None:
                cert[g] = d
    return closure_result(grasp, closed, margin, rank, cert, status)


def positive_span_cvxpy(W: np.ndarray) -> tuple[float, str]:
    """max t  s.t.  W lambda = 0,  lambda >= t >= 0,  sum lambda <= 1;  returns (M t, status)."""
    D, M = W.shape
    lam = cp.Variable(M)
    t = cp.Variable()
    status, _, _ = solve(cp.Problem(cp.Maximize(t), [W @ lam == 0, lam >= t, t >= 0, cp.sum(lam) <= 1]))
    return (float(M * t.value) if t.value is not None else np.nan), status


def linear_closure_cvxpy(grasp: Grasp, W: np.ndarray, tol: float = 1e-7):
    """Rank test, then the positive-span LP (interior point), on wrench sets (N, D, M)."""
    W = W[None] if W.ndim == 2 else W
    N, D, _ = W.shape
    rank = numerical_rank(W)
    closed, margin, cert, status = blank_closure(N, D)
    for g in range(N):
        if rank[g] == D:
            margin[g], status[g] = positive_span_cvxpy(W[g])
    closed = (rank == D) & (margin > tol)
    return closure_result(grasp, closed, margin, rank, cert, status)


def form_closure_cvxpy(grasp: Grasp):
    return linear_closure_cvxpy(grasp, frictionless_wrenches(grasp))


def force_closure_linear_cvxpy(grasp: Grasp, m: int, pyramid: str):
    return linear_closure_cvxpy(grasp, primitive_wrenches(grasp, m, pyramid))


def hull_distance_cvxpy(W: np.ndarray) -> float:
    """min ||W lambda||  s.t.  lambda >= 0,  sum lambda = 1."""
    lam = cp.Variable(W.shape[1])
    prob = cp.Problem(cp.Minimize(cp.norm(W @ lam)), [lam >= 0, cp.sum(lam) == 1])
    status, _, _ = solve(prob)
    return float(prob.value) if status == "optimal" else np.nan


def load_capacity_cvxpy(p: LoadProblem) -> Solution:
    """max c . y  s.t.  G f + L y = 0,  f in the cones,  0 <= f_n <= f_max,
    sum_{i in group j} f_n,i <= F_j,  y_lo <= y <= y_hi  (x = [f, y]; objective -c . y)."""
    layout = p.layout
    k = len(layout.models)
    f, y = cp.Variable(layout.size), cp.Variable(len(p.c))
    fn = cp.hstack([f[layout.normal(i)] for i in range(k)])
    cons = [p.G @ f + p.L @ y == 0] + _cone_constraints(f, layout, p.mu, p.gamma, p.rho, 0.0, p.cone, p.m)
    bounded = np.isfinite(p.f_max)
    if bounded.any():
        cons.append(fn[np.flatnonzero(bounded)] <= p.f_max[bounded])
    for row, limit in zip(p.group_rows, p.group_max):
        if np.isfinite(limit):
            cons.append(row @ fn <= limit)
    for bound, side in ((p.y_lo, 1.0), (p.y_hi, -1.0)):
        keep = np.isfinite(bound)
        if keep.any():
            cons.append(side * y[np.flatnonzero(keep)] >= side * bound[keep])
    prob = cp.Problem(cp.Maximize(p.c @ y), cons)
    status, ms, detail = solve(prob)
    if status != "optimal":
        return Solution(status, None, None, np.nan, ms, detail)
    return Solution("optimal", np.r_[np.asarray(f.value), np.asarray(y.value)], None, -float(prob.value), ms, detail)
