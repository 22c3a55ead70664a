"""Analytic cases: answers derived by hand, checked against every backend."""

import numpy as np
import pytest

from graspq.solvers import (
    contact_frames,
    epsilon_l1,
    epsilon_linf,
    exact_cone_epsilon,
    force_closure_exact,
    force_closure_linear,
    form_closure,
    grasp_map,
    grasp_matrix_measures,
    make_grasp,
    numerical_rank,
    optimal_forces,
    primitive_wrenches,
    wrench_basis,
    wrench_space_quality,
)
from graspq.solvers.cones import cone_support_min
from graspq.solvers.quality import ball_volume

CUBE_FACES = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1.0]])


def planar_box(r=1.0, mu=0.5, rho=1.0):
    """Murray, Li and Sastry's planar box: two frictional contacts at (-r, 0) and (r, 0)."""
    return make_grasp([[-r, 0.0], [r, 0.0]], [[1.0, 0.0], [-1.0, 0.0]], friction=mu, torque_scale=rho)


def equator_grasp(mu=0.5, r=1.0):
    theta = np.deg2rad([0.0, 120.0, 240.0])
    p = r * np.stack([np.cos(theta), np.sin(theta), np.zeros(3)], axis=1)
    return make_grasp(p, -p / r, friction=mu, torque_scale=r)


# --- grasp map ---------------------------------------------------------------

@pytest.mark.parametrize("r", [0.5, 1.0, 2.0])
def test_planar_box_grasp_map_is_the_lecture_notes_one(r):
    # Contact frames: C1 at (-r, 0) with R = [[0, 1], [-1, 0]], C2 at (r, 0) with
    # R = [[0, -1], [1, 0]] (y-axis = inward normal). G_i = [[R_i], [p_i x R_i]].
    expected = np.array([[0, 1, 0, -1], [-1, 0, 1, 0], [r, 0, r, 0]], dtype=float)
    assert np.array_equal(grasp_map(planar_box(r)), expected)
    assert numerical_rank(expected) == 3


def test_planar_frames_are_the_lecture_notes_frames():
    R = contact_frames(np.array([[1.0, 0.0], [-1.0, 0.0]]))
    assert np.array_equal(R[0], [[0, 1], [-1, 0]])
    assert np.array_equal(R[1], [[0, -1], [1, 0]])


def test_wrench_bases():
    assert wrench_basis("frictionless").T.tolist() == [[0, 0, 1, 0, 0, 0]]
    assert np.array_equal(wrench_basis("hard"), np.eye(6)[:, :3])
    assert np.array_equal(wrench_basis("soft"), np.eye(6)[:, [0, 1, 2, 5]])
    assert np.array_equal(wrench_basis("hard", 2), np.eye(3)[:, :2])
    with pytest.raises(ValueError, match="planar"):
        wrench_basis("soft", 2)


