"""Surface queries on an object mesh: closest points, ray casts, principal curvatures.

Every function takes a :class:`~meshes.loading.LoadedMesh` or a ``trimesh.Trimesh`` and
arrays of points (``(n, 3)``, or one ``(3,)`` point), and returns arrays with one row per
input. Normals follow docs/conventions.md: a **contact normal points into the object**,
so it is minus the (outward) face normal of the mesh.

- :func:`closest_points`: nearest surface point, distance, face and inward normal
  (exact point-triangle distances on candidates from KD-trees; unlike
  ``trimesh.proximity.closest_point``, points far from the surface stay cheap).
  :func:`snap_contacts` returns just positions and inward normals, ready for
  ``solvers.make_grasp``.
- :func:`cast_rays`: first hit of each ray, between ``min_distance`` and ``max_distance``
  along it, with trimesh's ray module: Embree (``embreex``) when it is installed, else
  trimesh's triangle intersector (``rtree``). The hit distance is recomputed in float64 on
  the plane of the hit triangle, so hits lie on the surface to round-off with either
  engine (Embree works in float32).
- :func:`principal_curvatures`: k1 >= k2 and their directions, by the normal-cycle
  curvature tensor of Cohen-Steiner and Morvan (SoCG 2003), in a ball of radius ``radius``
  around each point::

      T = 1 / (pi R^2) * sum over edges e of  beta(e) |e ∩ B(p, R)| ê ê^T

  where beta(e) is the signed dihedral angle of edge e (positive where the surface is
  convex), |e ∩ B| the length of e inside the ball and ê the edge direction projected
  onto the tangent plane at p and renormalised. On a smooth surface the eigenvalues of T
  in the tangent plane are the principal curvatures, each with its direction
  perpendicular to its eigenvector (an edge along a direction bends the surface across
  it). Positive curvature is convex (a sphere of radius r has k1 = k2 = +1/r), on
  outward-oriented meshes (as :func:`meshes.load_mesh` returns).

  Accuracy. A plane's curvature is exactly 0 while the ball holds no bent edge, and k2
  on a cylinder's side is 0 to round-off. The error in the rest comes from how the ball
  clips the edges and falls as the mesh is refined at a fixed R: on a unit icosphere with
  R = 0.3 it is at most 6 %, 2.3 % and 1 % at 3, 4 and 5 subdivisions; on a 64-section
  cylinder of radius r, 1.8 % with R = r/2. With the default radius (about four
  triangles across, :func:`default_curvature_radius`) it is within 3 % on a
  4-subdivision icosphere and 2 % on a 64-section cylinder (tests/test_meshes_surface.py
  require 5 %).
  The estimate is an average over the ball, so it also smooths real features: near a
  sharp edge it reports the edge's turning spread over the ball.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import chain

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from graspq.errors import InvalidInput
from graspq.solvers.contacts import tangent_basis

from .loading import DEGENERATE_RELATIVE, degenerate_faces

__all__ = [
    "Curvatures", "RayHits", "SurfacePoints", "available_ray_engines", "cast_rays",
    "closest_points", "default_curvature_radius", "principal_curvatures", "snap_contacts",
]


def _as_trimesh(mesh) -> trimesh.Trimesh:
    m = getattr(mesh, "mesh", mesh)
    if not isinstance(m, trimesh.Trimesh):
        raise InvalidInput("mesh", "type", f"expected a LoadedMesh or trimesh.Trimesh, got {type(mesh).__name__}")
    return m


def _points(points, name: str = "points") -> np.ndarray:
    p = np.asarray(points, dtype=float)
    if p.ndim == 1:
        p = p[None]
    if p.ndim != 2 or p.shape[1] != 3:
        raise InvalidInput(name, "shape", f"must be (n, 3) or (3,), got shape {np.shape(points)}")
    if not np.isfinite(p).all():
        raise InvalidInput(name, "not_finite", "must be finite")
    return p


def _unit_rows(v: np.ndarray, name: str) -> np.ndarray:
    norm = np.linalg.norm(v, axis=1)
    if (norm <= 1e-300).any():
        raise InvalidInput(name, "zero_length", "zero-length vector", row=int(np.argmax(norm <= 1e-300)))
    return v / norm[:, None]


def _readonly(*arrays):
    for a in arrays:
        a.setflags(write=False)


# ----------------------------------------------------------------------- closest point


@dataclass(frozen=True, eq=False)
class SurfacePoints:
    """Closest surface points: ``points (n, 3)``, ``distances (n,)`` (unsigned),
    ``face_index (n,)`` and ``normals (n, 3)``: unit inward (contact) normals."""

    points: np.ndarray
    distances: np.ndarray
    face_index: np.ndarray
    normals: np.ndarray


def _face_index(m: trimesh.Trimesh):
    """Face centroids and bounding radii in KD-trees, one per size class (radii within a
    factor of 2), so that a few large faces do not make every face a candidate.
    Degenerate faces (no area) are left out: every point of one inside a closed surface
    is also on a neighbouring face, and their normals are undefined."""
    key = "graspq_face_index"
    data = m._cache[key]
    if data is None:
        tri = m.triangles
        centre = tri.mean(axis=1)
        radius = np.linalg.norm(tri - centre[:, None], axis=2).max(axis=1)
        proper = ~degenerate_faces(m, DEGENERATE_RELATIVE * float(np.linalg.norm(m.extents)))
        if not proper.any():
            proper[:] = True
        positive = radius[proper & (radius > 0)]
        base = float(positive.min()) if len(positive) else 1.0
        level = np.floor(np.log2(np.maximum(radius, base) / base)).astype(int)
        groups = []
        for lv in np.unique(level[proper]):
            idx = np.nonzero((level == lv) & proper)[0]
            groups.append((idx, cKDTree(centre[idx]), float(radius[idx].max())))
        vtree = cKDTree(m.vertices[np.unique(m.faces)])
        data = (centre, radius, groups, vtree)
        m._cache[key] = data
    return data


def _closest(m: trimesh.Trimesh, p: np.ndarray, chunk: int = 1_000_000):
    """Exact closest points on the triangles: candidates are the faces whose bounding
    sphere reaches within the distance of the nearest vertex (an upper bound)."""
    centre, radius, groups, vtree = _face_index(m)
    bound = vtree.query(p)[0] * (1 + 1e-9) + 1e-300
    qi_parts, fi_parts = [], []
    for idx, tree, rmax in groups:
        cands = tree.query_ball_point(p, bound + rmax)
        counts = np.fromiter((len(c) for c in cands), dtype=np.int64, count=len(p))
        qi = np.repeat(np.arange(len(p)), counts)
        fi = idx[np.fromiter(chain.from_iterable(cands), dtype=np.int64, count=int(counts.sum()))]
        keep = np.linalg.norm(p[qi] - centre[fi], axis=1) - radius[fi] <= bound[qi]
        qi_parts.append(qi[keep])
        fi_parts.append(fi[keep])
    qi = np.concatenate(qi_parts)
    fi = np.concatenate(fi_parts)
    best_d = np.full(len(p), np.inf)
    best_f = np.zeros(len(p), dtype=np.int64)
    best_p = np.zeros((len(p), 3))
    tris = m.triangles
    for s in range(0, len(qi), chunk):
        q, f = qi[s:s + chunk], fi[s:s + chunk]
        cp = trimesh.triangles.closest_point(tris[f], p[q])
        d2 = np.einsum("ij,ij->i", cp - p[q], cp - p[q])
        order = np.lexsort((d2, q))
        q, f, cp, d2 = q[order], f[order], cp[order], d2[order]
        first = np.ones(len(q), dtype=bool)
        first[1:] = q[1:] != q[:-1]
        q, f, cp, d2 = q[first], f[first], cp[first], d2[first]
        better = d2 < best_d[q]
        q, f, cp, d2 = q[better], f[better], cp[better], d2[better]
        best_d[q], best_f[q], best_p[q] = d2, f, cp
    return best_p, np.sqrt(best_d), best_f


def closest_points(mesh, points, *, smooth_normals: bool = False) -> SurfacePoints:
    """The closest point of the surface to each query point, with its inward normal.

    Exact point-triangle distances (trimesh's ``triangles.closest_point``) on candidate
    faces found with KD-trees: the faces whose bounding sphere comes within the distance
    of the nearest vertex, which bounds the distance to the surface. The normal is minus
    the face normal of the closest triangle (on an edge or vertex, one of the triangles
    that meet there); with ``smooth_normals=True`` it is minus the vertex normals
    interpolated barycentrically (smoother on scans, but not exactly normal to the
    triangle).
    """
    m = _as_trimesh(mesh)
    p = _points(points)
    if len(p) == 0:
        z = np.zeros((0, 3))
        return SurfacePoints(z, np.zeros(0), np.zeros(0, dtype=np.int64), z.copy())
    closest, distance, tri = _closest(m, p)
    if smooth_normals:
        bary = trimesh.triangles.points_to_barycentric(m.triangles[tri], closest)
        vn = m.vertex_normals[m.faces[tri]]
        normals = -_unit_rows(np.einsum("ij,ijk->ik", bary, vn), "normals")
    else:
        normals = -np.array(m.face_normals[tri], dtype=float)
    _readonly(closest, distance, tri, normals)
    return SurfacePoints(closest, distance, tri, normals)


def snap_contacts(mesh, points, *,
                  smooth_normals: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """User contacts moved onto the surface: ``(positions, inward_normals)``, both (n, 3)."""
    s = closest_points(mesh, points, smooth_normals=smooth_normals)
    return np.array(s.points), np.array(s.normals)


# ---------------------------------------------------------------------------- rays


def available_ray_engines() -> tuple[str, ...]:
    """``("embree", "triangle")`` when embreex is installed, else ``("triangle",)``."""
    return ("embree", "triangle") if trimesh.ray.has_embree else ("triangle",)


def _intersector(m: trimesh.Trimesh, engine: str):
    if engine == "auto":
        engine = available_ray_engines()[0]
    if engine == "embree":
        if not trimesh.ray.has_embree:
            raise InvalidInput("engine", "missing_dependency", "'embree' needs the embreex package, which is not installed")
        key = "graspq_ray_embree"
        cls = trimesh.ray.ray_pyembree.RayMeshIntersector
    elif engine == "triangle":
        key = "graspq_ray_triangle"
        cls = trimesh.ray.ray_triangle.RayMeshIntersector
    else:
        raise InvalidInput("engine", "unknown_engine", f"must be 'auto', 'embree' or 'triangle', got {engine!r}")
    # trimesh's cache is cleared whenever the mesh changes
    inter = m._cache[key]
    if inter is None:
        inter = cls(m)
        m._cache[key] = inter
    return engine, inter


def _plane_distance(m: trimesh.Trimesh, tri, o, d) -> np.ndarray:
    """Distance along each ray to the plane of its hit triangle, in float64."""
    if len(tri) == 0:
        return np.zeros(0)
    fn = m.face_normals[tri]
    v0 = m.vertices[m.faces[tri, 0]]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.einsum("ij,ij->i", fn, v0 - o) / np.einsum("ij,ij->i", fn, d)


@dataclass(frozen=True, eq=False)
class RayHits:
    """First hit of each ray: ``hit (n,)`` bool; ``points (n, 3)`` (NaN where no hit);
    ``distances (n,)`` along the unit direction (inf where no hit); ``face_index (n,)``
    (-1 where no hit); ``normals (n, 3)`` inward (contact) normals (NaN where no hit);
    ``engine``: the intersector used."""

    hit: np.ndarray
    points: np.ndarray
    distances: np.ndarray
    face_index: np.ndarray
    normals: np.ndarray
    engine: str


def cast_rays(mesh, origins, directions, *, min_distance: float = 0.0,
              max_distance: float = np.inf, engine: str = "auto") -> RayHits:
    """The first surface hit of each ray ``origins + t * directions`` with
    ``min_distance < t <= max_distance`` (t in metres: directions are normalised).

    ``origins`` and ``directions`` are (n, 3) or (3,) and broadcast against each other.
    ``min_distance`` skips the surface a ray starts on (e.g. a small multiple of the
    mesh's size when casting from a contact). ``engine``: ``"auto"`` (Embree if installed,
    else the triangle intersector), ``"embree"`` or ``"triangle"``.
    """
    m = _as_trimesh(mesh)
    o = _points(origins, "origins")
    d = _points(directions, "directions")
    try:
        o, d = np.broadcast_arrays(o, d)
    except ValueError:
        raise InvalidInput("directions", "shape", f"origins {o.shape} and directions {d.shape} do not broadcast") from None
    o, d = np.array(o), _unit_rows(np.array(d), "directions")
    min_distance = float(min_distance)
    max_distance = float(max_distance)
    if not (min_distance >= 0 and max_distance > min_distance):
        raise InvalidInput("min_distance" if not min_distance >= 0 else "max_distance", "out_of_range",
                           "need 0 <= min_distance < max_distance")
    engine, inter = _intersector(m, engine)
    n = len(o)
    best_t = np.full(n, np.inf)
    best_f = np.full(n, -1, dtype=np.int64)
    if n:
        if engine == "embree":
            # first hits only; a hit that the float64 distance puts at or before
            # min_distance (float32 round-off at the start) is skipped by casting again
            # from just past it, at most three times
            todo = np.arange(n)
            skip = np.full(n, min_distance)
            for _ in range(3):
                tri, ray = inter.intersects_id(o[todo] + skip[todo, None] * d[todo], d[todo],
                                               multiple_hits=False, return_locations=False)
                tri = np.asarray(tri, dtype=np.int64)
                ray = todo[np.asarray(ray, dtype=np.int64)]
                t = _plane_distance(m, tri, o[ray], d[ray])
                early = np.isfinite(t) & (t <= min_distance)
                ok = np.isfinite(t) & ~early & (t <= max_distance)
                best_t[ray[ok]] = t[ok]
                best_f[ray[ok]] = tri[ok]
                todo = ray[early]
                if len(todo) == 0:
                    break
                # restart just past the hit, by more than Embree's float32 resolution
                skip[todo] = np.maximum(t[early], min_distance) + 1e-6 * (
                    float(m.scale) + np.abs(o[todo]).max(axis=1))
        else:
            tri, ray, _ = inter.intersects_id(o + min_distance * d, d, multiple_hits=True,
                                              return_locations=True)
            tri = np.asarray(tri, dtype=np.int64)
            ray = np.asarray(ray, dtype=np.int64)
            t = _plane_distance(m, tri, o[ray], d[ray])
            ok = np.isfinite(t) & (t > min_distance) & (t <= max_distance)
            tri, ray, t = tri[ok], ray[ok], t[ok]
            order = np.lexsort((t, ray))
            tri, ray, t = tri[order], ray[order], t[order]
            first = np.ones(len(ray), dtype=bool)
            first[1:] = ray[1:] != ray[:-1]
            best_t[ray[first]] = t[first]
            best_f[ray[first]] = tri[first]
    hit = best_f >= 0
    points = np.full((n, 3), np.nan)
    normals = np.full((n, 3), np.nan)
    points[hit] = o[hit] + best_t[hit, None] * d[hit]
    normals[hit] = -m.face_normals[best_f[hit]]
    _readonly(hit, points, best_t, best_f, normals)
    return RayHits(hit, points, best_t, best_f, normals, engine)


# ----------------------------------------------------------------------- curvature


@dataclass(frozen=True, eq=False)
class Curvatures:
    """Principal curvatures (1/m) at each point: ``k1 >= k2`` (positive = convex), unit
    tangent directions ``d1``, ``d2`` (n, 3) with ``d1 x d2 = normals`` (inward), the
    ``normals`` used, and the ball ``radius`` (m) they were averaged over."""

    k1: np.ndarray
    k2: np.ndarray
    d1: np.ndarray
    d2: np.ndarray
    normals: np.ndarray
    radius: float

    @property
    def mean(self) -> np.ndarray:
        return 0.5 * (self.k1 + self.k2)

    @property
    def gaussian(self) -> np.ndarray:
        return self.k1 * self.k2


def default_curvature_radius(mesh) -> float:
    """4 x the median over faces of each face's shortest edge (a few triangles across),
    but at most 1/8 of the bounding-box diagonal (for CAD meshes of few large triangles)."""
    m = _as_trimesh(mesh)
    tri = m.triangles
    edges = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2)
    shortest = float(np.median(edges.min(axis=1)))
    diag = float(np.linalg.norm(m.extents))
    return min(4.0 * shortest, diag / 8.0)


def _edge_data(m: trimesh.Trimesh):
    key = "graspq_curvature_edges"
    data = m._cache[key]
    if data is None:
        ev = m.face_adjacency_edges
        beta = m.face_adjacency_angles * np.where(m.face_adjacency_convex, 1.0, -1.0)
        a = m.vertices[ev[:, 0]]
        b = m.vertices[ev[:, 1]]
        d = b - a
        length = np.linalg.norm(d, axis=1)
        keep = length > 0
        a, d, length, beta = a[keep], d[keep], length[keep], beta[keep]
        tree = cKDTree(a + 0.5 * d) if len(a) else None
        data = (a, d, length, beta, tree, float(length.max()) if len(length) else 0.0)
        m._cache[key] = data
    return data


def principal_curvatures(mesh, points, *, normals=None, radius: float | None = None,
                         chunk: int = 2_000_000) -> Curvatures:
    """Principal curvatures and directions at surface points (see the module docstring).

    ``points`` (n, 3) should lie on the surface (use :func:`closest_points` first for
    others). ``normals``: inward unit normals at the points; by default minus the face
    normal of the closest triangle. ``radius``: the ball radius in metres; default
    :func:`default_curvature_radius`. ``chunk`` bounds the number of (point, edge) pairs
    handled at once.
    """
    m = _as_trimesh(mesh)
    p = _points(points)
    if normals is None:
        n_in = np.array(closest_points(m, p).normals) if len(p) else np.zeros((0, 3))
    else:
        n_in = _unit_rows(_points(normals, "normals"), "normals")
        if n_in.shape != p.shape:
            raise InvalidInput("normals", "shape", "must have the shape of points")
    R = default_curvature_radius(m) if radius is None else float(radius)
    if not (np.isfinite(R) and R > 0):
        raise InvalidInput("radius", "out_of_range", "must be a positive number")
    a, d, length, beta, tree, max_len = _edge_data(m)
    n_out = -n_in
    T = tangent_basis(n_out)
    t1, t2 = T[..., 0], T[..., 1]
    txx = np.zeros(len(p))
    txy = np.zeros(len(p))
    tyy = np.zeros(len(p))
    if tree is not None and len(p):
        cands = tree.query_ball_point(p, R + 0.5 * max_len)
        counts = np.fromiter((len(c) for c in cands), dtype=np.int64, count=len(p))
        qi_all = np.repeat(np.arange(len(p)), counts)
        ei_all = np.fromiter(chain.from_iterable(cands), dtype=np.int64, count=int(counts.sum()))
        for s in range(0, len(qi_all), chunk):
            qi, ei = qi_all[s:s + chunk], ei_all[s:s + chunk]
            f = a[ei] - p[qi]
            dd = d[ei]
            aa = length[ei] ** 2
            bb = np.einsum("ij,ij->i", f, dd)
            cc = np.einsum("ij,ij->i", f, f) - R * R
            disc = bb * bb - aa * cc
            ok = disc > 0
            root = np.sqrt(np.where(ok, disc, 0.0))
            lo = np.clip((-bb - root) / aa, 0.0, 1.0)
            hi = np.clip((-bb + root) / aa, 0.0, 1.0)
            w = beta[ei] * np.where(ok, hi - lo, 0.0) * length[ei]
            x = np.einsum("ij,ij->i", dd, t1[qi])
            y = np.einsum("ij,ij->i", dd, t2[qi])
            r = np.hypot(x, y)
            good = r > 1e-9 * length[ei]
            r = np.where(good, r, 1.0)
            x, y = np.where(good, x / r, 0.0), np.where(good, y / r, 0.0)
            txx += np.bincount(qi, weights=w * x * x, minlength=len(p))
            txy += np.bincount(qi, weights=w * x * y, minlength=len(p))
            tyy += np.bincount(qi, weights=w * y * y, minlength=len(p))
    scale = 1.0 / (np.pi * R * R)
    T = np.stack([np.stack([txx, txy], -1), np.stack([txy, tyy], -1)], -2) * scale
    lam, vec = np.linalg.eigh(T) if len(p) else (np.zeros((0, 2)), np.zeros((0, 2, 2)))
    # eigenvalue lam[:, 1] (largest) belongs to eigenvector vec[:, :, 1]; the curvature
    # direction is the perpendicular one, i.e. the other eigenvector
    k1, k2 = lam[:, 1], lam[:, 0]
    w1, w2 = vec[:, :, 0], vec[:, :, 1]
    d1 = w1[:, :1] * t1 + w1[:, 1:] * t2
    d2 = w2[:, :1] * t1 + w2[:, 1:] * t2
    # right-handed with the inward normal: d1 x d2 = n_in
    flip = np.einsum("ij,ij->i", np.cross(d1, d2), n_in) < 0
    d2[flip] = -d2[flip]
    k1, k2 = np.array(k1), np.array(k2)
    _readonly(k1, k2, d1, d2, n_in)
    return Curvatures(k1, k2, d1, d2, n_in, R)
