"""The lean single-call paths agree with the definitions they shortcut.

The grasp map, the primitive wrenches, cross products and frame changes are written out
with few array operations (their cost is what a single call pays); each is checked here
against the textbook construction it replaces: ``G_i = Ad^T_{g_oc_i^-1} B_c`` from 6x6
wrench transforms, ``w_ij = G_i f_ij`` from the pyramid's edges in contact coordinates,
``np.cross``. The force programs' cached rows and the skipped Ruiz scaling are checked
for what they must keep: the same programs, read-only shared data, and answers that do
not depend on the problems solved before.
"""

from __future__ import annotations

import sys

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from graspq import solvers
from graspq.solvers.backends import clarabel_backend as CB
from graspq.solvers.contacts import wrench_basis
from graspq.solvers.force_programs import forces_program, structure_program
from graspq.solvers.frames import frame_change
from graspq.solvers.grasp_map import force_layout
from graspq.solvers.screws import cross_rows, skew, wrench_transform

from conftest import bench_module, grasp_specs, random_batch

GM = sys.modules["graspq.solvers.grasp_map"]  # the module, not the function of that name
finite = st.floats(-1e3, 1e3, allow_nan=False, allow_subnormal=False)


def textbook_grasp_map(grasp: solvers.Grasp, g: int) -> np.ndarray:
    """[Ad^T_{g_oc_i^-1} B_c_i]_i with p_i - c and torque rows over rho, one contact at a time."""
    S = np.r_[np.ones(grasp.dim), np.full(3 if grasp.dim == 3 else 1, 1.0 / grasp.torque_scale[g])]
    blocks = []
    for i, model in enumerate(grasp.models):
        T = wrench_transform(grasp.positions[g, i] - grasp.center[g], grasp.frames[g, i])
        blocks.append((S[:, None] * T) @ wrench_basis(model, grasp.dim))
    return np.hstack(blocks)


def textbook_primitive_wrenches(grasp: solvers.Grasp, g: int, m: int) -> np.ndarray:
    """G_i f_ij for the pyramid edges f_ij = [mu c_j, mu s_j, 1] (a soft finger: with
    torsion +gamma, then -gamma; frictionless: [1]), contact by contact."""
    G = textbook_grasp_map(grasp, g)
    a = 2 * np.pi * np.arange(m) / m
    cols, start = [], 0
    for i, model in enumerate(grasp.models):
        width = wrench_basis(model, 3).shape[1]
        Gi = G[:, start:start + width]
        start += width
        mu, gamma = grasp.friction[g, i], grasp.torsion[g, i]
        if model.value == "frictionless":
            cols.append(Gi)
            continue
        edges = np.stack([mu * np.cos(a), mu * np.sin(a), np.ones(m)])
        if model.value == "soft":
            cols += [Gi @ np.vstack([edges, np.full(m, gamma)]), Gi @ np.vstack([edges, np.full(m, -gamma)])]
        else:
            cols.append(Gi @ edges)
    return np.hstack(cols)


@given(grasp_specs(dims=(3,), k_min=1, k_max=5))
def test_grasp_map_is_the_wrench_transforms_times_the_bases(spec):
    grasp = spec.build()
    np.testing.assert_allclose(solvers.grasp_map(grasp), textbook_grasp_map(grasp, 0), rtol=0, atol=1e-13)


@pytest.mark.parametrize("models", [("hard",) * 4, ("soft", "hard", "frictionless", "soft"), ("frictionless",) * 3])
def test_batched_grasp_map_and_wrenches_are_the_textbook_ones(models):
    rng = np.random.default_rng(7)
    grasp = random_batch(rng, 6, len(models), 3, "free", models=models, center_radius=2.0)
    G = solvers.grasp_map(grasp)
    for m in (3, 4, 8):
        W = solvers.primitive_wrenches(grasp, m)
        for g in range(grasp.batch_size):
            np.testing.assert_allclose(G[g], textbook_grasp_map(grasp, g), rtol=0, atol=1e-13)
            np.testing.assert_allclose(W[g], textbook_primitive_wrenches(grasp, g, m), rtol=0, atol=1e-13)


