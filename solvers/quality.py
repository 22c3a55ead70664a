"""Grasp quality: the epsilon and delta measures of the grasp wrench space (GWS).

* ``epsilon_l1`` (Ferrari and Canny): distance from the origin to the nearest facet of
  conv(union of primitive wrenches), i.e. the largest wrench ball the grasp resists
  in every direction per unit total normal force. 0 when not force closed.
* ``epsilon_linf``: the same for the Minkowski sum over contacts of
  conv({0} u W_i) (per unit largest normal force).
* ``signed_epsilon_l1``: epsilon_l1 when closed, else minus the distance from the
  origin to the GWS (a continuous objective for optimisers).
* ``worst_wrench``: the unit external disturbance hardest to resist. For a closed grasp
  it is -u, u the outward normal of the nearest facet (the contacts can apply at most
  epsilon along u, which is what resisting -u takes); for a grasp that is not closed it
  is the unresisted wrench d of the closure certificate. The two agree in the limit,
  so the direction does not jump at the closure boundary.
* volume of the GWS and ``delta``, the radius of the D-ball with the same volume.
* epsilon and volume of the projections on force space and on torque space.
* the exact-cone epsilon_l1 is bracketed in :mod:`solvers.exact_cone`.

Batch first: all grasps' wrenches are built by numpy at once, the grasps that are
certainly not force closed are removed by exact vectorised separation tests, and the
rest go to qhull, on growing subsets of their wrenches (:func:`expanding_subset`)
rather than on all of them at once; a subset's hull that holds the origin proves
closure, and the positive-span LP runs only for a set whose early hulls do not.

Frames: screening and hulls work on the wrenches about the grasp's well-conditioned
frame (:mod:`solvers.frames`; closure does not depend on the frame, their numerics
do), and every facet found there is measured in the grasp's own frame (c, rho) through
the frame change A: the facet ``u' . w' <= h'`` is ``u . w <= h'/|A^T u'|`` with
``u = A^T u' / |A^T u'|``. So epsilon, its facet and the volume are those of the
wrenches about c over rho, without the cancellation of a hull taken there when c is far.
"""


from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from math import gamma as gamma_fn, pi

import numpy as np

from graspq.errors import InvalidInput
from graspq.limits import DEFAULTS, LIMITS

from .backends.clarabel_backend import solve_clarabel
from .closure_fast import positive_span_lp, separating_direction
from .closure_result import CLOSURE_TOL
from .cones import _unit_circle, primitive_wrenches
from .contacts import Grasp, all_hard
from .frames import conditioned, covector_back
from .grasp_map import numerical_rank
from .hull import (Facets, GrowingHull, exact_nearest, facets_hold, facets_qhull, hull_facets, hull_vertices,
                   simplex_facets)
from .program import ConvexProgram


def ball_volume(D: int, r: float = 1.0) -> float:
    """Volume of the D-dimensional ball of radius r."""
    return pi ** (D / 2) / gamma_fn(D / 2 + 1) * r**D


def delta_from_volume(volume, D: int):
    """Radius of the D-ball with the given volume (the delta measure)."""
    return (np.asarray(volume, float) / ball_volume(D)) ** (1.0 / D)


def _batch(W: np.ndarray) -> np.ndarray:
    return W[None] if W.ndim == 2 else W


def framed_wrenches(grasp: Grasp, m: int = DEFAULTS.cone_edges, pyramid: str = "inscribed"):
    """The primitive wrenches about the grasp's well-conditioned frame, W' (N, D, M), and
    the frame changes A (N, D, D) with ``W' = A W`` (:func:`solvers.frames.conditioned`)."""
    framed, A = conditioned(grasp)
    return _batch(primitive_wrenches(framed, m, pyramid)), A


def near_rows(offsets: np.ndarray, best_upper: float, lower: float):
    """The facets (indices, or all) whose supports a refinement round needs: those nearer
    than the best upper bound (ties kept, and the nearest always). The support of a set
    along a facet's normal is at least the facet's offset when the hull lies in the set,
    so the others can neither lower the bound nor be refined; on a large hull they are
    most of its facets."""
    if best_upper == np.inf:
        return slice(None)
    return np.flatnonzero(offsets <= max(best_upper + 1e-9 * max(1.0, abs(best_upper)), lower))


def facet_scale(f: Facets, frame: np.ndarray | None) -> np.ndarray:
    """Per facet of a hull of wrenches w' = A w: ``1 / |A^T u'|``, the factor that turns its
    offset, and any support value along its normal, into the original frame's."""
    if frame is None or f.offsets.size == 0:
        return np.ones(f.offsets.shape)
    v = f.normals @ frame  # rows A^T u' (covector_back's, without normalising them: only |.| is needed)
    return 1.0 / np.sqrt((v * v).sum(axis=1))


def in_frame(f: Facets, frame: np.ndarray | None) -> Facets:
    """The facets of a hull of wrenches w' = A w as facets of the hull of w (``frame`` = A)."""
    if frame is None or not f.full or f.offsets.size == 0:
        return f
    normals, norms = covector_back(frame, f.normals)  # offsets scale by 1 / |A^T u'| (facet_scale)
    volume = f.volume if np.isnan(f.volume) else f.volume / abs(np.linalg.det(frame))
    return Facets(normals, f.offsets / norms, volume, True)


