"""Hands (solvers/hand.py) and torque-limited contact forces.

Checked against finite differences of the finger kinematics, closed forms, the
parallel-manipulator formulation (3-URS) and the cvxpy reference."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from graspq import solvers as S
from graspq.solvers import hand as H
from graspq.solvers import kinematics as K

# --------------------------------------------------------------------------- hands

URS = {"radius": 0.06, "proximal": 0.05, "distal": 0.03, "height": 0.05}


def urs_fingers(theta):
    """The three-finger, two-phalanx hand (3-URS): finger i at angle 2 pi i / 3 on a palm
    circle of radius R; a U joint there (abduction about z, flexion about the tangent t_i),
    a knee R joint about t_i at height L1; the distal phalanx, of length L2, points
    inwards at theta = 0. All in the palm frame S."""
    R, L1, L2 = URS["radius"], URS["proximal"], URS["distal"]
    fingers = []
    for i in range(3):
        a = 2 * np.pi * i / 3
        u, t, z = np.array([np.cos(a), np.sin(a), 0.0]), np.array([-np.sin(a), np.cos(a), 0.0]), np.eye(3)[2]
        base, knee = R * u, R * u + L1 * z
        X = [K.revolute_twist(z, base), K.revolute_twist(t, base), K.revolute_twist(t, knee)]
        fingers.append(H.serial_finger(X, theta[i], K.rigid(np.eye(3), knee - L2 * u)))
    return fingers


def urs_grasp(theta, torque_scale=0.03, friction=0.5):
    """Hard contacts at the three fingertips; the object frame is the palm frame raised by
    the height h (object_pose), normals point at the object frame's origin."""
    fingers = urs_fingers(theta)
    g_so = K.rigid(np.eye(3), [0, 0, URS["height"]])
    tips = np.array([f.tip[:3, 3] for f in fingers]) - g_so[:3, 3]
    normals = -tips / np.linalg.norm(tips, axis=1, keepdims=True)
    grasp = S.make_grasp(tips, normals, friction=friction, model="hard", torque_scale=torque_scale)
    return grasp, fingers, g_so


THETA = np.array([[0.1, -0.2, 0.3], [-0.15, 0.1, 0.25], [0.05, 0.2, -0.1]])


def scara_fingers():
    """Two SCARA fingers (three revolute joints about z, then a slide along z) whose tips
    touch a box of half-width 0.05 at (+-0.05, 0, 0)."""
    fingers = []
    for side in (1.0, -1.0):
        tip = np.array([side * 0.05, 0, 0])
        q0, q1, q2 = tip + [side * 0.10, -0.10, 0], tip + [side * 0.10, 0, 0], tip + [side * 0.05, 0, 0]
        z = np.eye(3)[2]
        X = [K.revolute_twist(z, q0), K.revolute_twist(z, q1), K.revolute_twist(z, q2), K.prismatic_twist(z)]
        fingers.append(H.serial_finger(X, np.zeros(4), K.rigid(np.eye(3), tip)))
    return fingers


def scara_grasp(model):
    return S.make_grasp([[0.05, 0, 0], [-0.05, 0, 0]], [[-1.0, 0, 0], [1.0, 0, 0]], model=model,
                        torsional_friction=0.005, torque_scale=0.05)


# --------------------------------------------------------------------- J_h itself

def test_hand_jacobian_matches_finite_differences_of_the_fingers():
    grasp, fingers, g_so = urs_grasp(THETA)
    grasp = S.make_grasp(grasp.positions[0], grasp.normals[0], model=["hard", "soft", "frictionless"],
                         torsional_friction=0.01)
    J = H.hand_jacobian(grasp, fingers, g_so)
    g_sc = H.contact_poses(grasp, g_so)
    h = 1e-6
    col = 0
    for i, f in enumerate(fingers):
        B = S.wrench_basis(grasp.models[i])
        rows = slice(*np.cumsum([0] + [S.wrench_basis(m).shape[1] for m in grasp.models])[[i, i + 1]])
        P0 = K.product_of_exponentials(f.twists, f.theta)[-1]
        for j in range(3):
            e = np.zeros(3)
            e[j] = h
            # the contact frame rides on the last link: g(theta) = P(theta) P(theta0)^-1 g_sc
            gp = K.product_of_exponentials(f.twists, f.theta + e)[-1] @ np.linalg.inv(P0) @ g_sc[i]
            gm = K.product_of_exponentials(f.twists, f.theta - e)[-1] @ np.linalg.inv(P0) @ g_sc[i]
            body = K.vee(np.linalg.inv(g_sc[i]) @ (gp - gm) / (2 * h))
            np.testing.assert_allclose(J[rows, col + j], B.T @ body, atol=1e-7)
        assert np.all(J[rows, :col] == 0) and np.all(J[rows, col + 3:] == 0)
        col += 3