@given(hnp.arrays(np.float64, (2, 3), elements=finite), hnp.arrays(np.float64, (2, 5, 3), elements=finite))
def test_cross_rows_and_skew_are_the_cross_product(a, b):
    expected = np.cross(a[:, None, :], b)
    scale = 1e-15 * max(1.0, float(np.abs(a).max() * np.abs(b).max()))
    np.testing.assert_allclose(cross_rows(a, b), expected, rtol=0, atol=4 * scale)
    np.testing.assert_allclose(np.einsum("nij,nmj->nmi", skew(a), b), expected, rtol=0, atol=4 * scale)
    S = skew(a)
    np.testing.assert_array_equal(S, -np.swapaxes(S, -1, -2))  # exactly skew-symmetric


@given(hnp.arrays(np.float64, 3, elements=finite), st.floats(1e-3, 1e3), hnp.arrays(np.float64, 3, elements=finite),
       st.floats(1e-3, 1e3))
def test_frame_change_moves_the_torque_reference(c, rho, c2, rho2):
    """A = [[I, 0], [(c - c')^ / rho', (rho / rho') I]]: a force f through a point x has
    torque (x - c) x f / rho about c and (x - c') x f / rho' about c'."""
    A = frame_change(3, c, rho, c2, rho2)
    x, f = np.array([0.3, -0.2, 0.7]), np.array([1.0, 2.0, -0.5])
    w = np.r_[f, np.cross(x - c, f) / rho]
    w2 = np.r_[f, np.cross(x - c2, f) / rho2]
    np.testing.assert_allclose(A @ w, w2, rtol=1e-9, atol=1e-9 * np.abs(w2).max())


def test_program_rows_are_shared_read_only_and_follow_the_friction():
    layout = force_layout(tuple(solvers.ContactModel(m) for m in ("hard",) * 3), 3)
    G = np.random.default_rng(0).normal(size=(6, 9))
    args = (layout, np.full(3, 0.5), np.zeros(3), 1.0, np.ones(6), "min_normal_sum", None, "exact", 8)
    a, b = forces_program(G, *args), forces_program(2 * G, *args)
    assert a.socs is b.socs and a.below is b.below  # one set of rows per structure and friction
    with pytest.raises(ValueError):
        a.socs[0][0][0, 0] = 1.0  # shared, so read-only
    np.testing.assert_array_equal(b.A_eq[:, :9], 2 * G)  # the equality rows are each grasp's own
    c = forces_program(G, layout, np.full(3, 0.8), *args[2:])
    assert c.socs is not a.socs and c.socs[0][0][0, 2] == -0.8  # mu_i in the cone's first row
    # the stacked rows are those of the program written out
    A, rhs, sizes = a.stacked()
    np.testing.assert_array_equal(A, np.vstack([a.A_eq, a.A_in] + [M for M, _ in a.socs]))
    np.testing.assert_array_equal(rhs, np.concatenate([a.b_eq, a.b_in] + [v for _, v in a.socs]))
    assert sizes == [3, 3, 3]
    # the sparsity pattern still covers every entry a grasp can use
    S, _, _ = structure_program(layout, 6, "min_normal_sum", False, "exact", 8).stacked()
    assert not np.any((A != 0) & (S == 0))


def test_ruiz_scaling_is_the_identity_on_balanced_programs_only():
    group, starts = np.arange(3), np.arange(3)
    balanced = np.array([[1.0, -0.5, 0.0], [0.2, 0.0, 3.0], [0.0, 0.0, 0.0]])  # an empty row stays unscaled
    assert CB.ruiz_scaling(balanced, None, group, starts) is None  # no scaling
    for big in (11.0, 0.05):  # one entry beyond RUIZ_BALANCED or one row below its inverse
        A = balanced.copy()
        A[1] = [0.0, 0.0, big] if big > 1 else [big, 0.0, 0.0]
        e, d = CB.ruiz_scaling(A, None, group, starts)
        assert not (np.all(e == 1.0) and np.all(d == 1.0))
        S = np.abs(A * e[:, None] * d)
        assert S.max() / S[S > 0].min() < np.abs(A).max() / np.abs(A)[A != 0].min()  # closer to balanced