def certainly_not_closed(W: np.ndarray) -> np.ndarray:
    """Exact, vectorised proofs that the origin is not inside conv(W) for W (N, D, M).

    True where the wrench set is rank deficient or some direction d has d . w_j >= 0
    for all j. Directions tried: the coordinate axes, the centroid of the wrenches, and
    the centroids of their force and torque parts. False means "undecided".
    """
    W = _batch(W)
    N, D, M = W.shape
    out = numerical_rank(W) < D
    if out.all():  # (two point contacts in 3-D, say): nothing left to test
        return out
    rest = np.flatnonzero(~out)
    Wr = W[rest]
    f = 3 if D == 6 else 2
    centroid = Wr.mean(axis=2)  # (n, D)
    # every direction at once: +-e_i, then the centroid and its force and torque parts
    dirs = np.concatenate([np.broadcast_to(_signed_axes(D), (len(rest), 2 * D, D)),
                           (centroid[:, None, :] * _part_masks(D, f))], axis=1)
    proj = np.einsum("nkd,ndm->nkm", dirs, Wr)
    out[rest] = ((proj >= 0).all(axis=2) & dirs.any(axis=2)).any(axis=1)
    return out


@lru_cache(maxsize=8)
def _signed_axes(D: int) -> np.ndarray:
    out = np.vstack([np.eye(D), -np.eye(D)])
    out.flags.writeable = False
    return out


@lru_cache(maxsize=8)
def _part_masks(D: int, f: int) -> np.ndarray:
    """(3, D): all of a wrench, its force part, its torque part."""
    out = np.ones((3, D))
    out[1, f:] = 0.0
    out[2, :f] = 0.0
    out.flags.writeable = False
    return out


def l1_facets(W: np.ndarray, backend: str = "qhull", screen: str = "lp",
              frames: np.ndarray | None = None) -> list[Facets | None]:
    """Hull facets of each grasp's wrench set; None where screening proved non-closure.

    ``screen``: "none" (hull every grasp), "vector" (numpy separation tests only) or
    "lp" (those, then the positive-span LP before any hull). ``frames`` (N, D, D): W are
    conditioned wrenches A w and the facets are returned as those of w (:func:`in_frame`).
    """
    W = _batch(W)
    N = W.shape[0]
    skip = np.zeros(N, bool) if screen == "none" else certainly_not_closed(W)
    out: list[Facets | None] = []
    for g in range(N):
        if skip[g]:
            out.append(None)
            continue
        if screen == "lp":
            margin, _, status = positive_span_lp(W[g])
            if status == "optimal" and margin <= CLOSURE_TOL * 1e-3:
                out.append(None)
                continue
        out.append(in_frame(hull_facets(W[g].T, backend), None if frames is None else frames[g]))
    return out


def nearest_facet_expanding(Wg: np.ndarray, backend: str = "qhull", rtol: float = 1e-12,
                            seeds: np.ndarray | None = None, start: np.ndarray | None = None):
    """epsilon_l1 and the outward normal of the nearest facet (None when epsilon is 0)
    of one wrench set (D, M), from hulls of growing subsets (:func:`expanding_subset`)."""
    eps, normal, _ = expanding_subset(Wg, backend, rtol, seeds, start)
    return eps, normal


