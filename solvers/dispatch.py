"""One table: which function solves which problem with which backend.

``SOLVERS[problem][backend]`` is the function; every backend of a problem takes the
same arguments and returns the same kind of answer (a :class:`~solvers.closure_result.
ClosureResult` for the closure tests, a :class:`~solvers.program.Solution` for one
:class:`~solvers.force_programs.ForceProblem`; for ``load_capacity`` a session
``(time_limit) -> (LoadProblem -> Solution)``). Backends:

* ``highs``: linear programs (HiGHS, dual simplex);
* ``clarabel``: linear, quadratic and second-order cone programs (Clarabel, set up
  once per problem structure);
* ``qpsolvers:<name>``: linear and quadratic programs through any installed qpsolvers
  solver, the answer checked (bare ``qpsolvers`` is ``qpsolvers:clarabel``);
* ``cvxpy``: the readable reference programs of :mod:`solvers.reference`;
* ``auto`` (where a problem has it): the first of ``AUTO[problem]`` that can solve the
  instance (the cheapest one: an LP solver for an LP).

>>> backends("optimal_forces")
('auto', 'clarabel', 'highs', 'qpsolvers', 'cvxpy')
>>> choose("optimal_forces", "auto", cones=False, quadratic=True)
'qpsolvers'
>>> solver("force_closure_exact", "clarabel").__name__
'exact_closure_clarabel'
>>> solver("form_closure", "gurobi")
Traceback (most recent call last):
...
graspq.errors.InvalidInput: backend: unknown backend 'gurobi'; expected 'highs' or 'cvxpy'
"""

from __future__ import annotations

from functools import lru_cache, partial
from typing import Callable

import numpy as np

from graspq.errors import InvalidInput
from graspq.limits import DEFAULTS

from .backends.clarabel_backend import solve_clarabel
from .backends.highs_backend import solve_highs
from .backends.highs_sequence import WarmHighs
from .backends.qpsolvers_backend import solve_qpsolvers
from .closure_fast import exact_closure_clarabel, linear_closure_highs
from .cones import frictionless_wrenches, primitive_wrenches
from .contacts import Grasp
from .force_programs import ForceProblem
from .load_programs import LoadProblem
from .program import Solution

DEFAULT_QP_SOLVER = "clarabel"


def _reference():
    # cvxpy takes about a second to import and only this backend needs it
    from . import reference

    return reference


# ------------------------------------------------------------ closure tests

def _form_closure_highs(grasp: Grasp, time_limit: float = DEFAULTS.solver_time_limit_s):
    return linear_closure_highs(grasp, frictionless_wrenches(grasp), time_limit)


def _form_closure_cvxpy(grasp: Grasp, time_limit: float = DEFAULTS.solver_time_limit_s):
    return _reference().form_closure_cvxpy(grasp)


def _linear_closure_highs(grasp: Grasp, m: int, pyramid: str, time_limit: float = DEFAULTS.solver_time_limit_s):
    return linear_closure_highs(grasp, primitive_wrenches(grasp, m, pyramid), time_limit)


def _linear_closure_cvxpy(grasp: Grasp, m: int, pyramid: str, time_limit: float = DEFAULTS.solver_time_limit_s):
    return _reference().force_closure_linear_cvxpy(grasp, m, pyramid)


def _exact_closure_cvxpy(grasp: Grasp, tol: float, time_limit: float = DEFAULTS.solver_time_limit_s):
    return _reference().force_closure_exact_cvxpy(grasp, tol)


# ------------------------------------------------------------ force programs

def _clarabel(p: ForceProblem, time_limit: float = DEFAULTS.solver_time_limit_s) -> Solution:
    return solve_clarabel(p.program(), p.key, p.structure, time_limit)


def _highs(p: ForceProblem, time_limit: float = DEFAULTS.solver_time_limit_s) -> Solution:
    return solve_highs(p.program(), time_limit)


def _qpsolvers(p: ForceProblem, time_limit: float = DEFAULTS.solver_time_limit_s, qp_solver: str = DEFAULT_QP_SOLVER) -> Solution:
    sol = solve_qpsolvers(p.program(), qp_solver)
    if sol.status == "numerical_failure" and sol.x is None:
        # qpsolvers does not say why it found nothing: an LP on the same constraints does
        if solve_highs(p.with_objective("min_normal_sum").program(), time_limit).status == "infeasible":
            return Solution("infeasible", None, None, np.inf, sol.solve_ms, "infeasible (confirmed by HiGHS)")
    return sol


def _forces_cvxpy(p: ForceProblem, time_limit: float = DEFAULTS.solver_time_limit_s) -> Solution:
    sol = _reference().optimal_forces_cvxpy(p.grasp, p.g, p.w, p.objective, p.f_max, p.cone, p.m, env=p.env,
                                            joint_torques=p.joint_torques, torque_limits=p.torque_limits, G=p.G)
    if p.objective == "max_margin":  # the reference maximises s; every backend reports the minimised -s
        sol.objective = -sol.objective
    return sol


def _torque_scaling_cvxpy(p: ForceProblem, time_limit: float = DEFAULTS.solver_time_limit_s) -> Solution:
    return _reference().torque_scaling_cvxpy(p.grasp, p.g, p.w, p.joint_torques, p.torque_limits, p.f_max,
                                             p.cone, p.m, env=p.env, G=p.G)


def _max_load_cvxpy(p: ForceProblem, time_limit: float = DEFAULTS.solver_time_limit_s) -> Solution:
    return _reference().max_load_cvxpy(p.grasp, p.g, p.w, p.load_rate, p.f_max, p.cone, p.m, env=p.env,
                                       joint_torques=p.joint_torques, torque_limits=p.torque_limits, G=p.G)


