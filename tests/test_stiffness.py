"""Grasp stiffness (solvers/stiffness.py; derivation in docs/stiffness.md).

(a) the classical K = G (C_c + J_h C_q J_h^T)^{-1} G^T: rigid joints give the sum of the
    contact stiffnesses mapped by G; series springs; the four computational forms agree
    with each other and with explicit inverses; symmetric PSD; reference-point change
    is a co-adjoint congruence; singular compliance is a status.
(b) the rolling-contact K_obj against an INDEPENDENT finite-difference computation
    written here (a nonlinear re-solve of each fingertip's equilibrium on its spring,
    with the rigid spheres kept touching and no slip at the contact), for the paper's
    test: a 2 cm sphere held by four 5 mm spherical fingertips in a tetrahedral grasp.
    The finite-difference code uses numpy and scipy.spatial.transform only.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from graspq import solvers
from graspq.solvers import rolling_stiffness as R
from graspq.solvers import stiffness as S

R_OBJ = 0.02       # object sphere radius [m]
R_TIP = 0.005      # fingertip sphere radius [m]
F_N = 5.0          # preload: normal squeezing force per finger [N]
ROT_LEN = 0.01     # k_rot = k_tr * ROT_LEN^2 ("matching" rotational stiffness) [m]
STEP_T = 1e-6      # finite-difference translation [m]
STEP_R = 1e-5      # finite-difference rotation [rad]


# ============================================================ independent FD model


def _rot(v):
    return Rotation.from_rotvec(v).as_matrix()


def _cross_mat(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def _tangent_pair(u, a):
    """A tangent basis of the plane normal to u, smooth in u (a: a fixed vector)."""
    t1 = a - a.dot(u) * u
    t1 /= np.linalg.norm(t1)
    return t1, np.cross(u, t1)


class FingerFD:
    """One finger of the finite-difference model: a rigid fingertip sphere (radius r,
    centre q0) on a spring to the palm, touching the rigid object sphere (radius R,
    centre c0) at p0 with force lam0 (on the object), rolling without slip.

    Spring law (exactly linear in these coordinates; both conventions of the module):
      body : wrench on the fingertip in its current axes about its current origin
             W_b = W_b0 - K xi_b,  xi_b = [R0^T dq; R0^T dphi]
      fixed: wrench in the reference axes about the reference origin q0
             W   = W_0  - K xi_b
    """

    def __init__(self, c0, R, q0, r, R0, lam0, K, spring_frame):
        self.c0, self.R, self.q0, self.r, self.R0 = c0, R, q0, r, R0
        self.K, self.frame = K, spring_frame
        self.p0 = c0 + R * (q0 - c0) / np.linalg.norm(q0 - c0)
        self.lam0 = lam0
        self.W0 = np.concatenate([R0.T @ lam0, R0.T @ np.cross(self.p0 - q0, lam0)])
        self.b = R0.T @ (self.p0 - q0)          # the contact material point, fingertip body
        u0 = (q0 - c0) / np.linalg.norm(q0 - c0)
        self.a = np.eye(3)[np.argmin(np.abs(u0))]

    def _spring(self, dq, dphi):
        """Spring force and torque about the CURRENT fingertip origin, world axes."""
        xi = np.concatenate([self.R0.T @ dq, self.R0.T @ dphi])
        W = self.W0 - self.K @ xi
        if self.frame == "body":
            Rf = _rot(dphi) @ self.R0
            return Rf @ W[:3], Rf @ W[3:]
        F = self.R0 @ W[:3]
        tau_q0 = self.R0 @ W[3:]
        return F, tau_q0 - np.cross(dq, F)

    def residual(self, z, c, Ro):
        dq, dphi, dlam = z[:3], z[3:6], z[6:]
        q = self.q0 + dq
        lam = self.lam0 + dlam
        d = q - c
        u = d / np.linalg.norm(d)
        p = c + self.R * u                     # the contact point now (line of centres)
        F, tau = self._spring(dq, dphi)
        r_force = F - lam                      # spring + (-lam) from the object
        r_torque = tau - np.cross(p - q, lam)
        r_touch = np.linalg.norm(d) - (self.R + self.r)
        slip = (q + _rot(dphi) @ self.R0 @ self.b) - (c + Ro @ (self.p0 - self.c0))
        t1, t2 = _tangent_pair(u, self.a)
        return np.concatenate([r_force, r_torque / 0.01, [r_touch * 1e3],
                               [t1 @ slip * 1e3, t2 @ slip * 1e3]])

    def solve(self, c, Ro):
        """Newton's method on the 9 unknowns (dq, dphi, dlam); returns lam and p."""
        z = np.zeros(9)
        h = np.array([1e-9] * 3 + [1e-7] * 3 + [1e-6] * 3)
        for _ in range(12):
            r = self.residual(z, c, Ro)
            if np.abs(r).max() < 1e-14:          # round-off level (forces ~ 5 N)
                break
            J = np.empty((9, 9))
            for j in range(9):
                e = np.zeros(9)
                e[j] = h[j]
                J[:, j] = (self.residual(z + e, c, Ro) - self.residual(z - e, c, Ro)) / (2 * h[j])
            step = np.linalg.solve(J, -r)
            z = z + step
        r = self.residual(z, c, Ro)
        assert np.max(np.abs(r)) < 1e-12, r
        q = self.q0 + z[:3]
        return self.lam0 + z[6:], c + self.R * (q - c) / np.linalg.norm(q - c)


