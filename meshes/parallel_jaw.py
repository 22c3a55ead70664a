"""Parallel-jaw grasps on a mesh: the grasps, antipodal sampling of closing lines.

A parallel-jaw grasp is a centre c, a unit closing axis a, a jaw opening w and an
approach direction (the grasp frame of :mod:`meshes.gripper`). Where its pads touch the
object, and the contacts that stand for them, are :mod:`meshes.patches`'s; whether the
gripper can get there, :mod:`meshes.jaw_check`'s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh


from graspq.limits import DEFAULTS
from graspq.solvers.contacts import tangent_basis
from graspq.solvers.rotations import quaternion_from_matrix

from .gripper import CollisionChecker, ParallelJawGripper, pose_matrix


@dataclass
class JawGrasps:
    """N parallel-jaw grasps. Arrays: center (N, 3), axis (N, 3), opening (N,),
    approach (N, 3)."""

    center: np.ndarray
    axis: np.ndarray
    opening: np.ndarray
    approach: np.ndarray

    def __len__(self) -> int:
        return len(self.center)

    def poses(self) -> np.ndarray:
        return pose_matrix(self.center, self.axis, self.approach)

    def quaternions(self) -> np.ndarray:
        return quaternion_from_matrix(self.poses()[:, :3, :3])

    def take(self, index) -> "JawGrasps":
        return JawGrasps(self.center[index], self.axis[index], self.opening[index], self.approach[index])


def first_hits(mesh: trimesh.Trimesh, origins: np.ndarray, directions: np.ndarray,
               max_distance: np.ndarray):
    """First intersection of each ray within max_distance: points (R, 3), face index (R,)
    (-1 where none) and distance (R,)."""
    R = len(origins)
    points = np.full((R, 3), np.nan)
    faces = np.full(R, -1)
    dist = np.full(R, np.inf)
    if R == 0:
        return points, faces, dist
    loc, ray, tri = mesh.ray.intersects_location(origins, directions, multiple_hits=True)
    if len(ray):
        t = np.einsum("ij,ij->i", loc - origins[ray], directions[ray])
        ok = (t >= 0) & (t <= max_distance[ray])
        loc, ray, tri, t = loc[ok], ray[ok], tri[ok], t[ok]
        order = np.lexsort((t, ray))
        first = order[np.r_[True, ray[order][1:] != ray[order][:-1]]] if len(order) else order
        points[ray[first]] = loc[first]
        faces[ray[first]] = tri[first]
        dist[ray[first]] = t[first]
    return points, faces, dist


def _ring_basis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (rows) spanning the plane perpendicular to each axis: (t2, -t1) of
    the axis's contact-frame tangent basis, the ring of directions around the axis
    starting at t2 and turning towards -t1."""
    T = tangent_basis(axis)
    return T[..., 1], -T[..., 0]


def antipodal_lines(mesh: trimesh.Trimesh, gripper: ParallelJawGripper, friction: float = DEFAULTS.friction,
                    samples: int = 400, cone_rays: int = 4, clearance: float = 0.005,
                    dedup_distance: float = 0.005, dedup_angle: float = np.deg2rad(10),
                    seed: int = 0, best_first: bool = False, with_alignment: bool = False):
    """Antipodal closing lines: grasps without an approach yet (approach left zero).

    1. ``samples`` points spread evenly over the surface (seeded).
    2. From each, rays into the object along the inward normal and ``cone_rays`` more
       directions at half the friction angle around it; each hit within the maximum
       opening is a partner.
    3. A pair is kept when the line between the contacts lies inside both friction
       cones (angle to each inward normal at most atan(mu)).
    4. The jaws open to the contact distance plus ``clearance`` on each side (at most
       the maximum opening). Lines closer than ``dedup_distance`` in centre and
       ``dedup_angle`` in axis to an earlier one are dropped.

    ``best_first``: the lines sorted (before deduplication) by how well they lie in
    the friction cones, the smaller of their two cosines to the inward normals first.
    ``with_alignment``: also return that cosine of each line, ``(lines, alignment)``.
    """
    empty = JawGrasps(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3)))
    rng = np.random.default_rng(seed)
    pts, face = trimesh.sample.sample_surface_even(mesh, samples, seed=int(rng.integers(2**31)))
    if len(pts) == 0:
        return empty
    n_in = -mesh.face_normals[face]
    half_angle = np.arctan(friction)
    perp, perp2 = _ring_basis(n_in)
    dirs = [n_in]
    tilt = np.tan(half_angle / 2)
    for j in range(cone_rays):
        phi = 2 * np.pi * j / cone_rays
        d = n_in + tilt * (np.cos(phi) * perp + np.sin(phi) * perp2)
        dirs.append(d / np.linalg.norm(d, axis=1, keepdims=True))
    dirs = np.concatenate(dirs)
    starts = np.tile(pts, (cone_rays + 1, 1))
    offset = 1e-6 * max(mesh.scale, 1e-9)
    hit_pts, hit_face, _ = first_hits(mesh, starts + offset * dirs, dirs,
                                      np.full(len(dirs), gripper.max_opening))
    ok = hit_face >= 0
    p1, p2 = starts[ok], hit_pts[ok]
    n1 = np.tile(n_in, (cone_rays + 1, 1))[ok]
    n2 = -mesh.face_normals[hit_face[ok]]
    line = p2 - p1
    length = np.linalg.norm(line, axis=1)
    good = length > 1e-6
    u = np.zeros_like(line)
    u[good] = line[good] / length[good, None]
    cos_lim = np.cos(half_angle)
    keep = good & (np.einsum("ij,ij->i", u, n1) >= cos_lim) & (np.einsum("ij,ij->i", -u, n2) >= cos_lim)
    if not keep.any():
        return (empty, np.zeros(0)) if with_alignment else empty
    lines = JawGrasps((p1[keep] + p2[keep]) / 2, u[keep],
                      np.minimum(length[keep] + 2 * clearance, gripper.max_opening),
                      np.zeros((int(keep.sum()), 3)))
    cos = np.minimum(np.einsum("ij,ij->i", u, n1), np.einsum("ij,ij->i", -u, n2))[keep]
    if best_first:
        by_cos = np.argsort(-cos, kind="stable")
        lines, cos = lines.take(by_cos), cos[by_cos]
    kept = distinct_lines(lines, dedup_distance, dedup_angle)
    return (lines.take(kept), cos[kept]) if with_alignment else lines.take(kept)


