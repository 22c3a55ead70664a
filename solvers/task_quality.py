"""Task-oriented grasp quality: does the grasp hold the object's weight with the grip it has?

epsilon measures the wrenches a grasp resists per unit of total normal force; it knows
neither the gripper's force limit nor the object's weight. These measures know both
(a :class:`Task`: mass m, centre of mass, gravity g, the grip-force limit F per jaw or
per contact):

* :func:`gravity_resistance` s*: the largest s such that the contacts balance the
  weight s m g at the centre of mass (force s m g, torque (com - c) x s m g). s* >= 1
  holds the object; s* is "in g": 2 means it would still hold at twice gravity.
* :func:`max_disturbance` a*: the largest a such that a force m a |g| d at the centre of
  mass is resisted in EVERY direction d, in units of |g| (the task's gravity); the
  weight itself is not added. a* is the inscribed radius (about the origin) of the set
  R of forces resistible at the centre of mass, divided by m |g|; along any direction
  d the radial extent of R is the gravity resistance with gravity along d, so
  a* = min over d of gravity_resistance(g = |g| d).

Both are physical: they do not change with the grasp's reference point c or torque
scale rho. Cones: ``inscribed``/``circumscribed`` pyramids (LP, HiGHS) or ``exact``
(SOCP, Clarabel); an inscribed value is a lower and a circumscribed an upper bound of
the exact one. Values are capped at :data:`RESISTANCE_CAP` (a grasp that resists any
multiple of its load, e.g. with an unlimited grip force); 0 means no positive multiple
at all.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from graspq.errors import InvalidInput
from graspq.limits import DEFAULTS

from . import dispatch
from .contacts import Grasp
from .dynamics import STANDARD_GRAVITY
from .frames import conditioned
from .hull import facets_qhull
from .load_programs import LoadProblem, load_problems, normal_limits
from .screws import skew, torque_scaling

RESISTANCE_CAP = 1e6
"""The largest value reported (in g): a grasp that resists any multiple of its load."""

LOAD_BACKENDS = dispatch.backends("load_capacity")


@dataclass(frozen=True)
class Task:
    """What the task asks of a grasp, object frame, SI: ``mass`` [kg], ``center_of_mass``
    (d,) [m], ``force_limit`` [N] (one number, one per contact (k,), or with ``groups``
    one per group: a parallel gripper presses each jaw with at most its grip force; inf:
    unlimited), ``groups`` (k,) the jaw index of each contact or None, ``gravity`` (d,)
    [m/s^2], default (0, 0, -9.81) (in the plane (0, -9.81)), or one per grasp (N, d)
    (grasps whose object turned in the hand see gravity turned with it)."""

    mass: float
    center_of_mass: tuple
    force_limit: float | tuple = np.inf
    groups: tuple | None = None
    gravity: tuple | None = None

    def __post_init__(self):
        m = float(self.mass)
        if not (np.isfinite(m) and m > 0):
            raise InvalidInput("mass", "out_of_range", f"must be positive and finite, got {self.mass!r}")
        com = np.asarray(self.center_of_mass, dtype=float)
        if com.shape not in ((2,), (3,)) or not np.isfinite(com).all():
            raise InvalidInput("center_of_mass", "shape", f"must be 2 or 3 finite numbers, got shape {com.shape}")
        down = np.zeros(len(com))
        down[-1] = -STANDARD_GRAVITY
        g = down if self.gravity is None else np.asarray(self.gravity, dtype=float)
        if g.shape[-1:] != com.shape or g.ndim > 2 or not np.isfinite(g).all() or \
                not (np.linalg.norm(g, axis=-1) > 0).all():
            raise InvalidInput("gravity", "out_of_range", f"must be {len(com)} finite numbers, not all zero")
        object.__setattr__(self, "mass", m)
        object.__setattr__(self, "center_of_mass", com)
        object.__setattr__(self, "gravity", g)
        if self.groups is not None:
            object.__setattr__(self, "groups", np.asarray(self.groups))

    def check(self, grasp: Grasp) -> None:
        if len(self.center_of_mass) != grasp.dim:
            raise InvalidInput("center_of_mass", "shape", f"the grasp is {grasp.dim}-D, the task's centre of mass "
                               f"has {len(self.center_of_mass)} coordinates")


def force_wrench_map(grasp: Grasp, point) -> np.ndarray:
    """The scaled wrench (torque about c, over rho) of a unit force applied at ``point``
    (d,) or (N, d), per newton: ``[I; (point - c)^ / rho]``. Shapes: (N, 6, 3) in 3-D,
    (N, 3, 2) in the plane.

    >>> from graspq.solvers import make_grasp
    >>> g = make_grasp([[1.0, 0], [-1.0, 0]], [[-1.0, 0], [1.0, 0]])
    >>> force_wrench_map(g, [0.0, 1.0])[0].tolist()   # a force (fx, fy) at (0, 1)
    [[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]]
    """
    r = np.broadcast_to(np.asarray(point, float), grasp.center.shape) - grasp.center  # (N, d)
    d = grasp.dim
    torque = skew(r) if d == 3 else np.stack([-r[:, 1], r[:, 0]], axis=-1)[:, None, :]
    M = np.concatenate([np.broadcast_to(np.eye(d), (len(r), d, d)), torque], axis=1)
    return M * torque_scaling(d, grasp.torque_scale)[:, :, None]


def load_wrench_map(grasp: Grasp, task: Task) -> np.ndarray:
    """:func:`force_wrench_map` at the task's centre of mass."""
    task.check(grasp)
    return force_wrench_map(grasp, task.center_of_mass)


