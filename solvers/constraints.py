"""Constraint surfaces: the object in frictionless contact with its environment.

A table or a wall touches the object at points p_j with unit normals n_j pointing INTO
the object (the same convention as the fingers). Each pushes with sigma_j >= 0 along
n_j, the wrench ``J_f^T sigma`` with the rows of the constraint Jacobian

    J_f[j] = [n_j; (p_j - c) x n_j / rho]          (n_e, D), scaled like G,

which are the frictionless-contact columns of a grasp map: ``J_f^T = G_env``. Read the
other way, ``J_f V`` for a scaled twist V = [v_c; rho omega] is the normal velocity of
each environment contact point, the derivative of the constraint Phi_f(p_o) = 0.
Equilibrium with the hand's forces f is

    G f + J_f^T sigma = -w,     sigma >= 0.

The multi-robot manipulation form ``Q_s F_s - J_f^T sigma`` writes the same term with
the surface gradient pointing away from the object; GraspQ takes J_f's rows along the
inward normals so that sigma >= 0 pushes.

The allowed motions J_p are an orthonormal basis (rows) of null(J_f): the twists that
keep every environment contact on its surface (sliding along it), with
``J_p J_f^T = 0`` (the orthogonal complement of Remark 1). Wrench space splits the same
way into the force-controlled subspace range(J_f^T), where the environment shares the
load, and the position-controlled subspace range(J_p^T), which only the hand can act on.
The split is orthogonal in the scaled coordinates [f; tau / rho].
"""

from __future__ import annotations

import numpy as np

from graspq.errors import InvalidInput

from .contacts import make_grasp
from .grasp_map import grasp_map, svd_rank


def constraint_jacobian(points, normals, center=None, torque_scale: float = 1.0) -> np.ndarray:
    """J_f (n_e, D): one row [n_j; (p_j - c) x n_j / rho] per environment contact.

    Shapes: points and normals (n_e, d), d = 3 (D = 6) or 2 (D = 3, rows [n; (p - c) x n / rho]).

    A box resting on a table at z = -0.05 below c: the table pushes up (+z) and the
    corner at x = +0.05 gives a torque about -y:

    >>> constraint_jacobian([[0.05, 0, -0.05]], [[0, 0, 1.0]]) + 0.0
    array([[ 0.  ,  0.  ,  1.  ,  0.  , -0.05,  0.  ]])
    """
    env = make_grasp(points, normals, model="frictionless", center=center, torque_scale=torque_scale)
    if not env.single:
        raise InvalidInput("points", "shape", "environment points and normals must be (n_e, d), one set")
    return grasp_map(env).T.copy()


def allowed_motions(J_f: np.ndarray, rtol: float = 1e-9) -> np.ndarray:
    """J_p (D - rank J_f, D): orthonormal rows spanning null(J_f), so ``J_p J_f^T = 0``.

    >>> J_f = np.array([[0, 0, 1.0, 0, 0, 0]])        # one table contact below c
    >>> J_p = allowed_motions(J_f)
    >>> J_p.shape, bool(np.abs(J_p @ J_f.T).max() < 1e-15)
    ((5, 6), True)
    """
    J_f = np.atleast_2d(np.asarray(J_f, dtype=float))
    _, _, Vt, r = svd_rank(J_f, rtol)
    return Vt[r:].copy()


def force_controlled_projector(J_f: np.ndarray, rtol: float = 1e-9) -> np.ndarray:
    """P_f (D, D): orthogonal projector onto range(J_f^T); I - P_f = J_p^T J_p."""
    J_f = np.atleast_2d(np.asarray(J_f, dtype=float))
    _, _, Vt, r = svd_rank(J_f, rtol)
    return Vt[:r].T @ Vt[:r]


def split_wrench(J_f: np.ndarray, wrench: np.ndarray, rtol: float = 1e-9):
    """``(force_controlled, position_controlled)`` parts of scaled wrenches (..., D):
    the orthogonal projections onto range(J_f^T) and range(J_p^T); they sum to the wrench.

    >>> J_f = np.array([[0, 0, 1.0, 0, 0, 0]])
    >>> f, p = split_wrench(J_f, np.array([1.0, 0, 2.0, 0, 0, 0]))
    >>> f + 0.0, p + 0.0
    (array([0., 0., 2., 0., 0., 0.]), array([1., 0., 0., 0., 0., 0.]))
    """
    P = force_controlled_projector(J_f, rtol)
    w = np.asarray(wrench, dtype=float)
    force = w @ P.T
    return force, w - force
