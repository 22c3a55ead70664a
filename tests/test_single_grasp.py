"""The compiled single-grasp paths of ``optimal_forces`` and ``epsilon_l1``
(solvers/single_grasp.py) against the general paths they shortcut.

One 3-D grasp of hard contacts goes through ``single_grasp``; the same grasp given as a
batch of one takes the general path (the compiled paths take single grasps only), so each
test computes one problem both ways and compares. The maps and wrenches must agree to
rounding, epsilon to rounding; the forces to the solver's tolerance (an interior-point
method stops inside a non-unique optimal face at a point that depends on rounding, so
forces are compared through what is unique: the objective, the balance and the cones).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from graspq import solvers
from graspq.errors import InvalidInput
from graspq.solvers import forces, single_grasp
from graspq.solvers.cones import _unit_circle
from graspq.solvers.quality import framed_wrenches
from graspq.solvers.frames import conditioned
from graspq.solvers.grasp_map import grasp_map

from conftest import grasp_specs, random_batch


def one(batch: solvers.Grasp, i: int = 0) -> solvers.Grasp:
    """Grasp i of a batch as a single grasp (the lean path)."""
    return solvers.make_grasp(batch.positions[i], batch.normals[i], batch.friction[i], batch.torsion[i],
                              [m.value for m in batch.models], tangents=batch.frames[i, :, :, 0],
                              center=batch.center[i], torque_scale=float(batch.torque_scale[i]))


def as_batch(g: solvers.Grasp) -> solvers.Grasp:
    """The same grasp as a batch of one (the general path)."""
    return solvers.make_grasp(g.positions, g.normals, g.friction, g.torsion, [m.value for m in g.models],
                              tangents=g.frames[..., 0], center=g.center, torque_scale=g.torque_scale)


def lean_maps(g: solvers.Grasp):
    nf = 3 * g.num_contacts
    return single_grasp.maps(g.positions[0], g.frames[0], g.center[0], float(g.torque_scale[0]),
                             single_grasp.probe_flat(nf, nf), nf)


def feasible_load(rng: np.random.Generator, g: solvers.Grasp) -> np.ndarray:
    """-G f0 in SI for contact forces f0 strictly inside the friction cones: a load the grasp holds."""
    k = g.num_contacts
    fn = rng.uniform(0.5, 2.0, k)
    t = rng.normal(size=(k, 2))
    t *= (0.8 * g.friction[0] * fn / np.linalg.norm(t, axis=1))[:, None] * rng.uniform(0, 1, (k, 1))
    f0 = np.column_stack((t, fn)).ravel()
    scale = np.r_[np.ones(3), np.full(3, 1.0 / g.torque_scale[0])]
    return -(grasp_map(g) @ f0) / scale


def same_verdict(a: str, b: str) -> bool:
    """Equal statuses, except that a load on the edge of infeasibility may come back from
    the interior-point solver as infeasible on one path and as numerical_failure (no
    progress) on the other: the two paths' data differ by rounding (1e-16)."""
    return a == b or {a, b} <= {"infeasible", "numerical_failure"}