@dataclass
class Resistance:
    """Per grasp (N,): ``value`` s* in g (capped at RESISTANCE_CAP; NaN if the solver
    failed), ``status``, ``normal_forces`` (N, k) [N] at s*, ``solve_ms``."""

    value: np.ndarray
    status: np.ndarray
    normal_forces: np.ndarray
    solve_ms: np.ndarray


def _session(cone: str, backend: str, time_limit: float):
    """The solver session (LoadProblem -> Solution) of ``backend`` for these cones."""
    chosen = dispatch.choose("load_capacity", backend, cones=cone == "exact")
    return dispatch.solver("load_capacity", chosen)(time_limit)


def gravity_resistance(grasp: Grasp, task: Task, cone: str = "inscribed", m: int = DEFAULTS.cone_edges,
                       backend: str = "auto", time_limit: float = DEFAULTS.solver_time_limit_s) -> Resistance:
    """The largest multiple s of the object's weight that every grasp of the batch holds.

    One LP (pyramid cones) or SOCP (exact) per grasp; their constraint matrices are built
    for the whole batch at once.

    Two hard fingers squeeze a 1 kg box from the sides with at most 10 N each, mu = 0.5:
    friction carries 2 mu F = 10 N against a weight of 9.81 N:

    >>> from graspq.solvers import make_grasp
    >>> g = make_grasp([[0.05, 0, 0], [-0.05, 0, 0]], [[-1.0, 0, 0], [1.0, 0, 0]], friction=0.5)
    >>> r = gravity_resistance(g, Task(1.0, (0.0, 0.0, 0.0), force_limit=10.0), cone="exact")
    >>> round(float(r.value[0]), 6), round(10 / 9.81, 6)
    (1.019368, 1.019368)
    """
    task.check(grasp)
    grasp = conditioned(grasp)[0]  # physical: computed where force and torque rows are alike
    limits = normal_limits(grasp, task.force_limit, task.groups)
    g = np.broadcast_to(task.gravity, (grasp.batch_size, grasp.dim))
    L = np.einsum("nij,nj->ni", load_wrench_map(grasp, task), task.mass * g)  # (N, D): the weight per g
    problems = load_problems(grasp, L[:, :, None], np.ones(1), 0.0, RESISTANCE_CAP, limits, cone, m)
    solve = _session(cone, backend, time_limit)
    sols = [solve(p) for p in problems]
    nf = problems[0].layout.size
    idx = problems[0].layout.normal_indices
    value = np.array([min(max(s.x[nf], 0.0), RESISTANCE_CAP) if s.status == "optimal" else np.nan for s in sols])
    normal = np.array([s.x[idx] if s.status == "optimal" else np.full(len(idx), np.nan) for s in sols])
    return Resistance(value, np.array([s.status for s in sols]), normal, np.array([s.solve_ms for s in sols]))


@dataclass
class Disturbance:
    """Per grasp (N,): ``value`` a* in units of |g| (certified: a force m a* |g| at the
    centre of mass is resisted in every direction), ``upper`` a bound a* <= upper (equal
    to value when converged), ``direction`` (N, d) the unit direction of the weakest
    force, ``iterations`` support programs solved, ``converged``."""

    value: np.ndarray
    upper: np.ndarray
    direction: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray


