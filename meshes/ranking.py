"""Rank candidate grasps on a mesh: compute a metric in batch, sort, keep the indices.

Candidates are either contact sets (positions and inward normals, (N, k, 3)) or
parallel-jaw grasps (:class:`meshes.parallel_jaw.JawGrasps`), whose contacts are
found by closing the jaws on the mesh. A parallel-jaw grasp whose jaws touch nothing
gets no contacts and ranks last, marked ``valid = False``, with the metric's
``invalid`` value. Metrics and their directions come from :mod:`meshes.metrics`;
:func:`best_first` is the one sort every ranking uses (this module's and synthesis's).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from graspq import solvers
from graspq.errors import InvalidInput
from graspq.limits import DEFAULTS

from .gripper import ParallelJawGripper
from .metrics import METRICS as REGISTRY
from .metrics import Evaluation, names, needs_robust
from .parallel_jaw import JawGrasps, jaw_contacts
from .robust import Perturbation, robust_quality

METRICS = names("rank")
ROBUST = tuple(n for n in METRICS if needs_robust(n))
SORTABLE = tuple(n for n, m in REGISTRY.items() if m.sortable)


@dataclass
class Ranking:
    """``order`` (N,): original indices, best first; ``value`` (N,) the metric in that
    order; ``valid`` (N,) in that order; ``positions``/``normals`` (N, k, 3) the
    contacts in that order (NaN for invalid parallel-jaw grasps)."""

    metric: str
    order: np.ndarray
    value: np.ndarray
    valid: np.ndarray
    positions: np.ndarray
    normals: np.ndarray


def best_first(metric: str, value) -> np.ndarray:
    """Indices that sort ``value`` best first by the metric's direction; stable, so ties
    keep their input order.

    >>> best_first("epsilon_l1", [0.1, 0.3, -np.inf, 0.3]).tolist()
    [1, 3, 0, 2]
    >>> best_first("robust_std_epsilon", [0.2, 0.1, np.inf]).tolist()
    [1, 0, 2]
    """
    m = _sortable(metric)
    value = np.asarray(value, float)
    return np.argsort(-value if m.higher_is_better else value, kind="stable")


def _sortable(metric: str):
    if metric not in SORTABLE:
        raise InvalidInput("metric", "unknown", f"unknown metric {metric!r}; expected one of {SORTABLE}")
    return REGISTRY[metric]


def constant_torsion(torsional_friction: float):
    """The torsion rule of point contacts: the same coefficient whatever the friction."""
    return lambda mu: np.full(np.shape(mu), float(torsional_friction))


def _contacts(mesh, candidates, gripper: ParallelJawGripper, model: str, torsional_friction: float):
    """(positions, normals, valid, model, torsion rule) of the candidates."""
    if isinstance(candidates, JawGrasps):
        c = jaw_contacts(mesh, candidates)
        return c.positions, c.normals, c.found, "soft", gripper.torsional_friction
    positions, normals = (np.asarray(a, float) for a in candidates)
    if positions.ndim != 3 or positions.shape != normals.shape or positions.shape[-1] != 3:
        raise InvalidInput("candidates", "shape", "contact candidates must be positions and normals of shape (N, k, 3)")
    return positions, normals, np.ones(len(positions), bool), model, constant_torsion(torsional_friction)


def contact_evaluation(mesh: trimesh.Trimesh, positions: np.ndarray, normals: np.ndarray, metrics,
                       center, torque_scale: float, friction: float, model: str, torsion,
                       robust: Perturbation | None = Perturbation(), cone_edges: int = DEFAULTS.cone_edges,
                       seed: int = 0, known: dict | None = None) -> Evaluation:
    """The :class:`~meshes.metrics.Evaluation` of contact sets (N, k, 3) on ``mesh``: the
    grasp batch and the robust statistics are computed when a metric first needs them."""
    def grasp():
        return solvers.make_grasp(positions, normals, friction=friction, model=model,
                                  torsional_friction=torsion(np.full(positions.shape[:2], friction)),
                                  center=center, torque_scale=torque_scale)

    def robust_stats():
        return robust_quality(mesh, positions, normals, friction, model, torsion, center, torque_scale,
                              robust, cone_edges, seed)

    return Evaluation(metrics, grasp, None if robust is None else robust_stats, cone_edges, known=known)


def evaluate(mesh: trimesh.Trimesh, candidates, metrics, center, torque_scale: float,
             friction: float = DEFAULTS.friction, model: str = DEFAULTS.contact_model,
             torsional_friction: float = DEFAULTS.torsional_friction,
             gripper: ParallelJawGripper = ParallelJawGripper(), robust: Perturbation | None = Perturbation(),
             cone_edges: int = DEFAULTS.cone_edges, seed: int = 0):
    """``(values, valid, positions, normals)``: ``values[name]`` per candidate for every
    metric named (None for candidates without contacts), in input order.

    Contact sets use ``model``, ``friction`` and ``torsional_friction``; parallel-jaw
    grasps use soft fingers with the gripper's pad torsion.
    """
    positions, normals, valid, model, torsion = _contacts(mesh, candidates, gripper, model, torsional_friction)
    ok = np.flatnonzero(valid)
    values = {}
    ev = contact_evaluation(mesh, positions[ok], normals[ok], metrics, center, torque_scale, friction,
                            model, torsion, robust, cone_edges, seed) if ok.size else None
    for name in metrics:
        v = np.full(len(positions), None, object)
        if ev is not None:
            v[ok] = list(ev.value(name))
        values[name] = v
    return values, valid, positions, normals


def rank_grasps(mesh: trimesh.Trimesh, candidates, metric: str, center, torque_scale: float,
                friction: float = DEFAULTS.friction, model: str = DEFAULTS.contact_model,
                torsional_friction: float = DEFAULTS.torsional_friction,
                gripper: ParallelJawGripper = ParallelJawGripper(),
                robust: Perturbation = Perturbation(), cone_edges: int = DEFAULTS.cone_edges,
                seed: int = 0) -> Ranking:
    """Sort ``candidates`` by ``metric``, best first (stable: ties keep input order).

    Contact sets use ``model``, ``friction`` and ``torsional_friction``; parallel-jaw
    grasps use soft fingers with the gripper's pad torsion.
    """
    spec = _sortable(metric)
    positions, normals, valid, model, torsion = _contacts(mesh, candidates, gripper, model, torsional_friction)
    value = np.full(len(positions), spec.invalid)
    ok = np.flatnonzero(valid)
    if ok.size:
        ev = contact_evaluation(mesh, positions[ok], normals[ok], [metric], center, torque_scale, friction,
                                model, torsion, robust, cone_edges, seed)
        value[ok] = ev.value(metric)
    order = best_first(metric, value)
    return Ranking(metric, order, value[order], valid[order], positions[order], normals[order])