def fd_object_stiffness(fingers, c0, object_frame):
    """-dW/dx by central differences of the re-solved equilibrium, dx = [dp; dphi]."""
    def wrench(dx):
        c = c0 + dx[:3]
        Ro = _rot(dx[3:])
        F = np.zeros(3)
        tau = np.zeros(3)
        for fg in fingers:
            lam, p = fg.solve(c, Ro)
            F += lam
            tau += np.cross(p - (c if object_frame == "body" else c0), lam)
        if object_frame == "body":
            return np.concatenate([Ro.T @ F, Ro.T @ tau])
        return np.concatenate([F, tau])

    K = np.empty((6, 6))
    for j in range(6):
        h = STEP_T if j < 3 else STEP_R
        e = np.zeros(6)
        e[j] = h
        K[:, j] = -(wrench(e) - wrench(-e)) / (2 * h)
    return K


def column_errors(K, K_ref, length=R_OBJ + R_TIP):
    """Relative error of K dx against K_ref dx for each unit displacement, with the
    torque rows divided by a length so that force and torque weigh alike."""
    w = np.array([1, 1, 1, 1 / length, 1 / length, 1 / length])[:, None]
    return np.linalg.norm(w * (K - K_ref), axis=0) / np.linalg.norm(w * K_ref, axis=0)


# ============================================================ the paper's test grasp


def tetrahedral_grasp(k_tr, k_rot, force=F_N, rotations=None):
    """Directions to the vertices of a regular tetrahedron, contacts on the 2 cm sphere,
    fingertip centres 5 mm further out, normal preload ``force`` on each."""
    v = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]) / np.sqrt(3.0)
    n = -v
    p = R_OBJ * v
    q = (R_OBJ + R_TIP) * v
    f = force * n
    Kdp = np.broadcast_to(np.diag([k_tr] * 3 + [k_rot] * 3), (4, 6, 6)).copy()
    Rf = np.broadcast_to(np.eye(3), (4, 3, 3)) if rotations is None else rotations
    return p, n, f, Kdp, q, Rf


def model_K(p, n, f, Kdp, q, Rf, spring_frame="body", object_frame="body"):
    return R.rolling_contact_stiffness(
        p, n, f, Kdp, q, R.sphere_curvature(R_OBJ, n), R.sphere_curvature(R_TIP, n),
        fingertip_rotations=Rf, center=np.zeros(3), spring_frame=spring_frame,
        object_frame=object_frame)


def fd_K(p, n, f, Kdp, q, Rf, spring_frame="body", object_frame="body"):
    fingers = [FingerFD(np.zeros(3), R_OBJ, q[i], R_TIP, Rf[i], f[i], Kdp[i], spring_frame)
               for i in range(len(p))]
    return fd_object_stiffness(fingers, np.zeros(3), object_frame)


@pytest.mark.parametrize("spring_frame", ["body", "fixed"])
@pytest.mark.parametrize("k_tr", [1e2, 1e3, 1e4])
def test_tetrahedral_sphere_matches_finite_differences(k_tr, spring_frame):
    """K_obj predicts the wrench change of all six small displacements within 1 % of the
    re-solved rolling contacts (it agrees to about 1e-9 in fact)."""
    grasp = tetrahedral_grasp(k_tr, k_tr * ROT_LEN**2)
    r = model_K(*grasp, spring_frame=spring_frame)
    assert r.status == "ok" and r.ok
    K_fd = fd_K(*grasp, spring_frame=spring_frame)
    err = column_errors(r.K, K_fd)
    assert err.max() < 1e-2, err
    assert err.max() < 1e-4, err      # what it really is: only the O(h^2) FD error


