"""epsilon_l1 of two soft-finger contacts by enumerating the facets of their GWS.

Each soft contact's primitive wrenches form a prism P_i: the m-gon of its pyramid
edges at torsion +gamma and at -gamma, a 3-dimensional polytope in the 6-D wrench
space. A facet H of conv(P_1 u P_2) meets each prism in a face F_i, and
aff(F_1 u F_2) must be 5-dimensional, so dim F_1 + dim F_2 >= 4 with each at most 3:
either two 2-faces (the two m-gons and the m side rectangles of each prism), or one
whole prism and an edge of the other. That is (m + 2)^2 + 6m candidate hyperplanes,
each through six known points; a candidate is a facet when every wrench lies on one
side. This is exact (the same planes qhull finds) and vectorised over grasps, where
qhull spends most of its time merging the coplanar points of the m-gons.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np


@lru_cache(maxsize=64)
def candidate_points(m: int) -> np.ndarray:
    """Indices (C, 6) into the 4m wrenches [P1 top, P1 bottom, P2 top, P2 bottom] of the
    six points that span each candidate hyperplane."""
    def prism(offset):
        top = offset + np.arange(m)
        bot = offset + m + np.arange(m)
        spread = [0, m // 3, (2 * m) // 3]
        faces = [top[spread], bot[spread]]
        faces += [[top[j], top[(j + 1) % m], bot[j]] for j in range(m)]
        edges = [[top[j], top[(j + 1) % m]] for j in range(m)]
        edges += [[bot[j], bot[(j + 1) % m]] for j in range(m)]
        edges += [[top[j], bot[j]] for j in range(m)]
        whole = [top[0], top[m // 3], top[(2 * m) // 3], bot[0]]
        return [list(f) for f in faces], edges, whole

    f1, e1, w1 = prism(0)
    f2, e2, w2 = prism(2 * m)
    rows = [a + b for a in f1 for b in f2]
    rows += [w1 + e for e in e2] + [e + w2 for e in e1]
    return np.array(rows, dtype=np.int64)


def epsilon_two_soft(W: np.ndarray, m: int, rtol: float = 1e-9, frame: np.ndarray | None = None) -> np.ndarray:
    """epsilon_l1 of N two-soft-contact wrench sets W (N, 6, 4m), columns ordered as
    :func:`solvers.primitive_wrenches` makes them (contact 1 edges at +gamma, at -gamma,
    then contact 2). Zero where the origin is not strictly inside. Returns (N,).
    NaN marks a set whose facets could not be found this way (degenerate geometry);
    the caller falls back to qhull for it. ``frame`` (N, 6, 6): W are the wrenches A w of
    the sets whose epsilon is wanted (:mod:`solvers.frames`), each facet's offset is then
    divided by ``|A^T u|``.
    """
    N, D, M = W.shape
    out = np.empty(N)
    for start in range(0, N, CHUNK):
        out[start:start + CHUNK] = _epsilon_chunk(W[start:start + CHUNK], m, rtol,
                                                  None if frame is None else frame[start:start + CHUNK])
    return out


CHUNK = 128  # grasps per vectorised block (keeps the (grasps, candidates, wrenches) arrays small)


def _epsilon_chunk(W: np.ndarray, m: int, rtol: float, frame: np.ndarray | None = None) -> np.ndarray:
    N, D, M = W.shape
    idx = candidate_points(m)  # (C, 6)
    X = np.swapaxes(W, 1, 2)[:, idx]  # (N, C, 6 points, 6 coords)
    A = X[:, :, 1:] - X[:, :, :1]  # (N, C, 5, 6)
    # the unit normal u with A u = 0: last column of the complete QR of A^T
    Q, Rr = np.linalg.qr(np.swapaxes(A, -1, -2), mode="complete")
    u = Q[..., :, -1]
    # the five difference vectors must span a 5-D space for the plane to exist
    diag = np.abs(np.diagonal(Rr, axis1=-2, axis2=-1))
    valid = diag.min(axis=-1) > 1e-9 * np.maximum(diag.max(axis=-1), 1e-300)
    h = np.einsum("ncd,ncd->nc", u, X[:, :, 0])
    side = np.einsum("ncd,ndm->ncm", u, W) - h[..., None]  # (N, C, M)
    tol = rtol * np.abs(W).max(axis=(1, 2))[:, None]
    below = side.max(axis=-1) <= tol
    above = side.min(axis=-1) >= -tol
    facet = valid & (below | above)
    offset = np.where(below, h, -h)  # distance of the facet plane along its outward normal
    if frame is not None:  # the same half-spaces in the original frame: (A^T u) . w <= h
        offset = offset / np.linalg.norm(np.einsum("nji,ncj->nci", frame, u), axis=-1)
    offset = np.where(facet, offset, np.inf)
    eps = offset.min(axis=1)
    eps = np.where(np.isfinite(eps), np.maximum(eps, 0.0), np.nan)
    # a full hull has at least D + 1 facets; fewer means the enumeration missed some
    return np.where(facet.sum(axis=1) >= D + 1, eps, np.nan)
