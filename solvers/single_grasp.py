"""The single-grasp paths of :func:`solvers.forces.optimal_forces` and
:func:`solvers.quality.epsilon_l1`, compiled.

For one 3-D grasp of hard contacts (point contacts with friction) the work around the
solver is a few dozen operations on arrays of 6 x 3k (forces) or 6 x km (wrenches)
numbers. Written with numpy calls they cost about as much as the solve itself (each call
a few microseconds, whatever its size); here each step is one compiled function (numba)
of the same formulas, so the answers agree with the general path to rounding
(tests/test_single_grasp.py):

- forces: the grasp maps about c over rho and about the conditioned frame, the frame
  change A, the SVD of the conditioned G (one-sided Jacobi, ``svd_wide``) for G^+ and
  null(G), the program's data in the solver's CSC order, and from the answer f the
  decomposition f = G^+(-w) + N lambda, the object-frame forces and the slip margins
  (``maps``, ``program_values``, ``finish``);
- epsilon_l1: the primitive wrenches about the conditioned frame, A and their rank, the
  first screen (``framed_hard_wrenches``), and the separation tests (``separated``).

Anything else takes the general path. This module imports numba, so the callers import it
on first use (half a second a process), and numba keeps the machine code in
``__pycache__`` (``cache=True``): only the first use on a machine pays the compile (about
7 s; :func:`solvers.forces.warm_up`).
"""

from __future__ import annotations

from functools import lru_cache

import numba
import numpy as np

_jit = numba.njit(cache=True, nogil=True)

#: SVD rank tolerance, as the default of :func:`grasp_map.svd_rank` and :func:`grasp_map.numerical_rank`
RANK_RTOL = 1e-9


@_jit
def conditioned_frame(P):  # pragma: no cover - compiled
    """:func:`solvers.frames.conditioned_frame` of one grasp: the centroid c' of the contact
    positions P (k, 3) and their RMS distance rho' from it (1 when they coincide)."""
    k = P.shape[0]
    centre = np.zeros(3)
    for i in range(k):
        centre += P[i]
    centre /= k
    ss = 0.0
    for i in range(k):
        for a in range(3):
            d = P[i, a] - centre[a]
            ss += d * d
    spread = np.sqrt(ss / k)
    if not spread > 0:
        spread = 1.0
    return centre, spread


@_jit
def frame_change(c, rho, centre, spread):  # pragma: no cover - compiled
    """:func:`solvers.frames.frame_change` in 3-D: A (6, 6) with w' = A w, a wrench about c
    over rho written about c' over rho': [[I, 0], [skew(t), (rho / rho') I]], t = (c - c') / rho'."""
    A = np.zeros((6, 6))
    t = (c - centre) / spread
    for a in range(3):
        A[a, a] = 1.0
        A[3 + a, 3 + a] = rho / spread
    A[3, 1], A[3, 2] = -t[2], t[1]
    A[4, 0], A[4, 2] = t[2], -t[0]
    A[5, 0], A[5, 1] = -t[1], t[0]
    return A