def expanding_subset(Wg: np.ndarray, backend: str = "qhull", rtol: float = 1e-12,
                     seeds: np.ndarray | None = None, start: np.ndarray | None = None,
                     frame: np.ndarray | None = None, lp: bool = False):
    """epsilon_l1, the nearest facet's outward normal (None when epsilon is 0) and the
    subset (mask (M,)) of the wrenches (D, M) whose hull the loop ended on.

    Q = conv(a subset of the wrenches) lies inside the GWS P, so eps(Q) <= eps(P), and
    eps(P) <= h_P(u) = max_j u . w_j for every unit u. Start from the wrenches that are
    extreme along the force axes; each round adds, for every facet of Q closer
    than the best upper bound, the wrench extreme along its normal (while the origin is
    outside Q, only the facets it is outside of when all would more than double Q:
    VISIBLE_ONLY_ABOVE). When the bounds
    meet, the nearest facet of Q supports P: eps(P) = eps(Q), the same facet plane a
    hull of all wrenches finds. Small hulls are much cheaper than one hull of all M
    points, whose degenerate (coplanar per contact) structure makes qhull slow.
    ``seeds`` (S, D): more start directions (the near facets' normals of a similar set);
    ``start`` (M,): a mask of wrenches to start with besides (a similar set's final subset).
    ``frame`` (D, D): Wg are conditioned wrenches A w; the hulls are taken on them, the
    distances (epsilon, the bounds) and the returned normal are those of w. Whether a
    facet supports P does not depend on the frame and is tested on Wg.
    ``lp``: the positive-span LP has not screened the set. A hull Q holding the origin
    proves closure (Q lies in P), and closed sets' second hull almost always holds it;
    so the LP runs only when a full hull after the first still leaves the origin
    outside, and a zero margin answers 0 (not closed).
    """
    D, M = Wg.shape
    points = Wg.T
    n_force = 3 if D == 6 else 2
    chosen = np.zeros(M, bool)
    # the wrenches extreme along +-(force axes): the fewest seeds measured fastest
    forces = Wg[:n_force]
    chosen[forces.argmax(axis=1)] = True
    chosen[forces.argmin(axis=1)] = True
    if seeds is not None and len(seeds):
        chosen[np.argmax(seeds @ Wg, axis=1)] = True
    if start is not None:
        chosen |= start
    best_upper = np.inf
    # Rounds read their hulls unchecked (see _RoundHulls); a round that would answer tests
    # its facets first, and is taken again by the checked path when one is flipped.
    checked = backend != "qhull"
    hulls = _RoundHulls(points, backend)
    full_rounds = 0
    while True:
        f = hulls.facets(chosen, checked)
        if f is None or not f.full:
            if chosen.all():
                if not checked:
                    checked = True
                    continue
                return 0.0, None, chosen
            # grow a flat start by the wrench farthest along minus the current centroid
            rest = np.flatnonzero(~chosen)
            c = points[chosen].mean(axis=0)
            chosen[rest[np.argmax(points[rest] @ -c)]] = True
            checked = backend != "qhull"
            continue
        scale = facet_scale(f, frame)  # offsets and supports in the wrenches' own frame
        offsets = f.offsets * scale
        near = int(np.argmin(offsets))
        lower = float(offsets[near])
        own = f.offsets[near]  # the nearest facet's offset where the hull was taken
        full_rounds += 1
        if lp and lower <= 0 and full_rounds >= 2:
            lp = False
            margin, _, status = positive_span_lp(Wg)
            if status == "optimal" and margin <= CLOSURE_TOL * 1e-3:
                return 0.0, None, chosen
        rows = near_rows(offsets, best_upper, lower)
        h = f.normals[rows] @ Wg
        j = np.argmax(h, axis=1)
        h_p = h[np.arange(len(h)), j]
        own_offsets = f.offsets[rows]
        if lower > 0:  # (h_P along any unit direction bounds eps(P), checked facets or not)
            best_upper = min(best_upper, float((h_p * scale[rows]).min()))
        supported = h_p <= own_offsets + rtol * max(1.0, abs(own))
        grow = (offsets[rows] < best_upper) & ~supported
        new = j[grow][~chosen[j[grow]]]
        if lower <= 0 and new.size > VISIBLE_ONLY_ABOVE * chosen.sum():
            visible = grow & (own_offsets <= 0)  # the facets the origin is outside of: they grow Q over it
            new = np.unique(j[visible][~chosen[j[visible]]])
        met = lower > 0 and best_upper - lower <= rtol * max(1.0, own) * scale[near]
        outside = lower <= 0 and bool((supported & (own_offsets <= 0)).any())
        if (met or outside or new.size == 0) and f.joggle > 0:
            # a joggled hull's planes are within its joggle only: the answer comes from
            # the exact planes of its nearest facets, or from the checked path
            exact = exact_nearest(f, points[chosen], scale)
            if exact is None:
                checked = True
                continue
            answer, grow_by = _answer_exact(exact, Wg, frame, best_upper, rtol)
            if answer is not None:
                return (*answer, chosen)
            if chosen[grow_by]:  # the exact nearest plane is not supporting yet its point is in: settle it checked
                checked = True
                continue
            chosen[grow_by] = True
            continue
        if (met or outside or new.size == 0) and not checked:
            checked = True
            if not facets_hold(f, points[chosen]):
                hulls.forget_grown()  # (if it came from the incremental run, that run is spoilt)
                continue  # a flipped facet: this round again, by the checked path
        if met:
            return lower, _normal(f, frame, near), chosen
        if outside:
            return 0.0, None, chosen  # a facet of P with the origin outside it: not closed
        if new.size == 0:
            return (lower, _normal(f, frame, near), chosen) if lower > 0 else (0.0, None, chosen)
        chosen[new] = True
        checked = backend != "qhull"


class _RoundHulls:
    """The hull of each round of :func:`expanding_subset` over the wrenches ``points``
    (M, D), chosen by ``chosen`` (M,): None below D + 1 of them.

    Checked: :func:`hull.hull_facets` ('Q0' tested by holds(), else qhull's default).
    Unchecked: the first simplex by its inverse; then, above GROW_MIN_WRENCHES, one
    incremental 'Q0' run (:class:`hull.GrowingHull`) that a round adding at most
    1 / GROW_MAX_SHARE of its set adds to, else a new one; below that, or once a 'Q0'
    run has stopped on a precision error, new 'Q0' runs and after such an error joggled
    ones (:func:`hull.facets_joggled`, whose answers need :func:`hull.exact_nearest`).
    """

    def __init__(self, points: np.ndarray, backend: str):
        self.points, self.backend = points, backend
        self.joggle = False
        self.forget_grown()

    def forget_grown(self) -> None:
        self.grown, self.in_grown = None, np.zeros(len(self.points), bool)

    def facets(self, chosen: np.ndarray, checked: bool) -> Facets | None:
        n, D = int(chosen.sum()), self.points.shape[1]
        if n <= D:
            return None
        if checked:
            return hull_facets(self.points[chosen], self.backend, premerge=False)
        if n == D + 1:
            return simplex_facets(self.points[chosen])
        if not self.joggle and n > GROW_MIN_WRENCHES:
            added = chosen & ~self.in_grown
            if self.grown is not None and added.sum() * GROW_MAX_SHARE <= n:
                self.grown.add(self.points[added])
            else:
                self.grown = GrowingHull(self.points[chosen], fallback=False)
            self.in_grown = chosen.copy()
            if self.grown.ok:
                return self.grown.facets(checked=False)
            self.forget_grown()  # a precision error: from now on joggled runs
            self.joggle = True
        f = facets_qhull(self.points[chosen], premerge=False, checked=False, joggle=self.joggle)
        self.joggle = self.joggle or f.joggle > 0
        return f


