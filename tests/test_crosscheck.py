"""Cross-checks: every fast path against an independent formulation of the same math.

* closure margins and optimal-force objectives: fast backends vs the cvxpy references;
* linearised force closure (LP) vs epsilon_l1 > 0 (qhull);
* epsilon_l1 fast path (screening + qhull) vs one ConvexHull per grasp, and qhull vs
  brute-force facet enumeration;
* epsilon as the minimum of the GWS support function, the worst wrench;
* signed epsilon vs the cvxpy distance to the GWS;
* epsilon_linf and the Minkowski sum vs a brute-force sum of all point combinations.

All randomness comes from numpy generators with fixed seeds.
"""

from __future__ import annotations

import functools
import itertools

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from graspq import solvers
from graspq.solvers import quality, reference
from graspq.solvers.cones import contact_wrench_counts
from graspq.solvers.hull import hull_facets
from graspq.solvers.quality import minkowski_vertices

from conftest import bench_module, random_batch, random_models, rel_close

epsilon_l1_baseline = bench_module("baselines").epsilon_l1_baseline

RTOL, ATOL = 1e-6, 1e-7


def assert_rel_close(fast, ref, what, rtol=RTOL, atol=ATOL):
    fast, ref = np.atleast_1d(fast), np.atleast_1d(ref)
    ok = rel_close(fast, ref, rtol, atol)
    bad = np.nonzero(~ok)[0]
    assert ok.all(), f"{what}: {bad.size} mismatches, e.g. " + ", ".join(
        f"#{i}: {fast[i]:.10g} vs {ref[i]:.10g}" for i in bad[:5])


# ------------------------------------------------------------ closure vs cvxpy

# (dim, k, kind, models or None for a random mix, N)
EXACT_CONFIGS = [
    (3, 3, "sphere", "hard", 30),
    (3, 4, "sphere", None, 30),
    (3, 5, "box", None, 30),
    (3, 4, "free", None, 30),
    (3, 3, "sphere", "soft", 25),
    (3, 4, "box", ("soft", "hard", "frictionless", "hard"), 25),
    (2, 2, "box", "hard", 25),
    (2, 3, "sphere", None, 25),
    (2, 4, "free", None, 25),
]


@pytest.mark.parametrize("cfg", EXACT_CONFIGS, ids=lambda c: f"{c[0]}d-k{c[1]}-{c[2]}")
def test_force_closure_exact_margin_matches_cvxpy(cfg):
    d, k, kind, models, N = cfg
    rng = np.random.default_rng(11 * d + 7 * k + len(kind))
    models = models or random_models(rng, k, d)
    g = random_batch(rng, N, k, d, kind, models)
    fast = solvers.force_closure_exact(g, backend="clarabel")
    ref = solvers.force_closure_exact(g, backend="cvxpy")
    assert (fast.status == "optimal").all() and (ref.status == "optimal").all()
    np.testing.assert_array_equal(fast.rank, ref.rank)
    assert_rel_close(fast.margin, ref.margin, "exact closure margin")
    decided = np.maximum(fast.margin, ref.margin) > 1e-6
    np.testing.assert_array_equal(fast.closed[decided], ref.closed[decided])


LINEAR_CONFIGS = [
    (3, 4, "sphere", None, 40),
    (3, 3, "box", "hard", 40),
    (3, 5, "free", None, 40),
    (2, 3, "sphere", None, 40),
    (2, 2, "free", "hard", 40),
]


@pytest.mark.parametrize("pyramid", ["inscribed", "circumscribed"])
@pytest.mark.parametrize("cfg", LINEAR_CONFIGS, ids=lambda c: f"{c[0]}d-k{c[1]}-{c[2]}")
def test_force_closure_linear_matches_cvxpy(cfg, pyramid):
    d, k, kind, models, N = cfg
    rng = np.random.default_rng(100 + 11 * d + 7 * k + len(kind))
    models = models or random_models(rng, k, d)
    g = random_batch(rng, N, k, d, kind, models)
    fast = solvers.force_closure_linear(g, m=8, pyramid=pyramid)
    ref = solvers.force_closure_linear(g, m=8, pyramid=pyramid, backend="cvxpy")
    np.testing.assert_array_equal(fast.closed, ref.closed)
    both = fast.closed & ref.closed
    assert_rel_close(fast.margin[both], ref.margin[both], "linear closure margin")