def test_grasp_constraint_moves_fingers_with_the_object_and_rho_scales_the_twist():
    """theta_dot = J_h^-1 G^T v~ with v~ = [v; rho w]: after a small step the fingertips
    and the object's contact points are where each says, up to O(h^2)."""
    for rho in (0.03, 1.0):
        grasp, fingers, g_so = urs_grasp(THETA, torque_scale=rho)
        grasp = S.make_grasp(grasp.positions[0], grasp.normals[0], center=[0.004, -0.002, 0.01],
                             torque_scale=rho)
        J = H.hand_jacobian(grasp, fingers, g_so)
        G = S.grasp_map(grasp)
        V = np.array([0.02, -0.01, 0.03, 0.4, -0.3, 0.2])  # SI body twist of the object at c
        theta_dot = np.linalg.solve(J, G.T @ H.object_twist_scaling(rho) @ V)
        h = 1e-5
        g_soc = g_so @ K.rigid(np.eye(3), grasp.center[0])  # object frame moved to c
        moved = g_soc @ K.exp_se3(V * h) @ np.linalg.inv(g_soc)
        for i, f in enumerate(fingers):
            p_s = (g_so @ np.r_[grasp.positions[0, i], 1.0])[:3]
            P0 = K.product_of_exponentials(f.twists, f.theta)[-1]
            P1 = K.product_of_exponentials(f.twists, f.theta + h * theta_dot[3 * i:3 * i + 3])[-1]
            finger_point = (P1 @ np.linalg.inv(P0) @ np.r_[p_s, 1.0])[:3]
            object_point = (moved @ np.r_[p_s, 1.0])[:3]
            assert np.linalg.norm(finger_point - object_point) < 1e-3 * h * np.linalg.norm(V)


def test_joint_torques_are_the_moments_of_the_contact_forces_about_the_joint_axes():
    grasp, fingers, g_so = urs_grasp(THETA)
    J = H.hand_jacobian(grasp, fingers, g_so)
    f = np.random.default_rng(3).normal(size=9)
    tau = H.joint_torques(J, f)
    g_sc = H.contact_poses(grasp, g_so)
    for i, fi in enumerate(fingers):
        F_s = g_sc[i][:3, :3] @ f[3 * i:3 * i + 3]  # the finger's force on the object, palm frame
        p = g_sc[i][:3, 3]
        for j in range(3):
            xi = fi.jacobian[:, j]
            w, q = xi[3:], np.cross(xi[3:], xi[:3])  # current axis and a point on it
            assert tau[3 * i + j] == pytest.approx(w @ np.cross(p - q, F_s), abs=1e-12)
    np.testing.assert_allclose(H.joint_torques(J, np.stack([f, 2 * f])), [tau, 2 * tau])


# ------------------------------------------------------------------ manipulability

def test_two_scara_fingers_with_soft_contacts_are_not_manipulable():
    fingers = scara_fingers()
    soft = H.analyze_hand(scara_grasp("soft"), fingers)
    assert not soft.manipulable
    # the missing object motion is the spin about the line through the contacts (x)
    assert soft.unreachable.shape == (6, 1)
    assert abs(soft.unreachable[3, 0]) == pytest.approx(1.0, abs=1e-12)
    # SCARA joints never spin a fingertip about x: both torsions are structural forces
    assert soft.structural_forces.shape == (8, 2)
    assert set(np.flatnonzero(np.abs(soft.structural_forces).sum(1) > 1e-9)) == {3, 7}
    assert soft.measures.sigma_min == 0.0 and soft.measures.ellipsoid_volume == 0.0
    assert soft.measures.uniformity == np.inf
    hard = H.analyze_hand(scara_grasp("hard"), fingers)
    assert hard.manipulable and hard.structural_forces.shape[1] == 0
    assert hard.internal_motions.shape == (8, 2)  # each finger can turn about z in place
    np.testing.assert_allclose(hard.hand_jacobian @ hard.internal_motions, 0, atol=1e-12)


