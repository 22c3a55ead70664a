"""The load a moving object puts on its grasp: Newton-Euler for one rigid body.

The object's equation of motion, with torques about its centre of mass and everything
written in the object frame O (the frame of the contacts),

    M_o v_dot + C_o(omega) v + G_o  =  F_os,

    M_o = [[m I_3, 0], [0, I]],   C_o(omega) = [[0, 0], [0, omega^ I]],   G_o = [-m g; 0],

with v = [v_com; omega] and v_dot = [a_com; alpha], is the wrench F_os that the
contacts (and the environment) must apply to the object. In multi-robot manipulation
it reads ``M_o v_dot_o + C_o v_o + G_o = Q_s F_s - J_f^T sigma`` (see :mod:`solvers.constraints`
for the environment term). Holding still, F_os = [-m g; 0]: the contacts carry the
weight. In GraspQ's convention the *external* wrench balanced by ``G f = -w`` is
``w = -F_os`` (gravity plus the d'Alembert inertia wrench), with torques about the
grasp's reference point c, so F_os is shifted from the centre of mass to c.

Frames. ``rotation`` R maps object-frame vectors to the world frame (the orientation
of the object's pose; its position does not enter). The motion state and gravity are
given in the world frame, as a planner knows them, and are rotated into O with R^T.
Because rotations preserve cross products, ``R^T (I_w alpha_w + omega_w x I_w omega_w)
= I alpha + omega x I omega`` with the body-frame vectors, I the inertia in O.

All functions take batches: a motion state of shape (T, 3) per vector gives (T, 6).
3-D only (a planar body has no omega x I omega term and no out-of-plane gravity).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspq.errors import InvalidInput

from .rotations import is_rotation

STANDARD_GRAVITY = 9.81
"""m/s^2; the default gravity vector is [0, 0, -9.81] in the world frame."""


@dataclass(frozen=True)
class RigidBody:
    """Mass properties in the object frame: ``mass`` [kg], ``inertia`` (3, 3) about the
    centre of mass [kg m^2], ``center_of_mass`` (3,) [m]."""

    mass: float
    inertia: np.ndarray
    center_of_mass: np.ndarray

    def __post_init__(self):
        m = float(self.mass)
        inertia = np.asarray(self.inertia, dtype=float)
        com = np.asarray(self.center_of_mass, dtype=float)
        if not (np.isfinite(m) and m > 0):
            raise InvalidInput("mass", "out_of_range", f"must be positive and finite, got {self.mass!r}")
        if inertia.shape != (3, 3) or not np.isfinite(inertia).all():
            raise InvalidInput("inertia", "shape", f"must be a finite 3x3 matrix, got shape {inertia.shape}")
        if not np.allclose(inertia, inertia.T, rtol=1e-9, atol=1e-12 * max(np.abs(inertia).max(), 1e-300)):
            raise InvalidInput("inertia", "not_symmetric", "must be symmetric")
        if np.linalg.eigvalsh(inertia).min() < -1e-9 * max(np.abs(inertia).max(), 1e-300):
            raise InvalidInput("inertia", "not_positive_semidefinite", "must be positive semidefinite")
        if com.shape != (3,) or not np.isfinite(com).all():
            raise InvalidInput("center_of_mass", "shape", f"must have 3 finite numbers, got shape {com.shape}")
        object.__setattr__(self, "mass", m)
        object.__setattr__(self, "inertia", inertia)
        object.__setattr__(self, "center_of_mass", com)


@dataclass(frozen=True)
class MotionState:
    """One instant of the object's motion, world-frame vectors, SI, shape (3,) or (T, 3).

    ``rotation`` (3, 3) or (T, 3, 3): object-to-world orientation R; ``linear_acceleration``
    of the centre of mass [m/s^2]; ``angular_velocity`` [rad/s]; ``angular_acceleration``
    [rad/s^2]; ``gravity`` [m/s^2], default [0, 0, -9.81].
    """

    rotation: np.ndarray = None
    linear_acceleration: np.ndarray = None
    angular_velocity: np.ndarray = None
    angular_acceleration: np.ndarray = None
    gravity: np.ndarray = None

    def __post_init__(self):
        defaults = {"rotation": np.eye(3), "linear_acceleration": np.zeros(3),
                    "angular_velocity": np.zeros(3), "angular_acceleration": np.zeros(3),
                    "gravity": np.array([0.0, 0.0, -STANDARD_GRAVITY])}
        for name, default in defaults.items():
            v = default if getattr(self, name) is None else np.asarray(getattr(self, name), dtype=float)
            tail = (3, 3) if name == "rotation" else (3,)
            if v.shape[-len(tail):] != tail or v.ndim > len(tail) + 1 or not np.isfinite(v).all():
                raise InvalidInput(name, "shape" if np.isfinite(v).all() else "not_finite",
                                   f"must be finite with shape {tail} or (T, *{tail}), got {v.shape}")
            object.__setattr__(self, name, v)
        R = self.rotation
        if not is_rotation(R).all():
            raise InvalidInput("rotation", "not_rotation", "must be a proper rotation matrix (R^T R = I, det R = 1)")


def spatial_inertia(mass: float, inertia: np.ndarray) -> np.ndarray:
    """M_o = [[m I_3, 0], [0, I]] (6, 6), about the centre of mass.

    >>> spatial_inertia(2.0, np.diag([1.0, 2.0, 3.0])).diagonal()
    array([2., 2., 2., 1., 2., 3.])
    """
    M = np.zeros((6, 6))
    M[:3, :3] = float(mass) * np.eye(3)
    M[3:, 3:] = np.asarray(inertia, dtype=float)
    return M


def gyroscopic_torque(inertia: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """The C_o v term, ``omega x (I omega)`` [N m]. Shapes: (3, 3), (..., 3) -> (..., 3).

    Zero when omega is along a principal axis (I omega parallel to omega):

    >>> I = np.diag([1.0, 2.0, 3.0])
    >>> gyroscopic_torque(I, np.array([0.0, 0.0, 5.0]))
    array([0., 0., 0.])
    >>> gyroscopic_torque(I, np.array([1.0, 1.0, 0.0]))   # (1, 1, 0) x (1, 2, 0)
    array([0., 0., 1.])
    """
    omega = np.asarray(omega, dtype=float)
    return np.cross(omega, omega @ np.asarray(inertia, dtype=float).T)


def shift_wrench(wrench: np.ndarray, from_point: np.ndarray, to_point: np.ndarray) -> np.ndarray:
    """The same wrench [f; tau] with its torque taken about another point:
    ``tau' = tau + (from - to) x f``. Shapes: (..., 6), (3,), (3,) -> (..., 6).

    >>> shift_wrench(np.array([0, 0, 1.0, 0, 0, 0]), np.array([1.0, 0, 0]), np.zeros(3))
    array([ 0.,  0.,  1.,  0., -1.,  0.])
    """
    w = np.array(wrench, dtype=float)
    r = np.asarray(from_point, dtype=float) - np.asarray(to_point, dtype=float)
    w[..., 3:] += np.cross(r, w[..., :3])
    return w


def _to_object(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R^T v for world-frame vectors v: (3, 3) or (T, 3, 3), (3,) or (T, 3) -> (..., 3)."""
    return np.einsum("...ji,...j->...i", R, v)