FORM_CONFIGS = [
    (3, 7, "box", 40),
    (3, 8, "sphere", 40),
    (3, 9, "free", 30),
    (2, 4, "box", 40),
    (2, 5, "sphere", 40),
    (2, 6, "free", 30),
]


@pytest.mark.parametrize("cfg", FORM_CONFIGS, ids=lambda c: f"{c[0]}d-k{c[1]}-{c[2]}")
def test_form_closure_matches_cvxpy(cfg):
    d, k, kind, N = cfg
    rng = np.random.default_rng(200 + 11 * d + 7 * k + len(kind))
    g = random_batch(rng, N, k, d, kind, "frictionless")
    fast = solvers.form_closure(g)
    ref = solvers.form_closure(g, backend="cvxpy")
    np.testing.assert_array_equal(fast.closed, ref.closed)
    both = fast.closed & ref.closed
    assert_rel_close(fast.margin[both], ref.margin[both], "form closure margin")
    # frictionless contacts: exact force closure is form closure
    exact = solvers.force_closure_exact(g)
    decided = np.maximum(exact.margin, fast.margin) > 1e-6
    np.testing.assert_array_equal(exact.closed[decided], fast.closed[decided])


# ------------------------------------------------------- optimal forces vs cvxpy

FORCE_CONFIGS = [
    (3, 3, "sphere", "hard", 10),
    (3, 4, "sphere", None, 10),
    (3, 4, "box", ("soft", "hard", "frictionless", "soft"), 8),
    (3, 3, "free", None, 8),
    (2, 3, "sphere", ("hard", "frictionless", "hard"), 10),
    (2, 4, "free", None, 8),
]
OBJECTIVES = [("min_normal_sum", None), ("min_max_normal", None), ("max_margin", 10.0),
              ("min_norm", None)]