# ------------------------------------------------------------ load capacity (task quality)
# each backend is a session: ``session(time_limit)`` is a function LoadProblem -> Solution;
# HiGHS starts each LP of a session from the last optimal basis

def _load_highs(time_limit: float = DEFAULTS.solver_time_limit_s) -> Callable[[LoadProblem], Solution]:
    lp = WarmHighs(time_limit)

    def solve(p: LoadProblem) -> Solution:
        A, lo, hi = p.lp
        clo, chi = p.column_bounds()
        return lp.solve(p.cost(), A, lo, hi, clo, chi)
    return solve


def _load_clarabel(time_limit: float = DEFAULTS.solver_time_limit_s) -> Callable[[LoadProblem], Solution]:
    return lambda p: solve_clarabel(p.program(), time_limit=time_limit)


def _load_cvxpy(time_limit: float = DEFAULTS.solver_time_limit_s) -> Callable[[LoadProblem], Solution]:
    return _reference().load_capacity_cvxpy


SOLVERS: dict[str, dict[str, Callable]] = {
    "form_closure": {"highs": _form_closure_highs, "cvxpy": _form_closure_cvxpy},
    "force_closure_linear": {"highs": _linear_closure_highs, "cvxpy": _linear_closure_cvxpy},
    "force_closure_exact": {"clarabel": exact_closure_clarabel, "cvxpy": _exact_closure_cvxpy},
    "optimal_forces": {"clarabel": _clarabel, "highs": _highs, "qpsolvers": _qpsolvers, "cvxpy": _forces_cvxpy},
    "torque_scaling": {"clarabel": _clarabel, "cvxpy": _torque_scaling_cvxpy},
    "max_load": {"clarabel": _clarabel, "highs": _highs, "cvxpy": _max_load_cvxpy},
    "load_capacity": {"highs": _load_highs, "clarabel": _load_clarabel, "cvxpy": _load_cvxpy},
}
#: the backend of a follow-up problem when the first answer's backend does not solve it
FOLLOW_UP = {"torque_scaling": "clarabel"}
AUTO = {"optimal_forces": ("highs", "qpsolvers", "clarabel"), "max_load": ("highs", "clarabel"),
        "load_capacity": ("highs", "clarabel")}
# what each backend can take besides linear programs
_CONES = {"clarabel", "cvxpy"}
_QUADRATIC = {"clarabel", "qpsolvers", "cvxpy"}


def backends(problem: str) -> tuple[str, ...]:
    """The backend names ``problem`` accepts, ``auto`` first where it has one."""
    return (("auto",) if problem in AUTO else ()) + tuple(SOLVERS[problem])


def _family(problem: str, backend: str) -> str:
    """``backend`` without its option (``qpsolvers:osqp`` -> ``qpsolvers``), checked."""
    family = backend.partition(":")[0] if isinstance(backend, str) else backend
    names = backends(problem)
    if family not in names or (backend != family and family != "qpsolvers"):
        expected = (f"{names[0]!r} or {names[1]!r}" if len(names) == 2
                    else f"one of {names}")
        raise InvalidInput("backend", "unknown_backend", f"unknown backend {backend!r}; expected {expected}",
                           backend=str(backend), expected=list(names))
    return family


def choose(problem: str, backend: str, cones: bool = False, quadratic: bool = False) -> str:
    """The backend that solves an instance of ``problem``: ``backend`` itself, checked
    against what the instance needs (second-order ``cones``, a ``quadratic`` objective),
    or for ``auto`` the first of ``AUTO[problem]`` that can."""
    try:
        return _choose_cached(problem, backend, cones, quadratic)
    except TypeError:  # an unhashable argument: decided (and refused) without the cache
        return _choose(problem, backend, cones, quadratic)


def _choose(problem: str, backend: str, cones: bool, quadratic: bool) -> str:
    family = _family(problem, backend)
    if family == "auto":
        return next(b for b in AUTO[problem] if b in SOLVERS[problem]
                    and (not cones or b in _CONES) and (not quadratic or b in _QUADRATIC))
    if cones and family not in _CONES:
        raise InvalidInput("backend", "unsupported", f"backend {backend!r} cannot solve exact (second-order) cones",
                           backend=backend)
    if quadratic and family not in _QUADRATIC:
        raise InvalidInput("backend", "unsupported",
                           f"backend {backend!r} solves linear objectives only; use qpsolvers for min_norm",
                           backend=backend)
    return backend


# a pure function of its arguments, asked once per call (a few microseconds each time)
_choose_cached = lru_cache(maxsize=256)(_choose)


def solver(problem: str, backend: str, qp_solver: str = DEFAULT_QP_SOLVER) -> Callable:
    """The function that solves ``problem`` with ``backend`` (not ``auto``: see :func:`choose`).

    A ``qpsolvers`` backend runs ``qp_solver`` unless the name says another
    (``qpsolvers:osqp``)."""
    family = _family(problem, backend)
    if family == "auto":
        raise InvalidInput("backend", "unknown_backend", "choose a backend for 'auto' first", backend=backend)
    fn = SOLVERS[problem][family]
    if family == "qpsolvers":
        fn = partial(fn, qp_solver=backend.partition(":")[2] or qp_solver)
    return fn


def follow_up(problem: str, backend: str) -> Callable:
    """The solver of a follow-up ``problem`` asked about an answer of ``backend`` (the
    torque-scaling report of an infeasible torque-limited plan): the same backend where
    ``problem`` has it, else ``FOLLOW_UP[problem]``."""
    family = backend if backend in SOLVERS[problem] else FOLLOW_UP[problem]
    return SOLVERS[problem][family]