def _answer_exact(exact: Facets, Wg: np.ndarray, frame: np.ndarray | None, best_upper: float,
                  rtol: float):
    """From the exact nearest planes of a loop's hull Q (:func:`hull.exact_nearest`):
    (epsilon, normal), or None when Q's nearest facet does not support P yet (the loop goes
    on), and the wrench extreme along that facet's normal (the one to add then). The
    nearest of them is Q's nearest facet: eps(P) = eps(Q) when the bounds meet or when P
    has no point beyond that facet; a non-positive offset then means not closed."""
    scale = facet_scale(exact, frame)
    offsets = exact.offsets * scale
    near = int(np.argmin(offsets))
    lower, own = float(offsets[near]), float(exact.offsets[near])
    support = exact.normals[near] @ Wg
    extreme = int(np.argmax(support))
    met = lower > 0 and best_upper - lower <= rtol * max(1.0, own) * scale[near]
    supported = float(support[extreme]) <= own + rtol * max(1.0, abs(own))
    if not (met or supported):
        return None, extreme
    return ((lower, _normal(exact, frame, near)) if lower > 0 else (0.0, None)), extreme


def _normal(f: Facets, frame: np.ndarray | None, i: int) -> np.ndarray:
    """Facet i's outward unit normal in the wrenches' own frame."""
    return f.normals[i] if frame is None else covector_back(frame, f.normals[i])[0]


def epsilon_from_facets(facets: list[Facets | None]) -> np.ndarray:
    return np.array([0.0 if f is None else max(f.epsilon(), 0.0) for f in facets])


def epsilon_l1(grasp: Grasp, m: int = DEFAULTS.cone_edges, pyramid: str = "inscribed", backend: str = "qhull",
               screen: str = "lp"):
    """Ferrari-Canny epsilon over conv(union_i W_i); 0 when not force closed.

    Torques are about the grasp's centre and divided by its torque scale.

    >>> from graspq.solvers import make_grasp
    >>> g = make_grasp([[1, 0], [-1, 0], [0, 1], [0, -1]],
    ...                [[-1, 0], [1, 0], [0, -1], [0, 1]], friction=0.5)
    >>> round(float(epsilon_l1(g)), 6)
    0.5
    """
    if grasp.single and grasp.dim == 3 and screen != "none" and all_hard(grasp.models):
        from . import single_grasp as lean

        # one compiled call for the wrenches, the frame and the rank screen (a single call's cost)
        W, A, rank = lean.framed_hard_wrenches(grasp.positions[0], grasp.frames[0], grasp.friction[0],
                                               grasp.center[0], float(grasp.torque_scale[0]), *_unit_circle(m, pyramid))
        if rank < W.shape[0]:
            return np.float64(0.0)
        # the screens of nearest_facets_screened for one set, the separation tests compiled
        lazy = screen == "lp" and backend == "qhull"
        if lazy and single_hull(W.shape[1], m):
            screen = "rank"
        if screen != "rank" and lean.separated(W):
            return np.float64(0.0)
        if screen == "lp" and not lazy and not len(screened(W[None], "lp")):
            return np.float64(0.0)
        return np.float64(nearest_facet(W, backend, edges=m, frame=A, lp=lazy)[0])
    W, A = framed_wrenches(grasp, m, pyramid)
    if backend == "qhull" and _two_soft_fingers(grasp):
        return grasp.unbatch(_epsilon_two_soft_screened(W, m, backend, A))
    return grasp.unbatch(epsilon_l1_screened(W, backend, screen, m, A))


def _two_soft_fingers(grasp: Grasp) -> bool:
    """Two soft fingers with friction in 3-D: the structured facet enumeration applies."""
    from .contacts import ContactModel

    return (grasp.dim == 3 and grasp.models == (ContactModel.SOFT, ContactModel.SOFT)
            and bool(np.all(grasp.friction > 0)))


def _epsilon_two_soft_screened(W: np.ndarray, m: int, backend: str, frames: np.ndarray) -> np.ndarray:
    from .two_contacts import epsilon_two_soft

    out = np.zeros(len(W))
    todo = np.flatnonzero(~certainly_not_closed(W))
    if todo.size:
        eps = epsilon_two_soft(W[todo], m, frame=frames[todo])
        out[todo] = eps
        for g in todo[np.isnan(eps)]:  # degenerate geometry: the general path
            out[g] = nearest_facet(W[g], backend, edges=m, frame=frames[g])[0]
    return out


def epsilon_l1_screened(W: np.ndarray, backend: str = "qhull", screen: str = "lp",
                        edges: int | None = None, frames: np.ndarray | None = None) -> np.ndarray:
    """epsilon_l1 of a batch of wrench sets (N, D, M): screening, then the fast hull paths
    (``edges``: the pyramids' m, for :func:`nearest_facet`'s choice; ``frames`` as for
    :func:`nearest_facets_screened`)."""
    return nearest_facets_screened(W, backend, screen, edges, frames)[0]


def screened(W: np.ndarray, screen: str = "lp") -> np.ndarray:
    """Indices of the wrench sets (N, D, M) that screening does not prove not closed.

    ``screen``: "none" (every set), "rank" (the full-rank sets), "vector" (those passing
    the numpy separation tests of :func:`certainly_not_closed` too) or "lp" (those, then
    the positive-span LP)."""
    W = _batch(W)
    if screen == "none":
        return np.arange(W.shape[0])
    if screen == "rank":
        return np.flatnonzero(numerical_rank(W) == W.shape[1])
    todo = np.flatnonzero(~certainly_not_closed(W))
    if screen != "lp":
        return todo
    keep = []
    for g in todo:
        margin, _, status = positive_span_lp(W[g])
        if not (status == "optimal" and margin <= CLOSURE_TOL * 1e-3):
            keep.append(g)
    return np.array(keep, dtype=int)