@pytest.mark.parametrize("cone", ["exact", "inscribed"])
@pytest.mark.parametrize("cfg", FORCE_CONFIGS, ids=lambda c: f"{c[0]}d-k{c[1]}-{c[2]}")
def test_optimal_forces_objective_matches_cvxpy(cfg, cone):
    d, k, kind, models, N = cfg
    rng = np.random.default_rng(300 + 11 * d + 7 * k + len(kind))
    models = models or random_models(rng, k, d)
    pool = random_batch(rng, 6 * N, k, d, kind, models)
    # mostly robustly closed grasps (feasible for every wrench), some that are not
    margin = np.atleast_1d(solvers.force_closure_exact(pool).margin)
    closed = np.nonzero(margin > 1e-3)[0][:N]
    other = np.nonzero(margin <= 1e-3)[0][: max(2, N // 3)]
    if kind != "free":
        assert closed.size >= N // 2
    g = pool.select(np.r_[closed, other])
    D = g.wrench_dim
    mismatches = []
    n_optimal = 0
    for i in range(g.batch_size):
        gi = g.select(i)
        w = rng.normal(size=D) * 0.5
        for objective, f_max in OBJECTIVES:
            fast = solvers.optimal_forces(gi, w, objective, max_normal_force=f_max, cone=cone)[0]
            ref = solvers.optimal_forces(gi, w, objective, max_normal_force=f_max, cone=cone,
                                         backend="cvxpy")[0]
            same = fast.status == ref.status
            if same and fast.status == "optimal":
                n_optimal += 1
                same = bool(rel_close(fast.objective_value, ref.objective_value, RTOL, ATOL))
                same &= fast.residual < 1e-6 * (1 + np.linalg.norm(w))
            if not same:
                mismatches.append((i, objective, fast.status, ref.status, fast.objective_value,
                                   ref.objective_value, fast.backend))
    assert not mismatches, f"{len(mismatches)} mismatches: {mismatches[:6]}"
    # closed grasps balance every wrench: at least the three objectives without a force
    # bound are optimal for them (the comparison is not vacuous)
    assert n_optimal >= 3 * closed.size


# ------------------------------------------ batches for the epsilon cross-checks

# (dim, k, kind, models, N); soft contacts only at k <= 4 to keep qhull fast
BATCH_CONFIGS = [
    (3, 3, "sphere", "hard", 80), (3, 4, "sphere", "hard", 80), (3, 5, "box", "hard", 60),
    (3, 6, "sphere", "hard", 60), (3, 4, "free", "hard", 60), (3, 6, "free", "hard", 40),
    (3, 3, "sphere", "soft", 60), (3, 4, "box", ("soft", "hard", "soft", "hard"), 60),
    (3, 4, "sphere", ("soft", "frictionless", "hard", "hard"), 40), (3, 5, "sphere", "mixed", 40),
    (2, 3, "sphere", "hard", 100), (2, 4, "box", "hard", 80), (2, 5, "free", "hard", 80),
    (2, 6, "sphere", "mixed", 80), (2, 3, "free", "mixed", 80),
]


@pytest.fixture(scope="module")
def batches():
    out = []
    for j, (d, k, kind, models, N) in enumerate(BATCH_CONFIGS):
        rng = np.random.default_rng(400 + j)
        if models == "mixed":
            models = random_models(rng, k, d)
        g = random_batch(rng, N, k, d, kind, models)
        out.append((g, np.atleast_1d(solvers.epsilon_l1(g))))
    return out


def test_batches_are_large_and_varied(batches):
    total = sum(g.batch_size for g, _ in batches)
    closed = sum(int((e > 0).sum()) for _, e in batches)
    assert total >= 1000
    assert 0.2 * total < closed < 0.9 * total


def test_linear_force_closure_iff_positive_epsilon(batches):
    mismatches = []
    for g, eps in batches:
        lin = solvers.force_closure_linear(g, m=8)
        bad = np.nonzero(lin.closed != (eps > 0))[0]
        mismatches += [(g.dim, g.num_contacts, int(i), float(eps[i]), float(lin.margin[i]))
                       for i in bad]
    assert not mismatches, mismatches[:10]


def test_epsilon_fast_path_equals_per_grasp_convex_hull(batches):
    n = 0
    for g, eps in batches:
        base = epsilon_l1_baseline(solvers.primitive_wrenches(g, 8))
        np.testing.assert_allclose(eps, base, rtol=0, atol=1e-12)
        n += g.batch_size
        if n >= 600:
            break
    assert n >= 500


@pytest.mark.parametrize("case", [
    (2, 2, "hard", 15), (2, 3, "hard", 15), (2, 4, ("hard", "frictionless", "hard", "hard"), 10),
    (3, 3, "hard", 12), (3, 2, ("soft", "hard"), 6), (3, 3, ("hard", "frictionless", "hard"), 6),
], ids=lambda c: f"{c[0]}d-k{c[1]}")
def test_qhull_matches_facet_enumeration(case):
    d, k, models, N = case
    rng = np.random.default_rng(500 + 10 * d + k)
    g = random_batch(rng, N, k, d, "sphere", models)
    m = 4
    e_q = np.atleast_1d(solvers.epsilon_l1(g, m=m, backend="qhull"))
    e_e = np.atleast_1d(solvers.epsilon_l1(g, m=m, backend="enumerate"))
    np.testing.assert_allclose(e_e, e_q, rtol=1e-9, atol=1e-10)
    W = solvers.primitive_wrenches(g, m)
    for i in range(N):
        fq = hull_facets(W[i].T, "qhull")
        fe = hull_facets(W[i].T, "enumerate")
        assert fq.full == fe.full
        assert fe.volume == pytest.approx(fq.volume, rel=1e-9, abs=1e-12)
        if fq.full:
            assert fe.epsilon() == pytest.approx(fq.epsilon(), rel=1e-9, abs=1e-10)
            # every enumerated facet plane is a qhull facet plane and vice versa
            for (A, a), (B, b) in (((fe.normals, fe.offsets), (fq.normals, fq.offsets)),
                                   ((fq.normals, fq.offsets), (fe.normals, fe.offsets))):
                dist = (np.abs(A[:, None, :] - B[None, :, :]).max(axis=2)
                        + np.abs(a[:, None] - b[None, :]))
                assert dist.min(axis=1).max() < 1e-7


# -------------------------------------------------- support function, worst wrench


def test_epsilon_is_the_minimum_of_the_support_function(batches):
    rng = np.random.default_rng(600)
    checked = 0
    for g, eps in batches[::2]:
        W = solvers.primitive_wrenches(g, 8)
        q = solvers.wrench_space_quality(g, 8)
        np.testing.assert_allclose(np.atleast_1d(q.epsilon_l1), eps, atol=1e-12)
        D = g.wrench_dim
        U = rng.normal(size=(2000, D))
        U /= np.linalg.norm(U, axis=1, keepdims=True)
        for i in np.nonzero(eps > 0)[0][:15]:
            support = (U @ W[i]).max(axis=1)  # h(u) = max_j u . w_j
            assert support.min() >= eps[i] - 1e-9
            u = -q.worst_wrench[i]  # the worst disturbance is minus the nearest facet's normal
            assert np.linalg.norm(u) == pytest.approx(1.0, abs=1e-9)
            assert (u @ W[i]).max() == pytest.approx(eps[i], abs=1e-9)
            checked += 1
        for i in np.nonzero(eps == 0)[0][:15]:
            u = q.worst_wrench[i]  # the unresisted wrench of the closure certificate
            if np.isfinite(u).all():
                assert (u @ W[i]).min() >= -1e-7
    assert checked >= 50


# ----------------------------------------------------------------- signed epsilon


@pytest.mark.parametrize("cfg", [(3, 3, "free", None, 20), (3, 4, "sphere", "hard", 15),
                                 (2, 3, "free", None, 20), (2, 2, "box", "hard", 15)],
                         ids=lambda c: f"{c[0]}d-k{c[1]}-{c[2]}")
def test_signed_epsilon(cfg):
    d, k, kind, models, N = cfg
    rng = np.random.default_rng(700 + 11 * d + k)
    models = models or random_models(rng, k, d)
    g = random_batch(rng, N, k, d, kind, models)
    W = solvers.primitive_wrenches(g, 8)
    eps = solvers.epsilon_l1(g)
    signed = solvers.signed_epsilon_l1(g)
    rank = solvers.numerical_rank(W)
    n_outside = 0
    for i in range(N):
        if eps[i] > 0:
            assert signed[i] == pytest.approx(eps[i], abs=1e-12)
            continue
        if rank[i] == g.wrench_dim:
            assert signed[i] < 0
            n_outside += 1
        dist = reference.hull_distance_cvxpy(W[i])
        assert abs(signed[i]) == pytest.approx(dist, rel=1e-6, abs=1e-6)
    assert n_outside > 0


# ----------------------------------------------------- epsilon_linf, Minkowski sums


@pytest.mark.parametrize("cfg", [(3, 3, "sphere", "hard", 25), (3, 3, "free", "mixed", 25),
                                 (3, 2, "sphere", "soft", 20), (2, 3, "sphere", "mixed", 40),
                                 (2, 4, "box", "hard", 40), (2, 5, "free", "hard", 40)],
                         ids=lambda c: f"{c[0]}d-k{c[1]}-{c[2]}")
def test_epsilon_linf_dominates_epsilon_l1(cfg):
    d, k, kind, models, N = cfg
    rng = np.random.default_rng(800 + 11 * d + k + len(kind))
    if models == "mixed":
        models = random_models(rng, k, d)
    g = random_batch(rng, N, k, d, kind, models)
    e1 = np.atleast_1d(solvers.epsilon_l1(g, m=4))
    einf = np.atleast_1d(solvers.epsilon_linf(g, m=4))
    # conv(union W_i) is inside sum_i conv({0} u W_i) ...
    bad = np.nonzero(einf < e1 - 1e-12)[0]
    assert bad.size == 0, f"{bad.size}/{N} grasps with eps_linf < eps_l1, e.g. " + ", ".join(
        f"#{i}: linf {einf[i]:.6g} < l1 {e1[i]:.6g}" for i in bad[:5])
    # ... and the origin is interior to one iff to the other (both mean force closure)
    np.testing.assert_array_equal(einf > 0, e1 > 0)


def brute_force_minkowski(W, counts):
    D = W.shape[0]
    sets, start = [], 0
    for c in counts:
        sets.append(np.vstack([np.zeros((1, D)), W[:, start:start + c].T]))
        start += c
    return np.array([np.sum(combo, axis=0) for combo in itertools.product(*sets)])


@pytest.mark.parametrize("case", [(2, 2, "hard"), (2, 3, ("hard", "frictionless", "hard")),
                                  (3, 3, "hard"), (3, 2, "soft"),
                                  (3, 3, ("soft", "hard", "frictionless"))],
                         ids=lambda c: f"{c[0]}d-k{c[1]}")
def test_minkowski_vertices_match_brute_force_sum(case):
    d, k, models = case
    rng = np.random.default_rng(900 + 10 * d + k)
    g = random_batch(rng, 6, k, d, "sphere", models)
    m = 4
    counts = contact_wrench_counts(g.models, m, d)
    W = solvers.primitive_wrenches(g, m)
    for i in range(g.batch_size):
        V = minkowski_vertices(W[i], counts)
        P = brute_force_minkowski(W[i], counts)
        hb = ConvexHull(P)
        hv = ConvexHull(V)
        assert hv.volume == pytest.approx(hb.volume, rel=1e-9)
        # V consists of sums of points (elements of P) ...
        dist = np.abs(V[:, None, :] - P[None, :, :]).max(axis=2).min(axis=1)
        assert dist.max() < 1e-12
        # ... and contains every extreme point of the brute-force sum
        ext = P[hb.vertices]
        dist = np.abs(ext[:, None, :] - V[None, :, :]).max(axis=2).min(axis=1)
        assert dist.max() < 1e-12
        fb = hull_facets(P, "qhull")
        fv = hull_facets(V, "qhull")
        assert fv.epsilon() == pytest.approx(fb.epsilon(), abs=1e-10)
        assert max(fv.epsilon(), 0.0) == pytest.approx(
            float(np.atleast_1d(solvers.epsilon_linf(g.select(i), m=m))[0]), abs=1e-12)


@pytest.mark.parametrize("case", [(2, 3, "sphere", "hard", 40), (2, 4, "box", "mixed", 30),
                                  (3, 4, "sphere", "hard", 10), (3, 3, "sphere", ("soft", "hard", "soft"), 10)],
                         ids=lambda c: f"{c[0]}d-k{c[1]}-{c[2]}")
def test_epsilon_linf_equals_epsilon_of_brute_force_minkowski_sum(case):
    d, k, kind, models, N = case
    rng = np.random.default_rng(950 + 10 * d + k)
    if models == "mixed":
        models = random_models(rng, k, d)
    g = random_batch(rng, N, k, d, kind, models)
    m = 4
    counts = contact_wrench_counts(g.models, m, d)
    W = solvers.primitive_wrenches(g, m)
    einf = np.atleast_1d(solvers.epsilon_linf(g, m=m))
    expected = np.zeros(N)
    for i in range(N):
        P = brute_force_minkowski(W[i], counts)
        expected[i] = max(hull_facets(P, "qhull").epsilon(), 0.0)
    assert (expected > 0).sum() >= N // 4  # enough closed grasps to compare
    assert_rel_close(einf, expected, "epsilon_linf vs brute-force Minkowski sum", 1e-9, 1e-10)


@functools.lru_cache(maxsize=1)
def _flipped_facet_case():
    """4 hard contacts, m = 8 (the benchmark's closed pool, seed 2, its grasp 6) and the
    epsilon of its brute-force Minkowski sum (9^4 points)."""
    g = bench_module("core").closed_pool(np.random.default_rng(2), 10, 4, 8).select(6)
    counts = contact_wrench_counts(g.models, 8, 3)
    P = brute_force_minkowski(solvers.primitive_wrenches(g, 8)[0], counts)
    return g, counts, hull_facets(P, "qhull").epsilon()


@pytest.mark.parametrize("seeded", [False, True], ids=["from-l1-points", "from-seeds"])
@pytest.mark.parametrize("per_round", [1, 2, 4, 6, 8])
def test_epsilon_linf_loop_survives_a_flipped_incremental_facet(per_round, seeded):
    # with 6 points a round, qhull's incremental run without premerging ended with a
    # flipped facet (the origin "outside", epsilon 0) and no error; such facets are now
    # refused and the hull rebuilt, and every round size gives the brute-force answer,
    # started from the L1 hull's points or from P's points along seed directions
    g, counts, expected = _flipped_facet_case()
    W, A = quality.framed_wrenches(g, 8)
    _, _, start = quality.nearest_facet(W[0], edges=8, frame=A[0])
    seeds = quality.linf_seeds(W[0], start, A[0]) if seeded else None
    eps = quality.epsilon_linf_single(W[0], counts, per_round=per_round, start=start, frame=A[0], seeds=seeds)
    assert expected > 0.1 and eps == pytest.approx(expected, rel=1e-9)


def test_seeded_epsilon_linf_loop_is_the_unseeded_one():
    """On 16 closed grasps (4 hard contacts, m = 8, the benchmark's pool): the loop started
    from P's points along the seed directions (whose hull mostly leaves the origin
    outside at first) ends on the same epsilon as the loop started from the L1 hull's
    points; and for a seed set whose Q holds the origin or not, a set that is not closed
    gives 0 (a facet with the origin outside it supports P)."""
    pool = bench_module("core").closed_pool(np.random.default_rng(5), 16, 4, 8)
    counts = contact_wrench_counts(pool.models, 8, 3)
    W, A = quality.framed_wrenches(pool, 8)
    outside_at_first = 0
    for i in range(pool.batch_size):
        eps_l1, _, start = quality.nearest_facet(W[i], edges=8, frame=A[i])
        assert eps_l1 > 0
        seeds = quality.linf_seeds(W[i], start, A[i])
        q0 = hull_facets(quality.unique_rows(quality.linf_support(W[i], counts, seeds)[0]), "qhull")
        outside_at_first += q0.epsilon() <= 0
        plain = quality.epsilon_linf_single(W[i], counts, start=start, frame=A[i])
        seeded = quality.epsilon_linf_single(W[i], counts, start=start, frame=A[i], seeds=seeds)
        assert seeded == pytest.approx(plain, rel=1e-9) and seeded >= eps_l1
    assert outside_at_first >= 1  # the refinement from outside ran
    # not closed: every contact pushes along +z, so no wrench has a negative z force
    P = np.array([[0.03, 0, 0], [-0.03, 0, 0], [0, 0.03, 0], [0, -0.03, 0]])
    g = solvers.make_grasp(P, np.tile([0.0, 0.0, 1.0], (4, 1)), friction=0.5)
    Wn = solvers.primitive_wrenches(g, 8)
    start = np.ones(Wn.shape[1], bool)
    for seeds in (np.vstack([np.eye(6), -np.eye(6)]), np.array([[0.0, 0, -1, 0, 0, 0]])):
        assert quality.epsilon_linf_single(Wn, counts, start=start, seeds=seeds) == 0.0


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_growing_hull_gives_the_facet_planes_of_one_hull(seed, monkeypatch):
    # qhull's incremental run through scipy's private wrapper, through the public
    # ConvexHull (what is used where the wrapper is missing), and one hull from scratch:
    # the same facet planes (their triangulations may differ), grown in three steps from
    # a grasp's primitive wrenches
    from graspq.solvers import hull as H

    rng = np.random.default_rng(seed)
    n = rng.normal(size=(4, 3))
    g = solvers.make_grasp(rng.normal(size=(4, 3)), n / np.linalg.norm(n, axis=1, keepdims=True), friction=0.6)
    P = np.asarray(solvers.primitive_wrenches(g, 8)).T
    order = rng.permutation(len(P))
    steps = [P[order[:12]], P[order[12:20]], P[order[20:]]]

    def grown():
        hull = H.GrowingHull(steps[0])
        for s in steps[1:]:
            hull.add(s)
        return hull

    def planes(f):
        return {tuple(x) for x in np.round(np.c_[f.normals, f.offsets], 7)}

    raw = grown()
    assert raw._raw and H._Qhull is not None  # the wrapper exists in the pinned scipy
    monkeypatch.setattr(H, "_Qhull", None)
    public = grown()
    assert not public._raw
    one = planes(H.facets_qhull(P, premerge=True))
    assert planes(raw.facets()) == planes(public.facets()) == one
