"""The compiled incremental hull (solvers/beneath_beyond.py) against qhull, and the compiled
L-infinity loop (solvers/linf_loop.py) against the qhull loop it shortcuts.

The hull: on random and on degenerate point sets (points on a grid, repeated points,
points on the hull's facets, midpoints), every facet plane qhull finds is one of its
planes, every one of its facets has every point inside it, neighbours are mutual, and
the nearest facet is qhull's. The loop: the same epsilon as
``quality.epsilon_linf_single`` (qhull) on closed grasps of every model, in 2-D and 3-D,
and no answer where it must leave the verdict to the L1 path.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull

from graspq import solvers
from graspq.solvers import beneath_beyond as bb
from graspq.solvers import linf_loop, quality
from graspq.solvers.cones import contact_wrench_counts

from conftest import random_batch, random_models


def hull(points: np.ndarray):
    points = np.ascontiguousarray(points, dtype=float)
    fv, nb, fn, fb, alive, nf, centre, status = bb.start(points, len(points), 16)
    live = np.flatnonzero(alive[:nf])
    return status, fv, nb, fn, fb, live


def point_sets(draw) -> np.ndarray:
    D = draw(st.sampled_from([2, 3, 4, 6]))
    n = draw(st.integers(D + 2, 36))
    seed = draw(st.integers(0, 2**32 - 1))
    kind = draw(st.sampled_from(["gaussian", "grid", "repeated", "on_facets"]))
    rng = np.random.default_rng(seed)
    P = rng.normal(size=(n, D))
    if kind == "grid":
        P = np.round(P)  # many coplanar points and repeated ones
    elif kind == "repeated":
        P = np.vstack([P, P[: n // 2], (P[:3] + P[3:6]) / 2])
    elif kind == "on_facets":  # points on qhull's facets: coplanar, never added
        h = ConvexHull(P)
        P = np.vstack([P, P[h.simplices].mean(axis=1)])
    return P


@settings(max_examples=150, deadline=None)
@given(st.composite(point_sets)())
def test_hull_is_qhulls(P):
    status, fv, nb, fn, fb, live = hull(P)
    D = P.shape[1]
    if np.linalg.matrix_rank(P[1:] - P[0]) < D:
        assert status == bb.FLAT
        return
    assert status == bb.OK
    scale = np.abs(P).max()
    # every facet supports the set
    assert bb.outside_by(np.ascontiguousarray(P), len(P), fn, fb, np.isin(np.arange(len(fb)), live), len(fb)) <= 1e-9
    assert (fn[live] @ P.T - fb[live, None]).max() <= 1e-9 * scale
    # every plane of qhull's is one of ours, and the nearest facet is the same
    q = ConvexHull(P)
    ours = np.hstack([fn[live], fb[live, None]])
    theirs = np.hstack([q.equations[:, :-1], -q.equations[:, -1:]])
    gap = np.abs(theirs[:, None, :] - ours[None, :, :]).max(axis=2).min(axis=1)
    assert gap.max() <= 1e-7 * max(1.0, scale)
    assert fb[live].min() == pytest.approx(-q.equations[:, -1].max(), abs=1e-9 * scale)
    # neighbours: live, mutual, and sharing the ridge opposite the slot
    for f in live:
        for s in range(D):
            g = nb[f, s]
            assert g in live and f in nb[g]
            ridge = set(np.delete(fv[f], s))
            assert ridge <= set(fv[g])


def test_flat_points_and_inside_points():
    P = np.eye(4)[:, :3] * 0.0  # four coincident points
    assert hull(P)[0] == bb.FLAT
    square = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float)  # flat in 3-D
    assert hull(square)[0] == bb.FLAT
    tetra = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    inside = np.vstack([tetra, [[0.1, 0.1, 0.1], [0.2, 0.2, 0.2], [0.25, 0.25, 0.0]]])
    status, fv, nb, fn, fb, live = hull(inside)
    assert status == bb.OK and len(live) == 4  # inner points and one on a facet add nothing
    assert fb[live].min() == pytest.approx(0.0, abs=1e-15)


def test_plane_orients_away_from_the_centre_and_reports_dependent_points():
    pts = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [2.0, -1.0, 0]])
    u, b, ok = bb.plane(pts, np.array([0, 1, 2]), np.zeros(3))
    assert ok and np.allclose(u, np.ones(3) / np.sqrt(3)) and b == pytest.approx(1 / np.sqrt(3))
    u, b, ok = bb.plane(pts, np.array([0, 1, 2]), np.ones(3))
    assert ok and np.allclose(u, -np.ones(3) / np.sqrt(3))
    assert not bb.plane(pts, np.array([0, 1, 3]), np.zeros(3))[2]  # three collinear points


def compiled_and_reference(g: solvers.Grasp, m: int):
    """Per grasp: the compiled loop's answer (or None) and the qhull loop's epsilon."""
    W, A = quality.framed_wrenches(g, m)
    counts = contact_wrench_counts(g.models, m, g.dim)
    out = []
    for i in range(len(W)):
        compiled = quality.linf_compiled(W[i], counts, A[i])
        eps, _, start = quality.nearest_facet(W[i], edges=m, frame=A[i])
        ref = quality.epsilon_linf_single(W[i], counts, start=start, frame=A[i]) if eps > 0 else 0.0
        out.append((compiled, ref))
    return out


@pytest.mark.parametrize("case", [(3, 4, 8, "sphere", "hard"), (3, 3, 8, "sphere", "hard"),
                                  (3, 6, 4, "box", "hard"), (3, 4, 16, "sphere", "hard"),
                                  (3, 4, 4, "sphere", "mixed"), (2, 3, 4, "sphere", "hard"),
                                  (2, 4, 8, "box", "mixed")],
                         ids=lambda c: f"{c[0]}d-k{c[1]}-m{c[2]}-{c[3]}-{c[4]}")
def test_compiled_loop_is_the_qhull_loop(case):
    d, k, m, kind, models = case
    rng = np.random.default_rng(4100 + 100 * d + 10 * k + m)
    if models == "mixed":
        models = random_models(rng, k, d)
    g = random_batch(rng, 40, k, d, kind, models)
    answered = 0
    for compiled, ref in compiled_and_reference(g, m):
        if ref > 1e-6:
            assert compiled is not None  # a closed grasp is answered by the compiled loop
        if compiled is not None:
            answered += 1
            assert compiled == pytest.approx(ref, rel=1e-10, abs=1e-13)
    assert answered >= 5
    # and epsilon_linf gives the same, batched
    ref = np.array([r for _, r in compiled_and_reference(g, m)])
    np.testing.assert_allclose(solvers.epsilon_linf(g, m=m), ref, rtol=1e-10, atol=1e-13)


def test_not_closed_grasps_are_left_to_the_l1_path():
    # the origin is then on P's boundary (P holds it: every contact may push nothing), so
    # the compiled loop ends at 0 to rounding and leaves the verdict to the L1 path
    rng = np.random.default_rng(11)
    g = random_batch(rng, 60, 4, 3, "sphere", tilt=1.0)
    W, A = quality.framed_wrenches(g, 8)
    counts = contact_wrench_counts(g.models, 8, 3)
    closed = solvers.force_closure_linear(g, 8).closed
    undecided = [i for i in quality.screened(W, "vector") if not closed[i]]
    assert len(undecided) >= 3  # not closed, and not caught by the first screen
    for i in undecided:
        assert quality.linf_compiled(W[i], counts, A[i]) is None
    assert (np.asarray(solvers.epsilon_linf(g, 8))[undecided] == 0.0).all()


def test_flat_seeds_take_the_backup_points_and_a_short_loop_answers_nothing():
    rng = np.random.default_rng(7)
    g = random_batch(rng, 12, 4, 3, "sphere")
    W, A = quality.framed_wrenches(g, 8)
    counts = np.asarray(contact_wrench_counts(g.models, 8, 3), np.int64)
    for i in range(len(W)):
        ref = quality.linf_compiled(W[i], counts, A[i])
        if ref is None:
            continue
        one_seed = np.ascontiguousarray(np.eye(6)[:1])  # one support point: flat, so W's own points join
        status, eps, *_ = linf_loop.epsilon_linf(np.ascontiguousarray(W[i]), counts, one_seed,
                                                 np.ascontiguousarray(W[i].T), np.ascontiguousarray(A[i]),
                                                 1e-10, 500, 1)
        assert status == linf_loop.OK and eps == pytest.approx(ref, rel=1e-10)
        assert quality.linf_compiled(W[i], counts, A[i], max_iter=1) is None  # not converged: no answer
        return
    pytest.fail("no closed grasp in the sample")


def test_symmetric_grasp_with_hundreds_of_rounds():
    # 12 contacts, two on each face of a cube, m = 4: many tied facets, so the loop refines
    # one facet a round for about 500 rounds (the compiled loop's rounds cost microseconds;
    # the qhull loop's take 6 s here)
    faces = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    P = np.vstack([faces * 0.05 + np.roll(faces, 1, axis=1) * 0.02, faces * 0.05 - np.roll(faces, 1, axis=1) * 0.02])
    g = solvers.make_grasp(P, -faces[np.r_[0:6, 0:6]], friction=0.5)
    W, A = quality.framed_wrenches(g, 4)
    counts = contact_wrench_counts(g.models, 4, 3)
    compiled = quality.linf_compiled(W[0], counts, A[0])
    eps, _, start = quality.nearest_facet(W[0], edges=4, frame=A[0])
    assert compiled is not None
    assert compiled == pytest.approx(quality.epsilon_linf_single(W[0], counts, start=start, frame=A[0]), rel=1e-10)


def test_a_hull_at_its_precision_ends_the_loop():
    # two soft contacts with mu = 100 on a micro-scale object: the torsion rows are a
    # million times the force rows, so a support point beyond its facet by more than the
    # loop's tolerance can lie within the hull's own precision of it. Both loops used to
    # find that point again every round until they gave up (epsilon_linf raised); now a
    # point found again ends the loop at the hull's nearest offset, a lower bound
    P = [[-6.3268294323994099e-07, -6.7386242564826892e-07, 3.8160414650875703e-07],
         [1.4300507292837233e-07, -9.1085626759918751e-07, 3.8715682725741507e-07]]
    N = [[0.5793364545751353, 0.7932880039297568, -0.1872522769459809],
         [0.2543409459225804, 0.8840298568183136, -0.3921758476512785]]
    g = solvers.make_grasp(P, N, friction=100.0, torsional_friction=0.5, model="soft",
                           center=[0.01097133862797833, 0.00546334556527296, 0.00569088717892741], torque_scale=0.001)
    W, A = quality.framed_wrenches(g, 3)
    counts = contact_wrench_counts(g.models, 3, 3)
    compiled = quality.linf_compiled(W[0], counts, A[0])
    eps_l1, _, start = quality.nearest_facet(W[0], edges=3, frame=A[0])
    qhull_loop = quality.epsilon_linf_single(W[0], counts, start=start, frame=A[0])
    assert compiled is not None and compiled >= eps_l1 > 0
    assert compiled == pytest.approx(qhull_loop, rel=1e-6)
    assert float(solvers.epsilon_linf(g, 3)) == compiled


def test_the_loops_cache_follows_the_hulls_source():
    # numba compiles beneath_beyond's kernels into linf_loop's cached machine code and
    # rebuilds it only when linf_loop.py changes: its hash of beneath_beyond.py must be current
    import hashlib
    from pathlib import Path

    source = Path(bb.__file__).read_bytes()
    assert linf_loop.HULL_SOURCE_SHA256 == hashlib.sha256(source).hexdigest(), (
        "beneath_beyond.py changed: set linf_loop.HULL_SOURCE_SHA256 to " + hashlib.sha256(source).hexdigest())
