"""The /v1/quality measures of a batch of grasps, one plain dict per grasp.

Shared by ``POST /v1/quality`` (a batch of one) and synthesis, so that a measure has one
meaning and one implementation in every answer: the metric registry
(:mod:`meshes.metrics`), where each measure is computed once on the whole batch. Only
the splitting into per-grasp dicts loops in Python.
"""

from __future__ import annotations

from graspq import solvers
from graspq.errors import InvalidInput
from graspq.limits import DEFAULTS
from graspq.meshes.metrics import METRICS, Evaluation, names, timer

__all__ = ["quality_measures", "timer"]


def quality_measures(grasp: solvers.Grasp, m: int, wanted: set[str] | frozenset[str],
                     timings: dict | None = None, time_limit: float = DEFAULTS.solver_time_limit_s,
                     known: dict | None = None) -> list[dict]:
    """The measures named in ``wanted`` (quality metrics of the registry) for every grasp
    of the batch, as ``[{name: value}]``, in registry order; per-measure times add up in
    ``timings`` (ms). Each closure solver call stops after ``time_limit`` s (its
    ``status`` is then time_limit). ``known``: measures already computed for the batch
    (by synthesis), reported as they are.

    Values are numpy scalars and arrays; :func:`graspq.api.output.plain` makes them JSON.
    """
    ev = Evaluation(_registry_order(wanted), grasp, cone_edges=m, time_limit=time_limit,
                    known={k: v for k, v in (known or {}).items() if k in wanted}, timings=timings)
    values = {name: ev.value(name) for name in ev.names}
    return [{name: v[i] for name, v in values.items()} for i in range(ev.grasp.batch_size)]


def _registry_order(wanted) -> tuple[str, ...]:
    unknown = set(wanted) - set(names("quality"))
    if unknown:
        raise InvalidInput("metrics", "unknown", f"not quality measures: {sorted(unknown)}")
    return tuple(n for n in METRICS if n in wanted)