def test_three_finger_spatial_grasp_is_manipulable_and_its_measures():
    grasp, fingers, g_so = urs_grasp(THETA)
    a = H.analyze_hand(grasp, fingers, g_so)
    assert a.manipulable and a.rank == 9
    assert a.internal_motions.shape == (9, 0) and a.structural_forces.shape == (9, 0)
    Ho = np.linalg.pinv(a.grasp_map).T @ a.hand_jacobian
    assert a.measures.ellipsoid_volume == pytest.approx(np.sqrt(np.linalg.det(Ho @ Ho.T)), rel=1e-9)
    s = np.linalg.svd(Ho, compute_uv=False)
    assert a.measures.sigma_min == pytest.approx(s[-1]) and a.measures.uniformity == pytest.approx(s[0] / s[-1])
    # the hand cannot follow every object motion when a finger loses its knee: rank drops
    weak = [fingers[0], H.jacobian_finger(fingers[1].jacobian[:, :2]), fingers[2]]
    b = H.analyze_hand(grasp, weak, g_so)
    assert not b.manipulable and b.structural_forces.shape[1] == 1
    assert b.measures.sigma_min == 0.0 and b.measures.uniformity == np.inf
    assert b.measures.singular_values[-1] > 0  # H_O itself keeps full rank: least squares


