"""Perturbation closure: the disturbance a grasp resists anywhere on the object, per unit grip.

A disturbance force F is applied at any point x of the object's contour (its surface in
3-D), in any direction. To balance it the contact forces change by Delta f (from no
load: there is no pre-load, Delta f is the contact force the disturbance calls for),
inside the friction cones, with G Delta f = -w(x, F), w = [F; (x - c) x F / rho].
Contact forces are measured by their L1 norm on the cone's edges,

    ||Delta f|| = sum_i (1 + mu_i) f_n,i       (= sum_i |f_t,i| + f_n,i for forces on the cone edges)

and the measure is the worst case over the points and directions, per unit force:

    m = |F| / max_{x, F/|F|} min { ||Delta f|| : G Delta f = -w(x, F), Delta f in the cones }.

Equivalently m is the largest k such that k times the object wrench space (the wrenches
of unit forces on the contour) fits in the grasp wrench space GWS = conv of the cone
edges scaled to unit L1 norm, (n_i + mu_i t_ij) / (1 + mu_i). m > 0 exactly when the grasp
is force closed. With the GWS facets u . w <= b,

    m = min over facets of  b / max_v |u_f + (u_tau x (v - c)) / rho|        (in the plane: u_tau J (v - c))

where v runs over the vertices of the contour's convex hull: the support of the object
wrench space, max over x and unit F of u . w(x, F) = max_x |u_f + u_tau x (x - c) / rho|, is
a convex function of x, so its maximum over the contour is at a hull vertex. This is
exact for polygons and meshes (their vertices); a smooth contour is sampled. m is
physical (independent of c and rho) and dimensionless. docs/perturbation_closure.md
derives the bounds, 0 <= m <= max_i sqrt(1 + mu_i^2) / (1 + mu_i) <= 1, and shows by
counterexamples why the bound n mu / (1 + mu)^2 of the lecture notes cannot hold.
"""

from __future__ import annotations

import numpy as np

from graspq.errors import InvalidInput
from graspq.limits import DEFAULTS

from . import dispatch
from .closure_result import CLOSURE_TOL
from .cones import contact_wrench_counts, primitive_wrenches
from .contacts import Grasp
from .hull import hull_vertices
from .load_programs import NormalLimits, load_problems
from .frames import conditioned
from .quality import l1_facets
from .task_quality import RESISTANCE_CAP, force_wrench_map, inscribed_radius

PERTURBATION_BACKENDS = ("qhull",) + tuple(b for b in dispatch.backends("load_capacity") if b != "auto")