@pytest.mark.parametrize("joint_scale", [None, 1e-3])  # balanced programs (scaling skipped); a hand's small J_h rows
def test_updated_solver_answers_as_a_new_one_whether_scaled_or_not(joint_scale, monkeypatch):
    """A persistent solver's answer does not depend on the problems it solved before:
    bit for bit that of a solver made for the problem."""
    rng = np.random.default_rng(3)
    grasps = []
    while len(grasps) < 3:  # force-closed ones: every load has an answer
        g = random_batch(rng, 1, 4, 3, "sphere")
        if solvers.force_closure_linear(g, 8).closed[0]:
            grasps.append(g)
    extra = {} if joint_scale is None else {"hand_jacobian": joint_scale * rng.normal(size=(12, 2)),
                                            "torque_limits": np.ones(2)}
    verdicts = []
    balanced = CB._balanced
    monkeypatch.setattr(CB, "_balanced", lambda *a: verdicts.append(balanced(*a)) or verdicts[-1])
    w = np.array([0.1, -0.2, 0.3, 0.01, 0.0, -0.02])
    forward = [solvers.optimal_forces(g, w, **extra)[0].contact_forces for g in grasps]
    # skipped on the balanced programs; the hand's rows make some unbalanced, scaled
    assert all(verdicts) if joint_scale is None else not all(verdicts)
    backward = [solvers.optimal_forces(g, w, **extra)[0].contact_forces for g in reversed(grasps)][::-1]
    fresh = []
    for g in grasps:
        CB._local.cache = {}  # a new solver for each
        fresh.append(solvers.optimal_forces(g, w, **extra)[0].contact_forces)
    for a, b, c in zip(forward, backward, fresh):
        assert a is not None
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a, c)


# ------------------------------------------------ hulls: the first simplex, unchecked rounds

@given(hnp.arrays(float, (7, 6), elements=finite), st.integers(0, 6), st.floats(0.0, 1.0))
def test_simplex_facets_are_qhulls_facets(points, i, t):
    """The first round's simplex by its inverse: the facet planes qhull finds (matched by
    normal), every vertex inside all and on all but its opposite facet; None when the
    points are affinely dependent (a vertex on the segment of two others)."""
    from graspq.solvers.hull import facets_qhull, holds, simplex_facets

    f = simplex_facets(points)
    if f is None:
        return
    assert holds(np.hstack([f.normals, -f.offsets[:, None]]), points)
    on = np.abs(points @ f.normals.T - f.offsets) <= 1e-9 * max(1.0, np.abs(points).max())
    assert (on.sum(axis=0) == 6).all() and (~np.diag(on)).all()  # facet j misses vertex j only
    q = facets_qhull(points, premerge=False)
    assert len(q.offsets) == 7
    match = np.argmax(f.normals @ q.normals.T, axis=1)
    scale = max(1.0, np.abs(points).max())
    np.testing.assert_allclose(f.normals, q.normals[match], atol=1e-6)
    np.testing.assert_allclose(f.offsets, q.offsets[match], atol=1e-6 * scale)
    flat = points.copy()
    flat[i] = t * points[(i + 1) % 7] + (1 - t) * points[(i + 2) % 7]
    assert simplex_facets(flat) is None


def test_expanding_loops_answer_from_checked_facets():
    """Rounds read unchecked hulls (the simplex, 'Q0' without holds()); answers are the
    checked ones: the same epsilon as the brute-force facet enumeration (L1) and as the
    hull of all of the Minkowski sum's vertices (L-infinity)."""
    from graspq.solvers.hull import facets_qhull
    from graspq.solvers.quality import epsilon_linf_single, expanding_subset, minkowski_vertices

    rng = np.random.default_rng(11)

    done = 0
    while done < 6:
        P = rng.normal(size=(4, 3)) * 0.05
        N = -P / np.linalg.norm(P, axis=1, keepdims=True)
        g = solvers.make_grasp(P, N, friction=0.6, torque_scale=0.05)
        W = solvers.primitive_wrenches(g, 4)
        e_fast, _, chosen = expanding_subset(W)
        e_ref, _, _ = expanding_subset(W, backend="enumerate")
        assert e_fast == pytest.approx(e_ref, rel=1e-9, abs=1e-12)
        if e_fast > 0:
            counts = [4] * 4
            every = facets_qhull(minkowski_vertices(W, counts))  # all of the Minkowski sum's vertices
            assert epsilon_linf_single(W, counts, start=chosen) == pytest.approx(every.epsilon(), rel=1e-9)
            done += 1


