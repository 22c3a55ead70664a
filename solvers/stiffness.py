"""Classical grasp stiffness: the compliance chain of contacts and joints.

Derivations, equation numbers and conventions: docs/stiffness.md. In short:

* A stiffness ``K`` maps a small displacement ``dx = [dp; dphi]`` of a body (translation
  of its reference point and rotation vector) to the change of the wrench that the
  springs apply to it: ``dW = -K dx``. Equivalently ``K dx`` is the external wrench that
  holds the body displaced by ``dx``.
* Cutkosky and Kao; Murray, Li and Sastry's compliance chain:
  ``K = G (C_c + J_h C_q J_h^T)^{-1} G^T`` with the contact compliance ``C_c = K_c^{-1}``
  (block-diagonal, in the B_c force coordinates) and joint compliance ``C_q = K_q^{-1}``;
  rigid joints are ``C_q = 0`` and rigid contacts ``C_c = 0``. Computed with solves in
  whichever of four equivalent forms needs no inverse of a given matrix (eqs. 3-6).

The rolling-contact model (fingertips on springs that roll on the object) is
:mod:`solvers.rolling_stiffness`. Everything here is pure numpy and broadcasts over
leading batch axes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspq.errors import InvalidInput

from .matrices import RCOND, require_finite, solve_where, well_conditioned
from .screws import skew

__all__ = [
    "StiffnessResult", "block_diagonal", "change_reference_point", "effective_contact_stiffness",
    "grasp_stiffness", "symmetric_part",
]


def block_diagonal(blocks) -> np.ndarray:
    """Block-diagonal matrix from a list of square blocks (each ``(..., n_i, n_i)``, or a
    scalar for a 1x1 block, or a vector ``(..., n_i)`` for a diagonal block).

    Batch axes broadcast. Shapes: ``[(..., n_1, n_1), ...] -> (..., n, n)``, n = sum n_i.

    >>> block_diagonal([2.0, np.array([1.0, 3.0])])
    array([[2., 0., 0.],
           [0., 1., 0.],
           [0., 0., 3.]])
    """
    mats = []
    for b in blocks:
        b = np.asarray(b, dtype=float)
        if b.ndim == 0:
            b = b.reshape(1, 1)
        elif b.ndim == 1:
            b = np.diag(b)
        mats.append(b)
    batch = np.broadcast_shapes(*(m.shape[:-2] for m in mats))
    n = sum(m.shape[-1] for m in mats)
    out = np.zeros(batch + (n, n))
    o = 0
    for m in mats:
        s = m.shape[-1]
        out[..., o:o + s, o:o + s] = m
        o += s
    return out


def symmetric_part(K: np.ndarray) -> np.ndarray:
    """``(K + K^T) / 2``; shapes ``(..., n, n) -> (..., n, n)``."""
    K = np.asarray(K, dtype=float)
    return 0.5 * (K + np.swapaxes(K, -1, -2))


def _as_square(M, n: int, name: str) -> np.ndarray:
    """A stiffness/compliance given as a scalar, a diagonal ``(..., n)`` or ``(..., n, n)``."""
    M = np.asarray(M, dtype=float)
    require_finite(name, M)
    if M.ndim == 0:
        return M * np.eye(n)
    if M.shape[-1] != n:
        raise InvalidInput(name, "shape", f"expected size {n}, got shape {M.shape}")
    if M.ndim >= 2 and M.shape[-2] == n:
        return M
    return M[..., None, :] * np.eye(n)


@dataclass(frozen=True)
class StiffnessResult:
    """Result of :func:`grasp_stiffness` (batch axes ``...`` as given).

    K        (..., D, D)   grasp stiffness [N/m, N, N·m/rad; see the torque scale], NaN
                           where singular
    K_eff    (..., n_f, n_f)  effective contact stiffness (C_c + J_h C_q J_h^T)^{-1}
    ok       (...,)        False where C_c + J_h C_q J_h^T is singular: some contact
                           displacement is rigid, so K is infinite in some direction
    status   "ok" when every problem is ok, else "singular_compliance"
    form     which of eqs. (3)-(6) of docs/stiffness.md was used
    """

    K: np.ndarray
    K_eff: np.ndarray
    ok: np.ndarray
    status: str
    form: str


def effective_contact_stiffness(
    J_h=None, *, contact_stiffness=None, contact_compliance=None, joint_stiffness=None,
    joint_compliance=None, rcond: float = RCOND,
):
    """Effective stiffness of the contacts in series with the joints,
    ``K_eff = (C_c + J_h C_q J_h^T)^{-1}`` (docs/stiffness.md, eq. 2).

    Give the contacts as ``contact_stiffness`` K_c or ``contact_compliance`` C_c
    (``(..., n_f, n_f)``, a diagonal ``(..., n_f)`` or a scalar; in the contact force
    coordinates of B_c: [f_t1, f_t2, f_n] for a hard contact, [m/N]), and the joints as
    ``joint_stiffness`` K_q or ``joint_compliance`` C_q (``(..., n_q, n_q)``, diagonal or
    scalar); no joint argument (or ``J_h=None``) means rigid joints, ``C_q = 0``.
    ``J_h (..., n_f, n_q)`` is the hand Jacobian (contact displacements per joint motion).
    No input is ever inverted; the form used (eqs. 3 to 6) is the one that needs only
    solves with always-invertible or checked matrices.

    Returns ``(K_eff, ok, form)``: ``ok`` is False (and K_eff NaN) where the series
    compliance is singular (rigid contacts on joints that cannot move them).

    Series springs: one contact coordinate with k_c = 100 N/m on one joint with
    k_q = 300 N/m (J_h = 1) gives 1 / (1/100 + 1/300) = 75 N/m.

    >>> K, ok, form = effective_contact_stiffness([[1.0]], contact_stiffness=100.0,
    ...                                           joint_stiffness=300.0)
    >>> float(K[0, 0]), bool(ok), form
    (75.0, True, 'woodbury')
    """
    if (contact_stiffness is None) == (contact_compliance is None):
        raise InvalidInput("contact_stiffness", "exclusive", "give exactly one of contact_stiffness and "
                           "contact_compliance")
    if joint_stiffness is not None and joint_compliance is not None:
        raise InvalidInput("joint_stiffness", "exclusive", "give at most one of joint_stiffness and "
                           "joint_compliance")
    rigid_joints = J_h is None or (joint_stiffness is None and joint_compliance is None)
    if J_h is not None:
        J_h = np.asarray(J_h, dtype=float)
        if J_h.ndim < 2:
            raise InvalidInput("J_h", "shape", f"must be (..., n_f, n_q), got shape {J_h.shape}")
        require_finite("J_h", J_h)
        n_f, n_q = J_h.shape[-2:]
    else:
        src = contact_stiffness if contact_stiffness is not None else contact_compliance
        src = np.asarray(src, dtype=float)
        if src.ndim == 0:
            raise InvalidInput("contact_stiffness" if contact_stiffness is not None else "contact_compliance",
                               "shape", "a scalar needs J_h (or a matrix) to fix the number of contact coordinates")
        n_f = src.shape[-1]
    Jt = None if J_h is None else np.swapaxes(J_h, -1, -2)

    if contact_stiffness is not None:
        Kc = _as_square(contact_stiffness, n_f, "contact_stiffness")
        require_finite("contact_stiffness", Kc)
        if rigid_joints:  # eq. (3): K_eff = K_c
            return Kc.copy(), np.ones(Kc.shape[:-2], dtype=bool), "rigid_joints"
        if joint_stiffness is not None:  # eq. (5), Woodbury: no inverse of K_c or K_q
            Kq = _as_square(joint_stiffness, n_q, "joint_stiffness")
            require_finite("joint_stiffness", Kq)
            S = Kq + Jt @ Kc @ J_h
            ok = well_conditioned(S, rcond)
            KcJ = Kc @ J_h
            X = solve_where(S, np.swapaxes(KcJ, -1, -2), ok)
            K = Kc - KcJ @ X
            return symmetric_part(K), ok, "woodbury"
        # eq. (4): K_eff = (I + K_c J C_q J^T)^{-1} K_c; I + K_c H is always invertible
        Cq = _as_square(joint_compliance, n_q, "joint_compliance")
        require_finite("joint_compliance", Cq)
        H = J_h @ Cq @ Jt
        A = np.eye(n_f) + Kc @ H
        ok = well_conditioned(A, rcond)
        K = solve_where(A, Kc, ok)
        return symmetric_part(K), ok, "stiffness_compliance"

    # eq. (6): compliance form C = C_c + J_h C_q J_h^T, K_eff = C^{-1}
    Cc = _as_square(contact_compliance, n_f, "contact_compliance")
    require_finite("contact_compliance", Cc)
    if rigid_joints:
        C = Cc
    elif joint_compliance is not None:
        Cq = _as_square(joint_compliance, n_q, "joint_compliance")
        require_finite("joint_compliance", Cq)
        C = Cc + J_h @ Cq @ Jt
    else:
        Kq = _as_square(joint_stiffness, n_q, "joint_stiffness")
        require_finite("joint_stiffness", Kq)
        okq = well_conditioned(Kq, rcond)
        C = Cc + J_h @ solve_where(Kq, Jt, okq)
        C = np.where(okq[..., None, None], C, np.nan)
    C = symmetric_part(C)
    finite = np.isfinite(C).all(axis=(-1, -2))
    C_ok = np.where(finite[..., None, None], C, np.eye(n_f))
    ok = finite & well_conditioned(C_ok, rcond)
    K = solve_where(C_ok, np.broadcast_to(np.eye(n_f), C.shape), ok)
    return symmetric_part(K), ok, "compliance"


def grasp_stiffness(
    G, J_h=None, *, contact_stiffness=None, contact_compliance=None, joint_stiffness=None,
    joint_compliance=None, rcond: float = RCOND,
) -> StiffnessResult:
    """Classical grasp stiffness ``K = G (C_c + J_h C_q J_h^T)^{-1} G^T`` (eq. 1).

    ``G (..., D, n_f)`` is the grasp map (``solvers.grasp_map``; its torque rows are
    divided by the torque scale rho, so K is then in the scaled coordinates: force per
    displacement [N/m], and torque/rho per rho x rotation; with rho = 1 it is SI). The
    wrench is about the grasp map's reference point c, the displacement is the twist
    ``[dp; dphi]`` of that point; object frame axes. Contacts and joints as in
    :func:`effective_contact_stiffness`. K is symmetric positive semidefinite when the
    stiffness inputs are.

    Rigid joints: K equals the contact stiffnesses mapped by G, ``sum_i G_i K_ci G_i^T``.

    >>> from graspq.solvers import make_grasp, grasp_map
    >>> g = make_grasp([[0.05, 0, 0], [-0.05, 0, 0]], [[-1.0, 0, 0], [1.0, 0, 0]],
    ...                model="frictionless")
    >>> r = grasp_stiffness(grasp_map(g), contact_stiffness=[1000.0, 1000.0])
    >>> r.status, float(r.K[0, 0])        # two 1 kN/m springs along x, in parallel
    ('ok', 2000.0)
    """
    G = np.asarray(G, dtype=float)
    if G.ndim < 2:
        raise InvalidInput("G", "shape", f"must be (..., D, n_f), got shape {G.shape}")
    require_finite("G", G)
    n_f = G.shape[-1]
    if J_h is not None and np.shape(J_h)[-2] != n_f:
        raise InvalidInput("J_h", "shape", f"must have {n_f} rows (one per contact force coordinate), "
                           f"got shape {np.shape(J_h)}")
    cs, cc = contact_stiffness, contact_compliance
    if cs is not None and np.ndim(cs) == 0:
        cs = np.full(n_f, float(cs))
    if cc is not None and np.ndim(cc) == 0:
        cc = np.full(n_f, float(cc))
    K_eff, ok, form = effective_contact_stiffness(
        J_h, contact_stiffness=cs, contact_compliance=cc,
        joint_stiffness=joint_stiffness, joint_compliance=joint_compliance, rcond=rcond)
    K = G @ K_eff @ np.swapaxes(G, -1, -2)
    K = symmetric_part(K)
    K = np.where(ok[..., None, None], K, np.nan)
    status = "ok" if np.all(ok) else "singular_compliance"
    return StiffnessResult(K, K_eff, ok, status, form)


def change_reference_point(K, d) -> np.ndarray:
    """A stiffness about point c re-expressed about ``c + d`` (no preload): the
    co-adjoint congruence ``K' = T K T^T`` with ``T = [[I, 0], [-d^, I]]`` (eq. 21).

    Wrenches move as ``W' = T W`` (torque about the new point) and displacements as
    ``dx = T^T dx'``. Shapes: ``(..., 6, 6), (..., 3) -> (..., 6, 6)`` (SI, rho = 1).

    >>> K = np.diag([1.0, 1, 1, 0, 0, 0])   # a unit translational spring at the origin
    >>> change_reference_point(K, [0.0, 0, 1])[3:, :3]   # seen from z = 1: coupling
    array([[ 0.,  1.,  0.],
           [-1.,  0.,  0.],
           [ 0.,  0.,  0.]])
    """
    K = np.asarray(K, dtype=float)
    d = np.asarray(d, dtype=float)
    T = np.broadcast_to(np.eye(6), np.broadcast_shapes(K.shape[:-2], d.shape[:-1]) + (6, 6)).copy()
    T[..., 3:, :3] = -skew(d)
    return T @ K @ np.swapaxes(T, -1, -2)
