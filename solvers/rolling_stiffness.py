"""Rolling-contact grasp stiffness: fingertips on cartesian springs rolling on the object.

Derivations, equation numbers and conventions: docs/stiffness.md. A stiffness ``K``
maps a small displacement ``dx = [dp; dphi]`` of a body to the change of the wrench
that the springs apply to it, ``dW = -K dx`` (as in :mod:`solvers.stiffness`).

Each finger's distal phalanx (fingertip) hangs on a cartesian spring ``K_dp`` (6x6, at
a fingertip frame) and touches the object at one point with friction (force, no
moment), rolling without slipping. A displacement of the object makes the fingertip
roll: the contact point moves on both surfaces by the relative curvature, the
preloaded contact force is carried to the new point, and the preload wrenches change
with the frames that carry them. ``K_obj = sum_i K_i`` (eqs. 7-20).

Everything here is pure numpy and broadcasts over leading batch axes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspq.errors import InvalidInput

from .contacts import tangent_basis
from .matrices import RCOND, require_finite, solve_where, well_conditioned
from .rotations import is_rotation
from .screws import skew

__all__ = [
    "RollingStiffnessResult", "coadjoint_stiffness", "contact_point_stiffness", "curvature_tensor",
    "rolling_contact_stiffness", "rolling_map", "sphere_curvature",
]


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
    raise InvalidInput(name, "shape", f"each curvature must be a 3x3 tangent tensor or a 2x2 form, "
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
    C = T @ solve_where(K2, Tt, ok)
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
        raise InvalidInput("spring_frame", "unknown_frame", f"must be 'body' or 'fixed', got {spring_frame!r}")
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
    xi_ok = well_conditioned(Xi_dp, rcond)
    M = solve_where(Xi_dp, Xi_obj, xi_ok)           # eq. (15)
    Gp = np.swapaxes(Gp_T, -1, -2)
    E = np.swapaxes(E_T, -1, -2)
    dlam = Ktt @ Gp_T + Ktr @ M                     # -d lambda / dx, eq. (16)
    dpc = Gp_T + Gamma @ (M - E_T)                  # d p' / dx, eq. (17)
    K_i = Gp @ dlam + E @ fh @ dpc                  # eq. (19)
    return K_i, Xi_dp, Xi_obj, M, xi_ok


def rolling_contact_stiffness(
    contact_positions, normals, forces, finger_stiffness, fingertip_positions,
    object_curvature, fingertip_curvature, *, fingertip_rotations=None, center=None,
    spring_frame: str = "body", object_frame: str = "body", rcond: float = RCOND,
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
        raise InvalidInput("contact_positions", "shape", f"must be (..., k, 3), got shape {p.shape}")
    for name, a, shape in (("normals", n, p.shape), ("forces", f, p.shape),
                           ("fingertip_positions", q, p.shape),
                           ("finger_stiffness", K_dp, p.shape[:-1] + (6, 6))):
        if a.shape != shape:
            raise InvalidInput(name, "shape", f"must have shape {shape}, got {a.shape}")
        require_finite(name, a)
    require_finite("contact_positions", p)
    not_unit = np.abs(np.linalg.norm(n, axis=-1) - 1.0) > 1e-6
    if np.any(not_unit):
        raise InvalidInput("normals", "not_unit", "must be unit vectors", contact=int(np.argwhere(not_unit)[0][-1]))
    if object_frame not in ("body", "fixed"):
        raise InvalidInput("object_frame", "unknown_frame", f"must be 'body' or 'fixed', got {object_frame!r}")
    c = np.zeros(p.shape[:-2] + (3,)) if center is None else np.broadcast_to(
        np.asarray(center, dtype=float), p.shape[:-2] + (3,))
    require_finite("center", c)
    Ko = np.broadcast_to(_curvature_3x3(object_curvature, n, "object_curvature"), p.shape + (3,))
    Kf = np.broadcast_to(_curvature_3x3(fingertip_curvature, n, "fingertip_curvature"),
                         p.shape + (3,))
    require_finite("object_curvature", Ko)
    require_finite("fingertip_curvature", Kf)
    if fingertip_rotations is not None:
        Rf = np.asarray(fingertip_rotations, dtype=float)
        if Rf.shape != p.shape + (3,):
            raise InvalidInput("fingertip_rotations", "shape", f"must have shape {p.shape + (3,)}, got {Rf.shape}")
        proper = is_rotation(Rf)
        if not proper.all():
            raise InvalidInput("fingertip_rotations", "not_rotation", "must be rotation matrices",
                               contact=int(np.argwhere(~proper)[0][-1]))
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
    for singular, code, why in (
            (curvature_singular, "singular_relative_curvature",
             "the relative curvature K_o + K_f is not positive definite on the tangent plane, so "
             "rolling does not determine where the contact point moves"),
            (xi_singular, "singular_xi_dp",
             "Xi_dp is not invertible, so the fingertip's rotation is not determined by its spring "
             "and the contact (for example no rotational stiffness about the contact normal)")):
        if singular.any():  # the first problem of a batch, curvature first
            status, message = code, f"contact {int(np.argwhere(singular)[0][-1])}: {why}"
            break
    return RollingStiffnessResult(
        K=K, K_contacts=K_i, K_geometric=K_geo, Gamma=Gamma, Xi_dp=Xi_dp, Xi_obj=Xi_obj,
        fingertip_rotation=M, ok=ok, xi_singular=xi_singular,
        curvature_singular=curvature_singular, status=status, message=message)