def test_expanding_loop_growing_over_the_origin_by_its_visible_facets(monkeypatch):
    """While the origin is outside Q, a round that would more than double Q brings in only
    the wrenches of the facets the origin is outside of (VISIBLE_ONLY_ABOVE): on closed
    and open grasps of 9 four-edge contacts the loop ends on other subsets with the rule
    than without it, and on the same epsilon as one hull of all wrenches either way."""
    from graspq.solvers import quality
    from graspq.solvers.hull import hull_facets

    pool = bench_module("core").closed_pool(np.random.default_rng(1), 6, 9, 4)
    open_ones, _ = bench_module("core").candidates(np.random.default_rng(1), 6, 9)
    differ = 0
    for batch in (pool, open_ones):
        W, A = quality.framed_wrenches(batch, 4)
        for i in range(batch.batch_size):
            every = quality.facet_scale(f := hull_facets(W[i].T, "qhull"), A[i]) * f.offsets
            expected = max(float(every.min()), 0.0)
            answers = {}
            for above in (quality.VISIBLE_ONLY_ABOVE, np.inf):
                monkeypatch.setattr(quality, "VISIBLE_ONLY_ABOVE", above)
                eps, _, chosen = quality.expanding_subset(W[i], frame=A[i])
                assert eps == pytest.approx(expected, rel=1e-9, abs=1e-12)
                answers[above] = chosen.sum()
            differ += len(set(answers.values())) > 1
    assert differ >= 1


def test_q0_runs_through_scipys_wrapper_give_convexhulls_facets(monkeypatch):
    """'Q0' hulls through scipy's private _Qhull (no volume, area or triangulation) give
    the facet planes of the public ConvexHull, which is used where the wrapper is missing."""
    from graspq.solvers import hull as H

    rng = np.random.default_rng(5)
    for _ in range(10):
        P = rng.normal(size=(4, 3)) * 0.05
        g = solvers.make_grasp(P, -P / np.linalg.norm(P, axis=1, keepdims=True), friction=0.5, torque_scale=0.05)
        points = solvers.primitive_wrenches(g, 8).T
        fast = H.facets_qhull(points, premerge=False)
        monkeypatch.setattr(H, "_Qhull", None)
        public = H.facets_qhull(points, premerge=False)
        monkeypatch.undo()
        key = lambda f: np.lexsort(np.c_[f.normals, f.offsets].round(12).T)  # noqa: E731
        np.testing.assert_array_equal(fast.normals[key(fast)], public.normals[key(public)])
        np.testing.assert_array_equal(fast.offsets[key(fast)], public.offsets[key(public)])


# ------------------------------------- hulls: joggled runs after a 'Q0' precision error, incremental rounds

def _closed_wrench_sets(rng, m, ks, per_k, box=False):
    """(grasp, primitive wrenches (D, M)) of random force-closed hard-contact grasps on a
    sphere, or on a box's faces (axis-aligned normals: the coplanar sets on which 'Q0'
    runs stop on precision errors)."""
    half = np.array([0.04, 0.03, 0.05])
    out = []
    for k in ks:
        got = 0
        while got < per_k:
            if box:
                axis, side = rng.integers(0, 3, k), rng.choice([-1.0, 1.0], k)
                P = rng.uniform(-1, 1, (k, 3)) * half
                P[np.arange(k), axis] = side * half[axis]
                N = np.zeros((k, 3))
                N[np.arange(k), axis] = -side
            else:
                P = rng.normal(size=(k, 3))
                P *= 0.05 / np.linalg.norm(P, axis=1, keepdims=True)
                N = -P / 0.05 + rng.normal(size=(k, 3)) * 0.3
                N /= np.linalg.norm(N, axis=1, keepdims=True)
            g = solvers.make_grasp(P, N, friction=0.5, torque_scale=0.05)
            if solvers.epsilon_l1(g, m) > 0:
                out.append((g, solvers.primitive_wrenches(g, m)))
                got += 1
    return out


def _plain_epsilon(W):
    from graspq.solvers.hull import facets_qhull

    return max(facets_qhull(W.T, premerge=True).epsilon(), 0.0)


