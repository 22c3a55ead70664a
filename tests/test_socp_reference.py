"""The SOCP fast paths equal the cvxpy references on hundreds of random grasps."""

import numpy as np

from graspq import solvers


def random_grasps(rng, n, k):
    p = rng.normal(size=(n, k, 3))
    p /= np.linalg.norm(p, axis=2, keepdims=True)
    normals = -p + 0.35 * rng.normal(size=(n, k, 3))
    normals /= np.linalg.norm(normals, axis=2, keepdims=True)
    models = [["hard", "soft", "frictionless"][i % 3] for i in range(k)]
    return solvers.make_grasp(0.05 * p, normals, friction=rng.uniform(0.2, 1.0, (n, k)), model=models,
                              torsional_friction=rng.uniform(0.0005, 0.003, (n, k)),
                              torque_scale=0.05)


def rel_close(a, b, rtol=1e-6, atol=1e-7):
    return np.abs(a - b) <= atol + rtol * np.abs(b)


def test_closure_margins_and_min_normal_force_match_cvxpy_on_300_grasps():
    rng = np.random.default_rng(2026)
    g = random_grasps(rng, 300, 4)
    fast = solvers.force_closure_exact(g)
    ref = solvers.force_closure_exact(g, backend="cvxpy")
    assert rel_close(fast.margin, ref.margin).all()
    assert (fast.closed == ref.closed).all()
    assert 50 <= fast.closed.sum() <= 250  # a mix of closed and open grasps
    w = np.r_[0.0, 0.0, -9.81, rng.normal(0, 0.05, 3)]
    compared = 0
    for i in range(g.batch_size):
        gi = g.select(i)
        a = solvers.optimal_forces(gi, w, "min_normal_sum")[0]
        b = solvers.optimal_forces(gi, w, "min_normal_sum", backend="cvxpy")[0]
        assert a.status == b.status, (i, a.status, b.status)
        if a.status == "optimal":
            assert rel_close(a.objective_value, b.objective_value), (i, a.objective_value, b.objective_value)
            compared += 1
    assert compared >= 100
