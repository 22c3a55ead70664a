"""The expanding-polytope loop of :func:`solvers.quality.epsilon_linf_single`, compiled, on
the hull of :mod:`solvers.beneath_beyond`.

The same iteration, bounds and stopping rule: Q = conv(support points of P found so far)
lies in the L-infinity GWS P, so eps(Q) <= eps(P) <= h_P(u) for every unit u; each round
evaluates h_P on the normals of the ``per_round`` facets of Q nearest the origin (those
below the best upper bound) and adds the support points that lie beyond their facets,
until the bounds meet. Offsets and support values are read in the wrenches' own frame:
W are conditioned wrenches A w, and a facet u' . w' <= b of them is
(A^T u') . w <= b, at distance b / |A^T u'|.

Here a round adds each new point to the compiled hull with its facet as the hint (the
point is beyond it), so a round costs its new facets. The answer is returned only from a
hull whose facets every point passes (:func:`beneath_beyond.outside_by` within
:data:`solvers.hull.HOLDS_RTOL`); anything else says so (``status``), and the caller takes
the qhull loop.
"""

from __future__ import annotations

import numba
import numpy as np

from . import beneath_beyond as bb

_jit = numba.njit(cache=True, nogil=True)

#: :data:`solvers.hull.HOLDS_RTOL`, the test an answer's hull passes (not imported: hull imports scipy)
HOLDS_RTOL = 1e-9
#: the SHA-256 of beneath_beyond.py, whose kernels numba compiles into this module's. numba
#: rebuilds a cached function when its own file changes, not when a callee's file does, so
#: this line changes with that file (tests/test_compiled_hull.py checks it)
HULL_SOURCE_SHA256 = "4b5351afb455285d95fb7f23b09b268ad1d409f1d78b6317ad002efc0a75c974"

#: statuses: beneath_beyond's, and one of the loop's own
OK, BROKEN, FLAT = bb.OK, bb.BROKEN, bb.FLAT
NOT_CONVERGED = 3


@_jit
def support(W, counts, u, point):  # pragma: no cover - compiled
    """h_P(u) = sum_i max(0, max_j u . w_ij) of P = sum_i conv({0} u W_i), W (D, M) split by
    ``counts``; the support point into ``point`` (D,)."""
    D = W.shape[0]
    point[:] = 0.0
    h = 0.0
    start = 0
    for c in counts:
        best, arg = 0.0, -1
        for j in range(start, start + c):
            s = 0.0
            for a in range(D):
                s += u[a] * W[a, j]
            if s > best:
                best, arg = s, j
        if arg >= 0:
            h += best
            for a in range(D):
                point[a] += W[a, arg]
        start += c
    return h


@_jit
def _distinct(pts, n, x):  # pragma: no cover - compiled
    for i in range(n):
        same = True
        for a in range(pts.shape[1]):
            if pts[i, a] != x[a]:
                same = False
                break
        if same:
            return False
    return True


@_jit
def _frame_scale(u, A):  # pragma: no cover - compiled
    """1 / |A^T u|: turns an offset or support value along u' into the original frame's."""
    D = A.shape[0]
    ss = 0.0
    for j in range(D):
        v = 0.0
        for i in range(D):
            v += u[i] * A[i, j]
        ss += v * v
    return 1.0 / np.sqrt(ss)