def nearest_facets_screened(W: np.ndarray, backend: str = "qhull", screen: str = "lp",
                            edges: int | None = None, frames: np.ndarray | None = None):
    """epsilon_l1 (N,) and the nearest facets' outward normals (None where epsilon is 0)
    of a batch of wrench sets, skipping the sets that screening proves not closed.
    ``frames`` (N, D, D): W are conditioned wrenches A w, the answers are those of w."""
    W = _batch(W)
    N = W.shape[0]
    eps, normals = np.zeros(N), [None] * N
    lazy = screen == "lp" and backend == "qhull"
    if lazy:  # one hull decides closure too; the loop runs the LP only if its hulls leave it open
        # A single grasp on the one-hull path is screened by rank only (the separation
        # tests cost a tenth to a sixth of its call on closed grasps, and its hull decides
        # the rest); a batch keeps them: they cost little a grasp there.
        screen = "rank" if N == 1 and single_hull(W.shape[2], edges) else "vector"
    for g in screened(W, screen):
        eps[g], normals[g], _ = nearest_facet(W[g], backend, edges=edges,
                                              frame=None if frames is None else frames[g], lp=lazy)
    return eps, normals


# The expanding loop pays when the wrench set is large (coplanar contact by contact: what
# makes one hull of all of them slow). Below EXPANDING_MIN_WRENCHES wrenches one 'Q0' hull
# of all of them is faster; so it is for pyramids of fewer than EXPANDING_MIN_EDGES edges
# up to EXPANDING_MIN_WRENCHES_FEW_EDGES wrenches, beyond which 'Q0' runs on all of them
# hit precision errors (and the default run after them) while the loop's small hulls do
# not (measured for k = 3..16, m = 4, 8, 16: bench/core.py, single_call). Three 8-edge
# contacts (24 wrenches) are still one hull: 0.58 ms median and 0.69 ms worst against the
# loop's 0.74 and 1.39 ms, and 2.2 ms for qhull's default run (8 closed grasps).
EXPANDING_MIN_WRENCHES = 25
# The loop's rounds of more than GROW_MIN_WRENCHES wrenches keep their hull incremental,
# and a round adding at most 1 / GROW_MAX_SHARE of its set adds to the last round's hull:
# 3 points added to a hull of 20 cost 0.64 ms against 1.22 ms for a new run, 1 added to 54
# 2.7 against 10.8 ms. Measured on 12 closed grasps a cell (the call over its final hull
# and LP, median): k = 4, m = 8 2.28 -> 2.01; k = 8, m = 8 2.24 -> 1.84; k = 6, m = 16
# 2.47 -> 2.20; from 8 or 20 wrenches on no better.
GROW_MIN_WRENCHES = 14
GROW_MAX_SHARE = 3
EXPANDING_MIN_EDGES = 8
EXPANDING_MIN_WRENCHES_FEW_EDGES = 32


# A round with the origin still outside Q whose facets would bring in more new wrenches
# than Q has brings in only those of the facets the origin is outside of (the ones that
# grow Q over it). Measured on 8 closed grasps a cell, k = 3..16, m = 4 and 8, against
# bringing in all: medians 0.99-1.05x, single grasps up to 3.3x faster and at worst 0.86x;
# nine 4-edge contacts whose loop ran 6, 7, 11, 26, 28 wrenches (as slow as one plain hull
# of all 36) now run 6, 7, 11, 12, 19, 21 (2.5x faster). Limiting every such round
# measured worse (down to 0.5x on some grasps), as did limiting from half of Q's size.
VISIBLE_ONLY_ABOVE = 1.0


def single_hull(M: int, edges: int | None = None) -> bool:
    """One hull of all M wrenches (True) or the expanding loop, for m-edge pyramids."""
    few_edges = edges is not None and edges < EXPANDING_MIN_EDGES
    return M < (EXPANDING_MIN_WRENCHES_FEW_EDGES if few_edges else EXPANDING_MIN_WRENCHES)


def nearest_facet(Wg: np.ndarray, backend: str = "qhull", seeds: np.ndarray | None = None,
                  start: np.ndarray | None = None, edges: int | None = None,
                  frame: np.ndarray | None = None, lp: bool = False):
    """(epsilon_l1, outward normal of the nearest facet or None, mask of the wrenches
    whose hull gave it) of one screened set (D, M); ``seeds``, ``start`` and ``frame`` as
    for :func:`expanding_subset`. One hull of all wrenches or the expanding loop, by M and
    the pyramids' ``edges`` m (None: by M alone)."""
    if single_hull(Wg.shape[1], edges):
        f = _one_hull(Wg.T, backend, frame)
        e = f.epsilon()
        everything = np.ones(Wg.shape[1], bool)
        return (e, f.nearest(), everything) if e > 0 else (0.0, None, everything)
    return expanding_subset(Wg, backend, seeds=seeds, start=start, frame=frame, lp=lp)