@st.composite
def random_hands(draw):
    k = draw(st.integers(1, 3))
    rng = np.random.default_rng(draw(st.integers(0, 2**31)))
    models = [draw(st.sampled_from(["frictionless", "hard", "soft"])) for _ in range(k)]
    p = rng.normal(size=(k, 3))
    n = rng.normal(size=(k, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    grasp = S.make_grasp(p, n, model=models, torsional_friction=0.01)
    fingers = []
    for _ in range(k):
        joints = draw(st.integers(1, 5))
        X = []
        for _ in range(joints):
            axis = rng.normal(size=3)
            axis /= np.linalg.norm(axis)
            X.append(K.prismatic_twist(axis) if rng.random() < 0.3 else K.revolute_twist(axis, rng.normal(size=3)))
        if draw(st.booleans()) and joints > 1:  # a repeated joint: a rank-deficient finger
            X[-1] = X[0]
        fingers.append(H.serial_finger(X, rng.uniform(-1, 1, joints)))
    return grasp, fingers


@settings(max_examples=60)
@given(random_hands())
def test_structural_forces_exist_exactly_when_J_h_transpose_has_a_null_space(hand):
    grasp, fingers = hand
    J = H.hand_jacobian(grasp, fingers)
    Sf, Nm = H.structural_forces(J), H.internal_motions(J)
    rank = np.linalg.matrix_rank(J)
    assert Sf.shape == (J.shape[0], J.shape[0] - rank)
    assert Nm.shape == (J.shape[1], J.shape[1] - rank)
    assert (Sf.shape[1] > 0) == (np.linalg.matrix_rank(J.T) < J.shape[0])
    np.testing.assert_allclose(J.T @ Sf, 0, atol=1e-10)
    np.testing.assert_allclose(Sf.T @ Sf, np.eye(Sf.shape[1]), atol=1e-10)
    # manipulability is the range inclusion, tested here by least squares
    G = S.grasp_map(grasp)
    X = np.linalg.lstsq(J, G.T, rcond=None)[0]
    resid = np.linalg.norm(J @ X - G.T) / max(np.linalg.norm(G), 1e-12)
    if resid < 1e-9 or resid > 1e-4:  # away from the rank-tolerance boundary
        assert H.is_manipulable(G, J) == (resid < 1e-9)


# ---------------------------------------------------------------------- 3-URS view

def test_3urs_parallel_manipulator_equals_the_hand_up_to_the_moment_centre():
    """J_theta^-1 J_p (reciprocal screws of each leg's passive S joint) equals
    J_h^-1 G^T once the platform's spatial twist is written as the object's body twist
    at c (Ad_{g_sc'}) and G's rho-scaling is undone."""
    for theta in (np.zeros((3, 3)), THETA):
        grasp, fingers, g_so = urs_grasp(theta, torque_scale=0.04)
        grasp = S.make_grasp(grasp.positions[0], grasp.normals[0], center=[0.01, 0.0, -0.005],
                             torque_scale=0.04)
        J_h = H.hand_jacobian(grasp, fingers, g_so)
        G = S.grasp_map(grasp)
        tips = H.contact_poses(grasp, g_so)[:, :3, 3]
        passive = [np.array([K.revolute_twist(e, p) for e in np.eye(3)]).T for p in tips]
        J_p, J_t = H.parallel_jacobians([f.jacobian for f in fingers], passive)
        assert J_p.shape == (9, 6) and J_t.shape == (9, 9)
        # the reciprocal wrenches of a spherical joint are the forces through its centre
        for i, p in enumerate(tips):
            for F in J_p[3 * i:3 * i + 3]:
                np.testing.assert_allclose(F[3:], np.cross(p, F[:3]), atol=1e-12)
        g_soc = g_so @ K.rigid(np.eye(3), grasp.center[0])
        parallel = np.linalg.solve(J_t, J_p) @ K.adjoint(g_soc) @ np.diag([1, 1, 1, 1 / 0.04, 1 / 0.04, 1 / 0.04])
        np.testing.assert_allclose(parallel, np.linalg.solve(J_h, G.T), atol=1e-9)


# ------------------------------------------------------------------- torque limits

G_ACC = 9.81


def lever_grasp(L=0.04):
    """Three frictionless contacts under an object (0.1 kg), each pushed up by a finger with
    one revolute joint whose horizontal axis is L outward of its contact: tau = L f_n."""
    a = 2 * np.pi * np.arange(3) / 3
    u = np.c_[np.cos(a), np.sin(a), np.zeros(3)]
    t = np.c_[-np.sin(a), np.cos(a), np.zeros(3)]
    p = 0.05 * u + [0, 0, -0.02]
    grasp = S.make_grasp(p, np.tile([0, 0, 1.0], (3, 1)), model="frictionless", torque_scale=0.05)
    fingers = [H.serial_finger([K.revolute_twist(t[i], p[i] + L * u[i])], [0.0]) for i in range(3)]
    return grasp, H.hand_jacobian(grasp, fingers)


def test_lever_fingers_need_exactly_L_m_g_over_3():
    L, mg = 0.04, 0.1 * G_ACC
    grasp, J = lever_grasp(L)
    need = L * mg / 3
    w = [0, 0, -mg, 0, 0, 0]
    for backend in ("auto", "cvxpy"):
        for s in (0.5, 0.9, 0.99):
            r = S.optimal_forces(grasp, w, hand_jacobian=J, torque_limits=[s * need] * 3, backend=backend)
            assert r.status == "infeasible"
            rep = r.torque_limit
            assert rep.cause == "torque_limits" and rep.required_scaling == pytest.approx(1 / s, rel=1e-6)
            np.testing.assert_allclose(np.abs(rep.torques), need, rtol=1e-6)
            assert rep.binding.all()
        for s in (1.01, 1.5):
            r = S.optimal_forces(grasp, w, hand_jacobian=J, torque_limits=[s * need] * 3, backend=backend)
            assert r.status == "optimal" and r.torque_limit is None
            np.testing.assert_allclose(np.abs(r.joint_torques), need, rtol=1e-6)
    # one weak joint: only it binds, and the scaling is its own shortfall
    r = S.optimal_forces(grasp, w, hand_jacobian=J, torque_limits=[need, need / 2, 2 * need])
    assert r.status == "infeasible" and r.torque_limit.required_scaling == pytest.approx(2.0, rel=1e-6)
    assert r.torque_limit.binding.tolist() == [False, True, False]


def test_torque_limits_cut_at_the_lightest_plan_of_a_friction_grasp():
    """The 3-URS hand holding its object against gravity: feasible just above the
    lightest plan's torque scaling, infeasible just below, for every objective."""
    grasp, fingers, g_so = urs_grasp(THETA)
    J = H.hand_jacobian(grasp, fingers, g_so)
    w = [0.0, 0.3, -2.0, 0.01, 0.0, 0.02]
    tau0 = np.full(9, 0.02)
    r = S.optimal_forces(grasp, w, hand_jacobian=J, torque_limits=tau0)
    assert r.status == "infeasible" and r.torque_limit.cause == "torque_limits"
    t = r.torque_limit.required_scaling
    assert t > 1 and r.torque_limit.binding.any()
    np.testing.assert_allclose(r.torque_limit.utilisation, np.abs(r.torque_limit.torques) / tau0)
    lo, hi = tau0 * t * (1 - 1e-3), tau0 * t * (1 + 1e-3)
    for objective in ("min_normal_sum", "min_max_normal", "min_norm", "max_margin"):
        kw = {"max_normal_force": 50.0} if objective == "max_margin" else {}
        below = S.optimal_forces(grasp, w, objective=objective, hand_jacobian=J, torque_limits=lo, **kw)
        above = S.optimal_forces(grasp, w, objective=objective, hand_jacobian=J, torque_limits=hi, **kw)
        assert below.status == "infeasible", objective
        assert above.status == "optimal", objective
        assert np.all(np.abs(above.joint_torques) <= hi * (1 + 1e-6))
        assert above.residual < 1e-6


@pytest.mark.parametrize("objective", ["min_normal_sum", "min_max_normal", "min_norm", "max_margin"])
def test_torque_limited_forces_fast_path_equals_cvxpy(objective):
    grasp, fingers, g_so = urs_grasp(THETA)
    J = H.hand_jacobian(grasp, fingers, g_so)
    w = [0.0, 0.3, -2.0, 0.01, 0.0, 0.02]
    kw = {"max_normal_force": 50.0} if objective == "max_margin" else {}
    free = S.optimal_forces(grasp, w, objective=objective, **kw)
    for scale in (0.5, 1.0, 3.0):
        limits = scale * np.abs(free.joint_torques if free.joint_torques is not None
                                else H.joint_torques(J, free.contact_forces)).max() * np.linspace(0.6, 1.2, 9)
        a = S.optimal_forces(grasp, w, objective=objective, hand_jacobian=J, torque_limits=limits, **kw)
        b = S.optimal_forces(grasp, w, objective=objective, hand_jacobian=J, torque_limits=limits,
                             backend="cvxpy", **kw)
        assert a.status == b.status
        if a.status == "optimal":
            assert a.objective_value == pytest.approx(b.objective_value, rel=1e-5, abs=1e-7)
            assert np.all(np.abs(a.joint_torques) <= limits * (1 + 1e-6) + 1e-9)
        else:
            assert a.torque_limit.required_scaling == pytest.approx(b.torque_limit.required_scaling, rel=1e-5)


def test_torque_limit_report_when_the_contacts_cannot_hold_the_load():
    grasp, J = lever_grasp()
    r = S.optimal_forces(grasp, [0, 0, 1.0, 0, 0, 0], hand_jacobian=J, torque_limits=[1.0] * 3)
    assert r.status == "infeasible" and r.torque_limit.cause == "contacts"
    assert r.certificate is not None  # pulling up: no pushing contact can resist it


def test_torque_limit_inputs_are_checked():
    grasp, J = lever_grasp()
    with pytest.raises(ValueError, match="hand_jacobian must be"):
        S.optimal_forces(grasp, np.zeros(6), hand_jacobian=J[:2], torque_limits=[1.0] * 3)
    with pytest.raises(ValueError, match="one limit per joint"):
        S.optimal_forces(grasp, np.zeros(6), hand_jacobian=J, torque_limits=[1.0] * 2)
    with pytest.raises(ValueError, match="positive"):
        S.optimal_forces(grasp, np.zeros(6), hand_jacobian=J, torque_limits=[1.0, 0.0, 1.0])
    with pytest.raises(ValueError, match="need both"):
        S.optimal_forces(grasp, np.zeros(6), hand_jacobian=J)