def test_geometric_terms_are_needed_to_match():
    """The same check fails without the preload terms (rolling, force transport and
    co-adjoints), so the 1 % test above can fail."""
    grasp = tetrahedral_grasp(1e2, 1e2 * ROT_LEN**2)
    K_fd = fd_K(*grasp)
    r = model_K(*grasp)
    K_elastic = r.K - r.K_geometric
    assert column_errors(K_elastic, K_fd).max() > 0.2
    p, n, f, Kdp, q, Rf = grasp
    r0 = model_K(p, n, 0 * f, Kdp, q, Rf)
    np.testing.assert_allclose(r0.K, K_elastic, atol=1e-9)


def test_tetrahedral_grasp_rotated_fingertip_frames():
    """Fingertip frames turned arbitrarily (K_dp diagonal in those frames)."""
    Rf = Rotation.random(4, random_state=3).as_matrix()
    grasp = tetrahedral_grasp(1e3, 1e3 * ROT_LEN**2, rotations=Rf)
    for frame in ("body", "fixed"):
        err = column_errors(model_K(*grasp, spring_frame=frame).K, fd_K(*grasp, spring_frame=frame))
        assert err.max() < 1e-4, (frame, err)


@pytest.mark.parametrize("object_frame", ["body", "fixed"])
@pytest.mark.parametrize("spring_frame", ["body", "fixed"])
def test_general_preload_and_springs_match_finite_differences(spring_frame, object_frame):
    """Unequal preloads with tangential parts (the net wrench is not zero, so the object
    frame matters), full SPD K_dp with translation-rotation coupling, fingertip frames
    off the sphere centres and turned."""
    rng = np.random.default_rng(7)
    p, n, _, _, q, _ = tetrahedral_grasp(1.0, 1.0)
    f = np.empty((4, 3))
    Kdp = np.empty((4, 6, 6))
    Rf = Rotation.random(4, random_state=11).as_matrix()
    qf = np.empty((4, 3))
    for i in range(4):
        t = rng.normal(size=3)
        t -= t.dot(n[i]) * n[i]
        f[i] = rng.uniform(2, 8) * n[i] + 0.3 * t
        A = rng.normal(size=(6, 6)) * np.array([30, 30, 30, 0.3, 0.3, 0.3])
        Kdp[i] = A @ A.T + np.diag([200.0] * 3 + [0.02] * 3)
        qf[i] = q[i] + rng.normal(scale=0.003, size=3)   # frame origin off the centre
    # the FD model needs the sphere centre for the geometry; the spring frame is at qf
    fingers = []
    for i in range(4):
        fg = FingerFD(np.zeros(3), R_OBJ, q[i], R_TIP, Rf[i], f[i], Kdp[i], spring_frame)
        fingers.append(_OffsetFinger(fg, qf[i]))
    K_fd = fd_object_stiffness(fingers, np.zeros(3), object_frame)
    r = R.rolling_contact_stiffness(
        p, n, f, Kdp, qf, R.sphere_curvature(R_OBJ, n), R.sphere_curvature(R_TIP, n),
        fingertip_rotations=Rf, spring_frame=spring_frame, object_frame=object_frame)
    assert r.status == "ok"
    err = column_errors(r.K, K_fd)
    assert err.max() < 1e-4, err


class _OffsetFinger(FingerFD):
    """A finger whose spring frame origin is ``qs`` (rigidly attached to the fingertip),
    not the fingertip sphere centre."""

    def __init__(self, fg: FingerFD, qs):
        self.__dict__.update(fg.__dict__)
        self.qs0 = np.asarray(qs, float)
        self.s = self.R0.T @ (self.qs0 - self.q0)   # spring origin in the fingertip body
        self.W0 = np.concatenate([self.R0.T @ self.lam0,
                                  self.R0.T @ np.cross(self.p0 - self.qs0, self.lam0)])

    def _spring(self, dq, dphi):
        Rf = _rot(dphi) @ self.R0
        dqs = dq + Rf @ self.s - self.R0 @ self.s          # motion of the spring origin
        xi = np.concatenate([self.R0.T @ dqs, self.R0.T @ dphi])
        W = self.W0 - self.K @ xi
        if self.frame == "body":
            F, tau_s = Rf @ W[:3], Rf @ W[3:]
        else:
            F = self.R0 @ W[:3]
            tau_s = self.R0 @ W[3:] - np.cross(dqs, F)
        # torque about the current sphere centre q = qs - Rf s
        return F, tau_s + np.cross(Rf @ self.s, F)


