"""Rigid motions, screws and serial chains (solvers/kinematics.py), checked against
scipy's matrix exponential, closed forms and finite differences."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from graspq.solvers import kinematics as K

finite = st.floats(-3.0, 3.0, allow_nan=False, allow_infinity=False)
vec3 = hnp.arrays(float, 3, elements=finite)
vec6 = hnp.arrays(float, 6, elements=finite)


def unit(v):
    n = np.linalg.norm(v)
    return v / n if n > 1e-3 else np.array([0.0, 0.0, 1.0])


@st.composite
def rotation_vectors(draw):
    """Rotation vectors with angles in [0, pi], the ends included and sampled often."""
    axis = unit(draw(vec3))
    t = draw(st.one_of(st.floats(0.0, np.pi), st.sampled_from(
        [0.0, 1e-12, 1e-7, 1e-3, np.pi / 2, np.pi - 1e-3, np.pi - 1e-7, np.pi - 1e-12, np.pi])))
    return axis * t


@st.composite
def rigid_motions(draw):
    return K.rigid(K.exp_so3(draw(rotation_vectors())), draw(vec3))


# ------------------------------------------------------------------ SO(3), SE(3)

@settings(max_examples=200)
@given(rotation_vectors())
def test_exp_so3_matches_expm_and_log_inverts_it(phi):
    R = K.exp_so3(phi)
    np.testing.assert_allclose(R, scipy.linalg.expm(K.skew(phi)), atol=1e-12)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
    back = K.log_so3(R)
    # angles in [0, pi]: the same rotation comes back (at pi, w and -w are the same rotation)
    np.testing.assert_allclose(K.exp_so3(back), R, atol=1e-10)
    if np.linalg.norm(phi) < np.pi - 1e-6:
        np.testing.assert_allclose(back, phi, atol=1e-9)


def test_log_so3_at_pi_and_zero():
    for axis in ([1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], unit(np.array([1.0, -2.0, 0.5]))):
        axis = np.asarray(axis)
        phi = K.log_so3(K.exp_so3(np.pi * axis))
        assert np.linalg.norm(phi) == pytest.approx(np.pi, abs=1e-12)
        assert abs(abs(phi @ axis) - np.pi) < 1e-10
    np.testing.assert_array_equal(K.log_so3(np.eye(3)), np.zeros(3))
    # batched, mixed small and large angles
    phis = np.array([[1e-9, 0, 0], [0, 2.0, 0], [0, 0, np.pi - 1e-9], [0.3, 0.4, 0.5]])
    np.testing.assert_allclose(K.log_so3(K.exp_so3(phis)), phis, atol=1e-8)


@settings(max_examples=200)
@given(rotation_vectors(), vec3)
def test_exp_se3_matches_expm_and_log_inverts_it(phi, v):
    xi = np.r_[v, phi]
    g = K.exp_se3(xi)
    np.testing.assert_allclose(g, scipy.linalg.expm(K.hat(xi)), atol=1e-10)
    np.testing.assert_allclose(K.exp_se3(K.log_se3(g)), g, atol=1e-9)
    if np.linalg.norm(phi) < np.pi - 1e-3:
        np.testing.assert_allclose(K.log_se3(g), xi, atol=1e-8)


def test_exp_se3_is_mls_2_36_for_unit_axes():
    w, v, t = unit(np.array([0.2, -0.4, 1.0])), np.array([0.3, 0.1, -0.2]), 1.3
    R = K.exp_so3(w * t)
    p = (np.eye(3) - R) @ np.cross(w, v) + np.outer(w, w) @ v * t
    np.testing.assert_allclose(K.exp_se3(np.r_[v, w] * t), K.rigid(R, p), atol=1e-14)


@given(rigid_motions(), vec6)
def test_adjoint_is_conjugation_and_preserves_power(g, xi):
    np.testing.assert_allclose(K.adjoint(g) @ xi, K.vee(g @ K.hat(xi) @ K.rigid_inverse(g)), atol=1e-10)
    np.testing.assert_allclose(K.adjoint_inverse(g) @ K.adjoint(g), np.eye(6), atol=1e-10)
    np.testing.assert_allclose(K.rigid_inverse(g), np.linalg.inv(g), atol=1e-10)
    F = np.r_[xi[3:], xi[:3]] + 1.0
    # a wrench F^b in the body frame is Ad_g^{-T} F^b in space; power does not depend on the frame
    Fs = np.linalg.inv(K.adjoint_transpose(g)) @ F
    assert K.power(Fs, K.adjoint(g) @ xi) == pytest.approx(K.power(F, xi), abs=1e-9)


def test_adjoint_transpose_of_inverse_is_the_core_wrench_transform():
    from graspq.solvers.screws import wrench_transform

    g = K.rigid(K.exp_so3([0.3, -0.2, 0.9]), [0.1, 0.2, -0.3])
    np.testing.assert_allclose(K.adjoint_transpose(K.rigid_inverse(g)),
                               wrench_transform(g[:3, 3], g[:3, :3]), atol=1e-14)


# ------------------------------------------------------------------ screws

@given(vec3, vec3, st.one_of(finite, st.just(np.inf)), st.floats(0.1, 5.0))
def test_screw_twist_round_trip(w, q, h, M):
    w = unit(w)
    xi = K.twist_from_screw(w, q, h, M)
    h2, w2, q2, M2 = K.screw_from_twist(xi)
    assert M2 == pytest.approx(M, rel=1e-12)
    np.testing.assert_allclose(w2, w, atol=1e-12)
    if np.isinf(h):
        assert np.isinf(h2)
    else:
        assert h2 == pytest.approx(h, abs=1e-9)
        # q2 is on the axis through q: q2 - q is parallel to w
        np.testing.assert_allclose(np.cross(q2 - q, w), 0.0, atol=1e-9)
    np.testing.assert_allclose(K.twist_from_screw(w2, q2, h2, M2), xi, atol=1e-9)


@given(vec3, vec3, st.one_of(finite, st.just(np.inf)), st.floats(0.1, 5.0))
def test_screw_wrench_round_trip(w, q, h, M):
    w = unit(w)
    F = K.wrench_from_screw(w, q, h, M)
    h2, w2, q2, M2 = K.screw_from_wrench(F)
    np.testing.assert_allclose(K.wrench_from_screw(w2, q2, h2, M2), F, atol=1e-9)
    if not np.isinf(h):
        # a zero-pitch wrench is a force through q: its torque about q vanishes
        tau_q = F[3:] - np.cross(q, F[:3])
        np.testing.assert_allclose(tau_q, h * M * w, atol=1e-9)


@given(vec6, vec6, rigid_motions())
def test_reciprocal_product_is_invariant_and_is_the_power(a, b, g):
    Ad = K.adjoint(g)
    assert K.reciprocal_product(Ad @ a, Ad @ b) == pytest.approx(K.reciprocal_product(a, b), abs=1e-8)
    assert K.reciprocal_product(a, b) == pytest.approx(K.reciprocal_product(b, a))
    assert K.reciprocal_product(a, K.wrench_as_screw(b)) == pytest.approx(K.power(b, a))


def test_force_through_a_point_is_reciprocal_to_rotations_about_it():
    p = np.array([0.1, -0.2, 0.3])
    F = K.wrench_from_screw(unit(np.array([1.0, 2.0, -1.0])), p, 0.0)
    for axis in np.eye(3):
        assert K.power(F, K.revolute_twist(axis, p)) == pytest.approx(0.0, abs=1e-15)
    assert K.power(F, K.revolute_twist([0, 0, 1.0], p + [1.0, 0, 0])) != pytest.approx(0.0)


# ------------------------------------------------------------------ chains

def planar_arm(lengths):
    """Revolute joints about z at the link starts along x; tool at the end."""
    q = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
    twists = np.array([K.revolute_twist([0, 0, 1.0], [x, 0, 0]) for x in q])
    return twists, K.rigid(np.eye(3), [sum(lengths), 0, 0])


@given(hnp.arrays(float, 3, elements=st.floats(-np.pi, np.pi)))
def test_poe_planar_arm_matches_closed_form(theta):
    L = np.array([0.3, 0.2, 0.1])
    X, g0 = planar_arm(L)
    g = K.forward_kinematics(X, theta, g0)
    cum = np.cumsum(theta)
    np.testing.assert_allclose(g[:2, 3], [L @ np.cos(cum), L @ np.sin(cum)], atol=1e-12)
    np.testing.assert_allclose(g[:3, :3], K.exp_so3([0, 0, cum[-1]]), atol=1e-12)


@st.composite
def chains(draw):
    n = draw(st.integers(1, 5))
    twists = []
    for _ in range(n):
        axis, point = unit(draw(vec3)), draw(vec3)
        twists.append(K.prismatic_twist(axis) if draw(st.booleans()) else K.revolute_twist(axis, point))
    theta = draw(hnp.arrays(float, n, elements=st.floats(-2.0, 2.0)))
    return np.array(twists), theta, draw(rigid_motions())


@settings(max_examples=60)
@given(chains())
def test_jacobians_match_finite_differences(chain):
    X, theta, g0 = chain
    g = K.forward_kinematics(X, theta, g0)
    Js, Jb = K.spatial_jacobian(X, theta), K.body_jacobian(X, theta, g0)
    h = 1e-6
    for j in range(len(theta)):
        e = np.zeros(len(theta))
        e[j] = h
        gdot = (K.forward_kinematics(X, theta + e, g0) - K.forward_kinematics(X, theta - e, g0)) / (2 * h)
        np.testing.assert_allclose(K.vee(gdot @ np.linalg.inv(g)), Js[:, j], atol=1e-6)
        np.testing.assert_allclose(K.vee(np.linalg.inv(g) @ gdot), Jb[:, j], atol=1e-6)


def test_batched_forward_kinematics_equals_one_by_one():
    X, g0 = planar_arm([0.3, 0.2, 0.1])
    thetas = np.random.default_rng(0).uniform(-3, 3, (7, 3))
    batch = K.forward_kinematics(X, thetas, g0)
    Js = K.spatial_jacobian(X, thetas)
    for i, th in enumerate(thetas):
        np.testing.assert_allclose(batch[i], K.forward_kinematics(X, th, g0), atol=1e-14)
        np.testing.assert_allclose(Js[i], K.spatial_jacobian(X, th), atol=1e-14)


def test_is_rotation_accepts_what_the_service_accepted_before():
    """Rotations rounded to 6 decimals: is_rotation decides exactly as the old request
    checks did (numpy.allclose(RᵀR, I, atol=1e-6) and det > 0), on 2000 random ones."""
    from scipy.spatial.transform import Rotation

    from graspq.solvers.rotations import is_rotation

    R = np.round(Rotation.random(2000, random_state=3).as_matrix(), 6)
    old = np.array([np.allclose(r.T @ r, np.eye(3), atol=1e-6) and np.linalg.det(r) > 0 for r in R])
    assert (is_rotation(R) == old).all()
    assert old.mean() > 0.9
