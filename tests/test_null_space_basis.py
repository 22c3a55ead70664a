"""The internal-force basis N of null(G) is canonical: it depends on the null space only,
not on which of its orthonormal bases the machine's LAPACK returned (a CI machine's
OpenBLAS gave a rotated one, and with it other internal-force coordinates for the same
contact forces). Each test hands the code a rotated SVD and asserts the same answers."""

from __future__ import annotations

import importlib

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from graspq import solvers
from graspq.solvers import forces
from graspq.solvers.frames import conditioned
from graspq.solvers.grasp_map import canonical_basis, null_space_basis

# the module (graspq.solvers.grasp_map the name is the function grasp_map)
grasp_map_module = importlib.import_module("graspq.solvers.grasp_map")


def _orthogonal(rng, r: int) -> np.ndarray:
    Q, R = np.linalg.qr(rng.normal(size=(r, r)))
    return Q * np.sign(np.diag(R))


def _rotating_svd_rank(rng, real):
    """svd_rank that returns another orthonormal basis of the same null space (rows of Vt
    past the rank turned by a random orthogonal matrix, reflections included)."""
    def rotated(G, rtol=1e-9):
        U, s, Vt, rank = real(G, rtol)
        null = Vt[rank:]
        if len(null) > 1:
            Vt = np.vstack([Vt[:rank], _orthogonal(rng, len(null)) @ null])
        return U, s, Vt, rank
    return rotated


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(2, 12), r=st.integers(1, 6))
def test_canonical_basis_depends_on_the_subspace_only(seed, n, r):
    rng = np.random.default_rng(seed)
    r = min(r, n)
    N = np.linalg.qr(rng.normal(size=(n, r)))[0]
    C = canonical_basis(N)
    np.testing.assert_allclose(C.T @ C, np.eye(r), atol=1e-12)  # orthonormal
    np.testing.assert_allclose(N @ (N.T @ C), C, atol=1e-12)  # in span(N)
    np.testing.assert_allclose(canonical_basis(N @ _orthogonal(rng, r)), C, atol=1e-9)


def test_two_finger_internal_coordinates_do_not_depend_on_the_lapack_basis(monkeypatch):
    """Two soft fingers squeezing a box: null(G) is 2-dimensional (the squeeze and the
    twist about the line between the fingers), where the SVD's basis is arbitrary."""
    g = solvers.make_grasp([[0.04, 0, 0], [-0.04, 0, 0]], [[-1.0, 0, 0], [1.0, 0, 0]], friction=0.5,
                           model="soft", torsional_friction=0.003, torque_scale=0.05)
    w = np.array([0.0, 0.0, -9.81 * 0.4, 0.0, 0.0, 0.0])
    want = solvers.optimal_forces(g, w)
    N = solvers.internal_force_basis(g)
    assert want.status == "optimal" and N.shape[1] == 2
    for seed in range(5):
        rotated = _rotating_svd_rank(np.random.default_rng(seed), grasp_map_module.svd_rank)
        monkeypatch.setattr(forces, "svd_rank", rotated)
        monkeypatch.setattr(grasp_map_module, "svd_rank", rotated)
        got = solvers.optimal_forces(g, w)
        np.testing.assert_allclose(got.internal_coordinates, want.internal_coordinates, atol=1e-9)
        np.testing.assert_allclose(solvers.internal_force_basis(g), N, atol=1e-12)
        monkeypatch.undo()


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), k=st.integers(3, 5))
def test_internal_force_basis_of_random_grasps_is_canonical(seed, k):
    rng = np.random.default_rng(seed)
    n = rng.normal(size=(k, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    g = solvers.make_grasp(-0.05 * n, n, friction=0.5, model="hard", torque_scale=0.05)
    G = solvers.grasp_map(conditioned(g)[0])  # where the basis is computed
    N = solvers.internal_force_basis(g)
    _, _, Vt, rank = grasp_map_module.svd_rank(G)
    assert N.shape == (3 * k, 3 * k - rank)
    np.testing.assert_allclose(G @ N, 0.0, atol=1e-9)
    turned = Vt[rank:].T @ _orthogonal(rng, N.shape[1])
    np.testing.assert_allclose(canonical_basis(turned), N, atol=1e-9)
    np.testing.assert_allclose(null_space_basis(G), Vt[rank:].T)  # the SVD's own, for other callers


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), log_distance=st.floats(0.0, 7.0))
def test_two_fingers_with_the_centre_far_away_keep_their_internal_force(seed, log_distance):
    """Two hard fingers (rank G = 5: no torque about the line through them, one internal
    force, the squeeze) hold a load through their midpoint, with the torque reference c up
    to 1e7 m off. The forces are computed about the contacts' own frame: the answer is
    feasible, its internal coordinates match the internal-force basis, and it balances
    the load. G taken as A G (c's frame mapped there) lost the rank test from c ~ 1e5 m."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=3)
    d /= np.linalg.norm(d)
    mid = rng.normal(size=3) * 0.02
    c = rng.uniform(-1.0, 1.0, 3) * 10.0 ** log_distance
    g = solvers.make_grasp([mid + 0.04 * d, mid - 0.04 * d], [-d, d], friction=0.5, model="hard",
                           center=c, torque_scale=0.05)
    F = rng.normal(size=3)
    w = np.r_[F, np.cross(mid - c, F)]  # the load's force through the midpoint, torque about c
    r = solvers.optimal_forces(g, w)
    assert r.status == "optimal"
    assert len(r.internal_coordinates) == solvers.internal_force_basis(g).shape[1] == 1
    f = r.object_forces  # (2, 3), object frame
    np.testing.assert_allclose(f.sum(axis=0), -F, atol=1e-7 * max(1.0, np.abs(F).max()))
    np.testing.assert_allclose(np.cross(0.04 * d, f[0] - f[1]), 0.0, atol=1e-7)  # no torque about the midpoint