@_jit
def svd_wide(M):  # pragma: no cover - compiled
    """The thin SVD of a wide M (p, n), p <= n: U (p, p), s (p,) descending, V (n, p) with
    M = U diag(s) V^T, by one-sided Jacobi (Hestenes) on the columns of M^T: plane
    rotations W make M^T W's columns orthogonal, and then M^T W = V diag(s), M = W diag(s)
    V^T. For the 6 x 3k grasp map this is a few microseconds where LAPACK's driver costs
    ten (its calls and workspace), with singular values as accurate (Demmel and Veselic,
    1992). Columns of V for zero singular values are zero."""
    p, n = M.shape
    B = np.ascontiguousarray(M.T).copy()  # (n, p)
    W = np.eye(p)
    for _ in range(60):
        rotated = False
        for i in range(p - 1):
            for j in range(i + 1, p):
                a, b, c = 0.0, 0.0, 0.0
                for r in range(n):
                    a += B[r, i] * B[r, i]
                    b += B[r, j] * B[r, j]
                    c += B[r, i] * B[r, j]
                if c == 0.0 or abs(c) <= 1e-15 * np.sqrt(a * b):
                    continue
                rotated = True
                zeta = (b - a) / (2.0 * c)
                t = (1.0 if zeta >= 0 else -1.0) / (abs(zeta) + np.sqrt(1.0 + zeta * zeta))
                cs = 1.0 / np.sqrt(1.0 + t * t)
                sn = cs * t
                for r in range(n):
                    bi, bj = B[r, i], B[r, j]
                    B[r, i] = cs * bi - sn * bj
                    B[r, j] = sn * bi + cs * bj
                for r in range(p):
                    wi, wj = W[r, i], W[r, j]
                    W[r, i] = cs * wi - sn * wj
                    W[r, j] = sn * wi + cs * wj
        if not rotated:
            break
    norms = np.empty(p)
    for j in range(p):
        acc = 0.0
        for r in range(n):
            acc += B[r, j] * B[r, j]
        norms[j] = np.sqrt(acc)
    order = np.argsort(-norms)
    U = np.empty((p, p))
    s = np.empty(p)
    V = np.zeros((n, p))
    for q in range(p):
        j = order[q]
        s[q] = norms[j]
        for r in range(p):
            U[r, q] = W[r, j]
        if norms[j] > 0:
            for r in range(n):
                V[r, q] = B[r, j] / norms[j]
    return U, s, V


@_jit
def maps(P, R, c, rho, probe_flat, r_probe_max):  # pragma: no cover - compiled
    """G about c over rho and Gc about the conditioned frame (6, 3k), the frame change A
    (6, 6) with w' = A w, Gc^+ (3k, 6) and the canonical basis of null(Gc) (3k, r).

    P (k, 3) contact positions, R (k, 3, 3) contact frames (columns t1, t2, n), c (3,),
    rho > 0. ``probe_flat`` holds the fixed generic matrix of :func:`grasp_map._probe`
    for n = 3k, r = r_probe_max columns (row-major), of which the first r are used."""
    k = P.shape[0]
    nf = 3 * k
    centre, spread = conditioned_frame(P)
    G = np.zeros((6, nf))
    Gc = np.zeros((6, nf))
    for i in range(k):
        r1 = (P[i] - c) / rho
        r2 = (P[i] - centre) / spread
        for j in range(3):
            col = 3 * i + j
            v0, v1, v2 = R[i, 0, j], R[i, 1, j], R[i, 2, j]
            G[0, col] = Gc[0, col] = v0
            G[1, col] = Gc[1, col] = v1
            G[2, col] = Gc[2, col] = v2
            G[3, col] = r1[1] * v2 - r1[2] * v1
            G[4, col] = r1[2] * v0 - r1[0] * v2
            G[5, col] = r1[0] * v1 - r1[1] * v0
            Gc[3, col] = r2[1] * v2 - r2[2] * v1
            Gc[4, col] = r2[2] * v0 - r2[0] * v2
            Gc[5, col] = r2[0] * v1 - r2[1] * v0
    A = frame_change(c, rho, centre, spread)
    U, s, V = svd_wide(Gc)
    smax = max(s[0], 1e-300)
    rank = 0
    for v in s:
        if v > RANK_RTOL * smax:
            rank += 1
    pinv = np.zeros((nf, 6))
    for q in range(rank):
        for a in range(nf):
            va = V[a, q] / s[q]
            for b in range(6):
                pinv[a, b] += va * U[b, q]
    r = nf - rank
    N = np.zeros((nf, r))
    if r > 0:
        # grasp_map.canonical_basis: N Q_c with N^T X = Q_c R_c, diag(R_c) > 0, is the Q of
        # the QR (positive diagonal) of P X, P = I - V_r V_r^T the projector on null(Gc):
        # P X = N (N^T X) = (N Q_c) R_c, and that factorisation is unique.
        X = probe_flat.reshape(nf, r_probe_max)[:, :r].copy()
        Vr = np.ascontiguousarray(V[:, :rank])
        PX = X - Vr @ (np.ascontiguousarray(Vr.T) @ X)
        Qn, Rn = np.linalg.qr(PX)
        for j in range(r):
            sign = 1.0 if Rn[j, j] >= 0 else -1.0
            for a in range(nf):
                N[a, j] = sign * Qn[a, j]
    return G, Gc, A, pinv, N