def check_answer(g: solvers.Grasp, w: np.ndarray, r, f_max=None):
    """r balances w, lies in the friction cones and respects f_max."""
    G = grasp_map(g)
    scale = np.r_[np.ones(3), np.full(3, 1.0 / g.torque_scale[0])]
    np.testing.assert_allclose((G @ r.contact_forces) / scale, -w, atol=1e-6 * max(1.0, np.abs(w).max()))
    f = r.contact_forces.reshape(-1, 3)
    tangential = np.hypot(f[:, 0], f[:, 1])
    assert (tangential <= g.friction[0] * f[:, 2] + 1e-6 * max(1.0, np.abs(f).max())).all()
    if f_max is not None:
        assert (f[:, 2] <= f_max * (1 + 1e-6) + 1e-9).all()
    np.testing.assert_allclose(r.particular + r.internal, r.contact_forces, atol=1e-9)
    np.testing.assert_allclose(r.object_forces, np.einsum("kij,kj->ki", g.frames[0], f), atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(spec=grasp_specs(dims=(3,), k_min=1, k_max=8, models="hard", center_radius=3.0, rho=(0.01, 20.0)))
def test_maps_are_the_general_paths(spec):
    """G about c over rho, G about the conditioned frame, A, G^+ and the canonical null
    basis from the compiled kernel equal the numpy constructions."""
    g = spec.build()
    G, Gc, A, pinv, N = lean_maps(g)
    framed, A_ref = conditioned(g)
    Gc_ref = grasp_map(framed)
    pinv_ref, N_ref = forces._pinv_and_null_space(Gc_ref)
    scale = max(1.0, np.abs(G).max())
    np.testing.assert_allclose(G, grasp_map(g), atol=1e-12 * scale)
    np.testing.assert_allclose(Gc, Gc_ref, atol=1e-12)
    np.testing.assert_allclose(A, A_ref[0], atol=1e-12 * max(1.0, np.abs(A_ref).max()))
    assert N.shape == N_ref.shape
    if pinv_ref.size:
        np.testing.assert_allclose(pinv, pinv_ref, atol=1e-9 * max(1.0, np.abs(pinv_ref).max()))
    # the null bases are the same canonical basis, not merely the same space
    np.testing.assert_allclose(N, N_ref, atol=1e-9)


@pytest.mark.parametrize("objective", ["min_normal_sum", "min_max_normal", "max_margin", "min_norm"])
@pytest.mark.parametrize("k", [2, 3, 4, 6])
def test_answers_match_the_general_path(objective, k):
    rng = np.random.default_rng(100 * k + len(objective))
    f_max = 50.0 if objective == "max_margin" else None
    batch = random_batch(rng, 6, k, 3, "sphere", mu=(0.4, 1.0))
    for i in range(6):
        g = one(batch, i)
        assert g.single and not as_batch(g).single
        w = feasible_load(rng, g) if i % 2 == 0 else rng.normal(size=6) * np.r_[1, 1, 1, 0.05, 0.05, 0.05]
        lean = solvers.optimal_forces(g, w, objective=objective, max_normal_force=f_max)
        general = solvers.optimal_forces(as_batch(g), w, objective=objective, max_normal_force=f_max)[0]
        assert same_verdict(lean.status, general.status)
        if i % 2 == 0:
            assert lean.status == "optimal"
        if lean.status != "optimal":
            continue
        assert lean.objective_value == pytest.approx(general.objective_value, rel=1e-6, abs=1e-7)
        check_answer(g, w, lean, f_max)
        assert lean.residual < 1e-6
        assert np.isnan(lean.torsion_margins).all()
        np.testing.assert_allclose(lean.hand_wrench, general.hand_wrench, atol=1e-6)
        assert lean.internal_coordinates.shape == general.internal_coordinates.shape
        if objective == "min_norm":  # strictly convex: the optimum is unique
            np.testing.assert_allclose(lean.contact_forces, general.contact_forces, atol=1e-6)


def test_the_lean_path_is_the_one_taken(monkeypatch):
    """A single hard-contact grasp goes through single_grasp; a batch, a soft finger, a
    pyramid cone or an environment do not."""
    calls = []
    real = single_grasp.maps

    def spy(*args):
        calls.append(1)
        return real(*args)

    monkeypatch.setattr(single_grasp, "maps", spy)
    rng = np.random.default_rng(3)
    g = one(random_batch(rng, 1, 3, 3, "sphere"))
    w = np.r_[0, 0, -1.0, 0, 0, 0]
    solvers.optimal_forces(g, w)
    assert len(calls) == 1
    solvers.optimal_forces(as_batch(g), w)
    solvers.optimal_forces(g, w, cone="inscribed")
    solvers.optimal_forces(g, w, environment=([[0, 0, -2.0]], [[0, 0, 1.0]]))
    soft = one(random_batch(rng, 1, 3, 3, "sphere", models=("hard", "soft", "hard")))
    solvers.optimal_forces(soft, w)
    assert len(calls) == 1


def test_an_unbalanceable_load_is_infeasible_with_the_same_certificate():
    """Two fingers cannot resist a torque about the line through them: infeasible, and the
    certificate (a wrench direction no contact force reaches) is the general path's."""
    g = solvers.make_grasp([[0.03, 0, 0], [-0.03, 0, 0]], [[-1.0, 0, 0], [1.0, 0, 0]], friction=0.5,
                           model="hard")
    w = np.r_[0, 0, 0, 0.2, 0, 0]
    lean = solvers.optimal_forces(g, w)
    general = solvers.optimal_forces(as_batch(g), w)[0]
    assert lean.status == general.status == "infeasible"
    assert lean.contact_forces is None
    np.testing.assert_allclose(lean.certificate, general.certificate, atol=1e-9)
    assert lean.certificate @ w > 0
    # with a force limit the load is still infeasible (no certificate is promised then)
    assert solvers.optimal_forces(g, w, max_normal_force=10.0).status == "infeasible"


def test_a_force_limit_that_binds_makes_the_load_infeasible():
    """Two opposed fingers with mu = 0.5 hold a weight W only with normal forces >= W:
    f_max just above W is feasible, just below is not, on both paths."""
    g = solvers.make_grasp([[0.03, 0, 0], [-0.03, 0, 0]], [[-1.0, 0, 0], [1.0, 0, 0]], friction=0.5,
                           model="hard")
    w = np.r_[0, 0, -2.0, 0, 0, 0]
    for f_max, status in ((2.05, "optimal"), (1.95, "infeasible")):
        lean = solvers.optimal_forces(g, w, max_normal_force=f_max)
        general = solvers.optimal_forces(as_batch(g), w, max_normal_force=f_max)[0]
        assert lean.status == general.status == status
    r = solvers.optimal_forces(g, w, objective="min_normal_sum")
    assert r.objective_value == pytest.approx(4.0, rel=1e-7)  # (W / 2) / mu per finger, two fingers
    np.testing.assert_allclose(r.normal_forces, [2.0, 2.0], rtol=1e-6)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), friction=st.floats(1e-4, 2.0))
