"""Dynamic loads, constraint surfaces and the manipulating/internal split.

Analytic cases (Newton-Euler by hand), cross-checks between the Clarabel fast path and
the cvxpy reference, and the largest sustainable acceleration against a bisection over
feasibility.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from graspq import solvers
from graspq.meshes.loading import load_mesh
from graspq.meshes.mass import rigid_body
from graspq.solvers.constraints import allowed_motions, constraint_jacobian, split_wrench
from graspq.solvers.dynamics import (
    MotionState,
    RigidBody,
    acceleration_wrench_rate,
    dynamic_external_wrench,
    gyroscopic_torque,
    newton_euler_wrench,
    shift_wrench,
)
from graspq.solvers.load_limit import max_load

G0 = 9.81
RHO = 0.0866
CUBE_P = np.array([[0.05, 0, 0], [-0.05, 0, 0], [0, 0.05, 0.01], [0, -0.05, -0.01]])
CUBE_N = np.array([[-1.0, 0, 0], [1.0, 0, 0], [0, -1.0, 0], [0, 1.0, 0]])


def cube_grasp(center=(0, 0, 0), rho=RHO, model="hard"):
    return solvers.make_grasp(CUBE_P, CUBE_N, friction=0.5, model=model, center=list(center),
                              torque_scale=rho, torsional_friction=0.005 if model == "soft" else 0.0)


def box_body(m=2.0, a=0.1, b=0.16, c=0.2, com=(0, 0, 0)):
    """A solid a x b x c box: I = m/12 diag(b^2 + c^2, a^2 + c^2, a^2 + b^2)."""
    return RigidBody(m, m / 12 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b]), np.array(com, float))


def random_rotation(rng) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def box_mesh(extents=(0.1, 0.16, 0.2)):
    data = trimesh.creation.box(extents=extents).export(file_type="stl")
    return load_mesh(bytes(data), format="stl")


# ------------------------------------------------------------------ Newton-Euler

def test_holding_still_is_the_static_load_of_the_core():
    body = box_body(m=1.5)
    w = dynamic_external_wrench(body, MotionState(), np.zeros(3))
    np.testing.assert_array_equal(w, [0, 0, -1.5 * G0, 0, 0, 0])
    g = cube_grasp()
    moving = solvers.optimal_forces(g, w)
    static = solvers.optimal_forces(g, [0, 0, -1.5 * G0, 0, 0, 0])
    assert moving.status == static.status == "optimal"
    np.testing.assert_array_equal(moving.contact_forces, static.contact_forces)
    assert moving.objective_value == static.objective_value


def test_holding_still_with_the_centre_of_mass_away_from_c_matches_torques_about_the_com():
    """The contact forces do not depend on the reference point: w shifted to c solves the
    same problem as the static load about the centre of mass."""
    com = np.array([0.01, -0.02, 0.015])
    body = box_body(m=0.8, com=com)
    R = random_rotation(np.random.default_rng(3))
    state = MotionState(rotation=R)
    w_c = dynamic_external_wrench(body, state, np.zeros(3))
    weight = R.T @ np.array([0, 0, -0.8 * G0])  # gravity in the object frame
    np.testing.assert_allclose(w_c[:3], weight, atol=1e-15)
    np.testing.assert_allclose(w_c[3:], np.cross(com, weight), atol=1e-15)
    at_c = solvers.optimal_forces(cube_grasp(), w_c)
    at_com = solvers.optimal_forces(cube_grasp(center=com), np.r_[weight, 0, 0, 0])
    assert at_c.objective_value == pytest.approx(at_com.objective_value, rel=1e-7)
    np.testing.assert_allclose(at_c.contact_forces, at_com.contact_forces, atol=1e-6)


@settings(max_examples=25, deadline=None)
@given(m=st.floats(0.05, 20), a=st.floats(-9.0, 30.0))
def test_vertical_acceleration_scales_the_gravity_load_to_m_g_plus_a(m, a):
    body = box_body(m=m)
    F = newton_euler_wrench(body, MotionState(linear_acceleration=[0, 0, a]))
    np.testing.assert_allclose(F, [0, 0, m * (G0 + a), 0, 0, 0], rtol=1e-14, atol=1e-14)
    # the minimum normal force is positively homogeneous in the load: it scales by (g + a) / g
    g = cube_grasp()
    up = solvers.optimal_forces(g, dynamic_external_wrench(body, MotionState(linear_acceleration=[0, 0, a]),
                                                           np.zeros(3)))
    still = solvers.optimal_forces(g, dynamic_external_wrench(body, MotionState(), np.zeros(3)))
    assert up.objective_value == pytest.approx(still.objective_value * (G0 + a) / G0, rel=1e-6, abs=1e-9)


def test_spinning_about_a_principal_axis_adds_no_torque_but_a_non_principal_axis_does():
    rng = np.random.default_rng(0)
    Q = random_rotation(rng)  # principal axes of the body in the object frame: columns of Q
    I_principal = np.diag([0.01, 0.02, 0.035])
    body = RigidBody(1.0, Q @ I_principal @ Q.T, np.zeros(3))
    for axis in Q.T:
        w = newton_euler_wrench(body, MotionState(angular_velocity=7.0 * axis))
        np.testing.assert_allclose(w[3:], 0.0, atol=1e-15)
    omega = 7.0 * (Q[:, 0] + Q[:, 2]) / np.sqrt(2)  # between two principal axes
    w = newton_euler_wrench(body, MotionState(angular_velocity=omega))
    # in principal coordinates (7/sqrt2) (1, 0, 1) x (0.01, 0, 0.035) 7/sqrt2 = 24.5 (0, -0.025, 0)
    expected = Q @ np.array([0.0, 24.5 * (0.01 - 0.035), 0.0])
    np.testing.assert_allclose(w[3:], expected, atol=1e-14)
    assert np.linalg.norm(w[3:]) == pytest.approx(0.6125, rel=1e-12)
    np.testing.assert_array_equal(w[:3], [0, 0, G0])  # the weight is unchanged


def test_spinning_the_mesh_box_about_its_principal_axes():
    lm = box_mesh()
    body, approximate = rigid_body(lm, mass=2.0)
    assert not approximate
    expected = box_body(m=2.0).inertia
    np.testing.assert_allclose(body.inertia, expected, rtol=1e-6, atol=1e-12)  # STL stores float32
    for axis in np.eye(3):
        assert np.abs(gyroscopic_torque(body.inertia, 5.0 * axis)).max() < 1e-12
    tau = gyroscopic_torque(body.inertia, np.array([3.0, 4.0, 0.0]))
    np.testing.assert_allclose(tau, [0, 0, 12.0 * (expected[1, 1] - expected[0, 0])], rtol=1e-6, atol=1e-12)


def test_world_frame_newton_euler_equals_the_object_frame_form():
    rng = np.random.default_rng(1)
    body = box_body(m=1.3, com=(0.01, 0.0, -0.02))
    R = random_rotation(rng)
    a, omega, alpha, grav = rng.normal(size=(4, 3))
    F = newton_euler_wrench(body, MotionState(R, a, omega, alpha, grav))
    I_w = R @ body.inertia @ R.T
    force_w = body.mass * (a - grav)
    torque_w = I_w @ alpha + np.cross(omega, I_w @ omega)
    np.testing.assert_allclose(F, np.r_[R.T @ force_w, R.T @ torque_w], atol=1e-13)


def test_a_trajectory_is_a_batch_of_motion_states():
    rng = np.random.default_rng(2)
    body = box_body()
    T = 5
    R = np.array([random_rotation(rng) for _ in range(T)])
    a, omega, alpha = rng.normal(size=(3, T, 3))
    batch = dynamic_external_wrench(body, MotionState(R, a, omega, alpha), [0.01, 0.02, 0.0])
    assert batch.shape == (T, 6)
    for t in range(T):
        one = dynamic_external_wrench(body, MotionState(R[t], a[t], omega[t], alpha[t]), [0.01, 0.02, 0.0])
        np.testing.assert_allclose(batch[t], one, atol=1e-14)


def test_shift_wrench_moves_the_torque_reference():
    w = np.array([1.0, 2.0, 3.0, 0.1, 0.2, 0.3])
    p, q = np.array([0.1, 0.0, 0.0]), np.array([0.0, 0.3, -0.1])
    there = shift_wrench(w, p, q)
    np.testing.assert_allclose(shift_wrench(there, q, p), w, atol=1e-15)
    np.testing.assert_allclose(there[3:], w[3:] + np.cross(p - q, w[:3]))


def test_mass_or_density_from_the_mesh():
    lm = box_mesh()
    by_density, _ = rigid_body(lm, density=500.0)
    assert by_density.mass == pytest.approx(500.0 * 0.1 * 0.16 * 0.2, rel=1e-6)  # float32 STL
    by_mass, _ = rigid_body(lm, mass=by_density.mass)
    np.testing.assert_allclose(by_mass.inertia, by_density.inertia, rtol=1e-12)
    with pytest.raises(ValueError, match="exactly one"):
        rigid_body(lm)
    with pytest.raises(ValueError, match="exactly one"):
        rigid_body(lm, mass=1.0, density=1.0)


@pytest.mark.parametrize("kwargs, match", [
    ({"mass": 0.0, "inertia": np.eye(3), "center_of_mass": np.zeros(3)}, "mass"),
    ({"mass": 1.0, "inertia": np.eye(2), "center_of_mass": np.zeros(3)}, "3x3"),
    ({"mass": 1.0, "inertia": [[1, 0.5, 0], [0, 1, 0], [0, 0, 1]], "center_of_mass": np.zeros(3)}, "symmetric"),
    ({"mass": 1.0, "inertia": -np.eye(3), "center_of_mass": np.zeros(3)}, "semidefinite"),
])
def test_bad_bodies_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        RigidBody(**kwargs)


def test_bad_motion_states_are_refused():
    with pytest.raises(ValueError, match="proper rotation"):
        MotionState(rotation=np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(ValueError, match="linear_acceleration"):
        MotionState(linear_acceleration=[1.0, 2.0])


# ------------------------------------------------------------ constraint surfaces

TABLE = np.array([[x, y, -0.05] for x in (-0.05, 0.05) for y in (-0.05, 0.05)])
UP = np.tile([0.0, 0.0, 1.0], (4, 1))


@pytest.mark.parametrize("backend", ["auto", "cvxpy"])
def test_box_on_a_table_pushed_sideways(backend):
    """Two frictionless pushers on the -x face accelerate a 2 kg box at 1 m/s^2 along x
    over a frictionless table: the table takes all the weight, the pushers m a."""
    body = box_body(m=2.0, a=0.1, b=0.1, c=0.1)
    pushers = solvers.make_grasp([[-0.05, 0.03, 0.02], [-0.05, -0.03, 0.02]], [[1.0, 0, 0], [1.0, 0, 0]],
                                 model="frictionless", torque_scale=0.1)
    w = dynamic_external_wrench(body, MotionState(linear_acceleration=[1.0, 0, 0]), np.zeros(3))
    r = solvers.optimal_forces(pushers, w, environment=(TABLE, UP), backend=backend)
    assert r.status == "optimal"
    J_f = constraint_jacobian(TABLE, UP, np.zeros(3), 0.1)
    np.testing.assert_array_equal(r.constraint_jacobian, J_f)
    np.testing.assert_allclose(J_f[:, :3], UP)  # the rows are the table normals ...
    np.testing.assert_allclose(J_f[:, 3:] * 0.1, np.cross(TABLE, UP))  # ... as wrenches at the contacts
    assert (r.constraint_forces >= -1e-9).all()
    assert r.constraint_forces.sum() == pytest.approx(2.0 * G0, rel=1e-8)
    assert r.normal_forces.sum() == pytest.approx(2.0, rel=1e-8)
    np.testing.assert_allclose(r.environment_wrench[:3], [0, 0, 2.0 * G0], atol=1e-7)
    assert r.residual < 1e-8
    # the pushers act 2 cm above the centre of mass: the table leans onto its front edge
    front, back = r.constraint_forces[TABLE[:, 0] > 0].sum(), r.constraint_forces[TABLE[:, 0] < 0].sum()
    assert front - back == pytest.approx(2.0 * 1.0 * 0.02 / 0.05, rel=1e-6)  # m a h / half-width
    # allowed motions: slide in x and y, turn about z (J_f has rank 3)
    J_p = r.allowed_motions
    assert J_p.shape == (3, 6)
    np.testing.assert_allclose(J_p @ J_f.T, 0.0, atol=1e-14)
    np.testing.assert_allclose(J_p @ J_p.T, np.eye(3), atol=1e-14)
    # the force-controlled and position-controlled parts of the hand's wrench sum to it
    np.testing.assert_allclose(r.force_controlled + r.position_controlled, r.hand_wrench, atol=1e-12)
    np.testing.assert_allclose(r.position_controlled[:3], [2.0, 0, 0], atol=1e-7)  # pushing along x: motion
    assert abs(r.force_controlled[0]) < 1e-9


def test_table_and_fingers_share_the_weight_cross_checked():
    body = box_body(m=1.0, a=0.1, b=0.1, c=0.1)
    g = solvers.make_grasp([[-0.05, 0.0, 0.0], [0.05, 0.0, 0.0]], [[1.0, 0, 0], [-1.0, 0, 0]],
                           friction=0.3, model="hard", torque_scale=0.1)
    w = dynamic_external_wrench(body, MotionState(linear_acceleration=[0.5, 0.2, 0]), np.zeros(3))
    for objective in ("min_normal_sum", "min_max_normal", "min_norm"):
        fast = solvers.optimal_forces(g, w, objective=objective, environment=(TABLE, UP))
        ref = solvers.optimal_forces(g, w, objective=objective, environment=(TABLE, UP), backend="cvxpy")
        assert fast.status == ref.status == "optimal"
        assert fast.objective_value == pytest.approx(ref.objective_value, rel=1e-6, abs=1e-8)
        total_up = fast.hand_wrench[2] + fast.environment_wrench[2]
        assert total_up == pytest.approx(G0, rel=1e-8)
    pyramid = solvers.optimal_forces(g, w, cone="inscribed", environment=(TABLE, UP))
    assert pyramid.status == "optimal" and pyramid.residual < 1e-8


def test_the_table_cannot_pull():
    g = solvers.make_grasp([[-0.05, 0.0, 0.0], [-0.05, 0.01, 0.0]], [[1.0, 0, 0], [1.0, 0, 0]],
                           model="frictionless", torque_scale=0.1)
    lift = np.array([0, 0, 10.0, 0, 0, 0])  # an external pull upward that only a pulling table could resist
    for cone in ("exact", "inscribed"):
        r = solvers.optimal_forces(g, lift, environment=(TABLE, UP), cone=cone)
        assert r.status == "infeasible"
        d = r.certificate
        assert d is not None and d @ lift > 0
        J_f = constraint_jacobian(TABLE, UP, np.zeros(3), 0.1)
        scale = np.r_[np.ones(3), np.full(3, 0.1)]
        assert (J_f @ (d * scale) >= -1e-9).all()  # no sigma >= 0 pushes against d


def test_split_wrench_is_an_orthogonal_decomposition():
    rng = np.random.default_rng(5)
    J_f = constraint_jacobian(TABLE[:2], UP[:2], np.zeros(3), 0.1)
    w = rng.normal(size=(10, 6))
    f, p = split_wrench(J_f, w)
    np.testing.assert_allclose(f + p, w, atol=1e-15)
    np.testing.assert_allclose(np.einsum("ij,ij->i", f, p), 0.0, atol=1e-14)
    np.testing.assert_allclose(p @ J_f.T, 0.0, atol=1e-14)
    assert allowed_motions(J_f).shape == (4, 6)


# ------------------------------------------------- manipulating and internal parts

def _random_grasp(rng, k):
    n = rng.normal(size=(k, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return solvers.make_grasp(-0.05 * n, n, friction=rng.uniform(0.3, 1.0, k), model="hard", torque_scale=0.05)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), k=st.integers(3, 6), table=st.booleans())
def test_decomposition_sums_back_and_the_internal_part_is_internal(seed, k, table):
    rng = np.random.default_rng(seed)
    g = _random_grasp(rng, k)
    w = rng.normal(size=6) * np.r_[np.ones(3), np.full(3, 0.05)]
    env = (TABLE, UP) if table else None
    r = solvers.optimal_forces(g, w, objective="min_norm", environment=env)
    if r.status != "optimal":
        return
    G = solvers.grasp_map(g)
    S = solvers.internal_force_basis(g)
    f = r.contact_forces
    scale = np.r_[np.ones(3), np.full(3, 1 / 0.05)]
    np.testing.assert_allclose(r.particular + r.internal, f, atol=1e-9)
    np.testing.assert_allclose(G @ r.internal, 0.0, atol=1e-7 * max(1.0, np.abs(w).max()))
    np.testing.assert_allclose(S @ r.internal_coordinates, r.internal, atol=1e-9)
    np.testing.assert_allclose(S.T @ r.particular, 0.0, atol=1e-9)  # minimum norm: no internal part
    env_w = np.zeros(6) if r.environment_wrench is None else r.environment_wrench
    F_os = (-w - env_w) * scale  # the hand's share, scaled like G
    np.testing.assert_allclose(r.particular, np.linalg.pinv(G) @ F_os, atol=1e-9)


# ------------------------------------------------------- max sustainable acceleration

def _bisection(grasp, w0, w1, f_max, env=None, tol=1e-6):
    def ok(s):
        return solvers.optimal_forces(grasp, w0 + s * w1, max_normal_force=f_max,
                                      environment=env).status == "optimal"
    assert ok(0.0)
    lo, hi = 0.0, 1.0
    while ok(hi):
        lo, hi = hi, 2 * hi
        assert hi < 1e6
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return 0.5 * (lo + hi)


def test_max_acceleration_two_soft_fingers_analytic():
    """Two soft fingers squeeze a 1 kg block along x and accelerate it along +x: each
    finger carries half the weight by friction, so the trailing one needs f_n >= m g / (2 mu)
    and the leading one pushes f_max: s* = (f_max - m g / (2 mu)) / m."""
    g = solvers.make_grasp([[0.05, 0, 0], [-0.05, 0, 0]], [[-1.0, 0, 0], [1.0, 0, 0]], friction=0.5,
                           torsional_friction=0.01, model="soft", torque_scale=0.05)
    body = RigidBody(1.0, np.eye(3) * 1e-3, np.zeros(3))
    w0 = dynamic_external_wrench(body, MotionState(), np.zeros(3))
    w1 = acceleration_wrench_rate(body, np.eye(3), [1.0, 0, 0], np.zeros(3))
    fast = max_load(g, w0, w1, 30.0)
    ref = max_load(g, w0, w1, 30.0, backend="cvxpy")
    assert fast.status == ref.status == "optimal"
    assert fast.value == pytest.approx(30.0 - G0, abs=1e-6)
    assert ref.value == pytest.approx(30.0 - G0, abs=1e-6)
    assert fast.residual < 1e-8


@pytest.mark.parametrize("case", ["cube_sideways", "cube_up_rotated_com", "soft_diagonal", "table_push"])
def test_max_acceleration_matches_bisection_over_feasibility(case):
    rng = np.random.default_rng(11)
    env = None
    if case == "cube_sideways":
        g, body, R, d = cube_grasp(), box_body(m=0.9), np.eye(3), [1.0, 0, 0]
    elif case == "cube_up_rotated_com":
        g, body = cube_grasp(), box_body(m=0.6, com=(0.01, 0.005, -0.01))
        R, d = random_rotation(rng), [0.2, -0.1, 1.0]
    elif case == "soft_diagonal":
        g = cube_grasp(model="soft")
        body, R, d = box_body(m=1.2), np.eye(3), [1.0, 1.0, 0.5]
    else:
        g = solvers.make_grasp([[-0.05, 0.03, 0.02], [-0.05, -0.03, 0.02]], [[1.0, 0, 0], [1.0, 0, 0]],
                               friction=0.4, model="hard", torque_scale=0.1)
        body, R, d, env = box_body(m=2.0, a=0.1, b=0.1, c=0.1), np.eye(3), [1.0, 0.0, 0], (TABLE, UP)
    state = MotionState(rotation=R, angular_velocity=[0, 0, 1.0])
    w0 = dynamic_external_wrench(body, state, g.center[0])
    w1 = acceleration_wrench_rate(body, R, d, g.center[0])
    fast = max_load(g, w0, w1, 20.0, environment=env)
    ref = max_load(g, w0, w1, 20.0, environment=env, backend="cvxpy")
    assert fast.status == ref.status == "optimal"
    assert fast.value == pytest.approx(ref.value, rel=1e-6, abs=1e-6)
    s_bisect = _bisection(g, w0, w1, 20.0, env)
    assert abs(fast.value - s_bisect) < 1e-4, (fast.value, s_bisect)
    assert (fast.normal_forces <= 20.0 + 1e-7).all()
    assert fast.residual < 1e-7


def test_max_acceleration_pyramid_lp_and_statuses():
    g = cube_grasp()
    body = box_body(m=0.9)
    w0 = dynamic_external_wrench(body, MotionState(), np.zeros(3))
    w1 = acceleration_wrench_rate(body, np.eye(3), [0, 1.0, 0], np.zeros(3))
    exact = max_load(g, w0, w1, 20.0)
    inscribed = max_load(g, w0, w1, 20.0, cone="inscribed", m=16)
    circumscribed = max_load(g, w0, w1, 20.0, cone="circumscribed", m=16)
    assert inscribed.value <= exact.value + 1e-7 <= circumscribed.value + 2e-7
    heavy = dynamic_external_wrench(box_body(m=100.0), MotionState(), np.zeros(3))
    assert max_load(g, heavy, w1, 20.0).status == "infeasible"  # not even holding it still
    # on a table, pushing the box down into it is unbounded
    pushers = solvers.make_grasp([[-0.05, 0.0, 0.0]], [[1.0, 0, 0]], model="frictionless")
    down = max_load(pushers, np.zeros(6), np.array([0, 0, -1.0, 0, 0, 0]), 5.0, environment=(TABLE, UP))
    assert down.status == "unbounded"
    batch = max_load(g, np.stack([w0, 2 * w0]), w1, 20.0)
    assert len(batch) == 2 and batch[0].value > batch[1].value
    with pytest.raises(ValueError, match="max_normal_force"):
        max_load(g, w0, w1, None)
    with pytest.raises(ValueError, match="zero vector"):
        acceleration_wrench_rate(body, np.eye(3), [0, 0, 0], np.zeros(3))


def test_max_acceleration_respects_joint_torque_limits():
    """A hand whose joints move each contact along its normal (J_h = lever arms): the torque
    limits cut the sustainable acceleration below the force bound's, and the one-SOCP answer
    matches cvxpy and a bisection over torque-limited feasibility."""
    g = cube_grasp()
    body = box_body(m=0.9)
    w0 = dynamic_external_wrench(body, MotionState(), np.zeros(3))
    w1 = acceleration_wrench_rate(body, np.eye(3), [1.0, 0, 0], np.zeros(3))
    rng = np.random.default_rng(4)
    J = rng.normal(scale=0.05, size=(12, 5))  # 5 joints moving the 12 contact coordinates
    free = max_load(g, w0, w1, 20.0)
    need = np.abs(J.T @ free.contact_forces)  # the free optimum's joint torques
    tau = 0.5 * need + 0.2 * need.max()       # too weak for the free optimum
    fast = max_load(g, w0, w1, 20.0, hand_jacobian=J, torque_limits=tau)
    ref = max_load(g, w0, w1, 20.0, hand_jacobian=J, torque_limits=tau, backend="cvxpy")
    assert fast.status == ref.status == "optimal"
    assert fast.value < free.value - 1e-3
    assert fast.value == pytest.approx(ref.value, rel=1e-6, abs=1e-6)
    assert np.all(np.abs(J.T @ fast.contact_forces) <= tau * (1 + 1e-6) + 1e-9)

    def ok(s):
        return solvers.optimal_forces(g, w0 + s * w1, max_normal_force=20.0, hand_jacobian=J,
                                      torque_limits=tau).status == "optimal"
    lo, hi = 0.0, free.value + 1.0
    assert ok(lo) and not ok(hi)
    while hi - lo > 1e-6:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    assert abs(fast.value - 0.5 * (lo + hi)) < 1e-4