@_jit
def program_values(Gc, below_A, rows, cols, p, balanced_at):  # pragma: no cover - compiled
    """The values of the stacked program matrix [[Gc, 0], below_A] at the solver's CSC
    pattern (``rows``, ``cols``), and whether the program is balanced as
    :func:`clarabel_backend._balanced` decides it (entries and p at most ``balanced_at``,
    every nonzero row and column max-norm at least its inverse)."""
    n_eq, nf = Gc.shape
    n_rows, n = n_eq + below_A.shape[0], below_A.shape[1]
    values = np.empty(rows.shape[0])
    for e in range(rows.shape[0]):
        i, j = rows[e], cols[e]
        if i < n_eq:
            values[e] = Gc[i, j] if j < nf else 0.0
        else:
            values[e] = below_A[i - n_eq, j]
    row_max = np.zeros(n_rows)
    col_max = np.zeros(n)
    for e in range(rows.shape[0]):
        v = abs(values[e])
        if v > row_max[rows[e]]:
            row_max[rows[e]] = v
        if v > col_max[cols[e]]:
            col_max[cols[e]] = v
    if p.shape[0]:
        for j in range(n):
            if abs(p[j]) > col_max[j]:
                col_max[j] = abs(p[j])
    balanced = True
    lo = 1.0 / balanced_at
    for v in row_max:
        if v > balanced_at or (v > 0 and v < lo):
            balanced = False
    for v in col_max:
        if v > balanced_at or (v > 0 and v < lo):
            balanced = False
    return values, balanced


@_jit
def load(A, w, rho, Gc, pinv, rounding, b_rest):  # pragma: no cover - compiled
    """The scaled load ws = S w (torque rows over rho), the scaling S (6,),
    :func:`solvers.forces.conditioned_load` of it: b = A ws about the conditioned frame,
    less its part outside range(Gc) when that is within ``rounding`` times the terms each
    row of A ws sums, and the program's right-hand side [-b; b_rest]."""
    scale = np.ones(6)
    for a in range(3, 6):
        scale[a] = 1.0 / rho
    ws = w * scale
    b = np.zeros(6)
    bound = np.zeros(6)
    for i in range(6):
        for j in range(6):
            b[i] += A[i, j] * ws[j]
            bound[i] += abs(A[i, j]) * abs(ws[j])
    off = b - Gc @ (pinv @ b)
    oo, bb = 0.0, 0.0
    for i in range(6):
        oo += off[i] * off[i]
        bb += rounding * rounding * bound[i] * bound[i]
    if oo <= bb:
        b = b - off
    rhs = np.empty(6 + b_rest.shape[0])
    rhs[:6] = -b
    rhs[6:] = b_rest
    return ws, scale, b, rhs


@_jit
def finish(x, G, pinv, N, b, ws, scale, R, mu):  # pragma: no cover - compiled
    """From an optimal x (f first, 3 coordinates a contact: t1, t2, n): f, f per contact
    (k, 3, a copy), the particular part Gc^+ (-b) and the internal part f - particular,
    lambda = N^T internal, the forces in the object frame (k, 3), the normal forces, the
    slip margins, the torsion margins (NaN: no soft finger), G f and the residual
    |G f + ws| in SI (``scale``: the torque scaling S, ws = S w)."""
    nf = G.shape[1]
    k = nf // 3
    f = x[:nf].copy()
    particular = -(pinv @ b)
    internal = f - particular
    lam = N.T @ internal
    obj = np.zeros((k, 3))
    normals = np.empty(k)
    margins = np.empty(k)
    for i in range(k):
        ft1, ft2, fn = f[3 * i], f[3 * i + 1], f[3 * i + 2]
        for a in range(3):
            obj[i, a] = R[i, a, 0] * ft1 + R[i, a, 1] * ft2 + R[i, a, 2] * fn
        normals[i] = fn
        margins[i] = fn - np.sqrt(ft1 * ft1 + ft2 * ft2) / mu[i] if mu[i] > 0 else fn
    hand = G @ f
    res = 0.0
    for a in range(6):
        d = (hand[a] + ws[a]) / scale[a]
        res += d * d
    torsion = np.full(k, np.nan)
    return (f, f.reshape(k, 3).copy(), particular, internal, lam, obj, normals, margins, torsion, hand / scale,
            np.sqrt(res))