def test_default_frames_are_right_handed_and_deterministic():
    rng = np.random.default_rng(1)
    n = rng.normal(size=(200, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    R = contact_frames(n)
    assert np.allclose(R.swapaxes(1, 2) @ R, np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(R), 1.0)
    assert np.array_equal(R[:, :, 2], n)
    assert np.array_equal(contact_frames(n), R)
    # the documented rule: t1 is the least-aligned axis projected on the tangent plane
    assert np.allclose(contact_frames(np.array([0.0, 0.0, 1.0])), np.eye(3))


def test_given_tangent_fixes_the_frame():
    n = np.array([0.0, 0.0, 1.0])
    t = np.array([1.0, 1.0, 0.5])  # projected and normalised
    R = contact_frames(n, t)
    assert np.allclose(R[:, 0], np.array([1, 1, 0]) / np.sqrt(2))
    assert np.allclose(R[:, 1], np.array([-1, 1, 0]) / np.sqrt(2))
    with pytest.raises(ValueError, match="parallel"):
        contact_frames(n, n)


def test_cube_grasp_map_columns():
    g = make_grasp(CUBE_FACES, -CUBE_FACES, model="soft", torsional_friction=0.01, torque_scale=2.0)
    G = grasp_map(g)
    assert G.shape == (6, 24)
    # contact on +x face: n = -x, torsion column is [0; n / rho]
    block = G[:, 0:4]
    assert np.allclose(block[:3, 2], [-1, 0, 0])
    assert np.allclose(block[:, 3], [0, 0, 0, -0.5, 0, 0])
    # tangential force t1 at p = x gives torque p x t1 / rho
    t1 = g.frames[0, 0, :, 0]
    assert np.allclose(block[3:, 0], np.cross([1, 0, 0], t1) / 2.0)


# --- the planar box ------------------------------------------------------------

@pytest.mark.parametrize("r,mu", [(1.0, 0.5), (0.5, 0.3), (2.0, 1.0)])
def test_planar_box_epsilon_and_volume(r, mu):
    # W = {(1, -mu, r mu), (1, mu, -r mu), (-1, mu, r mu), (-1, -mu, -r mu)}: a
    # tetrahedron with centroid 0 and congruent faces, normal (r mu, r, 1) for one face.
    g = planar_box(r, mu)
    eps = r * mu / np.sqrt(1 + r**2 + (r * mu) ** 2)
    assert epsilon_l1(g) == pytest.approx(eps, rel=1e-12)
    q = wrench_space_quality(g, volume=True)
    assert q.volume_l1 == pytest.approx(8 * r * mu**2 / 3, rel=1e-12)
    assert q.delta_l1 == pytest.approx((8 * r * mu**2 / 3 / ball_volume(3)) ** (1 / 3), rel=1e-12)
    # planar cones are exact: bracket collapses
    b = exact_cone_epsilon(g)
    assert b.lower == b.upper == pytest.approx(eps) and b.converged


def test_planar_box_closure():
    g = planar_box(1.0, 0.5)
    assert force_closure_linear(g).closed
    ex = force_closure_exact(g)
    assert ex.closed and ex.margin == pytest.approx(1.0, abs=1e-7)  # slip margin: f_n = 1, f_t = 0
    assert not force_closure_exact(planar_box(1.0, 0.0)).closed


# --- six face-centre contacts on a cube ---------------------------------------

@pytest.mark.parametrize("mu", [0.2, 0.5, 1.0])
def test_cube_face_centres_epsilon(mu):
    # Contacts at face centres produce torque only by friction: for a pure-torque
    # direction u = (a, b, c) the support is mu * max(|(b, c)|, |(a, c)|, |(a, b)|),
    # smallest at a = b = c: eps = mu sqrt(2/3) (exact cone, and pyramids whose edges
    # include the face axes, m = 8, 16). With m = 4 edges along the axes: mu / sqrt(3).
    g = make_grasp(CUBE_FACES, -CUBE_FACES, friction=mu)
    assert epsilon_l1(g, m=8) == pytest.approx(mu * np.sqrt(2 / 3), rel=1e-12)
    assert epsilon_l1(g, m=16) == pytest.approx(mu * np.sqrt(2 / 3), rel=1e-12)
    assert epsilon_l1(g, m=4) == pytest.approx(mu / np.sqrt(3), rel=1e-12)
    b = exact_cone_epsilon(g, rel_gap=0.005)
    assert b.lower <= mu * np.sqrt(2 / 3) + 1e-12 <= b.upper + 2e-12
    assert b.converged and (b.upper - b.lower) <= 0.005 * b.upper
    q = wrench_space_quality(g)
    u = q.worst_wrench
    assert np.allclose(u[:3], 0, atol=1e-9)  # the worst disturbance is a pure torque
    assert np.allclose(np.abs(u[3:]), 1 / np.sqrt(3), atol=1e-9)


def test_cube_face_centres_closure_and_forces():
    mu = 0.5
    g = make_grasp(CUBE_FACES, -CUBE_FACES, friction=mu)
    assert force_closure_linear(g).closed
    ex = force_closure_exact(g)
    # squeezing every face with f_n = 1 is internal with zero tangential force
    assert ex.closed and ex.margin == pytest.approx(1.0, abs=1e-7)  # slip margin: f_n = 1, f_t = 0
    assert not form_closure(g).closed  # the normals all pass through the centre
    assert form_closure(g).rank == 3
    # holding a 1 N weight: the bottom contact pushes up with 1 N, nothing else
    r = optimal_forces(g, [0, 0, -1.0, 0, 0, 0], objective="min_normal_sum")
    assert r.status == "optimal"
    assert r.objective_value == pytest.approx(1.0, abs=1e-7)
    assert r.normal_forces[5] == pytest.approx(1.0, abs=1e-7)
    assert np.allclose(r.object_forces.sum(axis=0), [0, 0, 1.0], atol=1e-7)
    assert r.residual < 1e-8
    # min max normal force with a sideways force: shared by the faces that can push
    r = optimal_forces(g, [2.0, 0, 0, 0, 0, 0], objective="min_max_normal")
    assert r.status == "optimal" and r.objective_value == pytest.approx(2.0 / (1 + 4 * mu), rel=1e-6)


def test_cube_linf_epsilon_matches_support_function():
    # L-infinity GWS: sum over contacts of conv({0} u W_i). For a pure-torque
    # direction u the support is the sum over contacts of max(0, max_j u . w_ij).
    mu = 0.5
    g = make_grasp(CUBE_FACES, -CUBE_FACES, friction=mu)
    eps = epsilon_linf(g, m=4)
    W = primitive_wrenches(g, 4)
    rng = np.random.default_rng(0)
    U = rng.normal(size=(3000, 6))
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    support = np.maximum(np.einsum("ud,dkm->ukm", U, W.reshape(6, 6, 4)).max(axis=2), 0).sum(axis=1)
    assert eps <= support.min() + 1e-12
    assert eps >= epsilon_l1(g, m=4) - 1e-12
    # pure torque along (1, 1, 1)/sqrt(3): each contact adds mu/sqrt(3) (m = 4 edges on the axes)
    assert eps <= 6 * mu / np.sqrt(3) + 1e-12


# --- three contacts at 120 degrees on a sphere's equator -------------------------

@pytest.mark.parametrize("mu", [0.1, 0.5, 1.0])
def test_equator_grasp(mu):
    g = equator_grasp(mu)
    assert numerical_rank(grasp_map(g)) == 6
    ex = force_closure_exact(g)
    assert ex.closed and ex.margin == pytest.approx(1.0, abs=1e-7)  # squeeze: f_n = 1, f_t = 0
    assert force_closure_linear(g).closed
    eps = epsilon_l1(g)
    # upper bound from the pure-torque direction in the equator plane at 90 degrees
    # to one contact: support = mu sqrt(3)/2 (edges of the 8-pyramid include it)
    assert 0 < eps <= mu * np.sqrt(3) / 2 + 1e-12
    # frictionless: three normals through the centre never close
    assert not force_closure_exact(equator_grasp(0.0)).closed
    assert not force_closure_linear(equator_grasp(0.0)).closed


def test_equator_grasp_is_rotation_symmetric():
    g = equator_grasp(0.5)
    rot = np.array([[np.cos(2 * np.pi / 3), -np.sin(2 * np.pi / 3), 0],
                    [np.sin(2 * np.pi / 3), np.cos(2 * np.pi / 3), 0], [0, 0, 1]])
    p = g.positions[0] @ rot.T
    g2 = make_grasp(p, -p, friction=0.5, tangents=g.frames[0, :, :, 0] @ rot.T)
    assert epsilon_l1(g2) == pytest.approx(epsilon_l1(g), rel=1e-10)


# --- frictionless form closure ----------------------------------------------------

def test_planar_form_closure_needs_four_contacts():
    square = make_grasp([[-1, 0.5], [1, -0.5], [0.5, -1], [-0.5, 1]],
                        [[1, 0], [-1, 0], [0, 1], [0, -1]], model="frictionless")
    res = form_closure(square)
    assert res.closed and res.rank == 3
    assert form_closure(square, backend="cvxpy").closed
    # the same contacts without the offsets (normals through the centre) do not close
    centred = make_grasp([[1, 0], [-1, 0], [0, -1], [0, 1]], [[-1, 0], [1, 0], [0, 1], [0, -1]])
    assert not form_closure(centred).closed
    # three frictionless contacts never close in the plane (D + 1 = 4 are needed)
    rng = np.random.default_rng(3)
    for _ in range(200):
        ang = rng.uniform(0, 2 * np.pi, 3)
        nrm = rng.uniform(0, 2 * np.pi, 3)
        g = make_grasp(np.c_[np.cos(ang), np.sin(ang)], np.c_[np.cos(nrm), np.sin(nrm)])
        r = form_closure(g)
        assert not r.closed
        d = r.certificate
        assert np.isfinite(d).all() and (d @ primitive_wrenches(g.as_frictionless())).min() >= -1e-9


def _random_cube_contacts(rng, k):
    face = rng.integers(0, 6, k)
    axis, sign = face // 2, np.where(face % 2 == 0, 1.0, -1.0)
    p = rng.uniform(-1, 1, (k, 3))
    p[np.arange(k), axis] = sign
    n = np.zeros((k, 3))
    n[np.arange(k), axis] = -sign
    return p, n


def test_spatial_form_closure_needs_seven_contacts():
    rng = np.random.default_rng(7)
    for _ in range(200):
        p, n = _random_cube_contacts(rng, 6)
        assert not form_closure(make_grasp(p, n)).closed
    closed = 0
    for _ in range(300):
        p, n = _random_cube_contacts(rng, 7)
        g = make_grasp(p, n)
        fast, ref = form_closure(g), form_closure(g, backend="cvxpy")
        assert fast.closed == ref.closed
        closed += bool(fast.closed)
        if fast.closed:
            # dropping any one contact leaves six: never form closed
            for i in range(7):
                keep = np.delete(np.arange(7), i)
                assert not form_closure(make_grasp(p[keep], n[keep])).closed
    assert closed > 0


# --- two-contact grasps ----------------------------------------------------------------

def test_two_hard_contacts_are_never_force_closed_in_3d():
    g = make_grasp([[1.0, 0, 0], [-1.0, 0, 0]], [[-1.0, 0, 0], [1.0, 0, 0]], friction=2.0)
    assert numerical_rank(grasp_map(g)) == 5
    for res in (force_closure_linear(g), force_closure_exact(g)):
        assert not res.closed and res.rank == 5
        assert np.allclose(np.abs(res.certificate), [0, 0, 0, 1, 0, 0], atol=1e-9)
    assert epsilon_l1(g) == 0.0


def test_two_soft_contacts():
    kw = dict(friction=0.5, model="soft", torsional_friction=0.01)
    opposite = make_grasp([[1.0, 0, 0], [-1.0, 0, 0]], [[-1.0, 0, 0], [1.0, 0, 0]], **kw)
    assert force_closure_exact(opposite).closed and force_closure_linear(opposite).closed
    assert epsilon_l1(opposite) > 0
    same_face = make_grasp([[1.0, 0.3, 0], [1.0, -0.3, 0]], [[-1.0, 0, 0], [-1.0, 0, 0]], **kw)
    W = primitive_wrenches(same_face)
    G = grasp_map(same_face)
    for res in (force_closure_exact(same_face), force_closure_linear(same_face)):
        assert not res.closed
        d = res.certificate
        assert np.isfinite(d).all() and np.linalg.norm(d) == pytest.approx(1.0)
        assert (d @ W).min() >= -1e-7  # no contact wrench has a negative part along d
        assert cone_support_min(0, same_face, G, d).min() >= -1e-6
    assert epsilon_l1(same_face) == 0.0


def test_grasp_matrix_measures_planar_box():
    G = grasp_map(planar_box(1.0))
    s = np.linalg.svd(G, compute_uv=False)
    m = grasp_matrix_measures(planar_box(1.0))
    assert m.sigma_min == pytest.approx(s.min())
    assert m.isotropy == pytest.approx(s.min() / s.max())
    assert m.ellipsoid_volume == pytest.approx(np.sqrt(np.linalg.det(G @ G.T)))


def test_batch_equals_one_by_one():
    rng = np.random.default_rng(11)
    ps, ns = zip(*[_random_cube_contacts(rng, 4) for _ in range(40)])
    batch = make_grasp(np.array(ps), np.array(ns), friction=0.6)
    eps = epsilon_l1(batch)
    closed = force_closure_exact(batch).closed
    for i in range(40):
        one = make_grasp(ps[i], ns[i], friction=0.6)
        # a single grasp's wrenches come from the compiled path (solvers/single_grasp.py),
        # whose sums run in another order than numpy's: equal to rounding, not bit for bit
        assert epsilon_l1(one) == pytest.approx(eps[i], rel=1e-13, abs=0)
        assert (epsilon_l1(one) > 0) == (eps[i] > 0)
        assert force_closure_exact(one).closed == closed[i]
    assert eps.shape == (40,)


@pytest.mark.parametrize("bad,match", [
    (dict(normals=[[0, 0, 0], [1.0, 0, 0]]), "unit"),
    (dict(friction=-0.1), "non-negative"),
    (dict(model="sticky"), "unknown contact model"),
    (dict(model="soft"), "torsional_friction > 0"),
    (dict(positions=[[np.nan, 0, 0], [1.0, 0, 0]]), "finite"),
    (dict(torque_scale=0.0), "torque_scale"),
])
def test_invalid_grasps_are_refused_with_a_reason(bad, match):
    kw = dict(positions=[[1.0, 0, 0], [-1.0, 0, 0]], normals=[[-1.0, 0, 0], [1.0, 0, 0]])
    kw.update(bad)
    with pytest.raises(ValueError, match=match):
        make_grasp(**kw)


def test_qhull_precision_error_is_not_read_as_a_flat_set():
    # qhull's exact merging fails on this closed 8-contact grasp (QH6297): the hull is
    # retried with joggled input instead of being reported as lower-dimensional
    P = [[-0.05, -0.035424558797468995, 0.011084235384491815], [0.03172357778069673, 0.08, -0.04399582411417633],
         [-0.05, 0.06402572305056596, 0.004506918151348183], [0.010172152223091147, -0.08, 0.06554792755279097],
         [-0.05, -0.06674845718887902, -0.009767074559157374], [0.00129368175796295, 0.08, -0.054844499909171465],
         [0.0254555692650003, 0.08, 0.09774994947645835], [0.05, -0.07360726437074253, -0.010434805358796862]]
    N = [[1, 0, 0], [0, -1, 0], [1, 0, 0], [0, 1, 0], [1, 0, 0], [0, -1, 0], [0, -1, 0], [-1, 0, 0]]
    g = make_grasp(P, N, friction=0.5, torque_scale=float(np.linalg.norm([0.05, 0.08, 0.1])))
    assert force_closure_linear(g, 16).closed
    eps = epsilon_l1(g, 16)
    assert eps == pytest.approx(0.18270, abs=1e-4)
    assert epsilon_l1(g, 8) <= eps + 1e-12  # inscribed pyramids nest as m doubles