def test_zero_forces_equal_classical_schur_stiffness():
    """Cross-check (b) against (a): without preload, K_obj = sum G_i K_ci G_i^T with K_ci
    the fingertip spring seen at the contact with the fingertip free to turn (a point
    contact transmits no moment): the Schur complement K_tt - K_tr K_rr^-1 K_rt."""
    rng = np.random.default_rng(2)
    p, n, _, _, q, _ = tetrahedral_grasp(1.0, 1.0)
    Kdp = np.empty((4, 6, 6))
    for i in range(4):
        A = rng.normal(size=(6, 6))
        Kdp[i] = A @ A.T + np.eye(6)
    c = np.array([0.001, -0.002, 0.003])
    r = R.rolling_contact_stiffness(p, n, np.zeros((4, 3)), Kdp, q,
                                    R.sphere_curvature(R_OBJ, n), R.sphere_curvature(R_TIP, n),
                                    center=c)
    g = solvers.make_grasp(p, n, model="hard", center=c, torque_scale=1.0)
    G = solvers.grasp_map(g)
    blocks = []
    for i in range(4):
        P = np.eye(6)
        P[3:, :3] = -_cross_mat(p[i] - q[i])
        Kp = P @ Kdp[i] @ P.T
        schur = Kp[:3, :3] - Kp[:3, 3:] @ np.linalg.solve(Kp[3:, 3:], Kp[3:, :3])
        Rc = g.frames[0, i]
        blocks.append(Rc.T @ schur @ Rc)          # into [f_t1, f_t2, f_n] coordinates
    K_a = S.grasp_stiffness(G, contact_stiffness=S.block_diagonal(blocks)).K
    np.testing.assert_allclose(r.K, K_a, rtol=1e-10, atol=1e-10 * np.abs(K_a).max())


def test_xi_dp_not_invertible_is_a_status():
    """No rotational stiffness: the fingertip's spin about the normal is free, Xi_dp is
    singular. Reported per contact, K NaN, nothing raised."""
    grasp = list(tetrahedral_grasp(1e3, 1e3 * ROT_LEN**2))
    grasp[3] = grasp[3].copy()
    grasp[3][2, 3:, 3:] = 0.0
    r = model_K(*grasp)
    assert r.status == "singular_xi_dp"
    assert r.xi_singular.tolist() == [False, False, True, False]
    assert "contact 2" in r.message and "Xi_dp" in r.message
    assert not r.ok and np.isnan(r.K).all()


def test_flat_on_flat_is_a_curvature_status():
    p, n, f, Kdp, q, _Rf = tetrahedral_grasp(1e3, 0.1)
    Ko = R.sphere_curvature(R_OBJ, n)
    Ko[1] = 0.0
    r = R.rolling_contact_stiffness(p, n, f, Kdp, q, Ko, np.zeros((4, 3, 3)))
    assert r.status == "singular_relative_curvature"
    assert r.curvature_singular.tolist() == [False, True, False, False]
    assert np.isnan(r.K).all()


def test_rolling_map_sphere_on_sphere():
    n = np.array([0.0, 0.0, 1.0])
    Gam, ok = R.rolling_map(n, R.sphere_curvature(R_OBJ, n), R.sphere_curvature(R_TIP, n))
    assert ok
    rho = R_OBJ * R_TIP / (R_OBJ + R_TIP)
    np.testing.assert_allclose(Gam, rho * _cross_mat(n), atol=1e-15)
    # 2x2 forms in the contact-frame basis give the same map as the 3x3 tensors
    Gam2, _ = R.rolling_map(n, np.eye(2) / R_OBJ, np.eye(2) / R_TIP)
    np.testing.assert_allclose(Gam2, Gam, atol=1e-15)


