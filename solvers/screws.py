"""Rigid-body operators for wrenches (Murray, Li and Sastry, ch. 2 and 5).

Wrenches are ordered ``[force; torque]``: 6 entries in 3-D and ``[fx, fy, tau_z]``
in the plane. A rigid motion ``g = (p, R)`` maps frame C to frame O (``g_oc``).
All functions broadcast over leading batch axes.
"""

from __future__ import annotations

import numpy as np

from graspq.errors import InvalidInput


def skew(w: np.ndarray) -> np.ndarray:
    """The 3x3 matrix ``w^`` with ``w^ x = w x x`` (cross product).

    Shapes: ``(..., 3) -> (..., 3, 3)``. For finite w (the validated inputs): its zeros are
    products with 0, so an infinite entry would leave NaN there.

    >>> skew(np.array([1.0, 2.0, 3.0]))
    array([[ 0., -3.,  2.],
           [ 3.,  0., -1.],
           [-2.,  1.,  0.]])
    """
    w = np.asarray(w, dtype=float)
    # one gather and one product (a few ufunc calls cost more than the arithmetic here)
    return (w[..., _SKEW_INDEX] * _SKEW_SIGN).reshape(w.shape[:-1] + (3, 3)) + 0.0


# w^ row by row: [0, -w_z, w_y], [w_z, 0, -w_x], [-w_y, w_x, 0]
_SKEW_INDEX = np.array([0, 2, 1, 2, 0, 0, 1, 0, 0])
_SKEW_SIGN = np.array([0.0, -1.0, 1.0, 1.0, 0.0, -1.0, -1.0, 1.0, 0.0])


def cross_rows(a: np.ndarray, b: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """``a x b_j`` for every row b_j of b: ``b @ (a^)^T``, one matrix product where
    ``np.cross`` costs several times more on grasp-sized arrays.

    Shapes: a ``(..., 3)``, b ``(..., m, 3)`` -> ``(..., m, 3)`` (written into ``out`` if given).

    >>> cross_rows(np.array([1.0, 0, 0]), np.array([[0.0, 1, 0], [0.0, 0, 1]]))
    array([[ 0.,  0.,  1.],
           [ 0., -1.,  0.]])
    """
    return np.matmul(b, np.swapaxes(skew(a), -1, -2), out=out)


def cross2(p: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Planar cross product ``p_x f_y - p_y f_x`` (the z-torque of f applied at p).

    Shapes: ``(..., 2), (..., 2) -> (...)``.

    >>> float(cross2(np.array([1.0, 0.0]), np.array([0.0, 2.0])))
    2.0
    """
    return p[..., 0] * f[..., 1] - p[..., 1] * f[..., 0]


def wrench_transform(p: np.ndarray, R: np.ndarray) -> np.ndarray:
    """``Ad^T_{g_oc^{-1}}``: maps a wrench written in frame C to frame O.

    With ``g_oc = (p, R)``, a wrench ``F_c = [f_c; tau_c]`` acting at the origin of C
    equals ``F_o = [R f_c; p x (R f_c) + R tau_c]`` in O, i.e.

        Ad^T_{g_oc^{-1}} = [[R, 0], [p^ R, R]].

    In the plane (``p`` of shape (..., 2), ``R`` of shape (..., 2, 2)) the wrench is
    ``[fx, fy, tau]`` and the matrix is ``[[R, 0], [p x R, 1]]`` (3x3).

    Shapes: 3-D ``(..., 3), (..., 3, 3) -> (..., 6, 6)``; planar ``-> (..., 3, 3)``.

    >>> T = wrench_transform(np.array([0.0, 1.0, 0.0]), np.eye(3))
    >>> T @ np.array([1.0, 0, 0, 0, 0, 0])   # unit x-force at y = 1 gives -z torque
    array([ 1.,  0.,  0.,  0.,  0., -1.])
    """
    p = np.asarray(p, dtype=float)
    R = np.asarray(R, dtype=float)
    d = p.shape[-1]
    batch = p.shape[:-1]
    if d == 3:
        T = np.zeros(batch + (6, 6))
        T[..., :3, :3] = R
        T[..., 3:, :3] = skew(p) @ R
        T[..., 3:, 3:] = R
        return T
    if d == 2:
        T = np.zeros(batch + (3, 3))
        T[..., :2, :2] = R
        T[..., 2, :2] = cross2(p[..., None, :], np.swapaxes(R, -1, -2))
        T[..., 2, 2] = 1.0
        return T
    raise InvalidInput("p", "shape", f"positions must have 2 or 3 coordinates, got {d}")


def torque_scaling(dim: int, torque_scale: np.ndarray) -> np.ndarray:
    """Diagonal of the matrix that divides the torque rows of a wrench by rho.

    Shapes: ``dim`` in {2, 3}, ``torque_scale (...,) -> (..., D)`` with D = 6 or 3.
    """
    rho = np.asarray(torque_scale, dtype=float)
    out = np.ones(rho.shape + (6 if dim == 3 else 3,))
    out[..., dim:] = (1.0 / rho)[..., None]
    return out
