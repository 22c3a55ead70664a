"""Rotations and poses of a request: 3x3 or 4x4 rows, or unit quaternions (x, y, z, w),
checked and converted by :mod:`graspq.solvers.rotations`."""

from __future__ import annotations

import numpy as np

from graspq.errors import InvalidInput
from graspq.limits import DEFAULTS
from graspq.solvers.rotations import is_rotation, matrix_from_quaternion, quaternion_norm

from .. import schemas as S


def square(rows, field: str, sizes: tuple[int, ...], message: str) -> np.ndarray:
    """``rows`` as an (n, n) array for n in ``sizes``; ragged rows are refused as well."""
    if len(rows) not in sizes or any(len(r) != len(rows) for r in rows):
        raise InvalidInput(field, "shape", message)
    return np.array(rows, float)


def rotation(rows, field: str) -> np.ndarray:
    """The rotation R (3, 3) of a 3x3 rotation or of a 4x4 pose's rotation part.

    >>> rotation([[0, -1, 0], [1, 0, 0], [0, 0, 1]], "matrix")[0]
    array([ 0., -1.,  0.])
    >>> rotation([[1, 0, 0], [0, 1, 0], [0, 0, -1]], "motion.rotation")
    Traceback (most recent call last):
    graspq.errors.InvalidInput: motion.rotation: must be a proper rotation (R^T R = I, det R = 1)
    """
    R = square(rows, field, (3, 4), "must be 3x3 or 4x4")[:3, :3]
    if not is_rotation(R):
        raise InvalidInput(field, "not_rotation", "must be a proper rotation (R^T R = I, det R = 1)")
    return R


def pose_rotation(pose: S.RankPose, field: str) -> np.ndarray:
    """The rotation (3, 3) of a jaw pose, from its unit quaternion or its matrix, or
    both when they agree (``field`` names the pose, e.g. ``grasps[3]``)."""
    R = None
    if pose.quaternion_xyzw is not None:
        n = float(quaternion_norm(pose.quaternion_xyzw))
        if abs(n - 1.0) > DEFAULTS.unit_tolerance:
            raise InvalidInput(f"{field}.quaternion_xyzw", "not_unit", f"has length {n:.6g}; must be 1")
        R = matrix_from_quaternion(pose.quaternion_xyzw)
    if pose.matrix is None:
        return R
    Rm = rotation(pose.matrix, f"{field}.matrix")
    if R is not None and np.max(np.abs(R - Rm)) > DEFAULTS.rotation_tolerance:
        raise InvalidInput(f"{field}.matrix", "conflict", "is not the rotation of quaternion_xyzw; "
                           "give one of them, or both agreeing")
    return Rm


def pose_matrix(pose: S.RankPose, field: str) -> np.ndarray:
    """The 4x4 gripper-to-object transform of a jaw pose: its rotation
    (:func:`pose_rotation`) and its ``position`` (the grasp centre).

    >>> pose_matrix(S.RankPose(position=[0, 0, 0.1], quaternion_xyzw=[0, 0, 0, 1]), "grasps[0]")[:3, 3]
    array([0. , 0. , 0.1])
    """
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = pose_rotation(pose, field), pose.position
    return T