def _general_grasp(seed):
    """Tetrahedral contacts on the sphere with random preloads (tangential parts, net
    wrench not zero), random SPD springs and turned fingertip frames off the centres."""
    rng = np.random.default_rng(seed)
    p, n, _, _, q, _ = tetrahedral_grasp(1.0, 1.0)
    t = rng.normal(size=(4, 3))
    t -= np.sum(t * n, axis=1, keepdims=True) * n
    f = rng.uniform(2, 8, size=(4, 1)) * n + 0.3 * t
    A = rng.normal(size=(4, 6, 6)) * np.array([30, 30, 30, 0.3, 0.3, 0.3])[:, None]
    Kdp = A @ np.swapaxes(A, -1, -2) + np.diag([200.0] * 3 + [0.02] * 3)
    Rf = Rotation.random(4, random_state=seed).as_matrix()
    qf = q + rng.normal(scale=0.003, size=(4, 3))
    return p, n, f, Kdp, qf, Rf


def _rolling(p, n, f, Kdp, qf, Rf, Ko, Kf, **kw):
    return R.rolling_contact_stiffness(p, n, f, Kdp, qf, Ko, Kf, fingertip_rotations=Rf, **kw)


@settings(max_examples=25)
@given(st.integers(0, 10_000), st.sampled_from(["body", "fixed"]),
       st.lists(st.floats(-0.03, 0.03), min_size=3, max_size=3))
def test_rolling_stiffness_is_frame_covariant(seed, spring_frame, shift):
    """Turning and shifting the whole grasp (object, contacts, forces, fingertip frames
    and curvatures; K_dp is attached to the fingertip frames) turns and shifts K_obj:
    K' = Qb K Qb^T with Qb = diag(Q, Q); and with the wrench about a fixed point, moving
    the reference point by d is the co-adjoint congruence T K T^T, preload or not."""
    p, n, f, Kdp, qf, Rf = _general_grasp(seed)
    Ko, Kf = R.sphere_curvature(R_OBJ, n), R.sphere_curvature(R_TIP, n)
    Q = Rotation.random(random_state=seed + 1).as_matrix()
    d = np.array(shift)
    K = _rolling(p, n, f, Kdp, qf, Rf, Ko, Kf, spring_frame=spring_frame).K
    K2 = _rolling(p @ Q.T + d, n @ Q.T, f @ Q.T, Kdp, qf @ Q.T + d, Q @ Rf, Q @ Ko @ Q.T,
                  Q @ Kf @ Q.T, spring_frame=spring_frame, center=d).K
    Qb = np.kron(np.eye(2), Q)
    scale = np.abs(K).max()
    np.testing.assert_allclose(K2, Qb @ K @ Qb.T, atol=1e-9 * scale)
    Kf0 = _rolling(p, n, f, Kdp, qf, Rf, Ko, Kf, spring_frame=spring_frame, object_frame="fixed").K
    Kfd = _rolling(p, n, f, Kdp, qf, Rf, Ko, Kf, spring_frame=spring_frame,
                   object_frame="fixed", center=d).K
    np.testing.assert_allclose(Kfd, S.change_reference_point(Kf0, d), atol=1e-9 * scale)