def test_joggled_runs_give_the_exact_nearest_facets():
    """A joggled run's planes are within its measured joggle of the hull's; the exact
    planes laid through the nearest facets' own points are the hull's nearest facet:
    epsilon and its normal as qhull's default run gives them, on sets where 'Q0' stops on
    a precision error among others, and with a frame's weights."""
    from scipy.spatial import QhullError

    from graspq.solvers import hull as H
    from graspq.solvers.frames import conditioned
    from graspq.solvers.quality import facet_scale, in_frame

    rng = np.random.default_rng(21)
    q0_failed = 0
    for g, W in _closed_wrench_sets(rng, 4, (6, 8, 10, 12), 4, box=True) + _closed_wrench_sets(rng, 4, (8,), 4):
        points = W.T
        A = conditioned(g)[1][0]
        Pc = (A @ W).T
        for P in (points, Pc):
            try:
                H.q0_equations(P)
            except QhullError:
                q0_failed += 1
        ref = H.facets_qhull(points, premerge=True)
        jog = H.facets_joggled(points)
        assert 0 < jog.joggle < 1e-8
        assert abs(jog.epsilon() - ref.epsilon()) <= 2 * jog.joggle
        exact = H.exact_nearest(jog, points)
        assert exact.epsilon() == pytest.approx(ref.epsilon(), rel=1e-12, abs=1e-15)
        np.testing.assert_allclose(exact.nearest(), ref.nearest(), atol=1e-9)
        # in a conditioned frame: nearest by the original frame's distances
        jc = H.facets_joggled(Pc)
        ec = in_frame(H.exact_nearest(jc, Pc, facet_scale(jc, A)), A)
        assert ec.epsilon() == pytest.approx(ref.epsilon(), rel=1e-9, abs=1e-15)
    assert q0_failed >= 1  # the case the joggled run is for was among them


def test_exact_nearest_refuses_planes_it_cannot_certify():
    """Facets whose vertex indices do not span their planes (here shuffled between
    facets) give no certified answer: None, and the callers take qhull's default run."""
    from graspq.solvers import hull as H

    rng = np.random.default_rng(4)
    (_, W), = _closed_wrench_sets(rng, 8, (4,), 1)
    jog = H.facets_joggled(W.T)
    wrong = H.Facets(jog.normals, jog.offsets, jog.volume, True, jog.joggle, jog.vertices[::-1].copy())
    near = np.argsort(jog.offsets)[:3]
    assert not np.array_equal(wrong.vertices[near], jog.vertices[near])
    assert H.exact_nearest(wrong, W.T) is None
    assert H.exact_nearest(H.facets_qhull(W.T), W.T) is None  # exact planes carry no vertices


@pytest.mark.parametrize("m", [4, 8])
def test_loops_whose_every_q0_run_fails_answer_exactly(m, monkeypatch):
    """With every 'Q0' run stopping on a precision error (forced), the loops' rounds are
    joggled runs and the single-hull path's too: epsilon_L1 is still the plain hull's, to
    rounding, closed or not, for k = 2..10."""
    from scipy.spatial import QhullError

    from graspq.solvers import hull as H

    rng = np.random.default_rng(7 + m)
    sets = _closed_wrench_sets(rng, m, (3, 5, 7, 9), 3) + _closed_wrench_sets(rng, m, (6, 10), 2, box=True)
    for k in (2, 4, 6):  # and grasps that are mostly not closed
        P = rng.normal(size=(6, k, 3)) * 0.05
        N = -P / np.linalg.norm(P, axis=2, keepdims=True) + 0.4 * rng.normal(size=(6, k, 3))
        g = solvers.make_grasp(P, N / np.linalg.norm(N, axis=2, keepdims=True), friction=0.4, torque_scale=0.05)
        sets += [(g.select(i), solvers.primitive_wrenches(g.select(i), m)[0]) for i in range(6)]
    ref = [float(np.ravel(solvers.epsilon_l1(g, m))[0]) for g, _ in sets]

    def fail(points):
        raise QhullError("forced precision error")

    certified = []

    def counted(*a, **kw):
        out = H.exact_nearest(*a, **kw)
        certified.append(out is not None)
        return out

    monkeypatch.setattr(H, "q0_equations", fail)
    monkeypatch.setattr(solvers.quality, "exact_nearest", counted)
    for (g, W), r in zip(sets, ref):
        e = float(np.ravel(solvers.epsilon_l1(g, m))[0])
        assert e == pytest.approx(r, rel=1e-12, abs=1e-15)
        assert e == pytest.approx(_plain_epsilon(W), rel=1e-9, abs=1e-15)
    assert sum(r > 0 for r in ref) >= 12
    assert sum(certified) >= 12  # the answers came from the joggled runs' exact planes


