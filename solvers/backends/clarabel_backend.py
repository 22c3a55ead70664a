"""Clarabel through its own Python API, set up once per problem and updated in place.

A solver is kept per problem structure ``key``, its sparsity pattern taken from a
structural mask. A new right-hand side or objective (another external wrench on the
same grasp) only overwrites data (``solver.update``, which needs presolve off and
explicit zeros kept). A new constraint matrix (another grasp) sets the solver up
again: Clarabel computes its equilibration scaling at set-up and keeps it through
updates, so updating A in place would make an answer depend on the problems solved
before it. Set-up costs a few tens of microseconds at grasp sizes.
"""

from __future__ import annotations

import threading
import time
from typing import Callable

import clarabel
import numpy as np
import scipy.sparse as sp

from graspq.limits import DEFAULTS

from ..program import ConvexProgram, Solution

_local = threading.local()

_STATUS = {
    "Solved": "optimal",
    "AlmostSolved": "optimal",
    "PrimalInfeasible": "infeasible",
    "AlmostPrimalInfeasible": "infeasible",
    "DualInfeasible": "unbounded",
    "AlmostDualInfeasible": "unbounded",
    "MaxTime": "time_limit",
}


def _settings(time_limit: float) -> clarabel.DefaultSettings:
    s = clarabel.DefaultSettings()
    s.verbose = False
    s.presolve_enable = False
    s.input_sparse_dropzeros = False
    s.chordal_decomposition_enable = False
    s.time_limit = float(time_limit)
    # tighter than Clarabel's 1e-8 defaults: margins and optimal forces are compared
    # with independent formulations at 1e-6 relative, and the extra iterations are few
    s.tol_gap_abs = s.tol_gap_rel = 1e-10
    s.tol_feas = 1e-10
    s.tol_ktratio = 1e-8
    return s


class _Persistent:
    """One Clarabel solver with a fixed sparsity pattern of A and diagonal P."""

    def __init__(self, program: ConvexProgram, mask: np.ndarray, time_limit: float):
        A, _, soc_sizes = program.stacked()
        cols, rows = np.nonzero(mask.T)  # column-major order = CSC data order
        self.rows, self.cols = rows, cols
        self.shape = A.shape
        self.n = program.n
        self.settings = _settings(time_limit)
        self.cones = []
        if len(program.b_eq):
            self.cones.append(clarabel.ZeroConeT(len(program.b_eq)))
        if len(program.b_in):
            self.cones.append(clarabel.NonnegativeConeT(len(program.b_in)))
        self.cones += [clarabel.SecondOrderConeT(s) for s in soc_sizes]
        self.solver = None
        self.matrix_data = None
        # CSC index arrays of the fixed pattern, so set-up only fills in values
        self.indices = self.rows.astype(np.int64)
        self.indptr = np.searchsorted(self.cols, np.arange(self.shape[1] + 1)).astype(np.int64)
        self.P_empty = sp.csc_matrix((self.n, self.n))
        self.diag = np.arange(self.n + 1, dtype=np.int64)
        self.A_csc = sp.csc_matrix((np.ones(len(self.rows)), self.indices, self.indptr), shape=self.shape)
        self.P_diag = sp.csc_matrix((np.ones(self.n), self.diag[:-1], self.diag), shape=(self.n, self.n))

    def _setup(self, A_values, p, q, b):
        # the solver copies its data at set-up, so one CSC container per pattern is refilled
        self.A_csc.data[:] = A_values
        if p is not None:
            self.P_diag.data[:] = p
        P = self.P_diag if p is not None else self.P_empty
        self.solver = clarabel.DefaultSolver(P, q, self.A_csc, b, self.cones, self.settings)

    def solve(self, program: ConvexProgram):
        A, b, _ = program.stacked()
        if A.shape != self.shape:
            raise ValueError("program does not match the cached structure")
        values = A[self.rows, self.cols]
        if np.count_nonzero(values) != np.count_nonzero(A):
            raise ValueError("program has a nonzero outside the cached sparsity pattern")
        p = program.p
        data = (values, None if p is None else p.copy())
        same = (self.matrix_data is not None and np.array_equal(values, self.matrix_data[0])
                and (p is None or np.array_equal(p, self.matrix_data[1])))
        if same:
            self.solver.update(q=program.q, b=b)
        else:
            self._setup(values, p, program.q, b)
            self.matrix_data = data
        return self.solver.solve()


def solve_clarabel(program: ConvexProgram, key=None, structure: Callable[[], ConvexProgram] | None = None,
                   time_limit: float = DEFAULTS.solver_time_limit_s) -> Solution:
    """Solve ``program``; with a ``key`` and a ``structure`` reuse the set-up solver.

    ``structure()`` returns a program of the same shape whose nonzeros mark every entry
    that can be nonzero for this key.
    """
    t0 = time.perf_counter()
    if key is None or structure is None:
        A, _, _ = program.stacked()
        runner = _Persistent(program, A != 0, time_limit)
    else:
        cache = getattr(_local, "cache", None)
        if cache is None:
            cache = _local.cache = {}
        runner = cache.get((key, time_limit))
        if runner is None:
            S, _, _ = structure().stacked()
            runner = _Persistent(program, S != 0, time_limit)
            if len(cache) > 256:
                cache.clear()
            cache[(key, time_limit)] = runner
    sol = runner.solve(program)
    ms = (time.perf_counter() - t0) * 1e3
    name = str(sol.status).split(".")[-1]
    status = _STATUS.get(name, "numerical_failure")
    x = np.asarray(sol.x)
    z = np.asarray(sol.z)
    n_eq = len(program.b_eq)
    if status == "optimal":
        return Solution(status, x, z[:n_eq].copy(), float(sol.obj_val), ms, name)
    if status == "infeasible":
        return Solution(status, None, z[:n_eq].copy(), np.inf, ms, name)
    return Solution(status, None, None, np.nan, ms, name)
