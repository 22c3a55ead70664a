"""Every backend on the same problems; answers that violate constraints are not trusted."""

import numpy as np
import pytest

import graspq.solvers.backends.qpsolvers_backend as qpb
from graspq.solvers import make_grasp, optimal_forces
from graspq.solvers.backends import solve_clarabel, solve_highs, solve_qpsolvers
from graspq.solvers.program import ConvexProgram

CUBE = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1.0]])


def small_lp():
    # min x + y  s.t.  x + 2y = 2,  x <= 1.5,  -x <= 0,  -y <= 0   ->  x = 0, y = 1
    return ConvexProgram(2, np.array([1.0, 1.0]), None, np.array([[1.0, 2.0]]), np.array([2.0]),
                         np.array([[1.0, 0], [-1.0, 0], [0, -1.0]]), np.array([1.5, 0, 0]))


@pytest.mark.parametrize("solve", [solve_clarabel, solve_highs, lambda p: solve_qpsolvers(p, "clarabel")])
def test_every_backend_solves_the_same_lp(solve):
    sol = solve(small_lp())
    assert sol.status == "optimal"
    assert np.allclose(sol.x, [0.0, 1.0], atol=1e-7)
    assert sol.objective == pytest.approx(1.0, abs=1e-7)


@pytest.mark.parametrize("solve", [solve_clarabel, solve_highs])
def test_every_backend_reports_infeasible(solve):
    p = small_lp()
    p.b_in = np.array([-1.0, 0, 0])  # x <= -1 and x >= 0
    assert solve(p).status == "infeasible"


def test_a_qp_solver_that_reports_success_at_loose_tolerance_is_not_trusted(monkeypatch):
    # OSQP stopped after a handful of iterations says "solved"; the residual check refuses it
    g = make_grasp(CUBE, -CUBE, friction=0.5)
    monkeypatch.setitem(qpb._OPTIONS, "osqp", {"eps_abs": 1e-1, "eps_rel": 1e-1, "max_iter": 5,
                                               "polishing": False, "verbose": False})
    loose = optimal_forces(g, [0.3, -0.2, -1.0, 0.05, 0.0, 0.02], objective="min_norm",
                           cone="inscribed", qp_solver="osqp")
    assert loose.status == "numerical_failure"
    assert "violates" in loose.detail or "no solution" in loose.detail


@pytest.mark.parametrize("qp_solver", ["clarabel", "osqp", "highs"])
def test_pyramid_min_norm_agrees_across_qp_solvers(qp_solver):
    g = make_grasp(CUBE, -CUBE, friction=0.5)
    w = [0.3, -0.2, -1.0, 0.05, 0.0, 0.02]
    ref = optimal_forces(g, w, objective="min_norm", cone="inscribed", backend="cvxpy")
    got = optimal_forces(g, w, objective="min_norm", cone="inscribed", qp_solver=qp_solver)
    assert got.status == "optimal"
    assert got.objective_value == pytest.approx(ref.objective_value, rel=1e-5)
    assert got.residual < 1e-6


def test_highs_still_solves_after_another_library_started_highs():
    # qpsolvers' HiGHS backend starts HiGHS's process-wide scheduler with its default
    # thread count; GraspQ's LPs must not ask for another one (they would all fail)
    import scipy.sparse as sp
    from qpsolvers import solve_qp

    from graspq.solvers.closure_fast import positive_span_lp

    solve_qp(sp.csc_matrix(np.eye(2)), np.zeros(2), sp.csc_matrix(np.array([[1.0, 1.0]])),
             np.array([1.0]), solver="highs")
    W = np.hstack([np.eye(3), -np.eye(3)])
    margin, _, status = positive_span_lp(W)
    assert status == "optimal" and margin > 0