def lever_arms(lines: JawGrasps, point) -> np.ndarray:
    """Distance (N,) [m] from ``point`` (3,) to each closing line (the line through the
    grasp centre along its axis): the arm of a force at ``point`` (the weight at the
    centre of mass) about the grasp.

    >>> l = JawGrasps(np.array([[0.0, 0, 0], [0, 0.1, 0]]), np.array([[1.0, 0, 0], [0, 1.0, 0]]),
    ...               np.array([0.05, 0.05]), np.zeros((2, 3)))
    >>> lever_arms(l, [0.3, 0.02, 0.0]).round(3).tolist()
    [0.02, 0.3]
    """
    r = np.asarray(point, float) - lines.center
    along = np.einsum("ij,ij->i", r, lines.axis)[:, None] * lines.axis
    return np.linalg.norm(r - along, axis=1)


def with_approaches(lines: JawGrasps, approaches: int = 8) -> JawGrasps:
    """Each line with ``approaches`` approach directions evenly around its axis, line by line."""
    base, other = _ring_basis(lines.axis)
    phi = 2 * np.pi * np.arange(approaches) / approaches
    Z = np.cos(phi)[None, :, None] * base[:, None] + np.sin(phi)[None, :, None] * other[:, None]
    rep = lambda a: np.repeat(a, approaches, axis=0)  # noqa: E731
    return JawGrasps(rep(lines.center), rep(lines.axis), rep(lines.opening), Z.reshape(-1, 3))


def collision_free(mesh: trimesh.Trimesh, gripper: ParallelJawGripper, grasps: JawGrasps,
                   checker: CollisionChecker | None = None) -> JawGrasps:
    checker = checker or CollisionChecker(mesh, gripper)
    return grasps.take(np.flatnonzero(~checker.collides(grasps.poses(), grasps.opening)))


def sample_antipodal(mesh: trimesh.Trimesh, gripper: ParallelJawGripper, friction: float = DEFAULTS.friction,
                     samples: int = 400, cone_rays: int = 4, approaches: int = 8,
                     clearance: float = 0.005, dedup_distance: float = 0.005,
                     dedup_angle: float = np.deg2rad(10), seed: int = 0) -> JawGrasps:
    """Antipodal parallel-jaw grasps that do not collide with the object.

    The closing lines of :func:`antipodal_lines`, each tried with ``approaches``
    approach directions around its axis; the gripper poses that collide with the
    object (fingers at the jaw opening, and the palm) are dropped. Deterministic for a
    seed.
    """
    lines = antipodal_lines(mesh, gripper, friction, samples, cone_rays, clearance,
                            dedup_distance, dedup_angle, seed)
    return collision_free(mesh, gripper, with_approaches(lines, approaches))


def deduplicate(grasps: JawGrasps, distance: float, angle: float) -> JawGrasps:
    """Greedy: keep a grasp unless an earlier kept one is within ``distance`` of its
    centre and within ``angle`` of its axis (either sign) and of its approach (grasps
    without an approach, all zero, compare by centre and axis only)."""
    return grasps.take(distinct_lines(grasps, distance, angle))


def distinct_lines(grasps: JawGrasps, distance: float, angle: float) -> np.ndarray:
    """The indices :func:`deduplicate` keeps, in order."""
    n = len(grasps)
    if n == 0:
        return np.zeros(0, dtype=int)
    cos_a = np.cos(angle)
    from scipy.spatial import cKDTree

    pairs = cKDTree(grasps.center).query_pairs(distance, output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]  # i < j
    same_axis = np.abs(np.einsum("ij,ij->i", grasps.axis[i], grasps.axis[j])) >= cos_a
    app_i, app_j = grasps.approach[i], grasps.approach[j]
    no_app = (np.abs(app_i).sum(axis=1) == 0) & (np.abs(app_j).sum(axis=1) == 0)
    same_app = no_app | (np.einsum("ij,ij->i", app_i, app_j) >= cos_a)
    close = same_axis & same_app
    i, j = i[close], j[close]
    order = np.lexsort((j, i))
    i, j = i[order], j[order]
    dropped = np.zeros(n, bool)
    start = np.searchsorted(i, np.arange(n))
    stop = np.searchsorted(i, np.arange(n), side="right")
    for a in range(n):  # earlier kept grasps remove their later near-duplicates
        if not dropped[a]:
            dropped[j[start[a]:stop[a]]] = True
    return np.flatnonzero(~dropped)