def test_any_friction_gives_the_general_answer(seed, friction):
    """Small friction coefficients make the program's rows badly scaled: the lean path then
    hands the problem to the general one (which equilibrates it); either way the answers agree."""
    rng = np.random.default_rng(seed)
    g = one(random_batch(rng, 1, 4, 3, "sphere", mu=(friction, friction)))
    w = rng.normal(size=6) * 0.1
    lean = solvers.optimal_forces(g, w)
    general = solvers.optimal_forces(as_batch(g), w)[0]
    assert same_verdict(lean.status, general.status)
    if lean.status == "optimal":
        assert lean.objective_value == pytest.approx(general.objective_value, rel=1e-5, abs=1e-6)
        check_answer(g, w, lean)


def test_a_stream_of_grasps_reuses_one_solver_and_does_not_depend_on_its_past():
    """The same grasp solved before and after others of its structure gives the same answer."""
    rng = np.random.default_rng(11)
    batch = random_batch(rng, 8, 4, 3, "sphere")
    w = np.r_[0.1, -0.2, -1.0, 0.01, 0.0, 0.02]
    first = solvers.optimal_forces(one(batch, 0), w)
    for i in range(1, 8):
        solvers.optimal_forces(one(batch, i), w)
    again = solvers.optimal_forces(one(batch, 0), w)
    assert first.status == again.status
    if first.status == "optimal":
        np.testing.assert_array_equal(first.contact_forces, again.contact_forces)


def test_the_conditioned_load_drops_only_rounding():
    """A load outside range(G) by more than rounding is kept as it is (and stays infeasible);
    one out by a rounding-sized sliver is projected onto range(G)."""
    g = solvers.make_grasp([[0.03, 0, 0], [-0.03, 0, 0]], [[-1.0, 0, 0], [1.0, 0, 0]], friction=0.5,
                           model="hard", center=[2e6, -1e6, 3e5], torque_scale=0.05)
    G, Gc, A, pinv, N = lean_maps(g)
    ws = np.r_[0, 0, -1.0, 0, 0, 0] * np.r_[1, 1, 1, np.full(3, 20.0)]
    ws[3:] = np.cross(-g.center[0], ws[:3]) * 20.0  # the weight through the origin, about c over rho
    b = forces.conditioned_load(A, ws, Gc, pinv)
    np.testing.assert_allclose(Gc @ (pinv @ b), b, atol=1e-15)
    ws_far = ws + np.r_[0, 0, 0, 1e-3, 0, 0]  # a real torque about the fingers' line
    np.testing.assert_array_equal(forces.conditioned_load(A, ws_far, Gc, pinv), A @ ws_far)


@settings(max_examples=60, deadline=None)
@given(spec=grasp_specs(dims=(3,), k_min=1, k_max=8, models="hard", center_radius=3.0, rho=(0.01, 20.0)),
       m=st.sampled_from([3, 4, 8, 16]), pyramid=st.sampled_from(["inscribed", "circumscribed"]))