def newton_euler_wrench(body: RigidBody, state: MotionState) -> np.ndarray:
    """F_os = M_o v_dot + C_o v + G_o in the object frame, torque about the centre of mass.

    The wrench [N; N m] that contacts and environment must apply for the motion.
    Shapes: (6,) for one state, (T, 6) for a trajectory.

    Holding a 2 kg body still, the contacts carry its weight:

    >>> b = RigidBody(2.0, np.eye(3) * 0.01, np.zeros(3))
    >>> newton_euler_wrench(b, MotionState())
    array([ 0.  ,  0.  , 19.62,  0.  ,  0.  ,  0.  ])
    """
    R = state.rotation
    a = _to_object(R, state.linear_acceleration)
    g = _to_object(R, state.gravity)
    omega = _to_object(R, state.angular_velocity)
    alpha = _to_object(R, state.angular_acceleration)
    a, g, omega, alpha = np.broadcast_arrays(a, g, omega, alpha)
    force = body.mass * (a - g)
    torque = alpha @ body.inertia.T + gyroscopic_torque(body.inertia, omega)
    return np.concatenate([force, torque], axis=-1)


def dynamic_external_wrench(body: RigidBody, state: MotionState, center) -> np.ndarray:
    """The external wrench w = -F_os (SI, torque about ``center`` c) that the grasp
    balances with ``G f = -w``, ready for :func:`solvers.optimal_forces`.

    Shapes: (6,) for one state, (T, 6) for a trajectory.

    A 1 kg body held still with its centre of mass 10 cm along x from c: gravity pulls
    down at the centre of mass, which about c is also a torque of +0.981 N m about y:

    >>> b = RigidBody(1.0, np.eye(3) * 1e-3, np.array([0.1, 0, 0]))
    >>> np.round(dynamic_external_wrench(b, MotionState(), np.zeros(3)), 6) + 0.0
    array([ 0.   ,  0.   , -9.81 ,  0.   ,  0.981,  0.   ])
    """
    return -shift_wrench(newton_euler_wrench(body, state), body.center_of_mass, center)


def acceleration_wrench_rate(body: RigidBody, rotation: np.ndarray, direction, center) -> np.ndarray:
    """dw/ds for the linear acceleration ``a0 + s d``: the change of the external wrench
    (SI, torque about ``center``) per m/s^2 of extra acceleration along the world-frame
    direction d (normalised). w is affine in s: w(s) = w(0) + s dw/ds.

    ``direction`` may have 6 entries [linear; angular] (the angular part in rad/s^2 per
    unit s, not normalised with the linear part).

    >>> b = RigidBody(2.0, np.eye(3), np.zeros(3))
    >>> acceleration_wrench_rate(b, np.eye(3), [3.0, 0, 0], np.zeros(3)) + 0.0
    array([-2.,  0.,  0.,  0.,  0.,  0.])
    """
    d = np.asarray(direction, dtype=float)
    if d.shape not in ((3,), (6,)) or not np.isfinite(d).all():
        raise InvalidInput("direction", "shape", f"must have 3 (linear) or 6 (linear; angular) finite entries, "
                           f"got {d.shape}")
    lin = d[:3]
    if d.shape == (3,):
        big = np.abs(lin).max()
        if big == 0:
            raise InvalidInput("direction", "zero", "must not be the zero vector")
        lin = lin / big  # first, so that the norm of a huge or tiny direction stays finite
        lin = lin / np.linalg.norm(lin)
        ang = np.zeros(3)
    else:
        ang = d[3:]
        if not (np.linalg.norm(lin) > 0 or np.linalg.norm(ang) > 0):
            raise InvalidInput("direction", "zero", "must not be the zero vector")
    R = np.asarray(rotation, dtype=float)
    # F_os is affine in (a, alpha) with slope M_o; gravity and omega x I omega are the offset
    rate = np.concatenate([body.mass * (R.T @ lin), body.inertia @ (R.T @ ang)])
    return -shift_wrench(rate, body.center_of_mass, center)