@_jit
def epsilon_linf(W, counts, seeds, backup, A, rtol, max_iter, per_round):  # pragma: no cover - compiled
    """(status, epsilon, rounds, points, facets made) of the L-infinity GWS of the
    conditioned wrenches W (D, M), split into contacts by ``counts`` (k,), in the frame of
    A (D, D). epsilon below 0 is the offset of a facet of P with the origin outside it:
    the grasp is not closed, and that is its distance from the origin.

    Q starts as the support points of ``seeds`` (S, D) (directions; duplicates dropped), and
    of ``backup`` (B, D) points of P as well when those span less than D dimensions.
    ``status`` is OK with the answer, or FLAT, BROKEN or NOT_CONVERGED with none (0).
    """
    D = W.shape[0]
    cap = seeds.shape[0] + backup.shape[0] + max_iter * per_round + 1
    pts = np.empty((cap, D))
    point = np.empty(D)
    n = 0
    for s in range(seeds.shape[0]):
        support(W, counts, seeds[s], point)
        if _distinct(pts, n, point):
            pts[n] = point
            n += 1
    fv, nb, fn, fb, alive, nf, centre, status = bb.start(pts, n, 1024)
    if status == bb.FLAT:
        for i in range(backup.shape[0]):
            if _distinct(pts, n, backup[i]):
                pts[n] = backup[i]
                n += 1
        fv, nb, fn, fb, alive, nf, centre, status = bb.start(pts, n, 1024)
    if status != bb.OK:
        return status, 0.0, 0, n, 0
    best_upper = np.inf
    near = np.empty(per_round, np.int64)
    near_off = np.empty(per_round)
    scale = np.zeros(fb.shape[0])
    scaled = 0  # facets below this index have their scale
    live = nf
    fresh = np.empty((per_round, D))
    hints = np.empty(per_round, np.int64)
    created = 0
    for rounds in range(max_iter):
        if nf > 2 * live + 64:  # mostly dead: compact, and the scales again
            nf = bb.compact(fv, nb, fn, fb, alive, nf)
            scaled = 0
        if scale.shape[0] < fb.shape[0]:
            scale = np.zeros(fb.shape[0])
            scaled = 0
        for f in range(scaled, nf):
            scale[f] = _frame_scale(fn[f], A)
        scaled = nf
        # the per_round nearest facets (scaled offsets), by insertion
        got = 0
        live = 0
        for f in range(nf):
            if not alive[f]:
                continue
            live += 1
            off = fb[f] * scale[f]
            if got < per_round or off < near_off[got - 1]:
                q = min(got, per_round - 1)
                while q > 0 and near_off[q - 1] > off:
                    near_off[q] = near_off[q - 1]
                    near[q] = near[q - 1]
                    q -= 1
                near_off[q] = off
                near[q] = f
                got = min(got + 1, per_round)
        lower = near_off[0]
        own = fb[near[0]]
        tol_own = rtol * max(1.0, own)
        nfresh = 0
        for i in range(got):
            f = near[i]
            if not near_off[i] < best_upper:
                break
            h = support(W, counts, fn[f], point)
            best_upper = min(best_upper, h * scale[f])
            # beyond its facet, and new: a point found again is one the hull already holds
            # (added, or left out as within its precision of a facet)
            if h > fb[f] + tol_own and _distinct(fresh, nfresh, point) and _distinct(pts, n, point):
                fresh[nfresh] = point
                hints[nfresh] = f
                nfresh += 1
        if best_upper - lower <= tol_own * scale[near[0]] or nfresh == 0:
            if bb.outside_by(pts, n, fn, fb, alive, nf) > HOLDS_RTOL:
                return bb.BROKEN, 0.0, 0, n, 0
            # lower is epsilon, or below 0 when a facet with the origin outside it supports P:
            # P then lies on one side of the origin (the grasp is not closed). With nothing new
            # to add and the bounds apart, the hull cannot be refined at its precision (rows of
            # very different scales: torsion rows of a micro-scale object a million times the
            # force rows), and lower, a lower bound, is the answer to that precision
            return bb.OK, lower, rounds, n, created
        for i in range(nfresh):
            pts[n] = fresh[i]
            n += 1
            before = nf
            fv, nb, fn, fb, alive, nf, status = bb.add(pts, n - 1, hints[i], fv, nb, fn, fb, alive, nf, centre)
            created += nf - before
            if status != bb.OK:
                return status, 0.0, 0, n, 0
    return NOT_CONVERGED, 0.0, max_iter, n, 0
