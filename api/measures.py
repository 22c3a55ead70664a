"""The /v1/quality measures of a batch of grasps, one plain dict per grasp.

Shared by ``POST /v1/quality`` (a batch of one), synthesis and ranking, so that a measure
has one meaning and one implementation in every answer. Each solver is called once on
the whole batch; only the splitting into per-grasp dicts loops in Python.
"""

from __future__ import annotations

import time
from contextlib import contextmanager

import numpy as np

from graspq import solvers

HULL_FIELDS = frozenset({"epsilon_l1", "signed_epsilon_l1", "volume_l1", "delta_l1", "epsilon_force",
                         "epsilon_torque", "worst_wrench"})
MATRIX_FIELDS = frozenset({"sigma_min", "isotropy", "ellipsoid_volume"})


@contextmanager
def timer(timings: dict, name: str):
    t0 = time.perf_counter()
    yield
    timings[name] = timings.get(name, 0.0) + (time.perf_counter() - t0) * 1e3


def _closures(res: solvers.ClosureResult) -> list[dict]:
    return [{"closed": bool(res.closed[i]), "margin": float(res.margin[i]), "rank": int(res.rank[i]),
             "certificate": None if np.isnan(res.certificate[i]).any() else res.certificate[i],
             "status": str(res.status[i])}
            for i in range(len(res.closed))]


def quality_measures(grasp: solvers.Grasp, m: int, wanted: set[str] | frozenset[str],
                     timings: dict | None = None, time_limit: float = 10.0) -> list[dict]:
    """The measures named in ``wanted`` (names of ``schemas.QUALITY_METRICS``) for every
    grasp of the batch, as ``[{name: value}]``; per-measure times add up in ``timings`` (ms).
    Each closure solver call stops after ``time_limit`` s (its ``status`` is then time_limit).

    Values are numpy scalars and arrays; :func:`service.analyze._plain` makes them JSON.
    """
    t = {} if timings is None else timings
    g = grasp.select(slice(None))  # always a batch: results carry the batch axis
    n = g.batch_size
    out: list[dict] = [{} for _ in range(n)]

    def put(name: str, values) -> None:
        for i in range(n):
            out[i][name] = values[i]

    if wanted & HULL_FIELDS:
        with timer(t, "wrench_space"):
            q = solvers.wrench_space_quality(
                g, m, signed=bool(wanted & {"signed_epsilon_l1", "worst_wrench"}),
                volume=bool(wanted & {"volume_l1", "delta_l1"}),
                projections=bool(wanted & {"epsilon_force", "epsilon_torque"}))
        for name in sorted(HULL_FIELDS & wanted):
            put(name, getattr(q, name))
    for name, test in (("force_closure", lambda: solvers.force_closure_exact(g, time_limit=time_limit)),
                       ("force_closure_linearized", lambda: solvers.force_closure_linear(g, m, time_limit=time_limit)),
                       ("form_closure", lambda: solvers.form_closure(g, time_limit=time_limit))):
        if name in wanted:
            with timer(t, name):
                put(name, _closures(test()))
    if "epsilon_linf" in wanted:
        with timer(t, "epsilon_linf"):
            put("epsilon_linf", solvers.epsilon_linf(g, m))
    if wanted & MATRIX_FIELDS:
        with timer(t, "grasp_matrix"):
            gm = solvers.grasp_matrix_measures(g)
        for name in sorted(MATRIX_FIELDS & wanted):
            put(name, getattr(gm, name))
    if "exact_cone_epsilon" in wanted:
        with timer(t, "exact_cone_epsilon"):
            b = solvers.exact_cone_epsilon(g, m0=m)
        put("exact_cone_epsilon", [{"lower": b.lower[i], "upper": b.upper[i], "cone_edges": b.edges[i],
                                    "converged": b.converged[i]} for i in range(n)])
    return out