def contour_vertices(contour, dim: int) -> np.ndarray:
    """The vertices of the convex hull of the contour points (M, d), checked."""
    pts = np.asarray(contour, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != dim or len(pts) < 1 or not np.isfinite(pts).all():
        raise InvalidInput("contour", "shape", f"the contour must be finite points of shape (M, {dim}), got {pts.shape}")
    return hull_vertices(pts)


def object_wrench_support(U: np.ndarray, vertices: np.ndarray, center: np.ndarray, rho: float) -> np.ndarray:
    """max over the contour and unit forces of u . w(x, F), for facet normals U (F, D).

    >>> U = np.array([[0.0, 0.0, 1.0]])           # a pure torque direction, in the plane
    >>> float(object_wrench_support(U, np.array([[2.0, 0.0], [0.0, 1.0]]), np.zeros(2), 1.0)[0])
    2.0
    """
    r = (vertices - center) / rho  # (V, d)
    d = vertices.shape[1]
    if d == 3:
        lever = np.cross(U[:, None, 3:], r[None])  # (F, V, 3): u_tau x r
    else:
        lever = U[:, None, 2:3] * np.stack([-r[:, 1], r[:, 0]], axis=-1)[None]
    return np.linalg.norm(U[:, None, :d] + lever, axis=-1).max(axis=1)


def edge_norm_wrenches(grasp: Grasp, m: int = DEFAULTS.cone_edges) -> np.ndarray:
    """The primitive wrenches scaled to unit L1 norm of their contact force,
    ``G_i f_ij / (1 + mu_i)``: (N, D, M)."""
    W = primitive_wrenches(grasp.select(slice(None)), m)
    owner = np.repeat(np.arange(grasp.num_contacts), contact_wrench_counts(grasp.models, m, grasp.dim))
    return W / (1.0 + grasp.friction[:, owner])[:, None, :]


def perturbation_closure(grasp: Grasp, contour, m: int = DEFAULTS.cone_edges, backend: str = "qhull",
                         time_limit: float = DEFAULTS.solver_time_limit_s) -> np.ndarray:
    """The perturbation-closure measure m of every grasp of the batch (N,), for the
    object whose contour (surface) points are ``contour`` (M, d) in the object frame.

    ``backend="qhull"``: the facet formula on the grasp wrench space hull (pyramid cones
    of ``m`` edges in 3-D; the plane's cones are exact). A load-capacity backend
    (``highs``, ``clarabel``, ``cvxpy``) computes the same number another way: for
    each hull vertex v, the inscribed radius of the set of forces resistible at v with
    sum (1 + mu_i) f_n,i <= 1 (:func:`solvers.task_quality.inscribed_radius`), and
    the minimum over v.

    Two fingers on the ends of a thin rod (the contour is the segment between them),
    mu = 1: the worst load is at a fingertip, m = mu / ((1 + mu) sqrt(mu^2 + 4)):

    >>> from graspq.solvers import make_grasp
    >>> g = make_grasp([[1.0, 0], [-1.0, 0]], [[-1.0, 0], [1.0, 0]], friction=1.0)
    >>> round(float(perturbation_closure(g, [[1.0, 0], [-1.0, 0]])[0]), 9), round(float(1 / (2 * np.sqrt(5))), 9)
    (0.223606798, 0.223606798)
    """
    if backend not in PERTURBATION_BACKENDS:
        raise InvalidInput("backend", "unknown_backend", f"unknown backend {backend!r}; expected one of "
                           f"{PERTURBATION_BACKENDS}", backend=str(backend), expected=list(PERTURBATION_BACKENDS))
    # physical, so computed about the well-conditioned frame (hull and supports alike)
    grasp = conditioned(grasp.select(slice(None)))[0]
    V = contour_vertices(contour, grasp.dim)
    if backend == "qhull":
        return _by_facets(grasp, V, m)
    return _by_slices(grasp, V, m, backend, time_limit)


def _by_facets(grasp: Grasp, V: np.ndarray, m: int) -> np.ndarray:
    out = np.zeros(grasp.batch_size)
    for g, facets in enumerate(l1_facets(edge_norm_wrenches(grasp, m))):
        if facets is None or not facets.full or facets.offsets.min() <= CLOSURE_TOL:
            continue
        h = object_wrench_support(facets.normals, V, grasp.center[g], float(grasp.torque_scale[g]))
        out[g] = float(np.min(facets.offsets / h))
    return out


def _by_slices(grasp: Grasp, V: np.ndarray, m: int, backend: str, time_limit: float) -> np.ndarray:
    N, k = grasp.batch_size, grasp.num_contacts
    budget = NormalLimits(np.full((N, k), np.inf), np.zeros(k, int), np.ones((N, 1)), 1.0 + grasp.friction)
    solve = dispatch.solver("load_capacity", backend)(time_limit)
    out = np.full(N, np.inf)
    d = grasp.dim
    for v in V:
        problems = load_problems(grasp, force_wrench_map(grasp, v), np.zeros(d), -RESISTANCE_CAP, RESISTANCE_CAP,
                                 budget, "inscribed", m)
        for g, p in enumerate(problems):
            out[g] = min(out[g], inscribed_radius(p, solve)[0])
    return out