def max_disturbance(grasp: Grasp, task: Task, cone: str = "inscribed", m: int = DEFAULTS.cone_edges,
                    backend: str = "auto", rtol: float = 1e-7, max_iterations: int = 200,
                    time_limit: float = DEFAULTS.solver_time_limit_s) -> Disturbance:
    """The worst-direction disturbance each grasp resists at the centre of mass.

    The set R of resistible forces (in units of m |g|) is explored from inside: support
    programs max u . y give boundary points; the hull of the points found is an inner
    polytope I of R. Its facet nearest the origin (offset b, normal u) is queried: if the
    support value h(u) equals b, the plane is a supporting plane of R and b is R's
    inscribed radius; otherwise the new point is added. Every h(u) is an upper bound,
    every inner radius a lower bound; the loop stops when they agree within ``rtol``
    (exactly, for pyramids: R is a polytope with finitely many facets).

    A planar box squeezed by two fingers along x with at most F = 10 N each, mu = 0.5:
    along the closing axis one finger pushes F; along y both together carry 2 mu F; in
    between, pushing x - wise relieves one finger and so its friction: the resistible
    forces are |f_y| <= 2 mu (F - |f_x|), the square of "radius" F / sqrt(2):

    >>> from graspq.solvers import make_grasp
    >>> g = make_grasp([[0.05, 0], [-0.05, 0]], [[-1.0, 0], [1.0, 0]], friction=0.5)
    >>> r = max_disturbance(g, Task(1.0, (0.0, 0.0), force_limit=10.0))
    >>> round(float(r.value[0]) * 9.81, 6), round(float(10 / np.sqrt(2)), 6), bool(r.converged[0])
    (7.071068, 7.071068, True)
    """
    task.check(grasp)
    grasp = conditioned(grasp)[0]  # physical: computed where force and torque rows are alike
    limits = normal_limits(grasp, task.force_limit, task.groups)
    d = grasp.dim
    weight = task.mass * float(np.linalg.norm(np.atleast_2d(task.gravity), axis=-1).max())
    L = load_wrench_map(grasp, task) * weight  # y in units of m |g|
    solve = _session(cone, backend, time_limit)
    base = load_problems(grasp, L, np.zeros(d), -RESISTANCE_CAP, RESISTANCE_CAP, limits, cone, m)
    N = grasp.batch_size
    out = Disturbance(np.zeros(N), np.zeros(N), np.full((N, d), np.nan), np.zeros(N, int), np.zeros(N, bool))
    for g, p in enumerate(base):
        _explore(p, solve, rtol, max_iterations, out, g)
    return out


def inscribed_radius(p: LoadProblem, solve, rtol: float = 1e-7, max_iterations: int = 200) -> tuple:
    """``(lower, upper, direction, iterations, converged)``: the inscribed radius about
    the origin of the set {y : the load L y is balanced} of one :class:`LoadProblem`
    (c ignored), by inner-polytope refinement (see :func:`max_disturbance`); ``solve`` a
    load_capacity session."""
    out = Disturbance(np.zeros(1), np.zeros(1), np.zeros((1, len(p.c))), np.zeros(1, int), np.zeros(1, bool))
    _explore(p, solve, rtol, max_iterations, out, 0)
    return out.value[0], out.upper[0], out.direction[0], int(out.iterations[0]), bool(out.converged[0])


def _explore(p: LoadProblem, solve, rtol, max_iterations, out: Disturbance, g: int) -> None:
    """Inner-polytope refinement of one grasp's resistible force set (see max_disturbance)."""
    nf, d = p.layout.size, len(p.c)

    def support(u):
        s = solve(replace(p, c=u))
        if s.status != "optimal":
            return np.nan, None
        y = s.x[nf:]
        return float(u @ y), y

    directions = np.concatenate([np.eye(d), -np.eye(d)])
    points, upper, worst = [], np.inf, directions[0]
    for u in directions:
        h, y = support(u)
        out.iterations[g] += 1
        if not np.isfinite(h):
            out.value[g] = out.upper[g] = np.nan
            return
        if h < upper:
            upper, worst = h, u
        points.append(y)
    if upper <= 1e-9 * max(np.abs(points).max(), 1e-300):  # the origin is on R's boundary
        out.value[g], out.upper[g], out.direction[g], out.converged[g] = 0.0, max(upper, 0.0), worst, True
        return
    lower = 0.0
    while out.iterations[g] < max_iterations:
        facets = facets_qhull(np.array(points))
        if not facets.full:
            # the points found so far are flat: look across their plane before calling R flat
            P = np.array(points)
            normal = np.linalg.svd(P - P.mean(axis=0))[2][-1]
            spread = 1e-9 * max(np.abs(P).max(), 1e-300)
            found = False
            for u in (normal, -normal):
                h, y = support(u)
                out.iterations[g] += 1
                if np.isfinite(h) and u @ (y - P.mean(axis=0)) > spread:
                    points.append(y)
                    found = True
            if not found:
                lower = 0.0
                break
            continue
        j = int(np.argmin(facets.offsets))
        u, b = facets.normals[j], float(facets.offsets[j])
        lower = max(b, 0.0)
        if upper - lower <= rtol * upper:
            break
        h, y = support(u)
        out.iterations[g] += 1
        if not np.isfinite(h):
            break
        if h < upper:
            upper, worst = h, u
        if h - b <= rtol * upper:
            worst = u
            upper = min(upper, h)
            break
        points.append(y)
    out.value[g] = min(lower, RESISTANCE_CAP)
    out.upper[g] = min(upper, RESISTANCE_CAP)
    out.direction[g] = worst
    out.converged[g] = upper - lower <= 2 * rtol * upper + 1e-12
