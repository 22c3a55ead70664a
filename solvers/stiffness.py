"""Grasp stiffness: the classical compliance model and the rolling-contact model.

Derivations, equation numbers and conventions: docs/stiffness.md. In short:

* A stiffness ``K`` maps a small displacement ``dx = [dp; dphi]`` of a body (translation
  of its reference point and rotation vector) to the change of the wrench that the
  springs apply to it: ``dW = -K dx``. Equivalently ``K dx`` is the external wrench that
  holds the body displaced by ``dx``.
* (a) Classical (Cutkosky and Kao; Murray, Li and Sastry's compliance chain):
  ``K = G (C_c + J_h C_q J_h^T)^{-1} G^T`` with the contact compliance ``C_c = K_c^{-1}``
  (block-diagonal, in the B_c force coordinates) and joint compliance ``C_q = K_q^{-1}``;
  rigid joints are ``C_q = 0`` and rigid contacts ``C_c = 0``. Computed with solves in
  whichever of four equivalent forms needs no inverse of a given matrix (eqs. 3-6).
* (b) Rolling contacts: each finger's distal phalanx (fingertip) hangs on a cartesian
  spring ``K_dp`` (6x6, at a fingertip frame) and touches the object at one point with
  friction (force, no moment), rolling without slipping. A displacement of the object
  makes the fingertip roll: the contact point moves on both surfaces by the relative
  curvature, the preloaded contact force is carried to the new point, and the preload
  wrenches change with the frames that carry them. ``K_obj = sum_i K_i`` (eqs. 7-20).

Everything here is pure numpy and broadcasts over leading batch axes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .contacts import tangent_basis
from .rotations import is_rotation
from .screws import skew

__all__ = [
    "RollingStiffnessResult", "StiffnessResult", "block_diagonal", "change_reference_point",
    "coadjoint_stiffness", "contact_point_stiffness", "curvature_tensor",
    "effective_contact_stiffness", "grasp_stiffness", "rolling_contact_stiffness",
    "rolling_map", "sphere_curvature", "symmetric_part",
]

_RCOND = 1e-10


# ----------------------------------------------------------------------------- helpers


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
    _finite(name, M)
    if M.ndim == 0:
        return M * np.eye(n)
    if M.shape[-1] != n:
        raise ValueError(f"{name}: expected size {n}, got shape {M.shape}")
    if M.ndim >= 2 and M.shape[-2] == n:
        return M
    return M[..., None, :] * np.eye(n)


def _finite(name: str, *arrays) -> None:
    for a in arrays:
        if a is not None and not np.isfinite(a).all():
            raise ValueError(f"{name}: must be finite")


def _conditioned(A: np.ndarray, rcond: float = _RCOND) -> np.ndarray:
    """True per matrix of ``A (..., n, n)`` when sigma_min > rcond * max(sigma_max, tiny)."""
    s = np.linalg.svd(A, compute_uv=False)
    if s.shape[-1] == 0:
        return np.ones(A.shape[:-2], dtype=bool)
    return s[..., -1] > rcond * np.maximum(s[..., 0], 1e-300)


def _safe_solve(A: np.ndarray, B: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """``A^{-1} B`` where ``ok``; NaN elsewhere (the singular ones are never factorised)."""
    n = A.shape[-1]
    A_ok = np.where(ok[..., None, None], A, np.eye(n))
    X = np.linalg.solve(A_ok, np.broadcast_to(B, A.shape[:-2] + B.shape[-2:]))
    return np.where(ok[..., None, None], X, np.nan)


# ------------------------------------------------------------- (a) classical stiffness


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
    joint_compliance=None, rcond: float = _RCOND,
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
        raise ValueError("contact_stiffness: give exactly one of contact_stiffness and "
                         "contact_compliance")
    if joint_stiffness is not None and joint_compliance is not None:
        raise ValueError("joint_stiffness: give at most one of joint_stiffness and "
                         "joint_compliance")
    rigid_joints = J_h is None or (joint_stiffness is None and joint_compliance is None)
    if J_h is not None:
        J_h = np.asarray(J_h, dtype=float)
        if J_h.ndim < 2:
            raise ValueError(f"J_h: must be (..., n_f, n_q), got shape {J_h.shape}")
        _finite("J_h", J_h)
        n_f, n_q = J_h.shape[-2:]
    else:
        src = contact_stiffness if contact_stiffness is not None else contact_compliance
        src = np.asarray(src, dtype=float)
        if src.ndim == 0:
            raise ValueError("contact_stiffness: a scalar needs J_h (or a matrix) to fix "
                             "the number of contact coordinates")
        n_f = src.shape[-1]
    Jt = None if J_h is None else np.swapaxes(J_h, -1, -2)

    if contact_stiffness is not None:
        Kc = _as_square(contact_stiffness, n_f, "contact_stiffness")
        _finite("contact_stiffness", Kc)
        if rigid_joints:  # eq. (3): K_eff = K_c
            return Kc.copy(), np.ones(Kc.shape[:-2], dtype=bool), "rigid_joints"
        if joint_stiffness is not None:  # eq. (5), Woodbury: no inverse of K_c or K_q
            Kq = _as_square(joint_stiffness, n_q, "joint_stiffness")
            _finite("joint_stiffness", Kq)
            S = Kq + Jt @ Kc @ J_h
            ok = _conditioned(S, rcond)
            KcJ = Kc @ J_h
            X = _safe_solve(S, np.swapaxes(KcJ, -1, -2), ok)
            K = Kc - KcJ @ X
            return symmetric_part(K), ok, "woodbury"
        # eq. (4): K_eff = (I + K_c J C_q J^T)^{-1} K_c; I + K_c H is always invertible
        Cq = _as_square(joint_compliance, n_q, "joint_compliance")
        _finite("joint_compliance", Cq)
        H = J_h @ Cq @ Jt
        A = np.eye(n_f) + Kc @ H
        ok = _conditioned(A, rcond)
        K = _safe_solve(A, Kc, ok)
        return symmetric_part(K), ok, "stiffness_compliance"

    # eq. (6): compliance form C = C_c + J_h C_q J_h^T, K_eff = C^{-1}
    Cc = _as_square(contact_compliance, n_f, "contact_compliance")
    _finite("contact_compliance", Cc)
    if rigid_joints:
        C = Cc
    elif joint_compliance is not None:
        Cq = _as_square(joint_compliance, n_q, "joint_compliance")
        _finite("joint_compliance", Cq)
        C = Cc + J_h @ Cq @ Jt
    else:
        Kq = _as_square(joint_stiffness, n_q, "joint_stiffness")
        _finite("joint_stiffness", Kq)
        okq = _conditioned(Kq, rcond)
        C = Cc + J_h @ _safe_solve(Kq, Jt, okq)
        C = np.where(okq[..., None, None], C, np.nan)
    C = symmetric_part(C)
    finite = np.isfinite(C).all(axis=(-1, -2))
    C_ok = np.where(finite[..., None, None], C, np.eye(n_f))
    ok = finite & _conditioned(C_ok, rcond)
    K = _safe_solve(C_ok, np.broadcast_to(np.eye(n_f), C.shape), ok)
    return symmetric_part(K), ok, "compliance"


def grasp_stiffness(
    G, J_h=None, *, contact_stiffness=None, contact_compliance=None, joint_stiffness=None,
    joint_compliance=None, rcond: float = _RCOND,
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

    >>> from solvers import make_grasp, grasp_map
    >>> g = make_grasp([[0.05, 0, 0], [-0.05, 0, 0]], [[-1.0, 0, 0], [1.0, 0, 0]],
    ...                model="frictionless")
    >>> r = grasp_stiffness(grasp_map(g), contact_stiffness=[1000.0, 1000.0])
    >>> r.status, float(r.K[0, 0])        # two 1 kN/m springs along x, in parallel
    ('ok', 2000.0)
    """
    G = np.asarray(G, dtype=float)
    if G.ndim < 2:
        raise ValueError(f"G: must be (..., D, n_f), got shape {G.shape}")
    _finite("G", G)
    n_f = G.shape[-1]
    if J_h is not None and np.shape(J_h)[-2] != n_f:
        raise ValueError(f"J_h: must have {n_f} rows (one per contact force coordinate), "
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


# -------------------------------------------------------------- (b) rolling contacts


def sphere_curvature(radius, normals) -> np.ndarray:
    """Curvature tensor ``(I - n n^T) / radius`` of a sphere at the points with unit
    normals ``n`` (..., 3): convex is positive; pass a negative radius for a concave
    spherical surface. Shapes: ``(...), (..., 3) -> (..., 3, 3)`` [1/m].

    >>> sphere_curvature(0.5, [0.0, 0, 1])
    array([[2., 0., 0.],
           [0., 2., 0.],
           [0., 0., 0.]])
    """
    n = np.asarray(normals, dtype=float)
    r = np.asarray(radius, dtype=float)
    P = np.eye(3) - n[..., :, None] * n[..., None, :]
    return P / r[..., None, None]


def curvature_tensor(k1, k2, d1, d2) -> np.ndarray:
    """Curvature tensor ``k1 d1 d1^T + k2 d2 d2^T`` (3x3, in the tangent plane) from
    principal curvatures [1/m] (positive = convex) and unit principal directions.

    This is the curvature form of the surface written in world axes: for tangent vectors
    u, v, ``u^T K v`` is the second fundamental form. It takes the output of
    ``meshes.surface.principal_curvatures`` directly (``c.k1, c.k2, c.d1, c.d2``), whose
    sign convention (convex positive) is the one used here for both surfaces.
    Shapes: ``(...), (...), (..., 3), (..., 3) -> (..., 3, 3)``.

    >>> curvature_tensor(2.0, 0.0, [1.0, 0, 0], [0.0, 1, 0])[0, 0]   # a cylinder
    np.float64(2.0)
    """
    k1 = np.asarray(k1, dtype=float)[..., None, None]
    k2 = np.asarray(k2, dtype=float)[..., None, None]
    d1 = np.asarray(d1, dtype=float)
    d2 = np.asarray(d2, dtype=float)
    return k1 * d1[..., :, None] * d1[..., None, :] + k2 * d2[..., :, None] * d2[..., None, :]


def _curvature_3x3(Kc, normals, name: str) -> np.ndarray:
    """A curvature given as a 3x3 tangent tensor, or 2x2 in the contact-frame tangent
    basis of ``solvers.contact_frames`` (t1 from the least aligned axis), as 3x3."""
    Kc = np.asarray(Kc, dtype=float)
    if Kc.shape[-2:] == (3, 3):
        return Kc
    if Kc.shape[-2:] == (2, 2):
        T = tangent_basis(normals)
        return T @ Kc @ np.swapaxes(T, -1, -2)
    raise ValueError(f"{name}: each curvature must be a 3x3 tangent tensor or a 2x2 form, "
                     f"got shape {Kc.shape}")


def rolling_map(normals, object_curvature, fingertip_curvature, rcond: float = 1e-9):
    """Rolling kinematics term ``Gamma^ = T (K_o + K_f)^{-1} T^T n^`` per contact (eq. 10).

    For a relative rotation ``dw`` of the fingertip with respect to the object (no
    slipping), the contact point moves on the object surface by ``Gamma^ dw`` (a
    tangent vector, object frame): a rolling ball of radius r on a sphere of radius R
    moves it by ``R r / (R + r) n x dw``. ``normals (..., 3)`` point into the object;
    the curvatures are 3x3 tangent tensors (or 2x2 forms, see :func:`curvature_tensor`),
    each surface convex positive. Returns ``(Gamma (..., 3, 3), ok (...))``; ``ok`` is
    False (Gamma NaN) where the relative curvature ``K_o + K_f`` is not positive
    definite on the tangent plane (a flat pad on a face, a ball in a matching socket:
    the contact point is not determined by rolling, or the surfaces interpenetrate).

    >>> G, ok = rolling_map([0.0, 0, 1], sphere_curvature(0.02, [0.0, 0, 1]),
    ...                     sphere_curvature(0.005, [0.0, 0, 1]))
    >>> np.round(G @ [1.0, 0, 0], 6)        # 4 mm of travel per rad about t1, along t2
    array([0.   , 0.004, 0.   ])
    """
    n = np.asarray(normals, dtype=float)
    Ko = _curvature_3x3(object_curvature, n, "object_curvature")
    Kf = _curvature_3x3(fingertip_curvature, n, "fingertip_curvature")
    T = tangent_basis(n)
    Tt = np.swapaxes(T, -1, -2)
    K2 = Tt @ (Ko + Kf) @ T
    K2 = 0.5 * (K2 + np.swapaxes(K2, -1, -2))
    lam = np.linalg.eigvalsh(K2)
    scale = np.maximum(np.abs(lam).max(axis=-1), 1e-300)
    ok = lam[..., 0] > rcond * scale
    C = T @ _safe_solve(K2, Tt, ok)
    return C @ skew(n), ok


def coadjoint_stiffness(W) -> np.ndarray:
    """The preload term ``[[0, f^], [f^, tau^]]`` of a wrench ``W = [f; tau]`` (eq. 8).

    If a spring's wrench is ``W_0 - K dx`` in a frame moving with the body (its axes and
    its moment point), the same wrench seen in the fixed frame that coincides with it is
    ``W_0 - (K + coadjoint_stiffness(W_0)) dx``: the preload rotates with the body and
    its moment point moves with it. Shapes: ``(..., 6) -> (..., 6, 6)``.

    >>> coadjoint_stiffness([0.0, 0, 1, 0, 0, 0])[:3, 3:] + 0.0   # f x dphi: follower force
    array([[ 0., -1.,  0.],
           [ 1.,  0.,  0.],
           [ 0.,  0.,  0.]])
    """
    W = np.asarray(W, dtype=float)
    M = np.zeros(W.shape[:-1] + (6, 6))
    fh = skew(W[..., :3])
    M[..., :3, 3:] = fh
    M[..., 3:, :3] = fh
    M[..., 3:, 3:] = skew(W[..., 3:])
    return M


def contact_point_stiffness(K_dp, fingertip_positions, contact_positions,
                            fingertip_rotations=None, forces=None, spring_frame="body"):
    """The fingertip springs ``K_dp`` re-expressed at the contact points, fixed axes.

    ``K_dp (..., k, 6, 6)`` [N/m, N/rad, N·m/rad] relate the fingertip's displacement to
    the spring wrench on it, at fingertip frames with origins ``fingertip_positions
    (..., k, 3)`` and rotations ``fingertip_rotations (..., k, 3, 3)`` (object frame,
    default identity). ``spring_frame="body"``: wrench and displacement in the moving
    fingertip frame (its axes, about its origin), so the preload ``W_0`` turns with the
    fingertip and eq. (8) adds ``coadjoint_stiffness(W_0)``; ``"fixed"``: about the
    fingertip frame's reference pose, fixed in the palm (no preload term).
    ``forces (..., k, 3)`` are the contact forces the fingers apply to the object [N]
    (the preload of each spring is ``[f; (p - q) x f]``). Returns ``(..., k, 6, 6)``:
    eq. (9), ``K_p = P (R K_dp R^T + M) P^T``.
    """
    K_dp = np.asarray(K_dp, dtype=float)
    q = np.asarray(fingertip_positions, dtype=float)
    p = np.asarray(contact_positions, dtype=float)
    if fingertip_rotations is None:
        Rf = np.broadcast_to(np.eye(3), q.shape[:-1] + (3, 3))
    else:
        Rf = np.asarray(fingertip_rotations, dtype=float)
    Rb = np.zeros(Rf.shape[:-2] + (6, 6))
    Rb[..., :3, :3] = Rf
    Rb[..., 3:, 3:] = Rf
    Kw = Rb @ K_dp @ np.swapaxes(Rb, -1, -2)
    if spring_frame == "body":
        if forces is not None:
            f = np.asarray(forces, dtype=float)
            W0 = np.concatenate([f, np.cross(p - q, f)], axis=-1)
            Kw = Kw + coadjoint_stiffness(W0)
    elif spring_frame != "fixed":
        raise ValueError(f"spring_frame: must be 'body' or 'fixed', got {spring_frame!r}")
    P = np.broadcast_to(np.eye(6), Kw.shape).copy()
    P[..., 3:, :3] = -skew(p - q)
    return P @ Kw @ np.swapaxes(P, -1, -2)


@dataclass(frozen=True)
class RollingStiffnessResult:
    """Result of :func:`rolling_contact_stiffness` (batch axes ``...``, k contacts).

    K             (..., 6, 6)  object stiffness K_obj [N/m, N/rad, N·m/rad], SI, about
                               ``center``; NaN where not ok. ``dW = -K dx``.
    K_contacts    (..., k, 6, 6)  each finger's share K_i (K = sum_i K_i before the
                               object-frame term of eq. 20)
    K_geometric   (..., 6, 6)  K minus the same model with zero contact forces: what the
                               preload adds (rolling, force transport, co-adjoints)
    Gamma         (..., k, 3, 3)  rolling maps (eq. 10)
    Xi_dp         (..., k, 3, 3)  fingertip matrices of eq. (13); invertible when ok
    Xi_obj        (..., k, 3, 6)  object coupling matrices of eq. (14)
    fingertip_rotation  (..., k, 3, 6)  dphi_f = Xi_dp^{-1} Xi_obj dx (eq. 15)
    ok            (...,)       False where some Xi_dp or K_o + K_f is singular
    xi_singular   (..., k)     True where Xi_dp_i is not invertible (the fingertip's
                               rotation is undetermined: e.g. no rotational stiffness
                               about the normal)
    curvature_singular (..., k)  True where K_o + K_f is not positive definite
    status        "ok", "singular_xi_dp" or "singular_relative_curvature"
    message       what was singular, naming the contacts (first problem of a batch)
    """

    K: np.ndarray
    K_contacts: np.ndarray
    K_geometric: np.ndarray
    Gamma: np.ndarray
    Xi_dp: np.ndarray
    Xi_obj: np.ndarray
    fingertip_rotation: np.ndarray
    ok: np.ndarray
    xi_singular: np.ndarray
    curvature_singular: np.ndarray
    status: str
    message: str


def _rolling_terms(Kp, p, c, f, Gamma, rcond):
    """K_i, Xi_dp, Xi_obj, M for contact-point stiffnesses Kp (eqs. 11-19)."""
    Ktt, Ktr = Kp[..., :3, :3], Kp[..., :3, 3:]
    Krt, Krr = Kp[..., 3:, :3], Kp[..., 3:, 3:]
    shape = Kp.shape[:-2]
    Gp_T = np.zeros(shape + (3, 6))                 # a = Gp^T dx: object point motion at p
    Gp_T[..., :, :3] = np.eye(3)
    Gp_T[..., :, 3:] = -skew(p - c[..., None, :])
    E_T = np.zeros(shape + (3, 6))                  # dphi_o = E^T dx
    E_T[..., :, 3:] = np.eye(3)
    fh = skew(f)
    Xi_dp = Krr - fh @ Gamma                        # eq. (13)
    Xi_obj = (fh - Krt) @ Gp_T - fh @ Gamma @ E_T   # eq. (14)
    xi_ok = _conditioned(Xi_dp, rcond)
    M = _safe_solve(Xi_dp, Xi_obj, xi_ok)           # eq. (15)
    Gp = np.swapaxes(Gp_T, -1, -2)
    E = np.swapaxes(E_T, -1, -2)
    dlam = Ktt @ Gp_T + Ktr @ M                     # -d lambda / dx, eq. (16)
    dpc = Gp_T + Gamma @ (M - E_T)                  # d p' / dx, eq. (17)
    K_i = Gp @ dlam + E @ fh @ dpc                  # eq. (19)
    return K_i, Xi_dp, Xi_obj, M, xi_ok


def rolling_contact_stiffness(
    contact_positions, normals, forces, finger_stiffness, fingertip_positions,
    object_curvature, fingertip_curvature, *, fingertip_rotations=None, center=None,
    spring_frame: str = "body", object_frame: str = "body", rcond: float = _RCOND,
) -> RollingStiffnessResult:
    """Object stiffness K_obj of a grasp by fingertips on cartesian springs, with
    rolling contacts (docs/stiffness.md, eqs. 7-20).

    Model. Finger i's fingertip is a rigid body on a spring ``K_dp_i`` to the (fixed)
    palm; it touches the object at ``p_i`` with a point contact with friction (force
    only) and rolls on it without slipping. The object moves by a small twist
    ``dx = [dp; dphi]`` of its reference point ``center`` c; each fingertip settles in
    equilibrium between its spring and the contact force, the contact points roll to
    new places on both surfaces, and the fingers' wrench on the object changes by
    ``dW = -K_obj dx`` (about c).

    Inputs (object frame, SI; ``...`` batch axes, k contacts):
        contact_positions (..., k, 3)  p_i [m]
        normals           (..., k, 3)  unit normals n_i into the object
        forces            (..., k, 3)  contact forces the fingers apply to the object
                                       at the reference configuration [N] (the preload)
        finger_stiffness  (..., k, 6, 6)  K_dp_i, see :func:`contact_point_stiffness`
        fingertip_positions (..., k, 3)  origins q_i of the fingertip frames [m]
        object_curvature, fingertip_curvature (..., k, 3, 3) curvature tensors at the
            contact [1/m] (:func:`curvature_tensor`, :func:`sphere_curvature`; or 2x2
            forms in the tangent basis of ``solvers.contact_frames``), each surface
            convex positive
        fingertip_rotations (..., k, 3, 3)  fingertip frame axes (default identity)
        center (..., 3)  reference point c (default origin)
        spring_frame  "body" (default) or "fixed": how K_dp is expressed
        object_frame  "body" (default): the wrench in the moving object frame, about
            the displaced c; "fixed": about the fixed point c. They differ by
            ``coadjoint_stiffness`` of the total finger wrench (eq. 20), zero when the
            preloads balance.

    Status: ``singular_xi_dp`` when some Xi_dp_i is not invertible (the fingertip's
    rotation is not determined by its spring and the contact), e.g. a fingertip with no
    rotational stiffness; ``singular_relative_curvature`` when K_o + K_f is not
    positive definite. K is NaN for those problems; nothing raises.

    Two balls squeezing a 2 cm sphere along x (5 N each), fingertips 5 mm, springs
    1 kN/m and 0.1 N·m/rad at the fingertip centres:

    >>> n = np.array([[-1.0, 0, 0], [1.0, 0, 0]]); p = -0.02 * n; q = -0.025 * n
    >>> Kdp = np.diag([1e3, 1e3, 1e3, 0.1, 0.1, 0.1])
    >>> r = rolling_contact_stiffness(p, n, 5.0 * n, [Kdp, Kdp], q,
    ...                               sphere_curvature(0.02, n), sphere_curvature(0.005, n))
    >>> r.status, round(float(r.K[0, 0]), 6)   # two 1 kN/m springs in parallel along x
    ('ok', 2000.0)
    """
    p = np.asarray(contact_positions, dtype=float)
    n = np.asarray(normals, dtype=float)
    f = np.asarray(forces, dtype=float)
    K_dp = np.asarray(finger_stiffness, dtype=float)
    q = np.asarray(fingertip_positions, dtype=float)
    if p.ndim < 2 or p.shape[-1] != 3:
        raise ValueError(f"contact_positions: must be (..., k, 3), got shape {p.shape}")
    for name, a, shape in (("normals", n, p.shape), ("forces", f, p.shape),
                           ("fingertip_positions", q, p.shape),
                           ("finger_stiffness", K_dp, p.shape[:-1] + (6, 6))):
        if a.shape != shape:
            raise ValueError(f"{name}: must have shape {shape}, got {a.shape}")
        _finite(name, a)
    _finite("contact_positions", p)
    if np.any(np.abs(np.linalg.norm(n, axis=-1) - 1.0) > 1e-6):
        raise ValueError("normals: must be unit vectors")
    if object_frame not in ("body", "fixed"):
        raise ValueError(f"object_frame: must be 'body' or 'fixed', got {object_frame!r}")
    c = np.zeros(p.shape[:-2] + (3,)) if center is None else np.broadcast_to(
        np.asarray(center, dtype=float), p.shape[:-2] + (3,))
    _finite("center", c)
    Ko = np.broadcast_to(_curvature_3x3(object_curvature, n, "object_curvature"), p.shape + (3,))
    Kf = np.broadcast_to(_curvature_3x3(fingertip_curvature, n, "fingertip_curvature"),
                         p.shape + (3,))
    _finite("object_curvature", Ko)
    _finite("fingertip_curvature", Kf)
    if fingertip_rotations is not None:
        Rf = np.asarray(fingertip_rotations, dtype=float)
        if Rf.shape != p.shape + (3,):
            raise ValueError(f"fingertip_rotations: must have shape {p.shape + (3,)}, "
                             f"got {Rf.shape}")
        if not is_rotation(Rf).all():
            raise ValueError("fingertip_rotations: must be rotation matrices")
    else:
        Rf = None

    Gamma, curv_ok = rolling_map(n, Ko, Kf)
    Kp = contact_point_stiffness(K_dp, q, p, Rf, f, spring_frame)
    K_i, Xi_dp, Xi_obj, M, xi_ok = _rolling_terms(Kp, p, c, f, np.nan_to_num(Gamma), rcond)
    Kp0 = contact_point_stiffness(K_dp, q, p, Rf, None, spring_frame)
    K0_i, _, _, _, xi0_ok = _rolling_terms(Kp0, p, c, np.zeros_like(f), np.nan_to_num(Gamma),
                                           rcond)
    xi_singular = ~xi_ok & curv_ok
    curvature_singular = ~curv_ok
    ok = xi_ok.all(axis=-1) & curv_ok.all(axis=-1)

    K = K_i.sum(axis=-3)
    if object_frame == "body":
        W = np.concatenate([f.sum(axis=-2), np.cross(p - c[..., None, :], f).sum(axis=-2)], -1)
        K = K - coadjoint_stiffness(W)
    K0 = np.where(xi0_ok.all(axis=-1)[..., None, None], K0_i.sum(axis=-3), np.nan)
    K = np.where(ok[..., None, None], K, np.nan)
    K_geo = K - K0

    status, message = "ok", ""
    if curvature_singular.any():
        idx = np.argwhere(curvature_singular)[0]
        status = "singular_relative_curvature"
        message = (f"contact {int(idx[-1])}: the relative curvature K_o + K_f is not "
                   "positive definite on the tangent plane, so rolling does not determine "
                   "where the contact point moves")
    elif xi_singular.any():
        idx = np.argwhere(xi_singular)[0]
        status = "singular_xi_dp"
        message = (f"contact {int(idx[-1])}: Xi_dp is not invertible, so the fingertip's "
                   "rotation is not determined by its spring and the contact (for example "
                   "no rotational stiffness about the contact normal)")
    return RollingStiffnessResult(
        K=K, K_contacts=K_i, K_geometric=K_geo, Gamma=Gamma, Xi_dp=Xi_dp, Xi_obj=Xi_obj,
        fingertip_rotation=M, ok=ok, xi_singular=xi_singular,
        curvature_singular=curvature_singular, status=status, message=message)
