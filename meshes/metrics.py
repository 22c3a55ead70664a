"""Every grasp metric in one registry: its name, how it is computed, which way is better.

A :class:`Metric` is a measure of a grasp: the function that computes it for a batch of
N grasps (from an :class:`Evaluation`, which shares the work several metrics need), its
direction (``higher_is_better``, and ``invalid``, the value of a grasp that has no
contacts, which ranks it last), what it needs, where the service uses it, and a one-line
description. Uses:

* ``quality``: a measure of POST /v1/quality, and of each synthesized grasp's ``quality``;
* ``rank``: a metric POST /v1/grasps/rank (and the batch runner) sorts grasps by;
* ``synthesis``: a metric synthesis ranks its grasps by.

The request schemas' metric names, ranking (:mod:`meshes.ranking`), synthesis, the
batch runner's robust columns and docs/metrics.md are all derived from :data:`METRICS`.

>>> names("synthesis")
('epsilon_l1', 'robust_epsilon', 'robust_lower', 'force_closure_probability', 'gravity_resistance', 'max_disturbance', 'perturbation_closure')
>>> METRICS["force_closure_probability"].needs
frozenset({'robust'})
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from graspq import solvers
from graspq.errors import InvalidInput
from graspq.limits import DEFAULTS

from .robust import RobustQuality

Task = solvers.Task

USES = ("quality", "rank", "synthesis")

#: What a metric may need, besides the contacts every metric takes.
NEEDS = {
    "cones": "linearised friction cones (`cone_edges` pyramid edges)",
    "hull": "the convex hull of the primitive wrenches (qhull)",
    "volume": "the whole hull of every grasp, also of those that are not closed",
    "projections": "the hulls of the wrenches' force and torque parts",
    "solver": "a conic program per grasp (LP or SOCP), stopped at the solver time limit",
    "robust": "Monte Carlo perturbations of the contacts on the mesh (the request's `robust`)",
    "task": "the task: the object's mass and centre of mass, gravity and the gripper's force limit (`Task`)",
    "contour": "the object's surface points, e.g. the mesh's vertices (their convex hull's vertices are used)",
}


@contextmanager
def timer(timings: dict, name: str):
    """Add the time spent in the block to ``timings[name]``, in milliseconds."""
    t0 = time.perf_counter()
    yield
    timings[name] = timings.get(name, 0.0) + (time.perf_counter() - t0) * 1e3


@dataclass(frozen=True)
class Metric:
    """One grasp metric. ``compute(ev)`` gives one value per grasp of the evaluation:
    an array (N,) for a scalar metric, (N, D) for a wrench, or N plain dicts for a report
    (a closure test, a bracket). ``higher_is_better`` is None for values that are not
    an order (reports, wrenches)."""

    name: str
    compute: Callable[["Evaluation"], Any]
    description: str
    uses: frozenset[str]
    needs: frozenset[str] = frozenset()
    higher_is_better: bool | None = True
    robust_statistic: str | None = None  # the RobustQuality field it is, for robust metrics

    @property
    def invalid(self) -> float | None:
        """The value of a grasp without contacts: the worst there is."""
        if self.higher_is_better is None:
            return None
        return -np.inf if self.higher_is_better else np.inf

    @property
    def sortable(self) -> bool:
        return self.higher_is_better is not None


def _lazy(value_or_function):
    return value_or_function() if callable(value_or_function) else value_or_function


class Evaluation:
    """N grasps and the work their metrics share, each piece done at most once.

    ``names``: the metrics wanted (their needs decide how the wrench-space hull is
    built). ``grasp``: the batch of contacts, a :class:`solvers.Grasp` or a function
    making it when first needed. ``robust``: their robust statistics, a
    :class:`meshes.robust.RobustQuality` or a function computing it. ``known``: values
    computed elsewhere (synthesis's epsilon_l1), used as they are. Shared pieces add
    their time to ``timings`` (ms) under their own names. ``task``: a :class:`Task`
    (mass, centre of mass, gravity, grip-force limit) for the task metrics; ``contour``:
    the object's surface points (M, d), or a function giving them.
    """

    def __init__(self, names, grasp=None, robust=None, cone_edges: int = DEFAULTS.cone_edges,
                 time_limit: float = DEFAULTS.solver_time_limit_s, known: dict | None = None,
                 timings: dict | None = None, task: Task | None = None, contour=None):
        self.names = tuple(names)
        unknown = [n for n in self.names if n not in METRICS]
        if unknown:
            raise InvalidInput("metrics", "unknown", f"unknown metric {unknown[0]!r}; expected one of {tuple(METRICS)}")
        self.needs = frozenset().union(*(METRICS[n].needs for n in self.names))
        self.cone_edges, self.time_limit = cone_edges, time_limit
        self.known = {} if known is None else known
        self.timings = {} if timings is None else timings
        self._grasp, self._robust = grasp, robust
        self._task, self._contour = task, contour
        self._cache: dict = {}

    def value(self, name: str):
        """The metric's values for the N grasps."""
        if name in self.known:
            return self.known[name]
        return self._once(("metric", name), lambda: METRICS[name].compute(self))

    def _once(self, key, compute):
        if key not in self._cache:
            self._cache[key] = compute()
        return self._cache[key]

    @property
    def grasp(self) -> solvers.Grasp:
        """The contacts as one batch (a batch of one stays a batch)."""
        return self._once("grasp", lambda: _lazy(self._grasp).select(slice(None)))

    @property
    def robust(self) -> RobustQuality:
        if self._robust is None:
            raise InvalidInput("robust", "required", f"metrics {sorted(n for n in self.names if 'robust' in METRICS[n].needs)} "
                               "need robust sampling")
        return self._once("robust", lambda: _lazy(self._robust))

    def _needing(self, need: str) -> list[str]:
        return sorted(n for n in self.names if need in METRICS[n].needs)

    @property
    def task(self) -> Task:
        if self._task is None:
            raise InvalidInput("task", "required", f"metrics {self._needing('task')} need a task: the object's "
                               "mass and center_of_mass, gravity and the gripper's force_limit")
        return self._task

    @property
    def contour(self) -> np.ndarray:
        if self._contour is None:
            raise InvalidInput("contour", "required", f"metrics {self._needing('contour')} need the object's "
                               "contour (surface points)")
        return self._once("contour", lambda: np.asarray(_lazy(self._contour), float))

    @property
    def shares_hull(self) -> bool:
        """Several hull measures wanted: they come from one wrench-space computation."""
        return sum("hull" in METRICS[n].needs for n in self.names if n not in self.known) > 1

    def wrench_space(self) -> solvers.quality.WrenchSpaceQuality:
        def compute():
            with timer(self.timings, "wrench_space"):
                return solvers.wrench_space_quality(
                    self.grasp, self.cone_edges, signed="signed_epsilon_l1" in self.names,
                    volume="volume" in self.needs, projections="projections" in self.needs)
        return self._once("wrench_space", compute)

    def grasp_matrix(self):
        def compute():
            with timer(self.timings, "grasp_matrix"):
                return solvers.grasp_matrix_measures(self.grasp)
        return self._once("grasp_matrix", compute)

    def timed(self, name: str, compute):
        """``compute()`` once, timed under ``name``."""
        def run():
            with timer(self.timings, name):
                return compute()
        return self._once(("timed", name), run)

    def closure(self, test: str) -> solvers.ClosureResult:
        """One of the closure tests (force_closure, force_closure_linearized, form_closure)."""
        g, m, t = self.grasp, self.cone_edges, self.time_limit
        run = {"force_closure": lambda: solvers.force_closure_exact(g, time_limit=t),
               "force_closure_linearized": lambda: solvers.force_closure_linear(g, m, time_limit=t),
               "form_closure": lambda: solvers.form_closure(g, time_limit=t)}[test]
        return self.timed(test, run)


# ------------------------------------------------------------------ the computations

def _hull_field(name: str):
    def compute(ev: Evaluation):
        return getattr(ev.wrench_space(), name)
    return compute


def _alone_or_shared(name: str, alone):
    """A hull measure wanted alone takes its own solver function (``alone(grasp, m)``);
    wanted with other hull measures, it comes from their one wrench-space computation."""
    def compute(ev: Evaluation) -> np.ndarray:
        if ev.shares_hull:
            return getattr(ev.wrench_space(), name)
        with timer(ev.timings, "wrench_space"):
            return np.atleast_1d(alone(ev.grasp, ev.cone_edges))
    return compute


def closure_reports(res: solvers.ClosureResult) -> list[dict]:
    """One plain dict per grasp of a closure test (the certificate None where closed)."""
    return [{"closed": bool(res.closed[i]), "margin": float(res.margin[i]), "rank": int(res.rank[i]),
             "certificate": None if np.isnan(res.certificate[i]).any() else res.certificate[i],
             "status": str(res.status[i])}
            for i in range(len(res.closed))]


def _closure(test: str):
    def compute(ev: Evaluation) -> list[dict]:
        return closure_reports(ev.closure(test))
    return compute


def _force_closure_margin(ev: Evaluation) -> np.ndarray:
    """The exact-closure margin where closed, else 0."""
    res = ev.closure("force_closure")
    return np.where(np.atleast_1d(res.closed), np.atleast_1d(res.margin), 0.0)


def _epsilon_linf(ev: Evaluation) -> np.ndarray:
    return np.atleast_1d(ev.timed("epsilon_linf", lambda: solvers.epsilon_linf(ev.grasp, ev.cone_edges)))


def _matrix_field(name: str):
    def compute(ev: Evaluation):
        return getattr(ev.grasp_matrix(), name)
    return compute


def _exact_cone_epsilon(ev: Evaluation) -> list[dict]:
    b = ev.timed("exact_cone_epsilon", lambda: solvers.exact_cone_epsilon(ev.grasp, m0=ev.cone_edges))
    return [{"lower": b.lower[i], "upper": b.upper[i], "cone_edges": b.edges[i], "converged": b.converged[i]}
            for i in range(len(b.lower))]


def _robust_field(name: str):
    def compute(ev: Evaluation) -> np.ndarray:
        return getattr(ev.robust, name)
    return compute


def _gravity_resistance(ev: Evaluation) -> np.ndarray:
    r = ev.timed("gravity_resistance", lambda: solvers.gravity_resistance(
        ev.grasp, ev.task, m=ev.cone_edges, time_limit=ev.time_limit))
    return r.value


def _max_disturbance(ev: Evaluation) -> np.ndarray:
    r = ev.timed("max_disturbance", lambda: solvers.max_disturbance(
        ev.grasp, ev.task, m=ev.cone_edges, time_limit=ev.time_limit))
    return r.value


def _perturbation_closure(ev: Evaluation) -> np.ndarray:
    return ev.timed("perturbation_closure", lambda: solvers.perturbation_closure(
        ev.grasp, ev.contour, ev.cone_edges))


def _metric(name, compute, description, uses, needs=(), higher_is_better=True, robust_statistic=None):
    return Metric(name, compute, description, frozenset(uses), frozenset(needs), higher_is_better,
                  robust_statistic)


Q, R, S = "quality", "rank", "synthesis"
_HULL = ("cones", "hull")
_ROBUST = ("robust",)

#: The registry, in the order the request schemas list the names.
METRICS: dict[str, Metric] = {m.name: m for m in [
    _metric("force_closure", _closure("force_closure"), "Exact-cone force closure (SOCP).",
            [Q], ["solver"], None),
    _metric("force_closure_linearized", _closure("force_closure_linearized"),
            "Linearised force closure (LP).", [Q], ["cones", "solver"], None),
    _metric("form_closure", _closure("form_closure"), "Form closure (frictionless).", [Q], ["solver"], None),
    _metric("epsilon_l1", _alone_or_shared("epsilon_l1", solvers.epsilon_l1),
            "Ferrari-Canny epsilon (L1 GWS), scaled units per unit total normal force.", [Q, R, S], _HULL),
    _metric("epsilon_linf", _epsilon_linf,
            "epsilon of the L-infinity GWS, per unit largest normal force.", [Q], _HULL),
    _metric("signed_epsilon_l1", _alone_or_shared("signed_epsilon_l1", solvers.signed_epsilon_l1),
            "epsilon_l1 if closed, else minus the distance from the origin to the GWS.", [Q, R],
            [*_HULL, "solver"]),
    _metric("volume_l1", _hull_field("volume_l1"),
            "Volume of the L1 grasp wrench space (scaled units^D).", [Q], [*_HULL, "volume"]),
    _metric("delta_l1", _hull_field("delta_l1"), "Radius of the D-ball with the GWS volume.", [Q, R],
            [*_HULL, "volume"]),
    _metric("force_closure_margin", _force_closure_margin,
            "Exact-cone force-closure margin (the SOCP optimum) when closed, else 0.", [R], ["solver"]),
    _metric("epsilon_force", _hull_field("epsilon_force"),
            "epsilon of the GWS projected onto force space.", [Q], [*_HULL, "projections"]),
    _metric("epsilon_torque", _hull_field("epsilon_torque"),
            "epsilon of the GWS projected onto (scaled) torque space.", [Q], [*_HULL, "projections"]),
    _metric("worst_wrench", _hull_field("worst_wrench"), "Unit outward normal of the nearest GWS facet.",
            [Q], _HULL, None),
    _metric("sigma_min", _matrix_field("sigma_min"), "Smallest singular value of G.", [Q]),
    _metric("isotropy", _matrix_field("isotropy"), "sigma_min / sigma_max of G.", [Q]),
    _metric("ellipsoid_volume", _matrix_field("ellipsoid_volume"), "sqrt(det(G G^T)).", [Q]),
    _metric("exact_cone_epsilon", _exact_cone_epsilon, "Bracket of the exact-cone epsilon_l1.", [Q],
            _HULL, None),
    _metric("robust_epsilon", _robust_field("mean_epsilon"),
            "Mean epsilon_l1 over the perturbed copies of the contacts.", [R, S], _ROBUST,
            robust_statistic="mean_epsilon"),
    _metric("robust_lower", _robust_field("lower_epsilon"),
            "Lower percentile of epsilon_l1 over the perturbed copies.", [R, S], _ROBUST,
            robust_statistic="lower_epsilon"),
    _metric("robust_std_epsilon", _robust_field("std_epsilon"),
            "Standard deviation of epsilon_l1 over the perturbed copies.", [],
            _ROBUST, False, robust_statistic="std_epsilon"),
    _metric("force_closure_probability", _robust_field("force_closure_probability"),
            "Fraction of the perturbed copies that are force closed, 0 to 1.", [R, S], _ROBUST,
            robust_statistic="force_closure_probability"),
    # task metrics: ranking and synthesis on a mesh carry the task (the object's mass, centre
    # of mass and gravity; the gripper's grip force) and the contour
    _metric("gravity_resistance", _gravity_resistance,
            "Largest multiple of the object's weight held with the grip-force limit, in g (>= 1 holds it).",
            [R, S], ["cones", "solver", "task"]),
    _metric("max_disturbance", _max_disturbance,
            "Largest force at the centre of mass resisted in every direction, in units of the weight.",
            [R, S], ["cones", "solver", "task"]),
    _metric("perturbation_closure", _perturbation_closure,
            "Largest unit-force disturbance anywhere on the object per unit L1 contact force, 0 to 1.",
            [R, S], ["cones", "hull", "contour"]),
]}


#: The metric synthesis, ranking and ``graspq rank`` sort by unless told otherwise: the one
#: with the best pooled ROC AUC against simulated success in bench/validity.py (README's
#: validity table; docs/metrics.md).
DEFAULT_METRIC = "max_disturbance"
#: The metric point-contact synthesis ranks by unless told otherwise (the task metrics are
#: for parallel jaws; point contacts take epsilon_l1 or a robust metric).
DEFAULT_POINT_METRIC = "epsilon_l1"


def names(use: str) -> tuple[str, ...]:
    """The metrics usable for ``use`` (quality, rank or synthesis), in registry order."""
    if use not in USES:
        raise InvalidInput("use", "unknown", f"unknown use {use!r}; expected one of {USES}")
    return tuple(n for n, m in METRICS.items() if use in m.uses)


def needs_robust(name: str) -> bool:
    return "robust" in METRICS[name].needs


def needs_task(name: str) -> bool:
    """Whether the metric holds the object against a task (its weight, or the contour's
    disturbances): the task metrics of parallel-jaw ranking and synthesis."""
    return bool(METRICS[name].needs & {"task", "contour"})


#: Robust statistics by metric name: the columns the batch runner writes.
ROBUST_STATISTICS = {n: m.robust_statistic for n, m in METRICS.items() if m.robust_statistic}


def markdown_table() -> str:
    """docs/metrics.md's table of the registry."""
    def cell(s):
        return ", ".join(sorted(s, key=lambda x: (USES + tuple(NEEDS)).index(x))) or "-"
    rows = ["| metric | uses | better | invalid grasp | needs | description |",
            "| --- | --- | --- | --- | --- | --- |"]
    for m in METRICS.values():
        better = "-" if m.higher_is_better is None else ("higher" if m.higher_is_better else "lower")
        invalid = "-" if m.invalid is None else f"{m.invalid:g}"
        rows.append(f"| `{m.name}` | {cell(m.uses)} | {better} | {invalid} | {cell(m.needs)} | "
                    f"{m.description} |")
    needs = [f"- `{k}`: {v}" for k, v in NEEDS.items()]
    return "\n".join(rows + ["", "Needs:", ""] + needs) + "\n"
