"""Convex hulls of wrench sets: qhull (fast path) and facet enumeration (reference).

Both backends answer the same question through :func:`hull_facets`: the facets of
conv(points) as unit outward normals u and offsets h (the facet is u . x = h, the
hull is u . x <= h), and the hull's volume. Sets that do not span the space
(lower-dimensional, "flat") are not an error: they come back with ``full=False``,
no facets and zero volume, which the quality measures read as epsilon = 0.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from graspq.errors import InvalidInput

try:  # qhull itself, without what ConvexHull adds to every run (volume, area, neighbours, triangulation)
    from scipy.spatial._qhull import _Qhull
except ImportError:  # a scipy without it: the public ConvexHull
    _Qhull = None

HULL_BACKENDS = ("qhull", "enumerate")


@dataclass(frozen=True)
class Facets:
    normals: np.ndarray  # (F, D) unit outward normals
    offsets: np.ndarray  # (F,)   u . x <= h on the hull
    volume: float
    full: bool  # the points span the space (a proper D-dimensional hull)
    # A joggled run ('QJ', :func:`facets_joggled`): its planes are those of points moved
    # by up to ``joggle``; ``vertices`` (F, D) index each facet's input points, through
    # which :func:`exact_nearest` lays the exact planes. 0 and None for exact planes.
    joggle: float = 0.0
    vertices: np.ndarray | None = None

    def epsilon(self) -> float:
        """Distance from the origin to the nearest facet plane; <= 0 if outside."""
        if not self.full or self.offsets.size == 0:
            return 0.0
        return float(self.offsets.min())

    def nearest(self) -> np.ndarray | None:
        if not self.full or self.offsets.size == 0:
            return None
        return self.normals[int(np.argmin(self.offsets))]


def affine_rank(points: np.ndarray, rtol: float = 1e-10) -> int:
    """Dimension of the affine hull of points (M, D)."""
    if len(points) < 2:
        return 0
    diffs = points[1:] - points[0]
    s = np.linalg.svd(diffs, compute_uv=False)
    scale = max(np.abs(points).max(), 1e-300)
    return int((s > rtol * scale * max(points.shape)).sum())


def _interval(points: np.ndarray) -> Facets:
    lo, hi = float(points.min()), float(points.max())
    if hi - lo <= 1e-12 * max(abs(lo), abs(hi), 1e-300):
        return Facets(np.zeros((0, 1)), np.zeros(0), 0.0, False)
    return Facets(np.array([[1.0], [-1.0]]), np.array([hi, -lo]), hi - lo, True)


def facets_qhull(points: np.ndarray, premerge: bool = True, checked: bool = True,
                 joggle: bool = False) -> Facets:
    """Facets by scipy's qhull (options as scipy's defaults).

    ``premerge=False`` runs qhull without merging coplanar facets ('Q0'): two to three
    times faster on grasp wrench sets, whose points are coplanar contact by contact,
    with the same facet planes (each through input points), so the same epsilon. The
    triangulation of coplanar facets may then overlap, so volumes need the default.
    A precision error falls back to the default run.
    ``checked=False`` (with ``premerge=False``) takes the 'Q0' run without the test that
    every point is inside every facet (:func:`holds`), for the rounds of an expanding
    loop that only choose the next points; a loop takes its answer from checked facets.
    Unchecked, a precision error of the 'Q0' run is followed by a joggled one
    (:func:`facets_joggled`: planes within its ``joggle`` of the hull's, at the cost of a
    'Q0' run), and ``joggle=True`` runs that alone (a loop whose 'Q0' runs have failed).
    """
    points = np.asarray(points, dtype=float)
    M, D = points.shape
    if D == 1:
        return _interval(points[:, 0])
    if M <= D:
        return Facets(np.zeros((0, D)), np.zeros(0), 0.0, False)
    if not premerge:
        if checked or not joggle:
            try:
                eq = q0_equations(points)
                if not checked or holds(eq, points):
                    return Facets(eq[:, :-1], -eq[:, -1], float("nan"), True)
            except (QhullError, ValueError):
                pass
        if not checked:
            if affine_rank(points) < D:  # a flat set (the error it gave 'Q0'): joggling would hide it
                return Facets(np.zeros((0, D)), np.zeros(0), 0.0, False)
            f = facets_joggled(points)
            if f is not None:
                return f
    try:
        hull = ConvexHull(points)
    except (QhullError, ValueError):
        if affine_rank(points) < D:
            return Facets(np.zeros((0, D)), np.zeros(0), 0.0, False)
        # a full-dimensional set that qhull's exact merging cannot settle (a precision
        # error on nearly degenerate facets): joggle the input instead (about 1e-11)
        hull = ConvexHull(points, qhull_options="QJ")
    eq = hull.equations  # u . x + b <= 0 inside, with |u| = 1
    return Facets(eq[:, :-1], -eq[:, -1], float(hull.volume), True)


def q0_equations(points: np.ndarray) -> np.ndarray:
    """The facet planes (F, D + 1) of a 'Q0' qhull run, ``u . x + b <= 0`` inside.

    Through scipy's own wrapper of qhull where it has one: ``ConvexHull`` also computes
    the volume and area, the neighbours and a triangulation ('Qt'; a no-op without
    premerging, whose facets are simplicial) of every run, a quarter of its time on
    grasp wrench sets (measured 0.23 against 0.32 ms for 24 wrenches). Raises QhullError
    as ConvexHull does."""
    if _Qhull is None:
        return ConvexHull(points, qhull_options="Q0").equations
    try:
        qh = _Qhull(b"i", np.ascontiguousarray(points), b"Q0", required_options=b"")
    except (TypeError, AttributeError):  # another scipy's private signature
        return ConvexHull(points, qhull_options="Q0").equations
    try:
        return qh.get_simplex_facet_array()[2]
    finally:
        qh.close()


def facets_joggled(points: np.ndarray) -> Facets | None:
    """Facets of a joggled qhull run ('QJ') of points (M, D), or None (no such run here).

    qhull moves every point by a tiny random amount (about 1e-10 of the coordinates) so
    that no D + 1 points are coplanar: the run never stops on a precision error, where a
    'Q0' run on a wrench set (coplanar contact by contact) sometimes does, after most of
    its work, and costs about what a 'Q0' run costs. The planes are those of the moved
    points: each offset is within ``joggle`` (the largest move, measured) of the hull's
    own (the hulls are that close). Enough to choose an expanding loop's next points; an
    answer takes its planes from :func:`exact_nearest`. Volumes are not kept (NaN). qhull
    draws the moves from its own fixed seed: the same points give the same run."""
    if _Qhull is None:
        return None
    try:
        qh = _Qhull(b"i", np.ascontiguousarray(points), b"QJ", required_options=b"")
    except (TypeError, AttributeError, QhullError, ValueError):
        return None
    try:
        vertices, _, eq, _, _ = qh.get_simplex_facet_array()
        moved = qh.get_hull_points()  # the joggled coordinates qhull worked on
    finally:
        qh.close()
    if moved.shape != points.shape or len(eq) == 0:
        return None
    d = moved - points
    joggle = float(np.sqrt((d * d).sum(axis=1)).max())
    return Facets(eq[:, :-1], -eq[:, -1], float("nan"), True, max(joggle, 1e-300), vertices)


def exact_nearest(f: Facets, points: np.ndarray, weights: np.ndarray | None = None,
                  band: float = 1e-6) -> Facets | None:
    """The exact planes of a joggled hull's facets nearest the origin: the facets of
    conv(points) (M, D) among them, or None when they cannot be certified.

    ``weights`` (F,): "nearest" by offset x weight (a loop's distances in the wrenches' own
    frame, :func:`quality.facet_scale`); 1 without. Each candidate (a joggled facet within
    ``band`` x the points' scale of the nearest) is laid through its own D input points:
    the joggled normal u is projected onto the normals of their edges E,
    n = u - E^T (E E^T)^-1 E u. A candidate is kept when that moves u by less than 1e-6
    (its points span a facet's plane; a sliver of nearly dependent points would not) and
    every point is inside its plane (within 1e-9 of their scale, as :func:`holds`). The
    kept planes support the hull, so none is nearer the origin than the nearest facet;
    that facet is among them (its joggled simplices lie within the band, and they cover
    its area, so one is well shaped) when the nearest kept offset is within twice the
    joggle of the joggled nearest, which is checked: otherwise None.
    """
    if f.vertices is None or not f.full or f.offsets.size == 0:
        return None
    scale = max(float(np.abs(points).max()), 1e-300)
    w = np.ones(f.offsets.size) if weights is None else weights
    dist = f.offsets * w
    lo = float(dist.min())
    cand = np.flatnonzero(dist <= lo + band * scale * w)
    V = points[f.vertices[cand]]  # (c, D, D): each candidate's vertices, unmoved
    E = V[:, 1:] - V[:, :1]
    u = f.normals[cand]
    try:
        c = np.linalg.solve(E @ E.transpose(0, 2, 1), (E @ u[:, :, None]))
    except np.linalg.LinAlgError:
        return None
    n = u - (E.transpose(0, 2, 1) @ c)[:, :, 0]
    moved = np.sqrt(((n - u) ** 2).sum(axis=1))
    n /= np.sqrt((n * n).sum(axis=1))[:, None]
    h = (n * V[:, 0]).sum(axis=1)
    inside = (points @ n.T - h).max(axis=0) <= 1e-9 * scale
    keep = (moved < 1e-6) & inside
    wk = w[cand][keep]
    if not keep.any() or (h[keep] * wk).min() > lo + (2 * f.joggle + 1e-12 * scale) * wk.max():
        return None
    return Facets(n[keep], h[keep], float("nan"), True)


HOLDS_RTOL = 1e-9


def holds(equations: np.ndarray, points: np.ndarray, rtol: float = HOLDS_RTOL) -> bool:
    """Every point (M, D) on the inner side of every facet plane (F, D + 1), qhull's
    ``u . x + b <= 0``, within rounding. Without premerging ('Q0') qhull does not settle
    every precision problem, and a run, above all an incremental one, can end with a
    flipped facet and no error; its facets are then not taken."""
    return _inside(equations[:, :-1], -equations[:, -1], points, rtol)


def _inside(normals: np.ndarray, offsets: np.ndarray, points: np.ndarray, rtol: float) -> bool:
    """Every point (M, D) within rtol x their scale of the inner side of every plane
    ``u . x <= h`` (F of them)."""
    scale = max(float(np.abs(points).max()), 1e-300)
    # facets as rows (F, M): several times faster than (M, F) on a large hull's thousands of facets
    d = normals @ points.T
    d -= offsets[:, None]
    return float(d.max()) <= rtol * scale


def facets_hold(f: Facets, points: np.ndarray, rows=None) -> bool:
    """:func:`holds` for facets already read: every point (M, D) inside every facet, or
    inside the facets ``rows`` (indices) only; vacuously for none (a flat set's facets)."""
    normals, offsets = (f.normals, f.offsets) if rows is None else (f.normals[rows], f.offsets[rows])
    if offsets.size == 0:
        return True
    return _inside(normals, offsets, points, HOLDS_RTOL)


def facets_enumerate(points: np.ndarray, tol: float = 1e-10) -> Facets:
    """Facets by brute force: every D-subset whose hyperplane leaves all points on one side.

    Independent of qhull; exponential in D, meant for checking small sets. The volume
    is summed over a fan of simplices from the centroid to the facets (facets are
    triangulated by the same enumeration, so each distinct facet plane is counted once
    with its own triangulation from its vertex set).
    """
    points = np.asarray(points, dtype=float)
    M, D = points.shape
    if D == 1:
        return _interval(points[:, 0])
    if M <= D or affine_rank(points) < D:
        return Facets(np.zeros((0, D)), np.zeros(0), 0.0, False)
    scale = np.abs(points).max()
    planes: list[tuple[np.ndarray, float]] = []
    for idx in itertools.combinations(range(M), D):
        P = points[list(idx)]
        diffs = P[1:] - P[0]
        _, s, Vt = np.linalg.svd(diffs)
        if s[-1] <= tol * scale:
            continue
        u = Vt[-1]
        h = float(u @ P[0])
        side = points @ u - h
        if side.max() <= tol * scale:
            pass
        elif side.min() >= -tol * scale:
            u, h = -u, -h
        else:
            continue
        if not any(np.allclose(u, u2, atol=1e-8) and abs(h - h2) <= 1e-8 * scale for u2, h2 in planes):
            planes.append((u, h))
    normals = np.array([p[0] for p in planes])
    offsets = np.array([p[1] for p in planes])
    centroid = points.mean(axis=0)
    volume = 0.0
    for u, h in planes:
        on = points[np.abs(points @ u - h) <= 1e-8 * scale]
        area = _facet_measure(on, u)
        volume += area * (h - u @ centroid) / D
    return Facets(normals, offsets, float(volume), True)


def _facet_measure(points: np.ndarray, u: np.ndarray) -> float:
    """(D-1)-dimensional measure of the convex hull of coplanar points on plane with normal u."""
    D = points.shape[1]
    basis = np.linalg.svd(np.eye(D) - np.outer(u, u))[0][:, : D - 1]
    local = (points - points[0]) @ basis
    if D - 1 == 1:
        return float(local.max() - local.min())
    try:
        return float(ConvexHull(local).volume) if D - 1 > 1 else 0.0
    except (QhullError, ValueError):
        return 0.0


def hull_facets(points: np.ndarray, backend: str = "qhull", premerge: bool = True,
                checked: bool = True) -> Facets:
    """Facets of conv(points) for points (M, D), by the chosen backend.

    ``premerge=False`` (qhull only) trades the volume for speed, ``checked=False`` also
    the test of its facets; see :func:`facets_qhull`.
    """
    if backend == "qhull":
        return facets_qhull(points, premerge, checked)
    if backend == "enumerate":
        return facets_enumerate(points)
    raise InvalidInput("backend", "unknown_backend", f"unknown hull backend {backend!r}; expected one of {HULL_BACKENDS}")


def simplex_facets(points: np.ndarray) -> Facets | None:
    """The D + 1 facets of the simplex with vertices points (D + 1, D), or None when they
    are affinely dependent (or nearly: 1-norm condition number above 1e10).

    Facet i is opposite vertex i: with ``[x, 1] @ inv([points, 1]) = lambda(x)`` the
    barycentric coordinates, lambda_i(x) = a_i . x + b_i >= 0 inside, so the outward
    normal is -a_i / |a_i| and the offset b_i / |a_i|. One 7x7 inverse in 6-D, where a
    qhull run costs about 80 us.

    >>> f = simplex_facets(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]))
    >>> np.round(f.offsets, 6).tolist()
    [0.707107, 0.0, 0.0]
    """
    M, D = points.shape
    if M != D + 1:
        raise ValueError(f"a simplex in {D}-D has {D + 1} vertices, got {M}")
    lifted = np.ones((M, M))
    lifted[:, :D] = points
    try:
        inv = np.linalg.inv(lifted)
    except np.linalg.LinAlgError:
        return None
    if not np.abs(lifted).sum(axis=0).max() * np.abs(inv).sum(axis=0).max() <= 1e10:  # (NaN too)
        return None
    a, b = inv[:D].T, inv[D]
    norm = np.sqrt((a * a).sum(axis=1))
    return Facets(-a / norm[:, None], b / norm, float("nan"), True)


def hull_vertices(points: np.ndarray) -> np.ndarray:
    """The extreme points of conv(points), also for lower-dimensional sets.

    A flat set is expressed in an orthonormal basis of its affine hull, its hull taken
    there, and the vertices mapped back. Shape: ``(M, D) -> (V, D)``.
    """
    points = np.asarray(points, dtype=float)
    M, D = points.shape
    if M <= 1:
        return points
    origin = points.mean(axis=0)
    centred = points - origin
    _, s, Vt = np.linalg.svd(centred, full_matrices=False)
    scale = max(np.abs(points).max(), 1e-300)
    r = int((s > 1e-10 * scale * max(M, D)).sum())
    if r == 0:
        return points[:1]
    local = centred @ Vt[:r].T
    if r == 1:
        keep = np.unique([int(np.argmin(local[:, 0])), int(np.argmax(local[:, 0]))])
        return points[keep]
    try:
        hull = ConvexHull(local)
    except (QhullError, ValueError):
        hull = ConvexHull(local, qhull_options="QJ")
    return points[np.sort(hull.vertices)]


class GrowingHull:
    """conv(points) as points are added: qhull's incremental mode without premerging
    ('Q0', the facet planes :func:`facets_qhull` gives with ``premerge=False``), so that
    a round of an expanding-polytope loop costs the new points' facets only. A precision
    error of the incremental run falls back to hulls built from scratch (qhull's
    defaults, then joggled), which are what :func:`facets_qhull` would give.
    Volumes are not kept (NaN). Points (M, D) with D >= 2.

    qhull is driven through scipy's own wrapper of it (``_Qhull``): scipy's public
    ``ConvexHull.add_points`` also recomputes the volume, the neighbours and a
    triangulation after every addition, which these loops never read (a fifth of their
    time). Where that wrapper is missing or changed, the public class is used.
    """

    def __init__(self, points: np.ndarray, fallback: bool = True):
        self.points = np.asarray(points, dtype=float)
        self._raw = _Qhull is not None
        self._fallback = fallback
        self._hull = self._start()

    @property
    def ok(self) -> bool:
        """The incremental run is alive. With ``fallback=False`` a caller that finds it
        dead (a precision error) takes another path instead of qhull's default run."""
        return self._hull is not None

    def _start(self):
        points = np.ascontiguousarray(self.points)
        if self._raw:
            try:
                return _Qhull(b"i", points, b"Q0", required_options=b"", incremental=True)
            except (QhullError, ValueError):
                return None
            except (TypeError, AttributeError):
                self._raw = False  # another scipy's private signature: the public class from now on
        try:
            return ConvexHull(points, incremental=True, qhull_options="Q0")
        except (QhullError, ValueError):
            return None

    def add(self, new: np.ndarray) -> None:
        new = np.asarray(new, dtype=float)
        if not len(new):
            return
        self.points = np.vstack([self.points, new])
        try:
            if self._hull is None:
                raise ValueError("no incremental hull")
            self._hull.add_points(np.ascontiguousarray(new))
        except (QhullError, ValueError):
            if self._hull is not None:
                self._hull.close()
            # a new incremental run on all points, else full hulls (or none: ``fallback``)
            self._hull = self._start() if self._fallback else None

    def facets(self, checked: bool = True) -> Facets:
        """The hull's facets. ``checked=False`` skips the test that every point is inside
        every facet (:func:`holds`, a tenth of an expanding loop's time), for rounds
        that only choose the next points; a loop must take its answer from checked facets."""
        if self._hull is not None:
            eq = self._hull.get_simplex_facet_array()[2] if self._raw else self._hull.equations
            if not checked or holds(eq, self.points):
                return Facets(eq[:, :-1], -eq[:, -1], float("nan"), True)
            self._hull.close()  # a flipped facet (see holds): this run is done, the next add starts anew
            self._hull = None
        return facets_qhull(self.points, premerge=True)