def test_batch_equals_one_by_one():
    g1 = tetrahedral_grasp(1e2, 1e-2)
    g2 = tetrahedral_grasp(1e4, 1.0, force=2.0, rotations=Rotation.random(4, random_state=1).as_matrix())
    batch = [np.stack([a, b]) for a, b in zip(g1, g2)]
    rb = model_K(*batch)
    assert rb.K.shape == (2, 6, 6) and rb.ok.all()
    np.testing.assert_allclose(rb.K[0], model_K(*g1).K, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(rb.K[1], model_K(*g2).K, rtol=1e-12, atol=1e-9)


def test_curvature_from_mesh_gives_nearly_the_sphere_stiffness():
    """Object curvatures estimated on an icosphere mesh (meshes.surface, convex positive,
    d1 x d2 = inward normal) give K_obj within a few per cent of the exact sphere's."""
    import trimesh

    from graspq.meshes.surface import principal_curvatures

    mesh = trimesh.creation.icosphere(subdivisions=4, radius=R_OBJ)
    p, n, f, Kdp, q, Rf = tetrahedral_grasp(1e2, 1e-2)
    cv = principal_curvatures(mesh, p, normals=n)
    np.testing.assert_allclose(cv.k1, 1 / R_OBJ, rtol=0.05)
    Ko = R.curvature_tensor(cv.k1, cv.k2, cv.d1, cv.d2)
    r_mesh = R.rolling_contact_stiffness(p, n, f, Kdp, q, Ko, R.sphere_curvature(R_TIP, n))
    r_exact = model_K(p, n, f, Kdp, q, Rf)
    assert r_mesh.status == "ok"
    assert column_errors(r_mesh.K, r_exact.K).max() < 0.05


def test_bad_input_is_named():
    p, n, f, Kdp, q, Rf = tetrahedral_grasp(1e3, 0.1)
    with pytest.raises(ValueError, match="finger_stiffness"):
        R.rolling_contact_stiffness(p, n, f, Kdp[:, :3, :3], q, 0 * Rf, 0 * Rf)
    with pytest.raises(ValueError, match="spring_frame"):
        R.rolling_contact_stiffness(p, n, f, Kdp, q, Rf, Rf, spring_frame="world")
    with pytest.raises(ValueError, match="normals"):
        R.rolling_contact_stiffness(p, 2 * n, f, Kdp, q, Rf, Rf)
    with pytest.raises(ValueError, match="object_curvature"):
        R.rolling_contact_stiffness(p, n, f, Kdp, q, np.zeros((4, 4, 4)), Rf)


# ============================================================ (a) classical stiffness


def _spd(rng, n, scale=1.0):
    A = rng.normal(size=(n, n))
    return scale * (A @ A.T + 0.1 * np.eye(n))


def _random_hand(seed, k=3, n_q=None):
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-0.05, 0.05, size=(k, 3))
    nrm = rng.normal(size=(k, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    g = solvers.make_grasp(pos, nrm, model="hard", center=rng.uniform(-0.01, 0.01, 3))
    G = solvers.grasp_map(g)
    n_f = 3 * k
    n_q = n_q or n_f + 2
    J = rng.normal(size=(n_f, n_q)) * 0.05
    blocks = [_spd(rng, 3, 1e3) for _ in range(k)]
    return g, G, J, blocks, _spd(rng, n_q, 5.0), rng


@settings(max_examples=30)
@given(st.integers(0, 10_000), st.integers(1, 5))
def test_rigid_joints_give_the_sum_of_contact_stiffnesses(seed, k):
    _g, G, J, blocks, _Kq, _ = _random_hand(seed, k)
    expected = sum(G[:, 3 * i:3 * i + 3] @ blocks[i] @ G[:, 3 * i:3 * i + 3].T for i in range(k))
    Kc = S.block_diagonal(blocks)
    for r in (S.grasp_stiffness(G, contact_stiffness=Kc),
              S.grasp_stiffness(G, J, contact_stiffness=Kc),                   # no joint data
              S.grasp_stiffness(G, J, contact_stiffness=Kc, joint_compliance=0.0),
              S.grasp_stiffness(G, J, contact_compliance=np.linalg.inv(Kc),
                                joint_compliance=np.zeros((3 * k + 2,) * 2))):
        assert r.status == "ok"
        np.testing.assert_allclose(r.K, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())


def test_series_springs_one_contact_one_joint():
    """A frictionless contact (one coordinate, along x at the origin) on one joint that
    moves it by J per radian: k = 1 / (1/k_c + J^2/k_q) in series, for every form."""
    g = solvers.make_grasp([[0.0, 0, 0]], [[1.0, 0, 0]], model="frictionless")
    G = solvers.grasp_map(g)
    kc, kq, j = 400.0, 2.0, 0.05
    k = 1.0 / (1.0 / kc + j * j / kq)
    forms = {
        "woodbury": {"contact_stiffness": kc, "joint_stiffness": kq},
        "stiffness_compliance": {"contact_stiffness": kc, "joint_compliance": 1 / kq},
        "compliance": {"contact_compliance": 1 / kc, "joint_stiffness": kq},
    }
    for form, kw in forms.items():
        r = S.grasp_stiffness(G, [[j]], **kw)
        assert r.form == form
        assert r.K[0, 0] == pytest.approx(k, rel=1e-12)
        assert np.count_nonzero(np.abs(r.K) > 1e-12) == 1
    r = S.grasp_stiffness(G, [[j]], contact_compliance=1 / kc, joint_compliance=1 / kq)
    assert r.K[0, 0] == pytest.approx(k, rel=1e-12)


@settings(max_examples=30)
@given(st.integers(0, 10_000), st.integers(1, 4))
def test_forms_agree_with_explicit_inverses_and_are_spd(seed, k):
    _g, G, J, blocks, Kq, _ = _random_hand(seed, k)
    Kc = S.block_diagonal(blocks)
    Cc, Cq = np.linalg.inv(Kc), np.linalg.inv(Kq)
    ref = G @ np.linalg.inv(Cc + J @ Cq @ J.T) @ G.T
    results = [S.grasp_stiffness(G, J, contact_stiffness=Kc, joint_stiffness=Kq),
               S.grasp_stiffness(G, J, contact_stiffness=Kc, joint_compliance=Cq),
               S.grasp_stiffness(G, J, contact_compliance=Cc, joint_stiffness=Kq),
               S.grasp_stiffness(G, J, contact_compliance=Cc, joint_compliance=Cq)]
    scale = np.abs(ref).max()
    for r in results:
        np.testing.assert_allclose(r.K, ref, rtol=1e-7, atol=1e-7 * scale)
        np.testing.assert_array_equal(r.K, r.K.T)
        assert np.linalg.eigvalsh(r.K).min() > -1e-9 * scale
    # joint compliance can only soften the grasp: K_rigid - K is PSD
    K_rigid = S.grasp_stiffness(G, contact_stiffness=Kc).K
    assert np.linalg.eigvalsh(K_rigid - results[0].K).min() > -1e-9 * scale


@settings(max_examples=30)
@given(st.integers(0, 10_000), st.lists(st.floats(-0.05, 0.05), min_size=3, max_size=3))
def test_reference_point_change_is_a_coadjoint_congruence(seed, shift):
    g, G, J, blocks, Kq, _ = _random_hand(seed, 3)
    d = np.array(shift)
    Kc = S.block_diagonal(blocks)
    K = S.grasp_stiffness(G, J, contact_stiffness=Kc, joint_stiffness=Kq).K
    g2 = solvers.make_grasp(g.positions[0], g.normals[0], model="hard", center=g.center[0] + d)
    K2 = S.grasp_stiffness(solvers.grasp_map(g2), J, contact_stiffness=Kc, joint_stiffness=Kq).K
    np.testing.assert_allclose(S.change_reference_point(K, d), K2, rtol=1e-9,
                               atol=1e-9 * np.abs(K).max())


def test_rigid_contacts_with_compliant_joints():
    """C_c = 0: K = G (J C_q J^T)^{-1} G^T when J_h has full row rank; a singular status
    (not an exception) when the joints cannot move every contact coordinate."""
    _g, G, J, _blocks, Kq, _rng = _random_hand(5, 2, n_q=8)
    r = S.grasp_stiffness(G, J, contact_compliance=0.0, joint_stiffness=Kq)
    ref = G @ np.linalg.inv(J @ np.linalg.inv(Kq) @ J.T) @ G.T
    assert r.status == "ok"
    np.testing.assert_allclose(r.K, ref, rtol=1e-8, atol=1e-8 * np.abs(ref).max())
    J_poor = J[:, :4]             # 4 joints for 6 contact coordinates
    r = S.grasp_stiffness(G, J_poor, contact_compliance=0.0, joint_stiffness=Kq[:4, :4])
    assert r.status == "singular_compliance" and not r.ok
    assert np.isnan(r.K).all()


def test_classical_batch_broadcasts():
    _g, G, J, blocks, Kq, _ = _random_hand(9, 2)
    Kc = S.block_diagonal(blocks)
    Gb = np.stack([G, 2 * G])
    r = S.grasp_stiffness(Gb, J, contact_stiffness=Kc, joint_stiffness=Kq)
    assert r.K.shape == (2, 6, 6) and r.ok.all()
    np.testing.assert_allclose(r.K[1], 4 * r.K[0], rtol=1e-12)


def test_classical_bad_input():
    G = np.eye(6)[:, :3]
    with pytest.raises(ValueError, match="contact_stiffness"):
        S.grasp_stiffness(G)
    with pytest.raises(ValueError, match="J_h"):
        S.grasp_stiffness(G, np.ones((4, 2)), contact_stiffness=1.0, joint_stiffness=1.0)
    with pytest.raises(ValueError, match="joint_stiffness"):
        S.grasp_stiffness(G, np.ones((3, 2)), contact_stiffness=1.0, joint_stiffness=1.0,
                          joint_compliance=1.0)
    with pytest.raises(ValueError, match="finite"):
        S.grasp_stiffness(G, contact_stiffness=[1.0, np.inf, 1.0])
