"""The two-soft-finger facet enumeration equals qhull, including degenerate grasps."""

import numpy as np
import pytest

from graspq import solvers
from graspq.solvers.two_contacts import epsilon_two_soft

from conftest import bench_module

epsilon_l1_baseline = bench_module("baselines").epsilon_l1_baseline


def antipodal_batch(rng, n, noise, exact=False):
    th = rng.uniform(0, 2 * np.pi, n)
    z = rng.uniform(-0.04, 0.04, n)
    p1 = np.c_[0.03 * np.cos(th), 0.03 * np.sin(th), z]
    p2 = -p1.copy()
    p2[:, 2] = z if exact else z + rng.normal(0, 0.003, n)
    n1 = -p1 / np.linalg.norm(p1, axis=1, keepdims=True)
    n1[:, 2] = 0
    n1 /= np.linalg.norm(n1, axis=1, keepdims=True)
    normals = np.stack([n1, -n1], 1) + rng.normal(0, noise, (n, 2, 3))
    normals /= np.linalg.norm(normals, axis=2, keepdims=True)
    return np.stack([p1, p2], 1), normals


@pytest.mark.parametrize("m", [4, 8, 16])
@pytest.mark.parametrize("noise", [0.0, 0.05, 0.4])
def test_two_soft_fingers_match_qhull(m, noise):
    rng = np.random.default_rng(m * 100 + int(noise * 100))
    p, n = antipodal_batch(rng, 120, noise)
    g = solvers.make_grasp(p, n, friction=rng.uniform(0.1, 1.0, (120, 2)), model="soft",
                           torsional_friction=rng.uniform(0.0005, 0.02, (120, 2)),
                           center=rng.normal(0, 0.005, 3), torque_scale=0.06)
    W = solvers.primitive_wrenches(g, m)
    fast = epsilon_two_soft(W, m)
    ref = epsilon_l1_baseline(W)
    assert not np.isnan(fast).any()
    assert np.allclose(fast, ref, rtol=0, atol=1e-13)
    assert np.array_equal(solvers.epsilon_l1(g, m) > 0, ref > 0)


def test_exactly_antipodal_symmetric_grasps():
    # parallel normals, mirrored positions, shared tangents: the most degenerate case
    rng = np.random.default_rng(5)
    p, n = antipodal_batch(rng, 60, 0.0, exact=True)
    tangents = np.broadcast_to([0.0, 0.0, 1.0], p.shape)
    g = solvers.make_grasp(p, n, friction=0.5, model="soft", torsional_friction=0.002,
                           tangents=tangents, torque_scale=0.03)
    W = solvers.primitive_wrenches(g, 8)
    ref = epsilon_l1_baseline(W)
    got = solvers.epsilon_l1(g, 8)
    assert np.allclose(got, ref, atol=1e-13)
    assert (ref > 0).all()


def test_one_sided_pairs_are_not_closed():
    # both fingers on the same side: never force closed, epsilon 0 on both paths
    p = np.array([[[0.03, 0.0, 0.0], [0.03, 0.01, 0.0]]])
    n = np.array([[[-1.0, 0, 0], [-1.0, 0, 0]]])
    g = solvers.make_grasp(p, n, friction=0.5, model="soft", torsional_friction=0.002)
    assert solvers.epsilon_l1(g)[0] == 0.0
    direct = epsilon_two_soft(solvers.primitive_wrenches(g, 8), 8)[0]
    assert np.isnan(direct) or direct == 0.0  # NaN: "not found this way", for the caller