@pytest.mark.parametrize("every_round", [True, False])
def test_incremental_rounds_answer_as_new_hulls(every_round, monkeypatch):
    """The loop's rounds that add a few wrenches to the last round's incremental hull give
    the epsilon and nearest facet that new hulls give: with every round from 8 wrenches
    on incremental, and with every incremental run failing (the joggled path then)."""
    from graspq.solvers import hull as H
    from graspq.solvers import quality as Q

    rng = np.random.default_rng(13)
    sets = (_closed_wrench_sets(rng, 8, (4, 6, 9), 3) + _closed_wrench_sets(rng, 4, (8, 12), 3)
            + _closed_wrench_sets(rng, 4, (9, 12), 2, box=True))
    ref = [Q.expanding_subset(W, rtol=1e-12) for _, W in sets]
    monkeypatch.setattr(Q, "GROW_MIN_WRENCHES", 7)
    monkeypatch.setattr(Q, "GROW_MAX_SHARE", 1)
    if not every_round:
        monkeypatch.setattr(H.GrowingHull, "_start", lambda self: None)
    added = []
    add = H.GrowingHull.add
    monkeypatch.setattr(H.GrowingHull, "add", lambda self, new: (added.append(len(new)), add(self, new)))
    for (_, W), (e_ref, n_ref, _) in zip(sets, ref):
        e, n, _ = Q.expanding_subset(W)
        assert e == pytest.approx(e_ref, rel=1e-12)
        assert e == pytest.approx(_plain_epsilon(W), rel=1e-9)
        np.testing.assert_allclose(n, n_ref, atol=1e-9)
    assert (len(added) >= 10) == every_round  # rounds did add to the last one's hull (none when it fails)


@given(hnp.arrays(np.float64, st.tuples(st.integers(0, 8), st.integers(1, 6)),
                  elements=st.sampled_from([-1.5, -0.0, 0.0, 0.25, 2.0])))
def test_unique_rows_is_numpys_unique_rows(X):
    """The L-infinity loop's dedupe of a round's support points gives np.unique's rows, in
    its order (signed zeros equal, as there)."""
    from graspq.solvers.quality import unique_rows

    got = unique_rows(X)
    want = np.unique(X, axis=0) if len(X) else X
    assert got.shape == want.shape
    np.testing.assert_array_equal(got, want)


def test_exact_cone_lower_bound_comes_from_checked_facets(monkeypatch):
    """The exact-cone refinement reads its incremental hull unchecked; its lower bound must
    still be that hull's own epsilon. With every unchecked read made 5 % too far from the
    origin (a wrong hull), the lower bounds stay below the circumscribed 64-pyramid's
    epsilon (an upper bound of the exact cones', computed before the patch) and the
    honest run's upper bounds, and equal the honest run's lower bounds or report
    themselves unconverged."""
    from graspq.solvers import hull as H
    from graspq.solvers.hull import Facets

    rng = np.random.default_rng(29)
    grasps = [g for g, _ in _closed_wrench_sets(rng, 8, (3, 4, 5), 2)]
    honest = [solvers.exact_cone_epsilon(g) for g in grasps]
    ceilings = [solvers.epsilon_l1(g, 64, pyramid="circumscribed") for g in grasps]  # before the patch
    facets = H.GrowingHull.facets

    def inflated(self, checked=True):
        f = facets(self, checked)
        return f if checked else Facets(f.normals, f.offsets * 1.05, f.volume, f.full)

    monkeypatch.setattr(H.GrowingHull, "facets", inflated)
    for g, ok, ceiling in zip(grasps, honest, ceilings):
        b = solvers.exact_cone_epsilon(g)
        assert ok.converged and ok.lower <= ceiling + 1e-12
        assert b.lower <= ceiling + 1e-12 and b.lower <= b.upper + 1e-12
        assert b.lower <= ok.upper + 1e-12  # a true lower bound of the same exact epsilon
        assert b.lower == pytest.approx(ok.lower, rel=1e-9) or not b.converged
