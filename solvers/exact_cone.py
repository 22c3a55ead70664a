"""epsilon_l1 with the exact (quadratic) friction cones, bracketed from the pyramids.

The exact cones' grasp wrench space P* lies between the GWS of the inscribed m-pyramids
and that of the circumscribed ones, and for a convex body holding the origin

    eps(P*) = min over unit u of h*(u),   h*(u) = max over w in P* of u . w,

where h* has a closed form per contact (Murray, Li and Sastry's cone, with f_n = 1):
``a_n + mu |a_t| (+ gamma |a_tau|)`` for a = G_i^T u. So:

* **upper bound**: h*(u) along any unit u, the least over the facet normals of a hull
  that approximates P*;
* **lower bound**: eps of any polytope whose vertices are exact-cone wrenches.

:func:`exact_cone_epsilon` starts from the inscribed m0-pyramid's hull as the
epsilon_l1 loop leaves it (:func:`solvers.quality.nearest_facet`: its final subset of
wrenches) and refines it as that loop refines its subsets: each round adds, for the
facets nearer than the best upper bound, the exact cone's support point along their
normals, until the two bounds are within ``rel_gap``. A grasp whose inscribed pyramid
is not closed (the exact cones may still close it) is bracketed by the pyramids
themselves, m doubled until they agree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspq.errors import InvalidInput
from graspq.limits import DEFAULTS, LIMITS

from .cones import contact_wrench_counts
from .contacts import ContactModel, Grasp
from .frames import conditioned
from .grasp_map import force_layout, grasp_map
from .hull import GrowingHull
from .quality import _two_soft_fingers, epsilon_l1, facet_scale, framed_wrenches, near_rows, nearest_facet, screened

REFINE_ROUNDS = 40  # rounds of support points before the bracket is reported unconverged
REFINE_PER_ROUND = 4  # support points per round at most, the nearest facets' (2-6 measured alike, 12 1.5x and 24 2x slower)


@dataclass
class ExactConeBounds:
    lower: np.ndarray
    upper: np.ndarray
    edges: np.ndarray  # m of the pyramids the bracket started from (or stopped at)
    converged: np.ndarray


def exact_cone_epsilon(grasp: Grasp, rel_gap: float = 0.01, m0: int = DEFAULTS.cone_edges,
                       m_max: int = LIMITS.cone_edges[1],
                       max_wrenches: int = 512, backend: str = "qhull") -> ExactConeBounds:
    """Bracket the exact-cone epsilon_l1: ``lower <= eps_exact <= upper``.

    Grasps closed by the inscribed m0-pyramids: the refinement of the module docstring,
    until ``upper - lower <= rel_gap * upper`` (at most ``max_wrenches`` points, or
    REFINE_ROUNDS rounds). The rest, and planar grasps (whose cones are exact with two
    edges), and the qhull-free ``backend="enumerate"``: the inscribed and circumscribed
    pyramids' epsilon_l1 with m doubled from m0 until they agree, or until the next m
    would pass ``m_max`` or ``max_wrenches``. ``converged`` says whether the gap was met.

    >>> from graspq.solvers import make_grasp
    >>> faces = np.vstack([np.eye(3), -np.eye(3)])
    >>> b = exact_cone_epsilon(make_grasp(faces, -faces, friction=0.5))
    >>> bool(b.converged), bool(b.lower <= 0.5 * np.sqrt(2 / 3) <= b.upper)
    (True, True)
    """
    if not (np.isfinite(rel_gap) and rel_gap >= 0):
        raise InvalidInput("rel_gap", "out_of_range", "must be a non-negative number")
    if not (isinstance(m0, (int, np.integer)) and 3 <= m0 <= m_max):
        raise InvalidInput("m0", "out_of_range", f"must be an integer from 3 to m_max ({m_max})")
    N = grasp.batch_size
    lower, upper = np.zeros(N), np.full(N, np.inf)
    edges = np.full(N, m0)
    done = np.zeros(N, bool)
    doubling = np.arange(N)
    if grasp.dim == 3 and backend == "qhull":
        doubling = _refined(grasp, m0, rel_gap, max_wrenches, lower, upper, done)
    if doubling.size:
        _pyramids_doubled(grasp.select(doubling), doubling, rel_gap, m0, m_max, max_wrenches, backend,
                          lower, upper, edges, done)
    u = grasp.unbatch
    return ExactConeBounds(u(lower), u(upper), u(edges), u(done))


def _refined(grasp: Grasp, m0: int, rel_gap: float, max_wrenches: int, lower, upper, done) -> np.ndarray:
    """Refine every grasp closed by its inscribed m0-pyramid (filling lower, upper, done);
    returns the indices of the others."""
    W, A = framed_wrenches(grasp, m0, "inscribed")
    framed, _ = conditioned(grasp)
    Gc = grasp_map(framed)
    Gc = Gc[None] if Gc.ndim == 2 else Gc
    layout = force_layout(grasp.models, grasp.dim)
    rest = []
    candidates = set(screened(W).tolist())
    for g in range(grasp.batch_size):
        if g not in candidates:
            rest.append(g)
            continue
        eps, _, mask = nearest_facet(W[g], edges=m0, frame=A[g])
        if eps <= 0:
            rest.append(g)
            continue
        support = ExactSupport(Gc[g], layout, grasp.friction[g], grasp.torsion[g])
        lower[g], upper[g], done[g] = refine(W[g].T[mask], support, A[g], rel_gap, max_wrenches)
    return np.array(rest, dtype=int)


class ExactSupport:
    """The support function of the exact cones' GWS, h*(u) = max over contacts of
    ``a_n + mu |a_t| (+ gamma |a_tau|)`` with a = G_i^T u (per unit normal force), and
    the wrench attaining it. G (D, n_f) is the grasp map of the frame u is written in."""

    def __init__(self, G: np.ndarray, layout, friction: np.ndarray, torsion: np.ndarray):
        self.G = G
        self.parts = []  # per contact: normal column, tangential columns, torsion column or None, mu, gamma
        for i, model in enumerate(layout.models):
            mu = 0.0 if model is ContactModel.FRICTIONLESS else float(friction[i])
            tangential = [] if model is ContactModel.FRICTIONLESS else layout.tangential(i)
            gamma = float(torsion[i]) if model is ContactModel.SOFT else 0.0
            self.parts.append((layout.normal(i), tangential, layout.torsion(i) if gamma else None, mu, gamma))

    def __call__(self, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """h*(u) (F,) and the attaining wrenches (F, D) for unit directions U (F, D)."""
        a = U @ self.G  # (F, n_f)
        F = len(U)
        values = np.empty((len(self.parts), F))
        forces = []
        for i, (n, t, tau, mu, gamma) in enumerate(self.parts):
            f = np.zeros((F, self.G.shape[1]))
            f[:, n] = 1.0
            values[i] = a[:, n]
            if t:
                at = a[:, t]
                norm = np.linalg.norm(at, axis=1)
                values[i] += mu * norm
                f[:, t] = mu * at / np.where(norm > 0, norm, 1.0)[:, None]
            if tau is not None:
                values[i] += gamma * np.abs(a[:, tau])
                f[:, tau] = gamma * np.sign(a[:, tau])
            forces.append(f)
        best = np.argmax(values, axis=0)
        f_best = np.stack(forces)[best, np.arange(F)]  # (F, n_f)
        return values[best, np.arange(F)], f_best @ self.G.T


def refine(points: np.ndarray, support: ExactSupport, frame: np.ndarray, rel_gap: float,
           max_points: int, rtol: float = 1e-12) -> tuple[float, float, bool]:
    """(lower, upper, converged) for the exact GWS from a closed hull of exact-cone wrenches
    ``points`` (M, D), all written in the conditioned frame (``frame``: A, so that the
    bounds are those of the grasp's own frame).

    The rounds add their support points to one incremental 'Q0' run (:class:`hull.
    GrowingHull`) and read it unchecked: any unit normal gives an upper bound. The lower
    bound, the hull's own epsilon, is read only from facets that hold every point."""
    best_upper = np.inf
    hull = GrowingHull(points)

    def checked_epsilon() -> float:  # the lower bound, from facets that hold every point
        f = hull.facets(checked=True)
        return float((f.offsets * facet_scale(f, frame)).min())

    for _ in range(REFINE_ROUNDS):
        f = hull.facets(checked=False)
        scale = facet_scale(f, frame)
        offsets = f.offsets * scale
        lower = float(offsets.min())
        rows = near_rows(offsets, best_upper, lower)  # (the hull lies in P*)
        h, w = support(f.normals[rows])
        best_upper = min(best_upper, float((h * scale[rows]).min()))
        if best_upper - lower <= rel_gap * best_upper + 1e-15:
            lower = checked_epsilon()  # a flipped facet: the rounds go on from a good hull
            if best_upper - lower <= rel_gap * best_upper + 1e-15:
                return lower, best_upper, True
            continue
        grow = np.flatnonzero((offsets[rows] < best_upper)
                              & (h > f.offsets[rows] + rtol * max(1.0, abs(f.offsets.min()))))
        if not grow.size or len(hull.points) >= max_points:
            break
        grow = grow[np.argsort(offsets[rows][grow])][:min(REFINE_PER_ROUND, max_points - len(hull.points))]
        hull.add(w[grow])
    lower = checked_epsilon()
    return lower, best_upper, best_upper - lower <= rel_gap * best_upper + 1e-15


def _pyramids_doubled(sub: Grasp, index: np.ndarray, rel_gap, m0, m_max, max_wrenches, backend,
                      lower, upper, edges, done) -> None:
    """The inscribed/circumscribed bracket of the grasps ``sub`` (rows ``index`` of the
    outputs), m doubled from m0."""
    N = sub.batch_size
    m = m0
    todo = np.arange(N)
    starts: list = [None] * N  # per grasp: the inscribed hull loop's final subset at m
    closed = np.zeros(N, bool)  # inscribed pyramids closed at some m (then at every finer m)
    structured = backend == "qhull" and _two_soft_fingers(sub)
    while todo.size:
        part = sub.select(todo)
        if structured:
            lo = np.atleast_1d(epsilon_l1(part, m, "inscribed", backend))
            hi = np.atleast_1d(epsilon_l1(part, m, "circumscribed", backend))
        else:
            lo, hi, masks = _pyramid_bracket(part, m, backend, [starts[g] for g in todo], closed[todo])
            for g, mask in zip(todo, masks):
                starts[g] = None if mask is None or sub.dim == 2 else _finer_mask(mask, sub.models, m)
            closed[todo] |= lo > 0
        rows = index[todo]
        lower[rows] = np.maximum(lower[rows], lo)
        upper[rows] = np.minimum(upper[rows], hi)
        edges[rows] = m
        ok = (upper[rows] - lower[rows]) <= rel_gap * upper[rows] + 1e-15
        if sub.dim == 2:
            ok[:] = True  # planar cones are exact with two edges
        done[rows[ok]] = True
        todo = todo[~ok]
        m *= 2
        if m > m_max or sum(contact_wrench_counts(sub.models, m, sub.dim)) > max_wrenches:
            break


def _pyramid_bracket(grasp: Grasp, m: int, backend: str, starts: list, closed: np.ndarray):
    """epsilon_l1 of the inscribed (lo) and circumscribed (hi) m-pyramids of each grasp,
    and the inscribed hull loops' final subsets (masks, None where not closed).

    The work of one is reused for the other and for the next m: the inscribed loop starts
    from ``starts`` (the previous m's final subset, mapped onto these edges); the
    circumscribed edges are the inscribed ones scaled out, so its loop starts from the
    inscribed final subset; screening is skipped where a coarser inscribed pyramid was
    ``closed`` already (the inscribed pyramids nest) and, for the circumscribed pyramid,
    where the inscribed one is closed (it contains it).
    """
    Wi, A = framed_wrenches(grasp, m, "inscribed")
    Wc, _ = framed_wrenches(grasp, m, "circumscribed")
    N = len(Wi)
    lo, hi = np.zeros(N), np.zeros(N)
    masks: list = [None] * N
    for g in _screened_unless(Wi, closed):
        lo[g], _, masks[g] = nearest_facet(Wi[g], backend, start=starts[g], edges=m, frame=A[g])
    closed_i = lo > 0
    for g in _screened_unless(Wc, closed_i):
        hi[g], _, _ = nearest_facet(Wc[g], backend, start=masks[g] if closed_i[g] else None, edges=m,
                                    frame=A[g])
    return lo, hi, [mask if c else None for mask, c in zip(masks, closed_i)]


def _screened_unless(W: np.ndarray, known_closed: np.ndarray) -> np.ndarray:
    """The sets known closed and those of the rest that pass screening, in order."""
    rest = np.flatnonzero(~known_closed)
    passed = rest[screened(W[rest])] if rest.size else rest
    return np.sort(np.concatenate([np.flatnonzero(known_closed), passed]))


def _finer_mask(mask: np.ndarray, models, m: int) -> np.ndarray:
    """A mask of the m-pyramid wrenches as a mask of the 2m-pyramid ones: edge j of m is
    edge 2j of 2m (a soft contact has two runs of m edges, +- torsion; a frictionless
    contact its one normal wrench)."""
    out, start = [], 0
    for c in contact_wrench_counts(models, m, 3):
        block = mask[start:start + c]
        start += c
        if c == 1:
            out.append(block)
            continue
        finer = np.zeros((c // m, 2 * m), bool)
        finer[:, ::2] = block.reshape(-1, m)
        out.append(finer.ravel())
    return np.concatenate(out)
