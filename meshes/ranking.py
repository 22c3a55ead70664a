"""Rank candidate grasps on a mesh: compute a metric in batch, sort, keep the indices.

Candidates are either contact sets (positions and inward normals, (N, k, 3)) or
parallel-jaw grasps (:class:`meshes.parallel_jaw.JawGrasps`). A parallel-jaw grasp gets
the full check of :mod:`meshes.jaw_check` (``too_wide``, ``collision``, ``no_contact``);
a valid one's contacts are its jaw patches as hard contacts
(:func:`meshes.patches.patch_contacts`, P per jaw) and its robust statistics come from
perturbing the gripper pose (:func:`meshes.robust.robust_jaw_quality`). An invalid grasp
gets no contacts and no quality: it ranks last, marked ``valid = False`` with its
``reason``, with the metric's ``invalid`` value. Metrics and their directions come from :mod:`meshes.metrics`;
:func:`best_first` is the one sort every ranking uses (this module's and synthesis's).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import trimesh

from graspq import solvers
from graspq.errors import InvalidInput
from graspq.limits import DEFAULTS

from .gripper import ParallelJawGripper
from .jaw_check import check_jaw_grasps
from .metrics import METRICS as REGISTRY
from .metrics import Evaluation, Task, names, needs_robust
from .parallel_jaw import JawGrasps
from .patches import DEFAULT_PATCH_CONTACTS, JawPatches
from .robust import Perturbation, robust_jaw_quality, robust_quality

METRICS = names("rank")
ROBUST = tuple(n for n in METRICS if needs_robust(n))
SORTABLE = tuple(n for n, m in REGISTRY.items() if m.sortable)


@dataclass
class Ranking:
    """``order`` (N,): original indices, best first; ``value`` (N,) the metric in that
    order; ``valid`` (N,) in that order; ``positions``/``normals`` (N, k, 3) the
    contacts in that order (NaN for invalid parallel-jaw grasps). Parallel-jaw
    candidates also have, in that order, ``reason`` (N,) (None where valid, see
    :mod:`meshes.jaw_check`), ``patches`` and ``jaw`` (k,), the jaw of each contact.
    ``also[name]`` (N,), in that order: each further metric asked for (None for invalid
    candidates)."""

    metric: str
    order: np.ndarray
    value: np.ndarray
    valid: np.ndarray
    positions: np.ndarray
    normals: np.ndarray
    reason: np.ndarray | None = None
    patches: JawPatches | None = None
    jaw: np.ndarray | None = None
    also: dict = field(default_factory=dict)


@dataclass
class Evaluated:
    """What :func:`evaluate` found, in input order: ``values[name]`` (N,) per metric (None
    for invalid candidates), ``valid`` (N,), the contacts ``positions``/``normals``
    (N, k, 3), and for parallel-jaw candidates ``reason``, ``patches`` and ``jaw``."""

    values: dict
    valid: np.ndarray
    positions: np.ndarray
    normals: np.ndarray
    reason: np.ndarray | None = None
    patches: JawPatches | None = None
    jaw: np.ndarray | None = None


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


def _sortable(metric: str, field: str = "metric"):
    if metric not in SORTABLE:
        raise InvalidInput(field, "unknown", f"unknown metric {metric!r}; expected one of {SORTABLE}")
    return REGISTRY[metric]


def constant_torsion(torsional_friction: float):
    """The torsion rule of point contacts: the same coefficient whatever the friction."""
    return lambda mu: np.full(np.shape(mu), float(torsional_friction))


@dataclass
class _Candidates:
    """The candidates' contacts and how to evaluate them: ``robust(ok, spec, ...)``
    computes the robust statistics of the valid candidates ``ok``."""

    positions: np.ndarray
    normals: np.ndarray
    valid: np.ndarray
    model: str
    torsion: object
    robust: object
    reason: np.ndarray | None = None
    patches: JawPatches | None = None
    jaw: np.ndarray | None = None


def _candidates(mesh, candidates, gripper: ParallelJawGripper, model: str, torsional_friction: float,
                friction: float, center, torque_scale: float, cone_edges: int, seed: int,
                contacts_per_jaw: int = DEFAULT_PATCH_CONTACTS) -> _Candidates:
    if isinstance(candidates, JawGrasps):
        check = check_jaw_grasps(mesh, candidates, gripper, contacts_per_jaw=contacts_per_jaw)
        c = check.contacts

        def robust(ok, spec):
            return robust_jaw_quality(mesh, candidates.take(ok), gripper, friction, center, torque_scale,
                                      spec, cone_edges, seed, contacts_per_jaw=contacts_per_jaw)
        return _Candidates(c.positions, c.normals, check.valid, "hard", constant_torsion(0.0), robust,
                           check.reason, check.patches, c.jaw)
    positions, normals = (np.asarray(a, float) for a in candidates)
    if positions.ndim != 3 or positions.shape != normals.shape or positions.shape[-1] != 3:
        raise InvalidInput("candidates", "shape", "contact candidates must be positions and normals of shape (N, k, 3)")
    torsion = constant_torsion(torsional_friction)

    def robust(ok, spec):
        return robust_quality(mesh, positions[ok], normals[ok], friction, model, torsion, center, torque_scale,
                              spec, cone_edges, seed)
    return _Candidates(positions, normals, np.ones(len(positions), bool), model, torsion, robust)


def contact_evaluation(mesh: trimesh.Trimesh, positions: np.ndarray, normals: np.ndarray, metrics,
                       center, torque_scale: float, friction: float, model: str, torsion,
                       robust: Perturbation | None = Perturbation(), cone_edges: int = DEFAULTS.cone_edges,
                       seed: int = 0, known: dict | None = None, robust_stats=None,
                       task: Task | None = None, contour=None) -> Evaluation:
    """The :class:`~meshes.metrics.Evaluation` of contact sets (N, k, 3) on ``mesh``: the
    grasp batch and the robust statistics are computed when a metric first needs them
    (``robust_stats()``, by default the per-contact perturbation of the contacts)."""
    def grasp():
        return solvers.make_grasp(positions, normals, friction=friction, model=model,
                                  torsional_friction=torsion(np.full(positions.shape[:2], friction)),
                                  center=center, torque_scale=torque_scale)

    def contact_robust():
        return robust_quality(mesh, positions, normals, friction, model, torsion, center, torque_scale,
                              robust, cone_edges, seed)

    robust_stats = robust_stats or contact_robust
    return Evaluation(metrics, grasp, None if robust is None else robust_stats, cone_edges, known=known,
                      task=task, contour=contour)


def evaluate(mesh: trimesh.Trimesh, candidates, metrics, center, torque_scale: float,
             friction: float = DEFAULTS.friction, model: str = DEFAULTS.contact_model,
             torsional_friction: float = DEFAULTS.torsional_friction,
             gripper: ParallelJawGripper = ParallelJawGripper(), robust: Perturbation | None = Perturbation(),
             cone_edges: int = DEFAULTS.cone_edges, seed: int = 0,
             contacts_per_jaw: int = DEFAULT_PATCH_CONTACTS, task: Task | None = None) -> Evaluated:
    """Every metric named for every candidate, in input order (None for invalid ones).

    Contact sets use ``model``, ``friction`` and ``torsional_friction``; parallel-jaw
    grasps are checked and use their patches' hard contacts (``contacts_per_jaw`` each)
    with ``friction``.
    """
    c = _candidates(mesh, candidates, gripper, model, torsional_friction, friction, center, torque_scale,
                    cone_edges, seed, contacts_per_jaw)
    ev = _evaluation(mesh, c, metrics, center, torque_scale, friction, robust, cone_edges, seed, task, gripper)
    ok = np.flatnonzero(c.valid)
    values = {}
    for name in metrics:
        v = np.full(len(c.positions), None, object)
        if ev is not None:
            v[ok] = list(ev.value(name))
        values[name] = v
    return Evaluated(values, c.valid, c.positions, c.normals, c.reason, c.patches, c.jaw)


#: The density taken when neither a task nor a mass is given (water), kg/m^3: the order of
#: grasps on one object does not depend on it, the task metrics' values in g do.
DEFAULT_DENSITY = 1000.0


def default_task(mesh: trimesh.Trimesh, density: float = DEFAULT_DENSITY) -> Task:
    """The task of an object of uniform ``density`` shaped like ``mesh`` (its convex hull
    where the mesh is not a closed volume), gravity along -z."""
    body = mesh if mesh.is_volume else mesh.convex_hull
    return Task(density * abs(float(body.volume)), tuple(np.asarray(body.center_mass, float)))


def candidate_task(task: Task | None, gripper: ParallelJawGripper, jaw=None, settle=None) -> Task | None:
    """The task of candidates: parallel-jaw grasps press each jaw (``jaw``, the jaw of each
    contact) with at most the gripper's grip force, and see gravity turned by their
    settling rotations ``settle`` (N, 3, 3) (:mod:`meshes.patches`); contact sets have the
    task's force limit per contact, or the gripper's grip force where it sets none."""
    if task is None:
        return None
    if jaw is None:
        limit = task.force_limit if np.all(np.isfinite(task.force_limit)) else gripper.grip_force
        return replace(task, force_limit=limit)
    g = np.asarray(task.gravity, float)
    gravity = g if settle is None else np.einsum("nij,j->ni", settle, g.reshape(-1)[:3])
    return replace(task, force_limit=gripper.grip_force, groups=np.asarray(jaw), gravity=gravity)


#: Surface samples whose convex hull stands for the object's contour in perturbation closure.
CONTOUR_SAMPLES = 128


def hull_contour(mesh: trimesh.Trimesh, samples: int = CONTOUR_SAMPLES, seed: int = 0) -> np.ndarray:
    """The object's contour for perturbation closure: the convex hull's vertices of
    ``samples`` points spread evenly over the surface (seeded). The measure is exact on
    the vertices of the hull of the points it is given (see
    :mod:`graspq.solvers.perturbation_closure`), and its cost grows with their number: a
    16k-face scan's own hull has about 2000 vertices (0.8 s a grasp), 128 samples keep it
    near 50 ms and move the value by a few per cent."""
    pts, _ = trimesh.sample.sample_surface_even(mesh, samples, seed=seed)
    if len(pts) < 4:
        return np.asarray(mesh.convex_hull.vertices, float)
    return np.asarray(trimesh.convex.convex_hull(pts).vertices, float)


def task_inputs(mesh: trimesh.Trimesh, metrics, task: Task | None, gripper: ParallelJawGripper,
                jaw=None, settle=None):
    """``(task, contour)`` for evaluating ``metrics`` on candidates of ``mesh``: the
    candidates' task (:func:`candidate_task`; :func:`default_task` when a metric needs
    one and none is given) and the contour (:func:`hull_contour`) when a metric needs it,
    else None for each."""
    named = [REGISTRY[m] for m in metrics if m in REGISTRY]
    if task is None and any("task" in m.needs for m in named):
        task = default_task(mesh)
    contour = hull_contour(mesh) if any("contour" in m.needs for m in named) else None
    return candidate_task(task, gripper, jaw, settle), contour


def _evaluation(mesh, c: _Candidates, metrics, center, torque_scale, friction, robust, cone_edges,
                seed, task: Task | None = None, gripper: ParallelJawGripper = ParallelJawGripper()) \
        -> Evaluation | None:
    """The evaluation of the valid candidates (None if there are none)."""
    ok = np.flatnonzero(c.valid)
    if not ok.size:
        return None
    t, contour = task_inputs(mesh, metrics, task, gripper, c.jaw,
                             None if c.patches is None else c.patches.settle[ok])
    return contact_evaluation(mesh, c.positions[ok], c.normals[ok], metrics, center, torque_scale, friction,
                              c.model, c.torsion, robust, cone_edges, seed,
                              robust_stats=None if robust is None else lambda: c.robust(ok, robust),
                              task=t, contour=contour)


def rank_grasps(mesh: trimesh.Trimesh, candidates, metric: str, center, torque_scale: float,
                friction: float = DEFAULTS.friction, model: str = DEFAULTS.contact_model,
                torsional_friction: float = DEFAULTS.torsional_friction,
                gripper: ParallelJawGripper = ParallelJawGripper(),
                robust: Perturbation = Perturbation(), cone_edges: int = DEFAULTS.cone_edges,
                seed: int = 0, contacts_per_jaw: int = DEFAULT_PATCH_CONTACTS,
                task: Task | None = None, also=()) -> Ranking:
    """Sort ``candidates`` by ``metric``, best first (stable: ties keep input order), and
    report the metrics ``also`` names for each, from the same evaluation.

    Contact sets use ``model``, ``friction`` and ``torsional_friction``; parallel-jaw
    grasps are checked and use their patches' hard contacts (``contacts_per_jaw`` each)
    with ``friction``. ``task`` (the object's mass, centre of mass and gravity, see
    :func:`candidate_task`) is what the task metrics need.
    """
    spec = _sortable(metric)
    for name in also:
        _sortable(name, "metrics")
    c = _candidates(mesh, candidates, gripper, model, torsional_friction, friction, center, torque_scale,
                    cone_edges, seed, contacts_per_jaw)
    value = np.full(len(c.positions), spec.invalid)
    ok = np.flatnonzero(c.valid)
    ev = _evaluation(mesh, c, list(dict.fromkeys([metric, *also])), center, torque_scale, friction, robust,
                     cone_edges, seed, task, gripper)
    extra = {name: np.full(len(c.positions), None, object) for name in also}
    if ev is not None:
        value[ok] = ev.value(metric)
        for name, v in extra.items():
            v[ok] = list(ev.value(name))
    order = best_first(metric, value)
    return Ranking(metric, order, value[order], c.valid[order], c.positions[order], c.normals[order],
                   None if c.reason is None else c.reason[order],
                   None if c.patches is None else c.patches.take(order), c.jaw,
                   {name: v[order] for name, v in extra.items()})
