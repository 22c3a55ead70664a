"""Rotations and poses of a request: 3x3 or 4x4 rows, or unit quaternions (x, y, z, w),
checked and converted by :mod:`graspq.solvers.rotations`.

A request's numbers are typed or stored with a few digits: a quaternion of length 1
within ``DEFAULTS.unit_tolerance`` is normalised and a matrix within it of orthonormal
is replaced by the nearest rotation; beyond, an InvalidInput says by how much. A pose
given twice (``matrix`` and ``position`` / ``quaternion_xyzw``) must agree within
``DEFAULTS.pose_position_tolerance`` and ``DEFAULTS.pose_angle_tolerance``.
"""

from __future__ import annotations

import numpy as np

from graspq.errors import InvalidInput
from graspq.limits import DEFAULTS
from graspq.solvers.rotations import matrix_from_quaternion, nearest_rotation, rotation_angle

from .. import schemas as S

TOL = DEFAULTS.unit_tolerance


def square(rows, field: str, sizes: tuple[int, ...], message: str) -> np.ndarray:
    """``rows`` as an (n, n) array for n in ``sizes``; ragged rows are refused as well."""
    if len(rows) not in sizes or any(len(r) != len(rows) for r in rows):
        raise InvalidInput(field, "shape", message)
    return np.array(rows, float)


def rotation(rows, field: str) -> np.ndarray:
    """The rotation R (3, 3) of a 3x3 rotation or of a 4x4 pose's rotation part: the
    nearest proper rotation, when the rows are within TOL of orthonormal.

    >>> rotation([[0, -1, 0], [1, 0, 0], [0, 0, 1]], "matrix")[0]
    array([ 0., -1.,  0.])
    >>> np.round(rotation([[0.866, -0.5, 0], [0.5, 0.866, 0], [0, 0, 1]], "matrix")[0, 0], 6)
    np.float64(0.866019)
    >>> rotation([[1, 0, 0], [0, 1, 0], [0, 0, -1]], "motion.rotation")
    Traceback (most recent call last):
    graspq.errors.InvalidInput: motion.rotation: must be a proper rotation (R^T R = I, det R = 1); a reflection or a degenerate matrix is none
    """
    R, off = nearest_rotation(square(rows, field, (3, 4), "must be 3x3 or 4x4")[:3, :3])
    if not np.isfinite(off):
        raise InvalidInput(field, "not_rotation", "must be a proper rotation (R^T R = I, det R = 1); a "
                           "reflection or a degenerate matrix is none")
    if not off <= TOL:
        raise InvalidInput(field, "not_rotation", f"is {off:.3g} from orthonormal (largest |sigma - 1| of its "
                           f"singular values), more than {TOL:g}: must be a proper rotation (R^T R = I, "
                           "det R = 1)", deviation=float(off), tolerance=TOL)
    return R


def rigid_motion(rows, field: str) -> np.ndarray:
    """A 4x4 rigid motion [[R, p], [0, 0, 0, 1]], R projected as by :func:`rotation`.

    >>> rigid_motion([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0.05], [0, 0, 0, 1]], "tip")[2, 3]
    np.float64(0.05)
    """
    g = square(rows, field, (4,), "must be a 4x4 matrix")
    if not np.allclose(g[3], [0, 0, 0, 1], atol=1e-12):
        raise InvalidInput(field, "not_rigid", "must be a rigid motion [[R, p], [0, 0, 0, 1]] with R a "
                           "proper rotation: its last row must be [0, 0, 0, 1]")
    g[:3, :3] = rotation(rows, field)
    return g


def quaternion_rotation(q, field: str) -> np.ndarray:
    """The rotation (3, 3) of a quaternion (x, y, z, w) of length 1 within TOL (normalised)."""
    n = float(np.hypot.reduce(np.asarray(q, float)))
    if not abs(n - 1.0) <= TOL:
        found = {"length": n} if np.isfinite(n) else {}  # details are JSON: no infinity
        raise InvalidInput(field, "not_unit", f"has length {n:.6g} (off by {abs(n - 1.0):.3g}); must be a unit "
                           f"quaternion: length 1 within {TOL:g}, then it is normalised", **found, tolerance=TOL)
    return matrix_from_quaternion(q)


def pose_rotation(pose: S.RankPose, field: str) -> np.ndarray:
    """The rotation (3, 3) of a jaw pose, from its unit quaternion or its matrix, or
    both when they agree (``field`` names the pose, e.g. ``grasps[3]``)."""
    R = None if pose.quaternion_xyzw is None else quaternion_rotation(pose.quaternion_xyzw, f"{field}.quaternion_xyzw")
    if pose.matrix is None:
        return R
    Rm = (rigid_motion if len(pose.matrix) == 4 else rotation)(pose.matrix, f"{field}.matrix")[:3, :3]
    if R is not None:
        angle = float(rotation_angle(R.T @ Rm))
        if angle > DEFAULTS.pose_angle_tolerance:
            raise InvalidInput(f"{field}.matrix", "conflict", f"its rotation is {angle:.3g} rad from "
                               f"quaternion_xyzw's (at most {DEFAULTS.pose_angle_tolerance:g}): give one of "
                               "them, or both agreeing", angle=angle, tolerance=DEFAULTS.pose_angle_tolerance)
    return Rm


def pose_position(pose: S.RankPose, field: str) -> np.ndarray:
    """The origin (3,) of a jaw pose: ``position``, or a 4x4 matrix's translation, or
    both when they agree."""
    t = np.array([r[3] for r in pose.matrix[:3]], float) if pose.matrix is not None and len(pose.matrix) == 4 else None
    if pose.position is None:
        return t
    p = np.array(pose.position, float)
    if t is not None:
        gap = float(np.linalg.norm(p - t))
        if gap > DEFAULTS.pose_position_tolerance:
            raise InvalidInput(f"{field}.position", "conflict", f"is {gap:.3g} m from the translation of matrix "
                               f"(at most {DEFAULTS.pose_position_tolerance:g}): give one of them, or both agreeing",
                               distance=gap, tolerance=DEFAULTS.pose_position_tolerance)
    return p


def pose_matrix(pose: S.RankPose, field: str) -> np.ndarray:
    """The 4x4 gripper-to-object transform of a jaw pose: its rotation
    (:func:`pose_rotation`) and its origin (:func:`pose_position`, the grasp centre).

    >>> pose_matrix(S.RankPose(position=[0, 0, 0.1], quaternion_xyzw=[0, 0, 0, 1]), "grasps[0]")[:3, 3]
    array([0. , 0. , 0.1])
    """
    T = np.eye(4)
    T[:3, :3] = pose_rotation(pose, field)
    T[:3, 3] = pose_position(pose, field)
    return T