def _one_hull(points: np.ndarray, backend: str, frame: np.ndarray | None) -> Facets:
    """Facets of conv(points) (M, D) in the wrenches' own frame, enough for epsilon and the
    nearest facet: an unchecked :func:`hull.facets_qhull` run (a 'Q0' run; after its
    precision error a flat set's no facets, or a joggled run, whose exact nearest planes
    :func:`hull.exact_nearest` lays), tested; qhull's default run where that fails."""
    f = None
    if backend == "qhull":
        f = facets_qhull(points, premerge=False, checked=False)
        if f.joggle > 0:
            f = exact_nearest(f, points, facet_scale(f, frame))
        elif not facets_hold(f, points):
            f = None  # a flipped 'Q0' facet
    return in_frame(hull_facets(points, backend) if f is None else f, frame)


def hull_distance(W: np.ndarray, time_limit: float = DEFAULTS.solver_time_limit_s) -> float:
    """Euclidean distance from the origin to conv(columns of W (D, M)); SOCP (Clarabel).

    min t  s.t.  ||W lambda|| <= t,  lambda >= 0,  sum lambda = 1.

    NaN when the solver does not finish (numerically hopeless wrenches, e.g. contacts
    10,000 km from a centimetre object): undecided, which answers show as null.
    """
    D, M = W.shape
    prog = _distance_program(W)
    sol = solve_clarabel(prog, ("hull_distance", D, M), lambda: _distance_program(np.ones((D, M))),
                         time_limit)
    if sol.status != "optimal":
        return float("nan")
    return max(float(sol.x[-1]), 0.0)


def _distance_program(W: np.ndarray) -> ConvexProgram:
    D, M = W.shape
    n = M + 1
    q = np.zeros(n)
    q[M] = 1.0
    A_eq = np.zeros((1, n))
    A_eq[0, :M] = 1.0
    A_in = np.zeros((M, n))
    A_in[:, :M] = -np.eye(M)
    A_soc = np.zeros((D + 1, n))
    A_soc[0, M] = -1.0
    A_soc[1:, :M] = -W
    return ConvexProgram(n, q, None, A_eq, np.ones(1), A_in, np.zeros(M), [(A_soc, np.zeros(D + 1))])


def signed_epsilon_l1(grasp: Grasp, m: int = DEFAULTS.cone_edges, pyramid: str = "inscribed", backend: str = "qhull"):
    """epsilon_l1 when force closed, else -(distance from the origin to the GWS)."""
    W, A = framed_wrenches(grasp, m, pyramid)
    facets = l1_facets(W, backend, "vector", A)
    return grasp.unbatch(_signed(_batch(primitive_wrenches(grasp, m, pyramid)), facets))


def _signed(W, facets) -> np.ndarray:
    out = np.zeros(len(facets))
    for g, f in enumerate(facets):
        e = 0.0 if f is None else f.epsilon()
        out[g] = e if e > 0 else -hull_distance(W[g])
    return out


def minkowski_vertices(W: np.ndarray, counts: list[int]) -> np.ndarray:
    """Vertices of sum_i conv({0} u W_i), W (D, M) split into contacts by ``counts``.

    Summed one contact at a time, keeping only the extreme points after each sum.
    Shape: ``(V, D)``.
    """
    D = W.shape[0]
    start = 0
    S = np.zeros((1, D))
    for c in counts:
        P = np.vstack([np.zeros((1, D)), W[:, start:start + c].T])
        start += c
        S = hull_vertices((S[:, None, :] + P[None, :, :]).reshape(-1, D))
    return S


