"""Rank candidate grasps on a mesh: compute a metric in batch, sort, keep the indices.

Candidates are either contact sets (positions and inward normals, (N, k, 3)) or
parallel-jaw grasps (:class:`meshes.parallel_jaw.JawGrasps`), whose contacts are
found by closing the jaws on the mesh. A parallel-jaw grasp whose jaws touch nothing
gets no contacts and ranks last, marked ``valid = False``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from graspq import solvers

from .gripper import ParallelJawGripper
from .parallel_jaw import JawGrasps, jaw_contacts
from .robust import Perturbation, robust_quality

METRICS = ("epsilon_l1", "signed_epsilon_l1", "delta_l1", "force_closure_margin",
           "robust_epsilon", "robust_lower", "force_closure_probability")
ROBUST = {"robust_epsilon": "mean_epsilon", "robust_lower": "lower_epsilon",
          "force_closure_probability": "force_closure_probability"}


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


def _metric(metric: str, grasp: solvers.Grasp, m: int) -> np.ndarray:
    if metric == "epsilon_l1":
        return np.atleast_1d(solvers.epsilon_l1(grasp, m))
    if metric == "signed_epsilon_l1":
        return np.atleast_1d(solvers.signed_epsilon_l1(grasp, m))
    if metric == "delta_l1":
        return np.atleast_1d(solvers.wrench_space_quality(grasp, m, volume=True).delta_l1)
    if metric == "force_closure_margin":
        res = solvers.force_closure_exact(grasp)
        return np.where(np.atleast_1d(res.closed), np.atleast_1d(res.margin), 0.0)
    raise ValueError(f"unknown metric {metric!r}; expected one of {METRICS}")


def rank_grasps(mesh: trimesh.Trimesh, candidates, metric: str, center, torque_scale: float,
                friction: float = 0.5, model: str = "hard", torsional_friction: float = 0.0,
                gripper: ParallelJawGripper = ParallelJawGripper(),
                robust: Perturbation = Perturbation(), cone_edges: int = 8, seed: int = 0) -> Ranking:
    """Sort ``candidates`` by ``metric``, best first (stable: ties keep input order).

    Contact sets use ``model``, ``friction`` and ``torsional_friction``; parallel-jaw
    grasps use soft fingers with the gripper's pad torsion.
    """
    if metric not in METRICS:
        raise ValueError(f"unknown metric {metric!r}; expected one of {METRICS}")
    if isinstance(candidates, JawGrasps):
        c = jaw_contacts(mesh, candidates)
        positions, normals, valid = c.positions, c.normals, c.found
        model = "soft"
        torsion = gripper.torsional_friction
    else:
        positions, normals = (np.asarray(a, float) for a in candidates)
        if positions.ndim != 3 or positions.shape != normals.shape or positions.shape[-1] != 3:
            raise ValueError("contact candidates must be positions and normals of shape (N, k, 3)")
        valid = np.ones(len(positions), bool)
        torsion = lambda mu: np.full(np.shape(mu), float(torsional_friction))  # noqa: E731
    N = len(positions)
    value = np.full(N, -np.inf)
    ok = np.flatnonzero(valid)
    if ok.size:
        if metric in ROBUST:
            rq = robust_quality(mesh, positions[ok], normals[ok], friction, model, torsion, center,
                                torque_scale, robust, cone_edges, seed)
            value[ok] = getattr(rq, ROBUST[metric])
        else:
            g = solvers.make_grasp(positions[ok], normals[ok], friction=friction, model=model,
                                   torsional_friction=torsion(np.full(positions[ok].shape[:2], friction)),
                                   center=center, torque_scale=torque_scale)
            value[ok] = _metric(metric, g, cone_edges)
    order = np.argsort(-value, kind="stable")
    return Ranking(metric, order, value[order], valid[order], positions[order], normals[order])
