"""Property tests of the grasp-analysis core: invariances, scaling laws, monotonicity,
soft-finger facts, certificates and optimal contact forces.

Every test states a mathematical fact that holds for the exact answers; tolerances
only absorb floating point and solver accuracy (qhull ~1e-12, simplex ~1e-10,
interior point ~1e-8 on these well-scaled problems).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from graspq import solvers
from graspq.solvers.cones import cone_support_min
from graspq.solvers.exact_cone import exact_cone_epsilon

from conftest import (
    GraspSpec,
    grasp_specs,
    random_batch,
    rotations,
    tangent_frames,
    vectors,
    wrench_scale,
)

EPS_TOL = 1e-9  # hull-based quantities (qhull)
LP_TOL = 1e-7  # simplex margins
IPM_TOL = 1e-6  # interior-point margins / objectives


def singular_values(grasp):
    return np.linalg.svd(solvers.grasp_map(grasp), compute_uv=False)


def rotate_tangents(spec: GraspSpec, R: np.ndarray):
    """The original grasp and the moved one with every contact frame rotated along."""
    g0 = spec.build()
    return g0, tangent_frames(g0) @ R.T


# ----------------------------------------------------------------- rigid motions


@settings(max_examples=60)
@given(spec=grasp_specs(k_min=2, k_max=5), data=st.data())
def test_rigid_motion_invariance(spec, data):
    d = spec.dim
    R = data.draw(rotations(d), label="R")
    t = data.draw(vectors(d), label="t")
    g0, tangents = rotate_tangents(spec, R)
    moved = spec.moved(R, t)
    g1 = moved.build(tangents=tangents)
    # the frames are carried along: R_oc' = R R_oc
    np.testing.assert_allclose(g1.frames[0], R @ g0.frames[0], atol=1e-12)

    # grasp map singular values, with and without carried tangents
    s0 = singular_values(g0)
    np.testing.assert_allclose(singular_values(g1), s0, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(singular_values(moved.build()), s0, rtol=1e-9, atol=1e-9)

    # epsilon (inscribed and circumscribed pyramids) with the pyramids rotated along
    for pyramid in ("inscribed", "circumscribed"):
        e0 = solvers.epsilon_l1(g0, m=8, pyramid=pyramid)
        e1 = solvers.epsilon_l1(g1, m=8, pyramid=pyramid)
        assert e1 == pytest.approx(e0, rel=1e-9, abs=EPS_TOL), pyramid

    # linearised force closure and form closure: same LP up to an orthogonal map
    for test in (lambda g: solvers.force_closure_linear(g, m=8), solvers.form_closure):
        r0, r1 = test(g0), test(g1)
        assert r0.rank == r1.rank
        assert r1.margin == pytest.approx(r0.margin, abs=LP_TOL)
        if r0.margin > 1e-6 or r0.rank < g0.wrench_dim:
            assert bool(r0.closed) == bool(r1.closed)

    # exact cones are symmetric about n: invariant even with the default tangents
    x0 = solvers.force_closure_exact(g0)
    x1 = solvers.force_closure_exact(moved.build())
    assert x0.rank == x1.rank
    assert x1.margin == pytest.approx(x0.margin, abs=IPM_TOL)
    if x0.margin > 1e-5 or x0.rank < g0.wrench_dim:
        assert bool(x0.closed) == bool(x1.closed)


@settings(max_examples=25)
@given(spec=grasp_specs(k_min=2, k_max=3, models=("hard", "frictionless")), data=st.data())
def test_rigid_motion_invariance_linf(spec, data):
    d = spec.dim
    R = data.draw(rotations(d), label="R")
    t = data.draw(vectors(d), label="t")
    g0, tangents = rotate_tangents(spec, R)
    g1 = spec.moved(R, t).build(tangents=tangents)
    e0 = solvers.epsilon_linf(g0, m=4)
    e1 = solvers.epsilon_linf(g1, m=4)
    assert e1 == pytest.approx(e0, rel=1e-9, abs=EPS_TOL)


# ------------------------------------------------------------------ rho scaling


@settings(max_examples=40)
@given(spec=grasp_specs(k_min=2, k_max=5), s=st.floats(0.05, 20.0))
def test_scaling_geometry_and_rho_together_leaves_quality_unchanged(spec, s):
    g0, g1 = spec.build(), spec.scaled(s).build()
    # every column is unchanged except the soft fingers' torsion tau_n [N m], whose
    # torque column n / rho scales by 1 / s (tau_n itself scales with gamma, by s)
    sizes = {"frictionless": 1, "hard": spec.dim, "soft": 4}
    column_scale = np.concatenate([[1.0] * 3 + [1.0 / s] if m == "soft" else [1.0] * sizes[m]
                                   for m in spec.models])
    np.testing.assert_allclose(solvers.grasp_map(g1), solvers.grasp_map(g0) * column_scale,
                               rtol=1e-12, atol=1e-12)
    e0, e1 = solvers.epsilon_l1(g0), solvers.epsilon_l1(g1)
    assert e1 == pytest.approx(e0, rel=1e-9, abs=EPS_TOL)
    l0, l1 = solvers.force_closure_linear(g0), solvers.force_closure_linear(g1)
    assert l1.margin == pytest.approx(l0.margin, abs=LP_TOL)
    x0, x1 = solvers.force_closure_exact(g0), solvers.force_closure_exact(g1)
    if "soft" not in spec.models:
        assert x1.margin == pytest.approx(x0.margin, abs=IPM_TOL)
    else:
        # the documented torsion margin gamma f_n - |tau_n| is in N m (not divided by
        # rho), so only its sign, i.e. closure, is unit-free
        assert x1.margin >= 0
    if x0.margin > 1e-5:
        assert x1.closed


@given(spec=grasp_specs(k_min=1, k_max=5), rho=st.floats(0.01, 100.0))
def test_torque_rows_scale_as_one_over_rho(spec, rho):
    f = spec.dim  # number of force rows
    G1 = solvers.grasp_map(spec.build(torque_scale=1.0))
    Gr = solvers.grasp_map(spec.build(torque_scale=rho))
    np.testing.assert_allclose(Gr[:f], G1[:f], rtol=0, atol=0)
    # entries that cancel to round-off (about 1e-16 of the largest) are compared absolutely
    np.testing.assert_allclose(Gr[f:], G1[f:] / rho, rtol=1e-13, atol=1e-14 * np.abs(G1).max() / rho)
    W1 = solvers.primitive_wrenches(spec.build(torque_scale=1.0))
    Wr = solvers.primitive_wrenches(spec.build(torque_scale=rho))
    np.testing.assert_allclose(Wr[:f], W1[:f], rtol=0, atol=0)
    np.testing.assert_allclose(Wr[f:], W1[f:] / rho, rtol=1e-13, atol=1e-14 * np.abs(W1).max() / rho)


# ------------------------------------------------------------------ monotonicity


@settings(max_examples=40)
@given(spec=grasp_specs(k_min=2, k_max=5, kinds=("sphere", "box")),
       factor=st.floats(1.0, 3.0), data=st.data())
def test_epsilon_and_closure_non_decreasing_in_friction(spec, factor, data):
    bump = data.draw(hnp.arrays(np.float64, spec.k, elements=st.floats(0.0, 1.0)), label="bump")
    mu1 = spec.friction
    mu2 = mu1 * (1.0 + (factor - 1.0) * bump)  # every mu_i grows (some may stay)
    g1, g2 = spec.build(friction=mu1), spec.build(friction=mu2)
    for pyramid in ("inscribed", "circumscribed"):
        e1 = solvers.epsilon_l1(g1, pyramid=pyramid)
        e2 = solvers.epsilon_l1(g2, pyramid=pyramid)
        assert e2 >= e1 - EPS_TOL
    x1, x2 = solvers.force_closure_exact(g1), solvers.force_closure_exact(g2)
    assert x2.margin >= x1.margin - IPM_TOL
    l1, l2 = solvers.force_closure_linear(g1), solvers.force_closure_linear(g2)
    if l1.closed:
        assert l2.closed


@settings(max_examples=30)
@given(spec=grasp_specs(dims=(3,), k_min=2, k_max=4, kinds=("sphere", "box")),
       m=st.sampled_from([4, 8]))
def test_inscribed_epsilon_increases_with_edges_and_stays_below_circumscribed(spec, m):
    g = spec.build()
    ins = [float(solvers.epsilon_l1(g, m=j, pyramid="inscribed")) for j in (m, 2 * m, 4 * m)]
    circ = [float(solvers.epsilon_l1(g, m=j, pyramid="circumscribed")) for j in (m, 2 * m, 4 * m)]
    # the m-edge angles 2 pi j / m are among the 2m-edge ones: the pyramids nest
    assert ins[0] <= ins[1] + EPS_TOL
    assert ins[1] <= ins[2] + EPS_TOL
    # every inscribed pyramid lies in the exact cone, which lies in every circumscribed one
    assert max(ins) <= min(circ) + EPS_TOL


@settings(max_examples=20)
@given(spec=grasp_specs(dims=(2, 3), k_min=2, k_max=4, kinds=("sphere", "box")),
       rel_gap=st.sampled_from([0.005, 0.01, 0.05, 0.2]))
def test_exact_cone_epsilon_brackets(spec, rel_gap):
    g = spec.build()
    b = exact_cone_epsilon(g, rel_gap=rel_gap, m0=8, m_max=64)
    assert b.lower <= b.upper + EPS_TOL
    assert b.lower >= float(solvers.epsilon_l1(g, m=8, pyramid="inscribed")) - EPS_TOL
    if b.converged:
        assert b.upper - b.lower <= rel_gap * b.upper + 1e-12
    # an independent bracket: the exact cones lie between the 64-edge pyramids (0.1 % apart)
    assert b.lower <= float(solvers.epsilon_l1(g, m=64, pyramid="circumscribed")) + EPS_TOL
    assert b.upper >= float(solvers.epsilon_l1(g, m=64, pyramid="inscribed")) - EPS_TOL
    m = int(b.edges)
    if b.lower == 0 or g.dim == 2:  # bracketed by the pyramids themselves at m
        assert b.lower == pytest.approx(float(solvers.epsilon_l1(g, m=m, pyramid="inscribed")), abs=1e-12)
        assert b.upper == pytest.approx(float(solvers.epsilon_l1(g, m=m, pyramid="circumscribed")), abs=1e-12)
    # the exact cones sit between the pyramids, so exact force closure agrees with the bracket
    x = solvers.force_closure_exact(g)
    if b.lower > 1e-6:
        assert x.closed
    if x.margin > 1e-6:
        assert b.upper > 0


def closure_nesting_violations(grasp):
    """Grasps where closure with the inscribed pyramid / exact cone / circumscribed
    pyramid fails to nest (inscribed => exact => circumscribed); in the plane all three
    cones are the same two-edge cone, so all three answers must agree."""
    ins = solvers.force_closure_linear(grasp, m=8, pyramid="inscribed")
    exact = solvers.force_closure_exact(grasp)
    circ = solvers.force_closure_linear(grasp, m=8, pyramid="circumscribed")
    bad = (ins.closed & ~exact.closed) | (exact.closed & ~circ.closed)
    if grasp.dim == 2:
        bad |= (ins.closed != exact.closed) | (circ.closed != exact.closed)
    return np.nonzero(np.atleast_1d(bad))[0], exact, ins


@pytest.mark.parametrize("dim,k,kind", [(2, 2, "box"), (2, 3, "sphere"), (2, 3, "free"),
                                        (3, 3, "free"), (3, 4, "sphere"), (3, 5, "box")])
def test_closure_answers_nest_across_cone_models(dim, k, kind):
    rng = np.random.default_rng(1000 + 10 * dim + k)
    g = random_batch(rng, 150, k, dim, kind, "hard")
    bad, exact, ins = closure_nesting_violations(g)
    detail = [(int(i), float(exact.margin[i]), float(ins.margin[i])) for i in bad[:5]]
    assert bad.size == 0, f"{bad.size} grasps (index, exact margin, linear margin): {detail}"


CORNER_GRASPS = {
    "off-centre": dict(positions=[[1.0, -0.15], [0.65, 1.0]], normals=[[-1.0, 0.0], [0.0, -1.0]],
                       friction=[0.875, 0.64], center=[0.11, 0.02], torque_scale=1.82),
    "symmetric": dict(positions=[[1.0, 0.0], [0.0, 1.0]], normals=[[-1.0, 0.0], [0.0, -1.0]],
                      friction=0.5),
}


@pytest.mark.parametrize("backend", ["clarabel", "cvxpy"])
@pytest.mark.parametrize("which", sorted(CORNER_GRASPS))
def test_exact_closure_of_two_fingers_at_a_square_corner(which, backend):
    """Two contacts on adjacent faces x = 1 and y = 1 of a square: d = (-1, -1, 0)/sqrt2
    has d . w >= 0 for every contact wrench (nothing pushes the object towards the
    corner), so the grasp is not force closed: the true closure margin is exactly 0."""
    g = solvers.make_grasp(**CORNER_GRASPS[which])
    W = solvers.primitive_wrenches(g)
    d = np.array([-1.0, -1.0, 0.0]) / np.sqrt(2)
    assert (d @ W).min() >= 0  # the unresisted direction, checked by hand
    assert cone_support_min(0, g, solvers.grasp_map(g), d).min() >= 0
    assert not solvers.force_closure_linear(g).closed
    r = solvers.force_closure_exact(g, backend=backend)
    assert not r.closed, f"closed with margin {float(r.margin):.3g} (tol 1e-9)"


# ------------------------------------------------------------------ soft fingers


@settings(max_examples=30)
@given(spec=grasp_specs(dims=(3,), k_min=2, k_max=4, kinds=("sphere", "box"),
                        models=("hard", "frictionless")),
       gamma=st.floats(0.005, 0.1), data=st.data())
def test_torsion_only_helps(spec, gamma, data):
    hard_idx = [i for i, m in enumerate(spec.models) if m == "hard"]
    assume(hard_idx)
    which = data.draw(st.lists(st.sampled_from(hard_idx), min_size=1, unique=True), label="soft")
    soft_models = tuple("soft" if i in which else m for i, m in enumerate(spec.models))
    hard = spec.build()
    soft = spec.with_models(soft_models, gamma).build(tangents=tangent_frames(hard))
    assert solvers.epsilon_l1(soft) >= solvers.epsilon_l1(hard) - EPS_TOL
    if solvers.force_closure_exact(hard).margin > 1e-6:
        assert solvers.force_closure_exact(soft).closed
    if solvers.force_closure_linear(hard).closed:
        assert solvers.force_closure_linear(soft).closed


cube_faces = st.integers(0, 5)


def face_frame(face: int):
    """Outward unit normal of cube face ``face`` and two in-face axes."""
    axis, sign = face % 3, (1.0 if face < 3 else -1.0)
    e = np.eye(3)
    return sign * e[axis], e[(axis + 1) % 3], e[(axis + 2) % 3]


@given(face=cube_faces, uv=hnp.arrays(np.float64, (2, 2), elements=st.floats(-1, 1)),
       mu=st.floats(0.05, 1.5), gamma=st.floats(0.001, 0.2), R=rotations(3))
def test_two_soft_fingers_on_one_face_are_not_closed(face, uv, mu, gamma, R):
    out, a, b = face_frame(face)
    p = np.array([out + u * a + v * b for u, v in uv]) @ R.T
    n = np.array([-out, -out]) @ R.T
    g = solvers.make_grasp(p, n, mu, gamma, "soft")
    assert not solvers.force_closure_exact(g).closed
    assert not solvers.force_closure_linear(g).closed
    assert solvers.epsilon_l1(g) == 0.0


@given(face=st.integers(0, 2), uv=hnp.arrays(np.float64, 2, elements=st.floats(-0.9, 0.9)),
       mu=st.floats(0.05, 1.5), gamma=st.floats(0.001, 0.2), R=rotations(3),
       t=vectors(3), rho=st.floats(0.2, 5.0))
def test_two_antipodal_soft_fingers_are_closed(face, uv, mu, gamma, R, t, rho):
    out, a, b = face_frame(face)
    q = uv[0] * a + uv[1] * b
    p = np.array([q + out, q - out]) @ R.T + t
    n = np.array([-out, out]) @ R.T
    g = solvers.make_grasp(p, n, mu, gamma, "soft", center=t, torque_scale=rho)
    exact = solvers.force_closure_exact(g)
    assert exact.rank == 6
    assert exact.closed and exact.margin > 1e-6
    assert solvers.force_closure_linear(g).closed
    assert solvers.epsilon_l1(g) > 0
    # the same two fingers without torsion can't resist a moment about their axis
    hard = solvers.make_grasp(p, n, mu, 0.0, "hard", center=t, torque_scale=rho)
    assert solvers.force_closure_exact(hard).rank == 5
    assert not solvers.force_closure_exact(hard).closed


@given(spec=grasp_specs(dims=(3,), k_min=2, k_max=2, models="hard", mu=(0.0, 3.0)))
def test_two_hard_contacts_in_3d_are_never_closed(spec):
    g = spec.build()
    assert solvers.numerical_rank(solvers.grasp_map(g)) <= 5
    exact = solvers.force_closure_exact(g)
    assert exact.rank <= 5 and not exact.closed
    lin = solvers.force_closure_linear(g)
    assert lin.rank <= 5 and not lin.closed
    assert solvers.epsilon_l1(g) == 0.0
    assert solvers.epsilon_linf(g, m=4) == 0.0


# ------------------------------------------------------------------ certificates


def check_linear_certificate(result, W):
    if result.closed:
        assert np.isnan(result.certificate).all()
        return
    d = result.certificate
    if not np.isfinite(d).all():
        return
    assert np.linalg.norm(d) == pytest.approx(1.0, abs=1e-9)
    assert (d @ W).min() >= -1e-7


@settings(max_examples=80)
@given(spec=grasp_specs(k_min=1, k_max=6), m=st.sampled_from([3, 4, 8]))
def test_linear_closure_certificates(spec, m):
    g = spec.build()
    for pyramid in ("inscribed", "circumscribed"):
        check_linear_certificate(solvers.force_closure_linear(g, m=m, pyramid=pyramid),
                                 solvers.primitive_wrenches(g, m, pyramid))


@settings(max_examples=60)
@given(spec=grasp_specs(k_min=3, k_max=9, kinds=("box", "free")))
def test_form_closure_certificates(spec):
    g = spec.build()
    check_linear_certificate(solvers.form_closure(g), solvers.frictionless_wrenches(g))


@settings(max_examples=80)
@given(spec=grasp_specs(k_min=1, k_max=6))
def test_exact_closure_certificates(spec):
    g = spec.build()
    r = solvers.force_closure_exact(g)
    if r.closed:
        assert np.isnan(r.certificate).all()
        return
    d = r.certificate
    if not np.isfinite(d).all():
        return
    assert np.linalg.norm(d) == pytest.approx(1.0, abs=1e-9)
    G = solvers.grasp_map(g)
    assert cone_support_min(0, g, G, d).min() >= -1e-6


# ------------------------------------------------------------------ optimal forces


def object_wrench_si(grasp, res):
    """sum_i [F_i; (p_i - c) x F_i + tau_n,i n_i] from the reported object-frame forces."""
    d = grasp.dim
    c = grasp.center[0]
    F = res.object_forces
    rel = grasp.positions[0] - c
    force = F.sum(axis=0)
    if d == 2:
        torque = np.array([np.sum(rel[:, 0] * F[:, 1] - rel[:, 1] * F[:, 0])])
    else:
        torque = np.cross(rel, F).sum(axis=0)
        for i, model in enumerate(grasp.models):
            if model is solvers.ContactModel.SOFT:
                torque = torque + res.per_contact[i][3] * grasp.normals[0, i]
    return np.r_[force, torque]


def check_force_result(grasp, w, res):
    G = solvers.grasp_map(grasp)
    scale = wrench_scale(grasp)
    wn = np.linalg.norm(w) + 1.0
    assert res.status == "optimal", res.detail
    assert res.residual < 1e-6 * wn
    # slip margins are cone slacks divided by mu (torsion: by gamma / rho), so the
    # solver's absolute accuracy on the cones grows by those factors
    mu = grasp.friction[0]
    soft = np.array([m is solvers.ContactModel.SOFT for m in grasp.models])
    gamma_rel = np.where(soft, grasp.torsion[0] / grasp.torque_scale[0], np.inf)
    cone_scale = min(mu[mu > 0].min(initial=1.0), gamma_rel.min(initial=1.0), 1.0)
    assert res.friction_margins.min() >= -1e-6 * wn / cone_scale
    tm = res.torsion_margins[np.isfinite(res.torsion_margins)]
    assert tm.size == 0 or tm.min() >= -1e-6 * wn / cone_scale
    assert res.normal_forces.min() >= -1e-6 * wn  # contacts push, never pull
    f = res.contact_forces
    np.testing.assert_allclose(np.concatenate(res.per_contact), f, atol=0)
    np.testing.assert_allclose(res.particular + res.internal, f, atol=1e-12)
    np.testing.assert_allclose(G @ res.internal, 0.0, atol=1e-6 * wn)
    np.testing.assert_allclose(G @ res.particular, -w * scale, atol=1e-9 * wn)
    np.testing.assert_allclose(G @ f, -w * scale, atol=1e-6 * wn)
    # balance in SI units: the object-frame forces (and torques) cancel w
    np.testing.assert_allclose(res.object_forces.sum(axis=0), -w[:grasp.dim], atol=1e-6 * wn)
    np.testing.assert_allclose(object_wrench_si(grasp, res), -w, atol=1e-6 * wn)


robust_specs = grasp_specs(k_min=3, k_max=5, kinds=("sphere",), mu=(0.4, 1.0))


@settings(max_examples=40)
@given(spec=robust_specs, w=hnp.arrays(np.float64, 6, elements=st.floats(-2, 2)))
def test_optimal_forces_balance_and_stay_in_the_cones(spec, w):
    g = spec.build()
    assume(solvers.force_closure_exact(g).margin > 1e-4)
    w = w[: g.wrench_dim]
    mns = solvers.optimal_forces(g, w, "min_normal_sum")
    mmn = solvers.optimal_forces(g, w, "min_max_normal")
    check_force_result(g, w, mns)
    check_force_result(g, w, mmn)
    assert mns.objective_value == pytest.approx(mns.normal_forces.sum(), rel=1e-6, abs=1e-6)
    assert mmn.objective_value == pytest.approx(mmn.normal_forces.max(), rel=1e-6, abs=1e-6)
    # each optimum is no worse than the other on its own objective
    tol = 1e-6 * (1.0 + mns.normal_forces.sum())
    assert mmn.normal_forces.max() <= mns.normal_forces.max() + tol
    assert mns.normal_forces.sum() <= mmn.normal_forces.sum() + tol
    # the most robust force within f_n <= f_max: all margins at least the optimum
    f_max = 2.0 * mmn.normal_forces.max() + 1.0  # feasible: mmn's forces satisfy it
    mm = solvers.optimal_forces(g, w, "max_margin", max_normal_force=f_max)
    check_force_result(g, w, mm)
    margin = mm.objective_value  # the smallest slip margin
    assert margin >= -1e-9
    assert mm.friction_margins.min() >= margin - tol
    assert mm.normal_forces.max() <= f_max + tol
    # the linear cones: the inscribed pyramid lies in the exact cone. It resists every
    # wrench when the grasp is closed with the pyramids too (not implied by exact closure)
    lin = solvers.optimal_forces(g, w, "min_normal_sum", cone="inscribed")
    if solvers.force_closure_linear(g).closed:
        check_force_result(g, w, lin)
        assert lin.objective_value >= mns.objective_value - tol
    else:
        assert lin.status in ("optimal", "infeasible")


@settings(max_examples=30)
@given(spec=grasp_specs(k_min=1, k_max=4, kinds=("free", "box")))
def test_unresisted_wrench_is_reported_infeasible_with_a_certificate(spec):
    """If closure fails with certificate d (scaled wrench coordinates), the external
    wrench w with scaled coordinates d cannot be balanced: G f = -d would need
    d . (G f) = -1 < 0."""
    g = spec.build()
    r = solvers.force_closure_exact(g)
    assume(not r.closed and np.isfinite(r.certificate).all())
    scale = wrench_scale(g)
    w = r.certificate / scale  # SI wrench whose scaled form is d
    res = solvers.optimal_forces(g, w, "min_normal_sum")
    assert res.status == "infeasible"
    c = res.certificate
    assert c is not None
    assert c @ w > 0
    G = solvers.grasp_map(g)
    # c is an SI direction: c . (G_si f) >= 0, i.e. (c / scale) . (G f) >= 0
    assert cone_support_min(0, g, G, c / scale).min() >= -1e-6 * np.abs(c / scale).max()


@pytest.mark.parametrize("backend", ["auto", "cvxpy"])
@pytest.mark.parametrize("cone", ["exact", "inscribed"])
def test_single_contact_cannot_pull(backend, cone):
    """A contact at z = -1 with inward normal +z pushes the object up (+z) only, so it
    cannot balance an external force +z (that would need G f = -w, a downward push)."""
    g = solvers.make_grasp([[0.0, 0.0, -1.0]], [[0.0, 0.0, 1.0]], friction=0.5)
    w = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    res = solvers.optimal_forces(g, w, "min_normal_sum", cone=cone, backend=backend)
    assert res.status == "infeasible"
    if cone == "exact" and backend == "auto":
        d = res.certificate
        assert d is not None and d @ w > 0
        assert cone_support_min(0, g, solvers.grasp_map(g), d).min() >= -1e-9
    ok = solvers.optimal_forces(g, -w, "min_normal_sum", cone=cone, backend=backend)
    assert ok.status == "optimal"
    np.testing.assert_allclose(ok.normal_forces, [1.0], atol=1e-6)


HISTORY_SCRIPT = """
from graspq import solvers as S
A = S.make_grasp([[0.0, 0.0]], [[0.0, 1.0]], friction=0.5)
B = S.make_grasp([[0.45850135, 0.45850135]], [[0.0, -1.0]], friction=0.3, torque_scale=0.5)
wB = [0.5599618, -0.5599618, 0.30532178]
if {first_a}:
    S.optimal_forces(A, [0.0, -1.0, 0.0])
