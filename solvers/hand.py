"""Hands: the hand Jacobian J_h, manipulability, internal motions, structural forces and
joint torques (Murray, Li and Sastry, sections 5.4-5.5), and the parallel-manipulator view.

Frames: the palm frame S (where the fingers' joint twists are written), the object
frame O (where the grasp's contacts are written) and ``g_so`` (``object_pose``, the
object frame in the palm frame; default identity). Contact i has the frame
``g_oc_i = (p_i, R_i)`` of :func:`solvers.contacts.contact_frames` (z = inward normal)
and sits on finger ``f(i)``, whose spatial Jacobian ``J^s_{s f}(theta)`` is taken
from its joint twists and angles (MLS 3.54) or given directly.

    J_h = blockdiag( B_ci^T Ad^{-1}_{g_{s c_i}} J^s_{s f_i}(theta^i) )     (n_f x n_q)

is the velocity of each finger at its contact, in the contact frame, in the
directions its contact model transmits (the columns of B_ci), in SI units (m/s, and
rad/s for a soft finger's spin). The grasp constraint is

    J_h theta_dot = G^T v~,     v~ = [v; rho w]

with G the core's grasp map (torques about c divided by rho) and ``v, w`` the
object's body velocity at c (the velocity of the object point at c and the angular
velocity, both in object axes). Dividing G's torque rows by rho means multiplying the
angular part of the twist by rho: ``G^T v~ = G_SI^T [v; w]``. So J_h needs no scaling,
``tau = J_h^T f`` holds with the SI contact forces f of :func:`solvers.optimal_forces`
(a soft finger's tau_n in N m), and every object-motion measure below (``H_O =
(G^+)^T J_h``) is in m/s per unit joint rate: the rotational part counts as the speed
rho w of a point at distance rho, just as the torques count as forces at rho.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspq.errors import InvalidInput

from .contacts import Grasp, wrench_basis
from .grasp_map import grasp_map, null_space_basis, svd_rank
from .kinematics import adjoint_inverse, forward_kinematics, rigid, spatial_jacobian


@dataclass(frozen=True)
class Finger:
    """One finger: its spatial Jacobian in the palm frame at the current configuration.

    ``jacobian`` (6, n): columns are the joints' current twists in S (MLS' J^s);
    ``twists`` (n, 6) and ``theta`` (n,) when the finger was given as a serial chain;
    ``g0`` (4, 4) the fingertip frame at theta = 0 (optional; gives :attr:`tip`).
    """

    jacobian: np.ndarray
    twists: np.ndarray | None = None
    theta: np.ndarray | None = None
    g0: np.ndarray | None = None

    @property
    def joints(self) -> int:
        return self.jacobian.shape[1]

    @property
    def tip(self) -> np.ndarray | None:
        """The fingertip frame ``g_st(theta)`` (4, 4) by POE, when twists and g0 are known."""
        if self.twists is None or self.g0 is None:
            return None
        return forward_kinematics(self.twists, self.theta, self.g0)


def serial_finger(twists, theta, g0=None) -> Finger:
    """A finger from its joint twists ``(n, 6)`` in the palm frame (at theta = 0) and angles ``(n,)``.

    >>> from graspq.solvers.kinematics import revolute_twist
    >>> f = serial_finger([revolute_twist([0, 0, 1.0], [0, 0, 0])], [0.3])
    >>> f.jacobian[:, 0].tolist()
    [0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
    """
    X = np.asarray(twists, float).reshape(-1, 6)
    th = np.asarray(theta, float).reshape(-1)
    if th.shape[0] != X.shape[0]:
        raise InvalidInput("theta", "shape", f"a finger with {X.shape[0]} joints needs {X.shape[0]} joint angles, "
                           f"got {th.shape[0]}")
    g = None if g0 is None else np.asarray(g0, float)
    return Finger(spatial_jacobian(X, th), X, th, g)


def jacobian_finger(jacobian) -> Finger:
    """A finger given by its spatial Jacobian ``(6, n)`` in the palm frame."""
    J = np.asarray(jacobian, float)
    if J.ndim != 2 or J.shape[0] != 6:
        raise InvalidInput("jacobian", "shape", f"a finger Jacobian must be 6 x n, got shape {J.shape}")
    return Finger(J)


def contact_poses(grasp: Grasp, object_pose=None, index: int = 0) -> np.ndarray:
    """``g_{s c_i} = g_so g_{o c_i}`` (k, 4, 4): the contact frames in the palm frame.

    Positions are the contacts' own (the torque centre c plays no part here).
    """
    g_oc = rigid(grasp.frames[index], grasp.positions[index])
    g_so = np.eye(4) if object_pose is None else np.asarray(object_pose, float)
    return g_so @ g_oc


def hand_jacobian(grasp: Grasp, fingers: list[Finger], object_pose=None, contact_fingers=None,
                  index: int = 0) -> np.ndarray:
    """The hand Jacobian ``J_h`` (n_f x n_q) of grasp ``index`` of a (3-D) batch.

    ``contact_fingers`` (k,) names the finger of each contact (default: contact i on
    finger i; then J_h is block diagonal). Rows are stacked like the columns of G
    (each contact's B_c coordinates), columns like the fingers' joints.

    Example: one frictionless contact pushing down (-z) on the top of an object at
    height 1, touched by a finger that slides along z: f_n moves with the slide.

    >>> from graspq.solvers import make_grasp
    >>> from graspq.solvers.kinematics import prismatic_twist
    >>> g = make_grasp([[0, 0, 1.0]], [[0, 0, -1.0]], model="frictionless")
    >>> hand_jacobian(g, [serial_finger([prismatic_twist([0, 0, 1.0])], [0.0])])
    array([[-1.]])
    """
    if grasp.dim != 3:
        raise InvalidInput("grasp", "dimension", "hand Jacobians are defined for 3-D grasps")
    k = grasp.num_contacts
    owner = np.arange(k) if contact_fingers is None else np.asarray(contact_fingers, int)
    if owner.shape != (k,):
        raise InvalidInput("contact_fingers", "shape", f"must name one finger per contact ({k}), got shape {owner.shape}")
    if len(fingers) == 0 or owner.min() < 0 or owner.max() >= len(fingers):
        raise InvalidInput("contact_fingers", "out_of_range", f"must be finger indices 0..{len(fingers) - 1}")
    g_sc = contact_poses(grasp, object_pose, index)
    offsets = np.concatenate([[0], np.cumsum([f.joints for f in fingers])])
    rows = []
    for i, model in enumerate(grasp.models):
        B = wrench_basis(model, 3)
        block = np.zeros((B.shape[1], offsets[-1]))
        j = owner[i]
        block[:, offsets[j]:offsets[j + 1]] = B.T @ adjoint_inverse(g_sc[i]) @ fingers[j].jacobian
        rows.append(block)
    return np.vstack(rows)


def object_twist_scaling(torque_scale) -> np.ndarray:
    """``diag(1, 1, 1, rho, rho, rho)``: the object twist ``[v; w]`` in G's coordinates ``v~``."""
    rho = float(torque_scale)
    return np.diag([1.0, 1.0, 1.0, rho, rho, rho])


def joint_torques(J_h: np.ndarray, forces: np.ndarray) -> np.ndarray:
    """``tau = J_h^T f``: joint torques (N m, N for prismatic joints) that hold contact forces f.

    ``forces`` (..., n_f) stacked B_c coordinates in SI; returns (..., n_q).
    """
    return np.einsum("ij,...i->...j", np.asarray(J_h, float), np.asarray(forces, float))


def unreachable_directions(G: np.ndarray, J_h: np.ndarray, rtol: float = 1e-9) -> np.ndarray:
    """Orthonormal object-twist directions (D, r) whose contact velocities G^T v the hand
    cannot produce: a basis of the part of R(G^T) outside R(J_h). Empty when manipulable.

    The residual ``(I - U U^T) G^T`` (U spanning R(J_h)) is rank-tested relative to |G|.
    """
    if J_h.size:
        U, _, _, r = svd_rank(J_h, rtol)
        Ur = U[:, :r]
    else:
        Ur = np.zeros((G.shape[1], 0))
    resid = G.T - Ur @ (Ur.T @ G.T)
    _, sg, Vt = np.linalg.svd(resid, full_matrices=False)
    scale = max(np.linalg.norm(G, 2), 1e-300)
    return Vt[sg > 1e-7 * scale].T.copy()


def is_manipulable(G: np.ndarray, J_h: np.ndarray, rtol: float = 1e-9) -> bool:
    """MLS' manipulability: every object motion is produced by some joint motion, R(G^T) in R(J_h)."""
    return unreachable_directions(G, J_h, rtol).shape[1] == 0


def internal_motions(J_h: np.ndarray, rtol: float = 1e-9) -> np.ndarray:
    """Orthonormal basis (n_q, r) of N(J_h): joint motions that move no contact (redundancy)."""
    return null_space_basis(J_h, rtol) if J_h.size else np.zeros((J_h.shape[1], 0))


def structural_forces(J_h: np.ndarray, rtol: float = 1e-9) -> np.ndarray:
    """Orthonormal basis (n_f, s) of N(J_h^T): contact forces the hand's structure holds with
    zero joint torque (``J_h^T f = 0``). Empty exactly when J_h has full row rank."""
    return null_space_basis(J_h.T, rtol) if J_h.size else np.zeros((J_h.shape[0], 0))


@dataclass(frozen=True)
class HandMeasures:
    """Measures of the hand configuration from ``H_O = (G^+)^T J_h`` (D x n_q), which maps
    joint rates to the object twist v~ they produce (when the grasp constraint holds).

    ``sigma_min`` its D-th singular value (0 when it has rank below D), in m/s per unit
    joint rate; ``ellipsoid_volume`` ``sqrt(det(H_O H_O^T))`` (the product of the D
    singular values: the volume, up to the unit-ball constant, of {H_O theta_dot :
    |theta_dot| <= 1}); ``uniformity`` ``sigma_max / sigma_min`` (inf when sigma_min = 0).
    """

    H_O: np.ndarray
    singular_values: np.ndarray
    sigma_min: float
    ellipsoid_volume: float
    uniformity: float


def hand_measures(G: np.ndarray, J_h: np.ndarray) -> HandMeasures:
    """:class:`HandMeasures` of one grasp (G from the core, J_h from :func:`hand_jacobian`).

    >>> m = hand_measures(np.eye(3)[:, :3], 2.0 * np.eye(3))
    >>> m.sigma_min, m.ellipsoid_volume, m.uniformity
    (2.0, 8.0, 1.0)
    """
    D = G.shape[0]
    H = np.linalg.pinv(G).T @ J_h
    s = np.linalg.svd(H, compute_uv=False) if H.size else np.zeros(0)
    s = np.pad(s, (0, max(D - s.size, 0)))[:D]
    smin = float(s[-1]) if D else 0.0
    tol = 1e-12 * max(float(s[0]) if D else 0.0, 1e-300)
    smin = smin if smin > tol else 0.0
    return HandMeasures(H, s, smin, float(np.prod(s)) if smin > 0 else 0.0,
                        float(s[0] / smin) if smin > 0 else float("inf"))


@dataclass(frozen=True)
class HandAnalysis:
    """Everything :func:`analyze_hand` reports for one grasp and hand configuration."""

    hand_jacobian: np.ndarray
    grasp_map: np.ndarray
    rank: int
    manipulable: bool
    unreachable: np.ndarray
    internal_motions: np.ndarray
    structural_forces: np.ndarray
    measures: HandMeasures


def analyze_hand(grasp: Grasp, fingers: list[Finger], object_pose=None, contact_fingers=None,
                 rtol: float = 1e-9) -> HandAnalysis:
    """J_h, manipulability, internal motions, structural forces and H_O measures of one grasp.

    When the grasp is not manipulable, ``measures.sigma_min`` and ``ellipsoid_volume`` are 0
    and ``uniformity`` inf (some object motion, in ``unreachable``, needs infinite joint
    rates); ``singular_values`` are still those of (G^+)^T J_h.
    """
    if grasp.batch_size != 1:
        raise InvalidInput("grasp", "batch", "analyze_hand takes one grasp")
    J = hand_jacobian(grasp, fingers, object_pose, contact_fingers)
    G = grasp_map(grasp)
    G = G[0] if G.ndim == 3 else G
    rank = int(svd_rank(J, rtol)[3]) if J.size else 0
    un = unreachable_directions(G, J, rtol)
    m = hand_measures(G, J)
    if un.shape[1]:
        # H_O is the least-squares object twist of a joint motion; when some object motion
        # cannot be produced at all, the worst-direction speed is 0 whatever H_O's rank
        m = HandMeasures(m.H_O, m.singular_values, 0.0, 0.0, float("inf"))
    return HandAnalysis(J, G, rank, un.shape[1] == 0, un, internal_motions(J, rtol),
                        structural_forces(J, rtol), m)


# ------------------------------------------------------------ parallel-manipulator view

def reciprocal_wrenches(twists: np.ndarray, rtol: float = 1e-9) -> np.ndarray:
    """Orthonormal basis (6, r) of the wrenches F with ``F . xi = 0`` for every given twist.

    ``twists`` (m, 6). These are the wrenches a chain with those (passive) joint twists
    transmits without any work by them: a spherical joint at p (three rotations through p)
    gives the three forces through p.
    """
    X = np.asarray(twists, float).reshape(-1, 6)
    return null_space_basis(X, rtol) if X.shape[0] else np.eye(6)


def parallel_jacobians(actuated: list[np.ndarray], passive: list[np.ndarray], rtol: float = 1e-9):
    """``(J_p, J_theta)`` of a parallel manipulator with one leg per list entry.

    Leg l has actuated joint twists ``actuated[l]`` (6, n_a) and passive ones
    ``passive[l]`` (6, n_p), all current twists in the base frame S. The platform's
    spatial twist V^s is ``sum_a xi_a theta_dot_a + sum_p xi_p theta_dot_p`` along every
    leg; pairing with the leg's reciprocal wrenches Z_l (:func:`reciprocal_wrenches` of
    the passive twists) removes the passive rates:

        Z_l^T V^s = (Z_l^T Xi_a,l) theta_dot_l,   i.e.   J_p V^s = J_theta theta_dot

    with ``J_p`` the stacked Z_l^T (sum r_l x 6) and ``J_theta = blockdiag(Z_l^T Xi_a,l)``.
    """
    Jp, blocks = [], []
    for Xa, Xp in zip(actuated, passive):
        Z = reciprocal_wrenches(np.asarray(Xp, float).T, rtol)
        Jp.append(Z.T)
        blocks.append(Z.T @ np.asarray(Xa, float))
    rows = sum(b.shape[0] for b in blocks)
    cols = sum(b.shape[1] for b in blocks)
    Jt = np.zeros((rows, cols))
    r = c = 0
    for b in blocks:
        Jt[r:r + b.shape[0], c:c + b.shape[1]] = b
        r, c = r + b.shape[0], c + b.shape[1]
    return np.vstack(Jp), Jt
