"""Rotations in SO(3): the one place that converts and checks them, on scipy's ``Rotation``.

Quaternions are (x, y, z, w), scalar last as in scipy and ROS, returned with w >= 0.
Batch first: every function takes one rotation or an (N, ...) stack.

>>> R = matrix_from_quaternion([0, 0, np.sin(np.pi / 4), np.cos(np.pi / 4)])  # 90 deg about z
>>> np.round(R @ [1.0, 0.0, 0.0], 12) + 0.0
array([0., 1., 0.])
>>> np.allclose(quaternion_from_matrix(R), [0, 0, np.sqrt(0.5), np.sqrt(0.5)])
True
>>> bool(is_rotation(np.eye(3))), bool(is_rotation(np.diag([1.0, 1.0, -1.0])))
(True, False)
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from graspq.limits import DEFAULTS


def is_rotation(R, tol: float = DEFAULTS.rotation_tolerance,
                rtol: float = DEFAULTS.rotation_rtol) -> np.ndarray:
    """True where ``R`` (..., 3, 3) is a proper rotation: RᵀR = I within ``numpy.allclose``'s
    tolerance (|RᵀR - I| <= tol + rtol |I| entrywise) and det R > 0. This is the math's
    check of a rotation it is handed; a request's rotations are projected onto SO(3)
    first (:func:`nearest_rotation`, within ``DEFAULTS.unit_tolerance``).

    The relative part admits rotations typed or stored with 6 decimals (their RᵀR is off
    by a few 1e-6 on the diagonal). A reflection (det -1) or a degenerate matrix (det 0)
    is not a rotation.

    >>> R = np.round(matrix_from_quaternion([0.1, 0.2, 0.3, 0.9]), 6)
    >>> bool(is_rotation(R))
    True
    """
    R = np.asarray(R, float)
    if R.shape[-2:] != (3, 3):
        return np.zeros(R.shape[:-2], bool)
    finite = np.isfinite(R).all(axis=(-2, -1))
    Rs = np.where(finite[..., None, None], R, 0.0)
    close = np.abs(np.swapaxes(Rs, -1, -2) @ Rs - np.eye(3)) <= tol + rtol * np.eye(3)
    return finite & close.all(axis=(-2, -1)) & (np.linalg.det(Rs) > 0)


def nearest_rotation(M) -> tuple[np.ndarray, np.ndarray]:
    """The proper rotation nearest ``M`` (..., 3, 3) in the Frobenius norm, U Vᵀ of the
    SVD M = U Σ Vᵀ, and how far M is from orthonormal: max |σ_i - 1| (..., ), the largest
    relative error of M's lengths along its principal directions, as |‖n‖ - 1| is a
    vector's. Inf where det M <= 0 (a reflection or a degenerate matrix has no nearest
    proper rotation) or where M is not finite.

    >>> R, off = nearest_rotation(np.round(matrix_from_quaternion([0.1, 0.2, 0.3, 0.9]), 3))
    >>> bool(is_rotation(R)), bool(off < 1e-3)
    (True, True)
    >>> float(nearest_rotation(np.diag([1.0, 1.0, -1.0]))[1])
    inf
    """
    M = np.asarray(M, float)
    finite = np.isfinite(M).all(axis=(-2, -1))
    Ms = np.where(finite[..., None, None], M, 0.0)
    U, sigma, Vt = np.linalg.svd(Ms)
    R = U @ Vt
    proper = finite & (np.linalg.det(Ms) > 0)
    off = np.where(proper, np.max(np.abs(sigma - 1.0), axis=-1), np.inf)
    return np.where(proper[..., None, None], R, Ms), off


def quaternion_from_matrix(R) -> np.ndarray:
    """Unit quaternions (x, y, z, w), w >= 0, of rotation matrices (..., 3, 3) -> (..., 4)."""
    R = np.asarray(R, float)
    q = Rotation.from_matrix(R.reshape(-1, 3, 3)).as_quat()
    q *= np.where(q[:, 3:] < 0, -1.0, 1.0)
    return q.reshape(R.shape[:-2] + (4,))


def matrix_from_quaternion(q) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of quaternions (x, y, z, w) (..., 4), normalised first."""
    q = np.asarray(q, float)
    return Rotation.from_quat(q.reshape(-1, 4)).as_matrix().reshape(q.shape[:-1] + (3, 3))


def quaternion_norm(q) -> np.ndarray:
    """‖q‖ of quaternions (..., 4): how far an input is from unit length before normalising."""
    return np.linalg.norm(np.asarray(q, float), axis=-1)


def quaternion_wxyz_from_matrix(R) -> np.ndarray:
    """Unit quaternions (w, x, y, z), scalar first as MuJoCo stores them, w >= 0: (..., 4)."""
    q = quaternion_from_matrix(R)
    return np.concatenate([q[..., 3:], q[..., :3]], axis=-1)


def matrix_from_rotvec(r) -> np.ndarray:
    """exp([r]): the rotation by |r| radians about r / |r|, (..., 3) -> (..., 3, 3)."""
    r = np.asarray(r, float)
    return Rotation.from_rotvec(r.reshape(-1, 3)).as_matrix().reshape(r.shape[:-1] + (3, 3))


def rotation_angle(R) -> np.ndarray:
    """The angle in [0, pi] of rotations (..., 3, 3): the geodesic distance from I.

    >>> float(np.round(rotation_angle(matrix_from_rotvec([0.0, 0.3, 0.0])), 12))
    0.3
    """
    R = np.asarray(R, float)
    return Rotation.from_matrix(R.reshape(-1, 3, 3)).magnitude().reshape(R.shape[:-2])
