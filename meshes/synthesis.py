"""Grasp synthesis on a mesh: ranked parallel-jaw grasps, and k-contact sets by local search.

Both return their grasps best first with the quality measures computed in batch:
epsilon_l1 of the nominal contacts, and, when asked, the robust statistics of
:mod:`meshes.robust`. Everything is deterministic for a seed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from graspq import solvers
from graspq.errors import InvalidInput
from graspq.limits import DEFAULTS

from .gripper import ParallelJawGripper
from .gripper import CollisionChecker
from .metrics import Evaluation, names, needs_robust
from .parallel_jaw import JawContacts, JawGrasps, antipodal_lines, jaw_contacts, with_approaches
from .ranking import best_first, constant_torsion
from .robust import Perturbation, RobustQuality, robust_quality

METRICS = names("synthesis")


@dataclass
class JawSynthesis:
    grasps: JawGrasps
    contacts: JawContacts
    epsilon_l1: np.ndarray
    robust: RobustQuality | None
    metric: str
    friction: float
    torsional_friction: float
    candidates_considered: int


def _check_metric(metric: str, robust: Perturbation | None) -> None:
    if metric not in METRICS:
        raise InvalidInput("metric", "unknown", f"unknown metric {metric!r}; expected one of {METRICS}")
    if needs_robust(metric) and robust is None:
        raise InvalidInput("robust", "required", f"metric {metric!r} needs robust sampling")


def _take(rq: RobustQuality, index) -> RobustQuality:
    """The robust statistics of the candidates ``index`` picks."""
    return RobustQuality(rq.mean_epsilon[index], rq.lower_epsilon[index], rq.std_epsilon[index],
                         rq.force_closure_probability[index], rq.samples)


def _best_first(metric: str, epsilon: np.ndarray, rq: RobustQuality | None) -> np.ndarray:
    """The ranking of grasps whose epsilon_l1 and robust statistics are known."""
    return best_first(metric, Evaluation([metric], robust=rq, known={"epsilon_l1": epsilon}).value(metric))


def synthesize_parallel_jaw(mesh: trimesh.Trimesh, center, torque_scale: float, count: int = 10,
                            gripper: ParallelJawGripper = ParallelJawGripper(),
                            friction: float = DEFAULTS.friction, metric: str = "robust_epsilon",
                            robust: Perturbation | None = Perturbation(),
                            cone_edges: int = DEFAULTS.cone_edges, seed: int = 0,
                            surface_samples: int | None = None,
                            preselect: int = 1, approaches: int = 8) -> JawSynthesis:
    """``count`` antipodal, collision-free parallel-jaw grasps ranked by ``metric``.

    Closing lines come from :func:`meshes.parallel_jaw.antipodal_lines`
    (``surface_samples`` points, by default 4 per requested grasp and at least 200), and
    their nominal epsilon_l1 is computed for all of them (the approach does not change
    the contacts). The best lines are then tried with ``approaches`` approach
    directions each, and the collision-free poses are kept until ``preselect * count``
    are found. Robust statistics are computed for those, and the ranking metric picks
    the final ``count``. Ties keep the candidates' order.
    """
    _check_metric(metric, robust)
    if not (isinstance(count, int) and count >= 1):
        raise InvalidInput("count", "out_of_range", "must be a positive integer")
    n_samples = surface_samples or max(200, 4 * count)
    gamma = float(gripper.torsional_friction(friction))
    lines = antipodal_lines(mesh, gripper, friction, samples=n_samples, seed=seed)
    line_contacts = jaw_contacts(mesh, lines)
    found = np.flatnonzero(line_contacts.found)
    lines = lines.take(found)
    lc = JawContacts(line_contacts.positions[found], line_contacts.normals[found], line_contacts.found[found])
    if len(lines) == 0:
        empty = JawContacts(np.zeros((0, 2, 3)), np.zeros((0, 2, 3)), np.zeros(0, bool))
        return JawSynthesis(lines, empty, np.zeros(0), None, metric, friction, gamma, 0)
    # the approach does not change the contacts: score each closing line once, then
    # check gripper poses for collision best line first, only as far as needed
    batch = solvers.make_grasp(lc.positions, lc.normals, friction=friction, model="soft",
                               torsional_friction=gamma, center=center, torque_scale=torque_scale)
    line_eps = np.atleast_1d(solvers.epsilon_l1(batch, cone_edges))
    line_order = best_first("epsilon_l1", line_eps)
    wanted = max(count * preselect, count)
    checker = CollisionChecker(mesh, gripper)
    picked_line: list[np.ndarray] = []
    picked: list[JawGrasps] = []
    total = 0
    for start in range(0, len(line_order), max(wanted // 4, 8)):
        block = line_order[start:start + max(wanted // 4, 8)]
        poses = with_approaches(lines.take(block), approaches)
        free = np.flatnonzero(~checker.collides(poses.poses(), poses.opening))
        picked.append(poses.take(free))
        picked_line.append(np.repeat(block, approaches)[free])
        total += len(free)
        if total >= wanted:
            break
    grasps = JawGrasps(*(np.concatenate([getattr(g, f) for g in picked])
                         for f in ("center", "axis", "opening", "approach")))
    line = np.concatenate(picked_line).astype(int)
    if len(grasps) == 0:  # every pose of every line collides with the object
        empty = JawContacts(np.zeros((0, 2, 3)), np.zeros((0, 2, 3)), np.zeros(0, bool))
        return JawSynthesis(grasps, empty, np.zeros(0), None, metric, friction, gamma, 0)
    considered = len(grasps)
    eps = line_eps[line]
    order = np.arange(len(grasps))[:wanted]
    rq = None
    if robust is not None:
        lines_used, inverse = np.unique(line[order], return_inverse=True)
        rq_lines = robust_quality(mesh, lc.positions[lines_used], lc.normals[lines_used], friction,
                                  "soft", gripper.torsional_friction, center, torque_scale, robust,
                                  cone_edges, seed)
        rq = _take(rq_lines, inverse)
        final = _best_first(metric, eps[order], rq)[:count]
        rq = _take(rq, final)
        order = order[final]
    else:
        order = order[:count]
    contacts = JawContacts(lc.positions[line], lc.normals[line], np.ones(len(line), bool))
    chosen = JawContacts(contacts.positions[order], contacts.normals[order], contacts.found[order])
    return JawSynthesis(grasps.take(order), chosen, eps[order], rq, metric, friction, gamma, considered)


def computed_quality(result: "JawSynthesis | ContactSynthesis") -> dict[str, np.ndarray]:
    """The quality measures synthesis computed for its grasps, by metric name (the
    service reports them rather than computing them again)."""
    return {"epsilon_l1": result.epsilon_l1}


@dataclass
class ContactSynthesis:
    positions: np.ndarray  # (count, k, 3)
    normals: np.ndarray  # (count, k, 3), inward
    epsilon_l1: np.ndarray
    robust: RobustQuality | None
    model: str
    friction: float
    torsional_friction: float


def synthesize_point_contacts(mesh: trimesh.Trimesh, center, torque_scale: float, k: int = 3,
                              count: int = 10, model: str = DEFAULTS.contact_model,
                              friction: float = DEFAULTS.friction,
                              torsional_friction: float = DEFAULTS.torsional_friction,
                              robust: Perturbation | None = None, cone_edges: int = DEFAULTS.cone_edges,
                              seed: int = 0, candidates: int = 128, surface_points: int = 2000,
                              iterations: int = 20, neighbours: int = 12,
                              metric: str = "epsilon_l1") -> ContactSynthesis:
    """``count`` distinct k-contact sets (3 <= k <= 6) maximising epsilon_l1.

    1. ``surface_points`` points spread evenly over the surface, with inward normals.
    2. ``candidates`` random k-subsets of them, scored in one batch.
    3. Local search on the surface: each round, every set proposes moving one contact
       to one of its ``neighbours`` nearest surface points; all proposals are scored in
       one batch, and the improvements are kept.
    4. The best ``count`` distinct sets (no two with the same contact points) are
       kept, with robust statistics when ``robust`` is given, and returned best first
       by ``metric`` (robust ones need ``robust``).
    """
    if not (isinstance(k, int) and 3 <= k <= 6):
        raise InvalidInput("k", "out_of_range", "point-contact synthesis takes k from 3 to 6 contacts")
    if model not in ("hard", "soft"):
        raise InvalidInput("model", "unknown", "point-contact synthesis takes model 'hard' or 'soft'")
    _check_metric(metric, robust)
    rng = np.random.default_rng(seed)
    pts, face = trimesh.sample.sample_surface_even(mesh, surface_points, seed=int(rng.integers(2**31)))
    normals = -mesh.face_normals[face]
    S = len(pts)
    if S < k:
        raise InvalidInput("mesh", "too_small", "the mesh surface is too small to place the contacts")
    near = cKDTree(pts).query(pts, k=min(neighbours + 1, S))[1][:, 1:]

    def score(sets: np.ndarray) -> np.ndarray:
        g = solvers.make_grasp(pts[sets], normals[sets], friction=friction, model=model,
                               torsional_friction=torsional_friction, center=center,
                               torque_scale=torque_scale)
        return np.atleast_1d(solvers.epsilon_l1(g, cone_edges))

    sets = np.array([rng.choice(S, k, replace=False) for _ in range(candidates)])
    value = score(sets)
    for _ in range(iterations):
        which = rng.integers(0, k, len(sets))
        proposal = sets.copy()
        proposal[np.arange(len(sets)), which] = near[sets[np.arange(len(sets)), which],
                                                     rng.integers(0, near.shape[1], len(sets))]
        distinct = np.array([len(set(row)) == k for row in proposal])
        new_value = np.where(distinct, score(proposal), -np.inf)
        better = new_value > value
        sets[better], value[better] = proposal[better], new_value[better]
    order = best_first("epsilon_l1", value)
    chosen, seen = [], set()
    for i in order:
        key = tuple(sorted(sets[i].tolist()))
        if key in seen or value[i] <= 0:
            continue
        seen.add(key)
        chosen.append(i)
        if len(chosen) == count:
            break
    chosen = np.array(chosen, dtype=int)
    P, N, eps = pts[sets[chosen]], normals[sets[chosen]], value[chosen]
    rq = None
    if robust is not None and len(chosen):
        rq = robust_quality(mesh, P, N, friction, model, constant_torsion(torsional_friction), center,
                            torque_scale, robust, cone_edges, seed)
        best = _best_first(metric, eps, rq)
        P, N, eps = P[best], N[best], eps[best]
        rq = _take(rq, best)
    return ContactSynthesis(P, N, eps, rq, model, friction, torsional_friction)
