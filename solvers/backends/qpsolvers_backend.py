"""Quadratic programs through qpsolvers, with the answer checked, not trusted.

Some QP solvers report success at loose tolerances; a solution whose constraint
violation exceeds ``tol`` is returned as ``numerical_failure``.
"""

from __future__ import annotations

import time

import numpy as np
import qpsolvers
import scipy.sparse as sp

from graspq.errors import InvalidInput

from ..program import ConvexProgram, Solution

# Tight settings per solver: defaults of first-order solvers are around 1e-3.
_OPTIONS = {
    "osqp": {"eps_abs": 1e-10, "eps_rel": 1e-10, "max_iter": 200000, "polishing": True, "verbose": False},
    "clarabel": {"verbose": False},
    "highs": {},
    "scs": {"eps_abs": 1e-9, "eps_rel": 1e-9, "verbose": False},
}


def available_qp_solvers() -> list[str]:
    return list(qpsolvers.available_solvers)


def solve_qpsolvers(program: ConvexProgram, solver: str = "osqp", tol: float = 1e-7) -> Solution:
    if program.has_cones:
        raise InvalidInput("program", "unsupported", "qpsolvers backend takes linear constraints only")
    if solver not in qpsolvers.available_solvers:
        raise InvalidInput("qp_solver", "not_installed",
                           f"QP solver {solver!r} is not installed; available: {available_qp_solvers()}",
                           available=available_qp_solvers())
    t0 = time.perf_counter()
    n = program.n
    p = program.p if program.p is not None else np.zeros(n)
    P = sp.csc_matrix(np.diag(p))
    G = sp.csc_matrix(program.A_in) if len(program.b_in) else None
    A = sp.csc_matrix(program.A_eq) if len(program.b_eq) else None
    problem = qpsolvers.Problem(P, program.q, G, program.b_in if G is not None else None,
                                A, program.b_eq if A is not None else None)
    sol = qpsolvers.solve_problem(problem, solver=solver, **_OPTIONS.get(solver, {}))
    ms = (time.perf_counter() - t0) * 1e3
    if not sol.found or sol.x is None:
        # qpsolvers does not say why; the caller tells infeasible from failure by an LP.
        return Solution("numerical_failure", None, None, np.nan, ms, f"{solver}: no solution found")
    x = np.asarray(sol.x, float)
    viol = program.violation(x)
    scale = 1.0 + float(np.abs(program.b_eq).max(initial=0.0))
    if not np.isfinite(x).all() or viol > tol * scale:
        return Solution("numerical_failure", x, None, np.nan, ms,
                        f"{solver} reported success but violates a constraint by {viol:.3g}")
    y = None if sol.y is None else np.asarray(sol.y, float)
    obj = float(0.5 * x @ (p * x) + program.q @ x)
    return Solution("optimal", x, y, obj, ms, solver)