print(S.optimal_forces(B, wB).status)
"""


def test_optimal_forces_do_not_depend_on_earlier_solves():
    """The same problem must get the same answer whatever was solved before it in the
    process. B: one planar contact pushing -y; wB has scaled coordinates equal to the
    closure certificate of B, so it is infeasible. Each order runs in a fresh process."""
    import subprocess
    import sys

    answers = {}
    for first_a in (False, True):
        out = subprocess.run([sys.executable, "-c", HISTORY_SCRIPT.format(first_a=first_a)],
                             capture_output=True, text=True, timeout=120, check=True)
        answers["after A" if first_a else "fresh"] = out.stdout.strip().splitlines()[-1]
    assert answers == {"fresh": "infeasible", "after A": "infeasible"}


@pytest.mark.parametrize("backend", ["auto", "cvxpy"])
@pytest.mark.parametrize("cone", ["exact", "inscribed"])
def test_zero_friction_hard_contact_cannot_pull(backend, cone):
    """mu = 0 is a legal friction coefficient (make_grasp accepts it): the cone is the
    ray f_t = 0, f_n >= 0, the same as a frictionless contact. Pulling is impossible."""
    p, n = [[0.0, 0.0, -1.0]], [[0.0, 0.0, 1.0]]
    w = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])  # needs f_n = -1
    frictionless = solvers.optimal_forces(solvers.make_grasp(p, n, model="frictionless"), w,
                                          cone=cone, backend=backend)
    assert frictionless.status == "infeasible"
    res = solvers.optimal_forces(solvers.make_grasp(p, n, friction=0.0), w, cone=cone,
                                 backend=backend)
    assert res.status == "infeasible", (
        f"status {res.status}, contact force {res.contact_forces} (f_n < 0: pulling)")


FORM_CLOSED_SQUARE = dict(positions=[[-1.0, 0.5], [1.0, -0.5], [0.5, -1.0], [-0.5, 1.0]],
                          normals=[[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])


def test_zero_friction_hard_contacts_close_like_frictionless_ones():
    """A form-closed square: with mu = 0 every hard contact can apply exactly what a
    frictionless one can, so every closure test must agree with form closure (the
    exact test reports 'not closed' only at mu = 0, 'closed' for any mu > 0)."""
    hard = solvers.make_grasp(**FORM_CLOSED_SQUARE, friction=0.0, model="hard")
    assert solvers.form_closure(hard).closed
    assert solvers.force_closure_linear(hard).closed
    assert solvers.epsilon_l1(hard) > 0
    assert solvers.force_closure_exact(solvers.make_grasp(**FORM_CLOSED_SQUARE, friction=1e-3)).closed
    assert solvers.force_closure_exact(hard).closed


@pytest.mark.parametrize("cone", ["exact", "inscribed"])
def test_zero_friction_hard_contacts_force_like_frictionless_ones(cone):
    w = np.array([0.3, -0.2, 0.1])
    ref = solvers.optimal_forces(solvers.make_grasp(**FORM_CLOSED_SQUARE, model="frictionless"),
                                 w, cone=cone)
    assert ref.status == "optimal"
    assert ref.objective_value == pytest.approx(0.6, abs=1e-6)
    res = solvers.optimal_forces(solvers.make_grasp(**FORM_CLOSED_SQUARE, friction=0.0), w,
                                 cone=cone)
    assert res.status == "optimal", res.status
    assert res.normal_forces.min() >= -1e-7, f"pulling normal forces {res.normal_forces}"
    assert res.objective_value == pytest.approx(ref.objective_value, abs=1e-6)


@pytest.mark.parametrize("model", ["hard", "soft"])
def test_exact_cone_bracket_is_refined_from_the_inscribed_pyramid(model):
    # grasps closed by the 8-pyramids: the bracket is refined there (no doubling of m) to
    # a gap of 0.2 %, and the 128-edge pyramids (0.03 % apart) agree with it
    rng = np.random.default_rng(11)
    p = rng.normal(size=(12, 4, 3))
    p /= np.linalg.norm(p, axis=-1, keepdims=True)
    g = solvers.make_grasp(0.05 * p, -p, friction=0.6, model=model, torsional_friction=0.01)
    g = g.select(np.flatnonzero(solvers.epsilon_l1(g, 8) > 0))
    assert g.batch_size >= 3
    b = exact_cone_epsilon(g, rel_gap=0.002)
    ins8 = solvers.epsilon_l1(g, 8, "inscribed")
    ins128 = solvers.epsilon_l1(g, 128, "inscribed")
    circ128 = solvers.epsilon_l1(g, 128, "circumscribed")
    assert b.converged.all() and (b.edges == 8).all()
    assert (b.upper - b.lower <= 0.002 * b.upper + 1e-15).all()
    assert (b.lower >= ins8 - EPS_TOL).all() and (b.lower > ins8).any()  # the refinement tightens it
    assert (b.lower <= circ128 + EPS_TOL).all() and (b.upper >= ins128 - EPS_TOL).all()