def test_framed_wrenches_are_the_general_paths(spec, m, pyramid):
    """The compiled wrenches about the conditioned frame, A and the rank screen equal
    framed_wrenches and numerical_rank."""
    g = spec.build()
    c, s = _unit_circle(m, pyramid)
    W, A, rank = single_grasp.framed_hard_wrenches(g.positions[0], g.frames[0], g.friction[0], g.center[0],
                                                   float(g.torque_scale[0]), c, s)
    W_ref, A_ref = framed_wrenches(g, m, pyramid)
    np.testing.assert_allclose(W, W_ref[0], atol=1e-13)
    np.testing.assert_allclose(A, A_ref[0], atol=1e-12 * max(1.0, np.abs(A_ref).max()))
    assert rank == solvers.numerical_rank(W_ref[0])


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), k=st.integers(2, 10), rank=st.integers(0, 6),
       log_scale=st.floats(-8, 8))
def test_jacobi_svd_is_lapacks(seed, k, rank, log_scale):
    """svd_wide (one-sided Jacobi) of a 6 x 3k matrix, of full rank or of rank r < 6:
    the singular values of LAPACK's SVD to rounding, the same numerical rank, U
    orthogonal, V's columns of nonzero singular values orthonormal, and U S V^T = M."""
    rng = np.random.default_rng(seed)
    n = 3 * k
    M = rng.normal(size=(6, n)) if rank == 6 else rng.normal(size=(6, rank)) @ rng.normal(size=(rank, n))
    M *= np.exp(log_scale)
    U, s, V = single_grasp.svd_wide(M)
    s_ref = np.linalg.svd(M, compute_uv=False)
    top = max(s_ref[0], 1e-300)
    np.testing.assert_allclose(s, s_ref, rtol=0, atol=1e-13 * top)
    assert (s > 1e-9 * max(s[0], 1e-300)).sum() == (s_ref > 1e-9 * top).sum() == rank
    np.testing.assert_allclose(U.T @ U, np.eye(6), atol=1e-13)
    np.testing.assert_allclose(V[:, :rank].T @ V[:, :rank], np.eye(rank), atol=1e-13)
    np.testing.assert_allclose(U @ np.diag(s) @ V.T, M, atol=1e-13 * top)


@settings(max_examples=150, deadline=None)
@given(spec=grasp_specs(dims=(3,), k_min=2, k_max=8, models="hard", center_radius=1.0),
       m=st.sampled_from([3, 4, 8]), flip=st.integers(0, 5))
def test_separated_is_certainly_not_closed(spec, m, flip):
    """The compiled separation tests decide as certainly_not_closed's (rank aside), on
    wrench sets closed or not, and on ones made separable along an axis (|row ``flip``|)."""
    from graspq.solvers.quality import certainly_not_closed

    W = framed_wrenches(spec.build(), m)[0][0]
    for V in (W, W * np.where(np.arange(6) == flip, 0, 1)[:, None] + np.abs(W) * (np.arange(6) == flip)[:, None]):
        if solvers.numerical_rank(V) < 6:
            continue
        assert single_grasp.separated(np.ascontiguousarray(V)) == bool(certainly_not_closed(V[None])[0])


@settings(max_examples=80, deadline=None)
@given(spec=grasp_specs(dims=(3,), k_min=2, k_max=7, models="hard"), m=st.sampled_from([4, 8]),
       pyramid=st.sampled_from(["inscribed", "circumscribed"]))
def test_epsilon_l1_is_the_general_paths(spec, m, pyramid):
    """epsilon_l1 of a single grasp (compiled wrenches) equals that of the same grasp as a
    batch of one (numpy wrenches), closed or not."""
    g = spec.build()
    single = solvers.epsilon_l1(g, m, pyramid)
    batched = solvers.epsilon_l1(as_batch(g), m, pyramid)[0]
    assert np.ndim(single) == 0
    assert (single > 0) == (batched > 0)
    assert single == pytest.approx(batched, rel=1e-9, abs=1e-12)


def test_two_fingers_are_never_closed_and_four_can_be():
    """Two point contacts with friction cannot resist the torque about their line
    (rank 5): epsilon 0 from the rank screen; a regular tetrahedron's four contacts with
    mu = 0.5 are force closed."""
    g = solvers.make_grasp([[0.03, 0, 0], [-0.03, 0, 0]], [[-1.0, 0, 0], [1.0, 0, 0]], friction=1.0)
    assert solvers.epsilon_l1(g) == 0.0
    v = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float) / np.sqrt(3)
    t = solvers.make_grasp(0.05 * v, -v, friction=0.5)
    e = solvers.epsilon_l1(t)
    assert e > 0
    assert e == pytest.approx(solvers.epsilon_l1(as_batch(t))[0], rel=1e-12)
    with pytest.raises(InvalidInput) as e:  # validated as on the general path
        solvers.epsilon_l1(t, 2)
    assert e.value.field == "m"
