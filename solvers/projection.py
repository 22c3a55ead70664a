"""The grasp wrench space projected onto force space or onto torque space.

A primitive wrench is ``w = [f; tau / rho]``. Projecting the GWS conv(w_1..w_M) onto
force space keeps the first ``dim`` coordinates (3 in 3-D), onto torque space the
rest; the projection of a convex hull is the convex hull of the projected points, so
the projected GWS is conv(projected primitive wrenches). Its epsilon is the same
number as ``wrench_space_quality(..., projections=True).epsilon_force`` (or
``epsilon_torque``): both come from :func:`solvers.hull.hull_facets` on these points.

The projection of the D-ball of radius epsilon (the 6-D epsilon ball) onto either
subspace is the 3-D ball of the same radius, and it lies inside the projected GWS.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from graspq.errors import InvalidInput

from .hull import hull_facets

SPACES = ("force", "torque")


def project_wrenches(W: np.ndarray, space: str, dim: int = 3) -> np.ndarray:
    """Force or (scaled) torque parts of wrenches W, one wrench per column.

    Shapes: ``W (D, M) -> (M, dim)`` for "force" and ``(M, D - dim)`` for "torque".

    >>> W = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0], [0.0, 0.5], [2.0, 0.0], [0.0, 0.0]])
    >>> project_wrenches(W, "torque")
    array([[0. , 2. , 0. ],
           [0.5, 0. , 0. ]])
    """
    if space not in SPACES:
        raise InvalidInput("space", "unknown_space", f"must be one of {SPACES}, got {space!r}")
    W = np.asarray(W, dtype=float)
    part = W[:dim] if space == "force" else W[dim:]
    return part.T.copy()


@dataclass(frozen=True)
class ProjectedHull:
    points: np.ndarray  # (M, d) projected primitive wrenches
    triangles: np.ndarray  # (T, d) indices into points: the hull's boundary simplices
    epsilon: float  # distance from the origin to the nearest facet; 0 if not inside
    nearest_normal: np.ndarray | None  # (d,) unit outward normal of that facet
    full: bool  # the projected points span the subspace


def projected_hull(W: np.ndarray, space: str, dim: int = 3, backend: str = "qhull") -> ProjectedHull:
    """Hull of one grasp's primitive wrenches W (D, M) projected onto ``space``.

    The triangles are qhull's simplices of the projected points (empty when they are
    flat); epsilon and the nearest facet come from :func:`hull_facets`.

    Six unit wrenches along the force axes, both signs (and the six torque ones,
    which project to the origin): the force projection is an octahedron.

    >>> W = np.hstack([np.eye(6), -np.eye(6)])
    >>> h = projected_hull(W, "force")
    >>> h.points.shape, len(h.triangles), round(h.epsilon, 6)
    ((12, 3), 8, 0.57735)
    >>> bool(np.allclose(np.abs(h.nearest_normal), 1 / np.sqrt(3)))
    True
    """
    P = project_wrenches(W, space, dim)
    f = hull_facets(P, backend)
    eps = max(f.epsilon(), 0.0)
    triangles = np.zeros((0, P.shape[1]), dtype=int)
    if f.full and P.shape[1] >= 2:
        try:
            triangles = ConvexHull(P).simplices
        except (QhullError, ValueError):
            triangles = ConvexHull(P, qhull_options="QJ").simplices
    return ProjectedHull(P, np.asarray(triangles, dtype=int), eps,
                         f.nearest() if eps > 0 else None, f.full)