@_jit
def framed_hard_wrenches(P, R, mu, c, rho, cs, sn):  # pragma: no cover - compiled
    """:func:`solvers.quality.framed_wrenches` of one grasp of hard contacts: the primitive
    wrenches about the conditioned frame W' (6, k m), contact by contact, f_ij = n_i +
    mu_i (cs_j t1_i + sn_j t2_i) and tau_ij = (p_i - c') x f_ij / rho'; A (6, 6) with
    W' = A W; and rank W' (singular values above RANK_RTOL times the largest), the
    screen that proves a rank-deficient set not closed. P (k, 3), R (k, 3, 3) with
    columns t1, t2, n, mu (k,), c (3,), rho; cs, sn (m,) the pyramid's edge directions."""
    k, m = P.shape[0], cs.shape[0]
    centre, spread = conditioned_frame(P)
    W = np.empty((6, k * m))
    for i in range(k):
        r = (P[i] - centre) / spread
        for j in range(m):
            col = i * m + j
            f0 = mu[i] * (cs[j] * R[i, 0, 0] + sn[j] * R[i, 0, 1]) + R[i, 0, 2]
            f1 = mu[i] * (cs[j] * R[i, 1, 0] + sn[j] * R[i, 1, 1]) + R[i, 1, 2]
            f2 = mu[i] * (cs[j] * R[i, 2, 0] + sn[j] * R[i, 2, 1]) + R[i, 2, 2]
            W[0, col], W[1, col], W[2, col] = f0, f1, f2
            W[3, col] = r[1] * f2 - r[2] * f1
            W[4, col] = r[2] * f0 - r[0] * f2
            W[5, col] = r[0] * f1 - r[1] * f0
    s = np.linalg.svd(W, False)[1]
    smax = max(s[0], 1e-300)
    rank = 0
    for v in s:
        if v > RANK_RTOL * smax:
            rank += 1
    return W, frame_change(c, rho, centre, spread), rank


@_jit
def separated(W):  # pragma: no cover - compiled
    """The separation tests of :func:`solvers.quality.certainly_not_closed` on one full-rank
    wrench set W (6, M): True when some direction d among +-e_i, the wrenches' centroid and
    its force and torque parts has d . w_j >= 0 for every j (the origin is then not inside
    conv(W)). The +-e_i tests read the entries' signs, the others their dot products."""
    D, M = W.shape
    for a in range(D):
        nonneg, nonpos = True, True
        for j in range(M):
            v = W[a, j]
            nonneg &= v >= 0
            nonpos &= v <= 0
        if nonneg or nonpos:
            return True
    centroid = np.zeros(D)
    for a in range(D):
        centroid[a] = W[a].sum() / M
    for lo, hi in ((0, D), (0, 3), (3, D)):
        nonzero = False
        for a in range(lo, hi):
            nonzero |= centroid[a] != 0
        if not nonzero:
            continue
        ok = True
        for j in range(M):
            p = 0.0
            for a in range(lo, hi):
                p += centroid[a] * W[a, j]
            if p < 0:
                ok = False
                break
        if ok:
            return True
    return False


@lru_cache(maxsize=64)
def probe_flat(n: int, r: int) -> np.ndarray:
    """:func:`grasp_map._probe` (n, r) row-major, for ``maps``."""
    from .grasp_map import _probe

    return np.ascontiguousarray(_probe(n, r)).ravel()
