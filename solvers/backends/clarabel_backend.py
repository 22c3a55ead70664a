"""Clarabel through its own Python API, set up once per problem and updated in place.

A solver is kept per problem structure ``key``, its sparsity pattern taken from a
structural mask, and every further problem of that structure (another external wrench,
another grasp) only overwrites its data in place (``solver.update``, which needs
presolve off and explicit zeros kept). Clarabel's own equilibration is off: it computes
its scaling at set-up and keeps it through updates, so an answer would depend on the
problems solved before. Each problem is equilibrated here instead, from its own data
alone (:func:`ruiz_scaling`, the same iteration Clarabel runs; none when the program is
balanced already, as programs about a grasp's conditioned frame mostly are), so an
updated solver gives bit for bit the answer a new one would, whatever came before.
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
RUIZ_ITERATIONS = 2  # fewer than Clarabel's 10: as reliable on these programs (the tests), and cheaper
# Rows and columns whose max-norms all lie within [1 / RUIZ_BALANCED, RUIZ_BALANCED] are left
# unscaled: programs written about a grasp's conditioned frame mostly are (hard contacts,
# any cone: norms 0.5 to 2), and on them Clarabel took as many iterations unscaled as
# scaled while the scaling cost a quarter of the call (bench/core.py, single_call).
RUIZ_BALANCED = 10.0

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
    s.equilibrate_enable = False  # in-place updates are then deterministic (module docstring)
    s.time_limit = float(time_limit)
    # tighter than Clarabel's 1e-8 defaults: margins and optimal forces are compared
    # with independent formulations at 1e-6 relative, and the extra iterations are few
    s.tol_gap_abs = s.tol_gap_rel = 1e-10
    s.tol_feas = 1e-10
    s.tol_ktratio = 1e-8
    return s


def ruiz_scaling(A: np.ndarray, p: np.ndarray | None, group: np.ndarray, starts: np.ndarray,
                 iters: int = RUIZ_ITERATIONS, bounds: tuple[float, float] = (1e-4, 1e4)):
    """Row scales e (m,) and column scales d (n,) that bring the rows and columns of
    E A D (and D P D, P = diag(p)) near unit max-norm: Ruiz's iteration; None (no scaling)
    when the program is balanced already (:func:`_balanced`). Rows of one
    group (``group`` (m,) the group of each row, ``starts`` the first row of each group;
    a second-order cone is one group) share their scale, which keeps every cone a cone.

    >>> A = np.array([[100.0, 0.0], [0.0, 0.01]])
    >>> e, d = ruiz_scaling(A, None, np.arange(2), np.arange(2), iters=10)
    >>> np.round(np.abs(A * e[:, None] * d), 6)
    array([[1., 0.],
           [0., 1.]])
    """
    m, n = A.shape
    absA = np.abs(A)
    absp = None if p is None else np.abs(p)
    if not m or _balanced(absA, absp):
        return None
    v = np.ones(m + n)  # [e; d] in one array: one ufunc call updates both
    e, d = v[:m], v[m:]
    lo, hi = bounds
    grouped = len(starts) < m
    norms = np.empty(m + n)
    for _ in range(iters):
        S = absA * e[:, None] * d
        if grouped:
            norms[:m] = np.maximum.reduceat(S.max(axis=1), starts)[group]
        else:
            S.max(axis=1, out=norms[:m])
        S.max(axis=0, out=norms[m:])
        if absp is not None:
            np.maximum(norms[m:], absp * d * d, out=norms[m:])
        # an empty row or column keeps its scale
        np.sqrt(norms, out=norms)
        np.divide(v, norms, out=v, where=norms > 0)
        np.minimum(np.maximum(v, lo, out=v), hi, out=v)  # clip: np.clip costs more on arrays this small
    return e, d


def _balanced(absA: np.ndarray, absp: np.ndarray | None) -> bool:
    """Every entry at most RUIZ_BALANCED and every nonzero row and column max-norm at least
    1 / RUIZ_BALANCED (a cone's rows then share a norm in that range too)."""
    if absA.max() > RUIZ_BALANCED:
        return False
    cols = absA.max(axis=0)
    if absp is not None:
        if absp.max() > RUIZ_BALANCED:
            return False
        cols = np.maximum(cols, absp)
    norms = np.concatenate((absA.max(axis=1), cols))
    nonzero = norms[norms > 0]
    return not nonzero.size or bool(nonzero.min() >= 1.0 / RUIZ_BALANCED)


class _Scaled:
    """A Clarabel solution mapped back from the equilibrated problem, with the time spent
    in Clarabel's own calls for it (``inside``, s: set-up if this problem made the solver,
    the data update, the solve). Clarabel's ``solve_time`` is not that time for an updated
    solver: it adds the set-up timed when the solver was made to every later solve."""

    def __init__(self, sol, scales: tuple[np.ndarray, np.ndarray] | None, inside: float):
        self.status, self.obj_val, self.inside = sol.status, sol.obj_val, inside
        self.x, self.z = np.asarray(sol.x), np.asarray(sol.z)
        if scales is not None:  # (e, d): row and column scales
            self.z = scales[0] * self.z
            self.x = scales[1] * self.x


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
        n_lin = len(program.b_eq) + len(program.b_in)
        sizes = [1] * n_lin + list(soc_sizes)
        self.starts = np.cumsum([0] + sizes[:-1]).astype(np.intp)
        self.group = np.repeat(np.arange(len(sizes)), sizes)
        self.solver = None
        self._q = None  # the q of the last solve when it was read-only (see run)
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
        p, q = program.p, program.q
        scales = ruiz_scaling(A, p, self.group, self.starts)
        if scales is not None:
            e, d = scales
            values = values * e[self.rows] * d[self.cols]
            q, b = q * d, b * e
            p = None if p is None else p * d * d
        return self.run(values, p, q, b, scales)

    def run(self, values, p, q, b, scales=None):
        """Solve with the A values ``values`` (CSC order of the pattern), diagonal ``p``
        (or None), q and b, all equilibrated already (``scales``: the (e, d) to map the
        answer back with, or None)."""
        t0 = time.perf_counter()
        if self.solver is None:
            self._setup(values, p, q, b)
        elif q is self._q:  # the same read-only q as the last solve (a cached program's): not sent again
            if p is None:
                self.solver.update(A=values, b=b)
            else:
                self.solver.update(P=p, A=values, b=b)
        elif p is None:
            self.solver.update(A=values, q=q, b=b)
        else:
            self.solver.update(P=p, A=values, q=q, b=b)
        self._q = q if not q.flags.writeable else None
        sol = self.solver.solve()
        return _Scaled(sol, scales, time.perf_counter() - t0)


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
        runner = persistent(key, structure, time_limit)
    return solution(runner.solve(program), len(program.b_eq), t0)


def persistent(key, structure: Callable[[], ConvexProgram], time_limit: float) -> "_Persistent":
    """This thread's solver for the structure ``key`` (made from ``structure()`` the first time)."""
    cache = getattr(_local, "cache", None)
    if cache is None:
        cache = _local.cache = {}
    runner = cache.get((key, time_limit))
    if runner is None:
        program = structure()
        S, _, _ = program.stacked()
        runner = _Persistent(program, S != 0, time_limit)
        if len(cache) > 256:
            cache.clear()
        cache[(key, time_limit)] = runner
    return runner


def _status_name(status) -> str:
    """Clarabel's status as its name ("Solved", ...), cached by status (str() of one costs microseconds)."""
    try:
        return _NAMES[status]
    except KeyError:
        name = _NAMES[status] = str(status).split(".")[-1]
        return name
    except TypeError:  # an unhashable status
        return str(status).split(".")[-1]


_NAMES: dict = {}


def solution(sol: "_Scaled", n_eq: int, t0: float) -> Solution:
    """The :class:`Solution` of a Clarabel answer (``n_eq`` equality rows first; ``t0``
    the call's perf_counter start, for its solve_ms)."""
    ms = (time.perf_counter() - t0) * 1e3
    name = _status_name(sol.status)
    status = _STATUS.get(name, "numerical_failure")
    x = np.asarray(sol.x)
    z = np.asarray(sol.z)
    inside = sol.inside * 1e3
    if status == "optimal":
        return Solution(status, x, z[:n_eq].copy(), float(sol.obj_val), ms, name, inside)
    if status == "infeasible":
        return Solution(status, None, z[:n_eq].copy(), np.inf, ms, name, inside)
    return Solution(status, None, None, np.nan, ms, name, inside)
