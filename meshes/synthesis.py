"""Grasp synthesis on a mesh: ranked parallel-jaw grasps, and k-contact sets by local search.

Both return their grasps best first with the quality measures computed in batch:
epsilon_l1 of the nominal contacts, and, when asked, the robust statistics of
:mod:`meshes.robust`. Everything is deterministic for a seed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from graspq import solvers
from graspq.errors import InvalidInput
from graspq.limits import DEFAULTS

from .distinct import Separation, distinct_first
from .gripper import CollisionChecker, ParallelJawGripper
from .jaw_check import JawCheck, check_jaw_grasps
from .metrics import DEFAULT_METRIC, DEFAULT_POINT_METRIC, Evaluation, Task, names, needs_robust, needs_task
from .parallel_jaw import JawGrasps, antipodal_lines, lever_arms, with_approaches
from .patches import DEFAULT_PATCH_CONTACTS, JawPatches, PatchContacts, concatenate
from .ranking import best_first, constant_torsion, contact_evaluation, default_task, task_inputs
from .robust import Perturbation, RobustQuality, robust_jaw_quality, robust_quality

METRICS = names("synthesis")
#: A task metric ranks up to TASK_PRESELECT candidates per requested grasp, up to
#: TASK_CANDIDATES in all (``preselect``'s default for it: 10 grasps choose among 100).
TASK_PRESELECT = 10
TASK_CANDIDATES = 100
#: Surface samples for the closing lines of a task metric (at least; 8 per requested
#: grasp beyond 100): the lines nearest the centre of mass are tried first, and a
#: denser sampling gives more of them (bench/validity.py: the power drill's top 10 held
#: 40 % of the time with 200 samples tried best aligned first, 100 % with 800 tried
#: nearest the centre of mass first).
TASK_SURFACE_SAMPLES = 800
#: Closing lines within this angle of both inward normals sit flat on the pads and are
#: tried first by a task metric: parallel pads on faces tilted to the closing axis turn
#: the object in the hand until it sits flat (tests/test_sim.py's cube, the cracker
#: box's edges), moving it from where the planner put it.
FLAT_TILT = np.deg2rad(10.0)


@dataclass
class JawSynthesis:
    """Parallel-jaw grasps best first: the ``grasps``; their ``patches``
    (:class:`meshes.patches.JawPatches`) and the patches' hard ``contacts``
    (:class:`meshes.patches.PatchContacts`, 2P a grasp with their jaw); nominal
    ``epsilon_l1``; the pose-level ``robust`` statistics; ``reason`` (None for every
    grasp: synthesis returns valid grasps only, see :mod:`meshes.jaw_check`)."""

    grasps: JawGrasps
    contacts: PatchContacts
    patches: JawPatches
    epsilon_l1: np.ndarray
    robust: RobustQuality | None
    metric: str
    friction: float
    candidates_considered: int
    reason: np.ndarray
    model: str = "hard"
    task_values: dict = field(default_factory=dict)  # a task metric synthesis ranked by: its values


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


def _empty_jaw(mesh, metric: str, friction: float, gripper: ParallelJawGripper, P: int,
               considered: int = 0) -> JawSynthesis:
    none = JawGrasps(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3)))
    check = check_jaw_grasps(mesh, none, gripper, contacts_per_jaw=P)
    return JawSynthesis(none, check.contacts, check.patches, np.zeros(0), None, metric, friction, considered,
                        np.zeros(0, object))


def synthesize_parallel_jaw(mesh: trimesh.Trimesh, center, torque_scale: float, count: int = 10,
                            gripper: ParallelJawGripper = ParallelJawGripper(),
                            friction: float = DEFAULTS.friction, metric: str = DEFAULT_METRIC,
                            robust: Perturbation | None = Perturbation(),
                            cone_edges: int = DEFAULTS.cone_edges, seed: int = 0,
                            surface_samples: int | None = None,
                            preselect: int | None = None, approaches: int = 8,
                            contacts_per_jaw: int = DEFAULT_PATCH_CONTACTS,
                            task: Task | None = None,
                            separation: Separation = Separation()) -> JawSynthesis:
    """``count`` valid, distinct parallel-jaw grasps ranked by ``metric``.

    Closing lines come from :func:`meshes.parallel_jaw.antipodal_lines`
    (``surface_samples`` points, by default 4 per requested grasp and at least 200),
    best aligned with the friction cones first. For a task metric the lines within
    ``FLAT_TILT`` of both normals come first, and each group is tried nearest the
    object's centre of mass first instead (their lever arm,
    :func:`meshes.parallel_jaw.lever_arms`: the weight's torque about the grasp is what
    the pads' friction must hold, and every line already lies in the friction cones),
    from at least ``TASK_SURFACE_SAMPLES`` points. Block by block in that order, each line
    is tried with ``approaches`` approach directions around it: the approach orients the
    pads, so each (line, approach) pose gets its own patches, the full check of
    :mod:`meshes.jaw_check` (too wide, collision on the approach path, no contact) and,
    when valid, the nominal epsilon_l1 of its patch contacts; this stops once
    ``preselect * count`` valid poses that are force closed (epsilon_l1 > 0) and distinct
    (:mod:`meshes.distinct`: patch centroids at least ``separation.distance`` apart, or
    approaches ``separation.approach_angle`` apart) are found (for a task metric:
    ``preselect * count`` poses with at least ``count`` distinct among them; it looks
    further when its own suppression leaves fewer). Without a task metric, of each group
    of duplicates the best by nominal epsilon_l1 is a candidate; the candidates get the
    pose-level robust statistics (:func:`meshes.robust.robust_jaw_quality`), and
    the ranking metric picks the final ``count``; a task metric (``gravity_resistance``,
    ``max_disturbance``, ``perturbation_closure``) is computed for those candidates with
    ``task`` (:func:`meshes.ranking.candidate_task`) and picks them. Ties keep the
    candidates' order.
    """
    _check_metric(metric, robust)
    if not (isinstance(count, int) and count >= 1):
        raise InvalidInput("count", "out_of_range", "must be a positive integer")
    by_task = needs_task(metric)
    if preselect is None:  # a task metric is cheap enough to choose among more candidates
        preselect = max(1, min(TASK_PRESELECT, TASK_CANDIDATES // count)) if by_task else 1
    n_samples = surface_samples or (max(TASK_SURFACE_SAMPLES, 8 * count) if by_task else max(200, 4 * count))
    lines, alignment = antipodal_lines(mesh, gripper, friction, samples=n_samples, seed=seed, best_first=True,
                                       with_alignment=True)
    if by_task and len(lines):  # flat on the pads first, then nearest the centre of mass first
        com = (task or default_task(mesh)).center_of_mass
        lines = lines.take(np.lexsort((lever_arms(lines, com), alignment < np.cos(FLAT_TILT))))
    if len(lines) == 0:
        return _empty_jaw(mesh, metric, friction, gripper, contacts_per_jaw)
    wanted = max(count * preselect, count)
    checker = CollisionChecker(mesh, gripper)
    # a task metric chooses among ``wanted`` poses, of which at least ``count`` distinct
    # (more when its choice suppresses some); the others rank ``wanted`` distinct ones
    distinct_needed = count if by_task else wanted
    per_line = approaches if separation.approach_angle < np.pi else 1  # distinct poses a line can give
    block = max(wanted // (2 * approaches), distinct_needed // (2 * per_line), 4)
    picked: list[JawGrasps] = []
    found: list[JawCheck] = []
    eps_parts = []
    total = considered = start = 0
    kept_contacts, kept_approach = np.zeros((0, 2, 3)), np.zeros((0, 3))  # distinct so far

    def collect():
        """Check lines block by block until enough valid, closed, distinct poses are found."""
        nonlocal total, considered, start, kept_contacts, kept_approach
        while start < len(lines) and not (total >= wanted and len(kept_contacts) >= distinct_needed):
            poses = with_approaches(lines.take(np.arange(start, min(start + block, len(lines)))), approaches)
            start += block
            check = check_jaw_grasps(mesh, poses, gripper, checker, contacts_per_jaw=contacts_per_jaw)
            considered += len(poses)
            ok = np.flatnonzero(check.valid)
            if not len(ok):
                continue
            c = check.contacts
            batch = solvers.make_grasp(c.positions[ok], c.normals[ok], friction=friction, model="hard",
                                       center=center, torque_scale=torque_scale)
            eps = np.atleast_1d(solvers.epsilon_l1(batch, cone_edges))
            ok, eps = ok[eps > 0], eps[eps > 0]  # closed at the nominal pose
            picked.append(poses.take(ok))
            found.append(check.take(ok))
            eps_parts.append(eps)
            total += len(ok)
            contacts = np.concatenate([kept_contacts, check.patches.centroid[ok]])
            approach = np.concatenate([kept_approach, poses.approach[ok]])
            order = np.r_[np.arange(len(kept_contacts)), len(kept_contacts) + best_first("epsilon_l1", eps)]
            keep = distinct_first(order, contacts, approach, separation, limit=distinct_needed)
            kept_contacts, kept_approach = contacts[keep], approach[keep]

    def robust_stats(order):
        return robust_jaw_quality(mesh, grasps.take(order), gripper, friction, center, torque_scale, robust,
                                  cone_edges, seed, checker, contacts_per_jaw=contacts_per_jaw)

    rq = task_value = None
    known: dict[int, float] = {}  # the task metric of each pose it was computed for, across rounds
    while True:
        collect()
        if total == 0:  # every pose of every line is invalid or not closed
            return _empty_jaw(mesh, metric, friction, gripper, contacts_per_jaw, considered)
        grasps = JawGrasps(*(np.concatenate([getattr(g, f) for g in picked])
                             for f in ("center", "axis", "opening", "approach")))
        patches = concatenate([f.patches for f in found])
        positions = np.concatenate([f.contacts.positions for f in found])
        normals = np.concatenate([f.contacts.normals for f in found])
        eps = np.concatenate(eps_parts)
        by_eps = best_first("epsilon_l1", eps)
        order = distinct_first(by_eps, patches.centroid, grasps.approach, separation, limit=distinct_needed)
        if not by_task:
            break
        # the best poses by epsilon_l1 and enough distinct ones, ranked by the task metric
        order = np.concatenate([by_eps[:wanted], order])
        order = order[np.sort(np.unique(order, return_index=True)[1])]
        todo = np.array([i for i in order if i not in known], dtype=int)
        if len(todo):
            t, contour = task_inputs(mesh, [metric], task, gripper, np.repeat([0, 1], contacts_per_jaw),
                                     patches.settle[todo])
            ev = contact_evaluation(mesh, positions[todo], normals[todo], [metric], center, torque_scale,
                                    friction, "hard", constant_torsion(0.0), None, cone_edges, seed, task=t,
                                    contour=contour)
            known.update(zip(todo.tolist(), np.asarray(ev.value(metric), float).tolist()))
        values = np.array([known[i] for i in order])
        final = distinct_first(best_first(metric, values), patches.centroid[order], grasps.approach[order],
                               separation, limit=count)
        if len(final) >= count or start >= len(lines):
            break
        distinct_needed *= 2  # the task metric's choice suppressed too many: look further
    if by_task:
        task_value, order = values[final], order[final]
        if robust is not None:
            rq = robust_stats(order)
    elif robust is not None:
        rq = robust_stats(order)
        final = _best_first(metric, eps[order], rq)[:count]
        rq, order = _take(rq, final), order[final]
    else:
        order = order[:count]
    jaw = np.repeat([0, 1], contacts_per_jaw)
    contacts = PatchContacts(positions[order], normals[order], jaw, np.ones(len(order), bool))
    return JawSynthesis(grasps.take(order), contacts, patches.take(order), eps[order], rq, metric, friction,
                        considered, np.full(len(order), None, object),
                        task_values={} if task_value is None else {metric: task_value})


def computed_quality(result: "JawSynthesis | ContactSynthesis") -> dict[str, np.ndarray]:
    """The quality measures synthesis computed for its grasps, by metric name (the
    service reports them rather than computing them again)."""
    return {"epsilon_l1": result.epsilon_l1, **getattr(result, "task_values", {})}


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
                              metric: str = DEFAULT_POINT_METRIC,
                              separation: Separation = Separation()) -> ContactSynthesis:
    """``count`` distinct k-contact sets (3 <= k <= 6) maximising epsilon_l1.

    1. ``surface_points`` points spread evenly over the surface, with inward normals.
    2. ``candidates`` random k-subsets of them, scored in one batch.
    3. Local search on the surface: each round, every set proposes moving one contact
       to one of its ``neighbours`` nearest surface points; all proposals are scored in
       one batch, and the improvements are kept.
    4. The best ``count`` distinct sets (:mod:`meshes.distinct`: no two whose contacts
       all lie within ``separation.distance`` of each other's) are kept, with robust statistics when ``robust`` is given, and returned best first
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
    order = order[value[order] > 0]
    chosen = distinct_first(order, pts[sets], None, separation, limit=count)
    P, N, eps = pts[sets[chosen]], normals[sets[chosen]], value[chosen]
    rq = None
    if robust is not None and len(chosen):
        rq = robust_quality(mesh, P, N, friction, model, constant_torsion(torsional_friction), center,
                            torque_scale, robust, cone_edges, seed)
        best = _best_first(metric, eps, rq)
        P, N, eps = P[best], N[best], eps[best]
        rq = _take(rq, best)
    return ContactSynthesis(P, N, eps, rq, model, friction, torsional_friction)