def linf_support(W: np.ndarray, counts: list[int], U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Support points and values of sum_i conv({0} u W_i) for directions U (F, D).

    The support of a Minkowski sum is the sum of supports:
    ``h(u) = sum_i max(0, max_j u . w_ij)``. Returns points (F, D) and values (F,).
    """
    U = np.atleast_2d(U)
    points = np.zeros((len(U), W.shape[0]))
    values = np.zeros(len(U))
    start = 0
    for c in counts:
        block = W[:, start:start + c]
        start += c
        s = U @ block
        j = np.argmax(s, axis=1)
        best = s[np.arange(len(U)), j]
        on = best > 0
        points[on] += block[:, j[on]].T
        values += np.where(on, best, 0.0)
    return points, values


def unique_rows(X: np.ndarray) -> np.ndarray:
    """The distinct rows of X (n, D), sorted lexicographically: ``np.unique(X, axis=0)``
    for the few rows of a round, without its structured-array sort (a tenth of an
    L-infinity loop's time).

    >>> unique_rows(np.array([[1.0, 2.0], [0.0, 5.0], [1.0, 2.0]])).tolist()
    [[0.0, 5.0], [1.0, 2.0]]
    """
    if len(X) < 2:
        return X.copy()
    X = X[np.lexsort(X.T[::-1])]
    keep = np.empty(len(X), bool)
    keep[0] = True
    keep[1:] = (X[1:] != X[:-1]).any(axis=1)
    return X[keep]


def epsilon_linf_single(W: np.ndarray, counts: list[int], backend: str = "qhull",
                        rtol: float = 1e-10, max_iter: int = 500, per_round: int = 4,
                        start: np.ndarray | None = None, frame: np.ndarray | None = None,
                        seeds: np.ndarray | None = None) -> float:
    """epsilon of the L-infinity GWS without forming the whole Minkowski sum.

    Expanding-polytope iteration. Q = conv(support points found so far) lies inside
    the GWS P, so eps(Q) <= eps(P); and eps(P) <= h_P(u) for every unit u. Each round
    evaluates h_P on the normals of the ``per_round`` facets of Q nearest the origin
    (among those closer than the best upper bound), and adds the support points of
    those that do not yet support P. It stops when the bounds meet: the nearest facet
    of Q then supports P and eps(P) = eps(Q). Q starts as the L1 GWS (every primitive
    wrench is a point of P: that contact alone at unit force), which holds the origin
    when the grasp is closed (``start``, a mask of the wrenches: a subset whose hull
    holds it, such as the L1 loop's final one), and grows by a few points a round on one
    incremental hull:
    a hull of all support points of many directions would have tens of thousands of
    facets (sums of coplanar cone edges), the nearest ones need only a few.
    ``frame`` (D, D): W are conditioned wrenches A w, epsilon is that of w (as for
    :func:`expanding_subset`).

    ``seeds`` (S, D): directions whose support points of P start Q instead (vertices of P,
    where the primitive wrenches are mostly inside it: the loop's hulls then have fewer
    facets, and it takes about half the time). Q need not hold the origin then: while it does not,
    rounds refine the facets nearest it (the most negative offsets), and a facet with
    the origin on its outer side that supports P proves epsilon 0. ``start`` (or all of
    W) is added if the seeds' points span less than D dimensions.
    """
    if seeds is not None and backend == "qhull":
        points = unique_rows(linf_support(W, counts, seeds)[0])
        backup = W.T[start] if start is not None else W.T.copy()
    else:
        points, backup = (W.T[start] if start is not None else W.T.copy()), None
    hull = GrowingHull(points) if backend == "qhull" else None
    best_upper = np.inf
    checked = hull is None  # rounds read the incremental hull unchecked; answers come checked
    for _ in range(max_iter):
        facets = hull.facets(checked) if hull is not None else hull_facets(points, backend, premerge=False)
        if not facets.full and backup is not None:
            hull.add(backup)
            points, backup = np.vstack([points, backup]), None
            continue
        if not facets.full or (seeds is None and facets.epsilon() <= 0):
            if not (checked or facets_hold(facets, hull.points)):
                checked = True  # a flipped facet: this round again, from a checked hull
                continue
            return 0.0
        scale = facet_scale(facets, frame)  # offsets and supports in the wrenches' own frame
        offsets = facets.offsets * scale
        order = np.argsort(offsets)
        lower, own = float(offsets[order[0]]), float(facets.offsets[order[0]])
        near = order[offsets[order] < best_upper][:per_round]
        new_points, h = linf_support(W, counts, facets.normals[near])
        # (h_P along any unit direction bounds eps(P), checked facets or not)
        best_upper = min(best_upper, float((h * scale[near]).min(initial=np.inf)))
        if best_upper - lower <= rtol * max(1.0, own) * scale[order[0]]:
            if not (checked or facets_hold(facets, hull.points)):
                checked = True
                continue
            return max(lower, 0.0)  # (below 0 only from seeds: P then lies on one side of the origin)
        if not checked and not facets_hold(facets, hull.points, rows=near):
            checked = True  # a facet refined here is flipped: its support points may be in the hull already
            continue
        checked = hull is None
        fresh = unique_rows(new_points[h > facets.offsets[near] + rtol * max(1.0, own)])
        if len(fresh):  # a point found again is one the hull already holds (or left out as coplanar)
            fresh = fresh[~(fresh[:, None, :] == points[None, :, :]).all(axis=2).any(axis=1)]
        if not len(fresh):
            if lower <= 0:
                return 0.0  # (checked) a facet with the origin outside it supports P: not closed
            # nothing new, the bounds apart: the hull cannot be refined at its precision (rows
            # of very different scales), and lower, a lower bound, is the answer to it
            if not (checked or facets_hold(facets, hull.points)):
                checked = True
                continue
            return lower
        if hull is not None:
            hull.add(fresh)
        points = np.vstack([points, fresh])
    raise RuntimeError("L-infinity epsilon did not converge")


#: how many of the L1 hull's nearest facets seed the L-infinity loop (besides +-e_i): 2 to
#: 6 measured alike on 16 closed grasps (k = 4, m = 8), about half the time of starting
#: from the L1 hull's own points
LINF_SEED_FACETS = 4


def linf_seeds(Wg: np.ndarray, start: np.ndarray, frame: np.ndarray | None) -> np.ndarray:
    """Start directions for :func:`epsilon_linf_single` of a closed set Wg (D, M): the
    normals of the LINF_SEED_FACETS facets nearest the origin of the hull of Wg's subset
    ``start`` (the L1 loop's final one; nearest in the wrenches' own frame) and +-e_i."""
    f = hull_facets(Wg.T[start], premerge=False)
    near = np.argsort(f.offsets * facet_scale(f, frame))[:LINF_SEED_FACETS]
    D = Wg.shape[0]
    return np.vstack([f.normals[near], np.eye(D), -np.eye(D)])


#: a compiled L-infinity answer of at most this leaves the verdict to the L1 path (closure
#: decided as for epsilon_l1; so near the boundary the two could disagree by rounding)
LINF_COMPILED_MIN = 1e-9


def linf_compiled(Wg: np.ndarray, counts: list[int], frame: np.ndarray,
                  rtol: float = 1e-10, max_iter: int = 5000, per_round: int = 1) -> float | None:
    """:func:`epsilon_linf_single` of one set Wg (D, M) on the compiled hull
    (:mod:`solvers.linf_loop`), started from the support points of P along +-e_i (Wg's own
    points added if those are flat), refining the nearest facet a round (its rounds cost
    microseconds: 1 a round adds the fewest points, and symmetric grasps with many tied
    facets need hundreds of rounds: 509 for 12 contacts on a cube's faces at m = 4, in
    0.2 s, where the qhull loop takes 6 s); None where that loop cannot answer (a precision
    failure of its hull, or an answer of at most LINF_COMPILED_MIN, where the verdict is
    left to the L1 path): the caller then takes the qhull loop."""
    from . import linf_loop

    D = Wg.shape[0]
    status, eps, *_ = linf_loop.epsilon_linf(
        np.ascontiguousarray(Wg), np.asarray(counts, np.int64), _signed_axes(D), np.ascontiguousarray(Wg.T),
        np.ascontiguousarray(frame), rtol, max_iter, per_round)
    # P holds the origin (every contact may push nothing), so an answer below 0 is the
    # stopping tolerance's: whether the grasp is closed is the L1 path's to say
    return eps if status == linf_loop.OK and eps > LINF_COMPILED_MIN else None


def epsilon_linf(grasp: Grasp, m: int = DEFAULTS.cone_edges, pyramid: str = "inscribed", backend: str = "qhull"):
    """epsilon over the Minkowski sum of the contacts' conv({0} u W_i) (L-infinity GWS).

    Zero exactly when the grasp is not force closed (the same condition as for L1).
    Each grasp the first screen leaves open goes to the compiled loop
    (:func:`linf_compiled`); where it gives no answer (not closed, or a precision failure
    of its hull) the L1 path decides closure and a closed grasp takes the qhull loop
    (:func:`epsilon_linf_single`), seeded from the L1 hull.
    """
    from .cones import contact_wrench_counts

    W, A = framed_wrenches(grasp, m, pyramid)
    counts = contact_wrench_counts(grasp.models, m, grasp.dim)
    out = np.zeros(len(W))
    lazy = backend == "qhull"  # the L1 loop runs the LP only if its hulls leave closure open
    for g in screened(W, "vector" if lazy else "lp"):
        if lazy:
            eps = linf_compiled(W[g], counts, A[g])
            if eps is not None:
                out[g] = eps
                continue
        eps, _, start = nearest_facet(W[g], backend, edges=m, frame=A[g], lp=lazy)
        if eps > 0:  # closed: the L-infinity loop starts from P's points along the L1 hull's nearest facets
            out[g] = epsilon_linf_single(W[g], counts, backend, start=start, frame=A[g],
                                         seeds=linf_seeds(W[g], start, A[g]) if backend == "qhull" else None)
    return grasp.unbatch(out)


@dataclass
class WrenchSpaceQuality:
    """Per grasp (arrays of length N, or scalars for one grasp)."""

    epsilon_l1: np.ndarray
    signed_epsilon_l1: np.ndarray | None
    volume_l1: np.ndarray | None
    delta_l1: np.ndarray | None
    worst_wrench: np.ndarray  # (N, D)
    epsilon_force: np.ndarray | None
    volume_force: np.ndarray | None
    epsilon_torque: np.ndarray | None
    volume_torque: np.ndarray | None


def wrench_space_quality(grasp: Grasp, m: int = DEFAULTS.cone_edges, pyramid: str = "inscribed",
                         backend: str = "qhull", signed: bool = False, volume: bool = False,
                         projections: bool = False) -> WrenchSpaceQuality:
    """Every hull-based measure of each grasp. The volume needs every grasp's whole hull,
    closed or not; without it the grasps proved not closed are skipped and epsilon and
    its facet come from the fast hull paths (:func:`nearest_facet`)."""
    W, A = framed_wrenches(grasp, m, pyramid)  # closure and hulls; the rest about c over rho
    N, D, _ = W.shape
    worst = np.full((N, D), np.nan)
    if volume:  # the volume needs every grasp's whole hull
        facets = l1_facets(W, backend, "none", A)
        eps = epsilon_from_facets(facets)
        normals = [f.nearest() if e > 0 else None for f, e in zip(facets, eps)]
    else:  # epsilon and its facet only: screening, then the fast hull paths
        eps, normals = nearest_facets_screened(W, backend, "lp", m, A)
    for g in range(N):
        if eps[g] > 0:
            worst[g] = -normals[g]
        else:
            margin, d, _ = positive_span_lp(W[g]) if numerical_rank(W[g]) == D else (0.0, None, "")
            if d is None:
                d = separating_direction(W[g], np.linalg.svd(W[g])[0][:, -1])
            if d is not None:
                worst[g] = covector_back(A[g], d)[0]
    if signed or projections:
        W = _batch(primitive_wrenches(grasp, m, pyramid))
    u = grasp.unbatch
    result = WrenchSpaceQuality(u(eps), None, None, None, u(worst), None, None, None, None)
    if signed:
        result.signed_epsilon_l1 = u(np.array([e if e > 0 else -hull_distance(Wg) for e, Wg in zip(eps, W)]))
    if volume:
        vol = np.array([f.volume if f is not None and f.full else 0.0 for f in facets])
        result.volume_l1 = u(vol)
        result.delta_l1 = u(delta_from_volume(vol, D))
    if projections:
        f = grasp.dim
        for name, part in (("force", W[:, :f]), ("torque", W[:, f:])):
            fs = [hull_facets(Wg.T, backend) for Wg in part]
            setattr(result, f"epsilon_{name}", u(np.array([max(x.epsilon(), 0.0) for x in fs])))
            setattr(result, f"volume_{name}", u(np.array([x.volume if x.full else 0.0 for x in fs])))
    return result
