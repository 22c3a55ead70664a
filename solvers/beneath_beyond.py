"""A convex hull grown one point at a time (beneath-beyond), compiled.

For the expanding-polytope loops of :mod:`solvers.quality`, which add a few points a round
to a hull of some dozens in up to 6 dimensions and read its facets between rounds. qhull
does the same in its incremental mode, but a round through scipy costs about half a
millisecond, most of it fixed; here a round costs the new facets only.

The hull is simplicial (a facet is D points, with a unit outward normal u and offset b:
``u . x <= b`` inside). A new point p sees the facets with ``u . p - b > tol``; each ridge
between a visible and a hidden facet gets a new facet, the ridge and p, and the visible
ones die. A point that sees none is inside (or on the boundary: coplanar points are not
added), so the hull is the hull of all points given, to ``tol``. Every facet stores its
D neighbours, ``nb[f, s]`` the one across the ridge opposite vertex ``fv[f, s]``; the new
facets find each other by their shared ridges through p (a hash table of the ridges'
other D - 2 points), which must pair up exactly.

A step that cannot be taken cleanly (a ridge that does not pair, a new facet whose points
are affinely dependent to rounding) marks the hull broken: the caller then takes qhull.
And answers are read only after :func:`outside_by`, the test that every point is inside
every facet, as for qhull's own unmerged runs. Where points lie within rounding of
coplanar, the surface can fold over itself (more facets than qhull's, covering some
directions twice); each of them still passes every point, so the nearest offset stays
within that test's tolerance of the hull's (what the loops built on it need).

The state is a tuple of arrays (numba has no plain classes): ``pts`` (P, D) with ``np_``
in use, ``fv``/``nb`` (F, D) int64, ``fn`` (F, D), ``fb`` (F,), ``alive`` (F,) with
``nf`` in use; ``centre`` (D,), a point strictly inside.
"""

from __future__ import annotations

import numba
import numpy as np

_jit = numba.njit(cache=True, nogil=True)

#: a point is beyond a facet when u . p - b exceeds this times the points' scale
VISIBLE_RTOL = 1e-12
#: a new facet's points are affinely dependent when its least pivot is below this times its largest
DEGENERATE_RTOL = 1e-12
#: the initial simplex needs each point this far (relative) from the span of those before it
FLAT_RTOL = 1e-9
#: a plane from its neighbours' (``_pivot``) must pass through its own points to this, relative
PLANE_RTOL = 1e-13
#: ridge keys pack D - 2 point indices of 15 bits each into 63 bits
MAX_POINTS, MAX_DIM = 1 << 15, 6

OK, BROKEN, FLAT = 0, 1, 2


@_jit
def _dot(a, b):  # pragma: no cover - compiled
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s


@_jit
def plane(pts, idx, centre):  # pragma: no cover - compiled
    """Unit normal u and offset b of the hyperplane through pts[idx] (D points of D
    dimensions), with ``centre`` on its inner side; ok False when the points are affinely
    dependent to rounding.

    u spans the null space of the differences p_i - p_0: the last column of Q in the
    Householder QR of their (D, D - 1) matrix; b is the mean of u . p_i.
    """
    D = pts.shape[1]
    u = np.zeros(D)
    b, ok = plane_into(pts, idx, centre, u, np.empty((D, max(D - 1, 1))), np.empty(max(D - 1, 1)))
    return u, b, ok


@_jit
def plane_into(pts, idx, centre, u, V, vv):  # pragma: no cover - compiled
    """:func:`plane` writing u into ``u``, with workspaces V (D, D - 1) and vv (D - 1,)."""
    D = pts.shape[1]
    if D == 1:
        u[0] = 1.0
    else:
        for j in range(D - 1):
            for a in range(D):
                V[a, j] = pts[idx[j + 1], a] - pts[idx[0], a]
        largest, least = 0.0, np.inf
        for j in range(D - 1):  # reflect column j's part from row j onto e_j
            norm = 0.0
            for a in range(j, D):
                norm += V[a, j] * V[a, j]
            norm = np.sqrt(norm)
            alpha = -norm if V[j, j] >= 0 else norm
            V[j, j] -= alpha  # V[j:, j] is now the reflection's vector v
            w = 0.0
            for a in range(j, D):
                w += V[a, j] * V[a, j]
            vv[j] = w
            if w > 0:
                for k in range(j + 1, D - 1):
                    t = 0.0
                    for a in range(j, D):
                        t += V[a, j] * V[a, k]
                    t *= 2.0 / w
                    for a in range(j, D):
                        V[a, k] -= t * V[a, j]
            largest = max(largest, norm)
            least = min(least, norm)
        if not least > DEGENERATE_RTOL * largest:
            return 0.0, False
        for a in range(D):  # u = H_0 ... H_{D-2} e_{D-1}, orthogonal to every column
            u[a] = 0.0
        u[D - 1] = 1.0
        for j in range(D - 2, -1, -1):
            t = 0.0
            for a in range(j, D):
                t += V[a, j] * u[a]
            t *= 2.0 / vv[j]
            for a in range(j, D):
                u[a] -= t * V[a, j]
    return _offset(pts, idx, centre, u)[0], True


@_jit
def _offset(pts, idx, centre, u):  # pragma: no cover - compiled
    """The offset b of the plane with normal u through pts[idx] (the mean of u . p_i), u
    turned (in place) to have ``centre`` on its inner side; and the spread of u . p_i and
    the points' scale (largest coordinate), how well u fits them."""
    D = pts.shape[1]
    b, low, high, scale = 0.0, np.inf, -np.inf, 0.0
    for i in range(D):
        v = _dot(u, pts[idx[i]])
        b += v
        low, high = min(low, v), max(high, v)
        for k in range(D):
            scale = max(scale, abs(pts[idx[i], k]))
    b /= D
    if _dot(u, centre) > b:
        for k in range(D):
            u[k] = -u[k]
        b = -b
    return b, high - low, scale


@_jit
def _pivot(pts, idx, s, uv, ug, centre, u):  # pragma: no cover - compiled
    """The plane of a new facet pts[idx] (D points, pts[idx[s]] the new point p) from those
    of the two facets on its ridge, the visible uv and the hidden ug: both are normal to
    the ridge, so u is the combination of them normal to d = p - r (r a ridge point),
    ``u ~ (ug . d) uv - (uv . d) ug``. There ug . d <= tol < uv . d, so the two terms
    add (no cancellation, even when the facets are nearly coplanar). The plane is then
    held to its own points: ok False (the caller takes :func:`plane_into`) when u . p_i
    spread by more than PLANE_RTOL of their scale, so that errors of the old planes do not
    pass on to the new, or when uv and ug are nearly opposite."""
    D = pts.shape[1]
    r = 1 if s == 0 else 0
    a, c = 0.0, 0.0
    for k in range(D):
        d = pts[idx[s], k] - pts[idx[r], k]
        a += ug[k] * d
        c += uv[k] * d
    norm = 0.0
    for k in range(D):
        u[k] = a * uv[k] - c * ug[k]
        norm += u[k] * u[k]
    norm = np.sqrt(norm)
    if not norm > 1e-3 * (abs(a) + abs(c)):
        return 0.0, False
    for k in range(D):
        u[k] /= norm
    b, spread, scale = _offset(pts, idx, centre, u)
    if not spread <= PLANE_RTOL * scale:
        return 0.0, False
    return b, True


@_jit
def simplex(pts, n):  # pragma: no cover - compiled
    """Indices (D + 1,) of an initial simplex among pts[:n], greedily spread (the point
    farthest from the mean, then each time the one farthest from the span of those
    chosen), and ok False when the points span fewer than D dimensions."""
    D = pts.shape[1]
    mean = np.zeros(D)
    for i in range(n):
        mean += pts[i]
    mean /= max(n, 1)
    chosen = np.full(D + 1, -1, np.int64)
    scale = 0.0
    best, far = -1, -1.0
    for i in range(n):
        d = 0.0
        for a in range(D):
            d += (pts[i, a] - mean[a]) ** 2
        if d > far:
            best, far = i, d
        for a in range(D):
            scale = max(scale, abs(pts[i, a]))
    if n < D + 1 or best < 0:
        return chosen, False
    chosen[0] = best
    basis = np.zeros((D, D))
    for k in range(1, D + 1):
        best, far = -1, -1.0
        for i in range(n):
            r = pts[i] - pts[chosen[0]]
            for j in range(k - 1):
                r -= _dot(r, basis[j]) * basis[j]
            d = np.sqrt(_dot(r, r))
            if d > far:
                best, far = i, d
        if not far > FLAT_RTOL * max(scale, 1e-300):
            return chosen, False
        chosen[k] = best
        r = pts[best] - pts[chosen[0]]
        for j in range(k - 1):
            r -= _dot(r, basis[j]) * basis[j]
        for j in range(k - 1):  # twice, for orthogonality to rounding
            r -= _dot(r, basis[j]) * basis[j]
        basis[k - 1] = r / np.sqrt(_dot(r, r))
    return chosen, True


@_jit
def start(pts, n, capacity):  # pragma: no cover - compiled
    """The hull of the initial simplex of pts[:n] (:func:`simplex`), then every other of
    those points added. Returns (fv, nb, fn, fb, alive, nf, centre, status)."""
    D = pts.shape[1]
    cap = max(capacity, 4 * (D + 1))
    fv = np.zeros((cap, D), np.int64)
    nb = np.zeros((cap, D), np.int64)
    fn = np.zeros((cap, D))
    fb = np.zeros(cap)
    alive = np.zeros(cap, np.bool_)
    centre = np.zeros(D)
    if n > MAX_POINTS or D > MAX_DIM:
        return fv, nb, fn, fb, alive, 0, centre, BROKEN
    chosen, ok = simplex(pts, n)
    if not ok:
        return fv, nb, fn, fb, alive, 0, centre, FLAT
    for i in range(D + 1):
        centre += pts[chosen[i]]
    centre /= D + 1
    for i in range(D + 1):  # facet i leaves out vertex chosen[i]
        s = 0
        for j in range(D + 1):
            if j != i:
                fv[i, s] = chosen[j]
                nb[i, s] = j  # across the ridge opposite chosen[j]: the facet that leaves it out
                s += 1
        u, b, good = plane(pts, fv[i], centre)
        if not good:
            return fv, nb, fn, fb, alive, 0, centre, FLAT
        fn[i] = u
        fb[i] = b
        alive[i] = True
    nf = D + 1
    status = OK
    for i in range(n):
        inside = True
        for j in range(D + 1):
            if chosen[j] == i:
                inside = False
        if not inside:
            continue
        fv, nb, fn, fb, alive, nf, status = add(pts, i, -1, fv, nb, fn, fb, alive, nf, centre)
        if status != OK:
            break
    return fv, nb, fn, fb, alive, nf, centre, status


@_jit
def compact(fv, nb, fn, fb, alive, nf):  # pragma: no cover - compiled
    """Drop the dead facets, renumbering the neighbours, in place; returns the new count."""
    new = np.full(nf, -1, np.int64)
    k = 0
    for f in range(nf):
        if alive[f]:
            new[f] = k
            k += 1
    for f in range(nf):
        if alive[f]:
            g = new[f]
            for s in range(fv.shape[1]):
                fv[g, s] = fv[f, s]
                nb[g, s] = new[nb[f, s]]
                fn[g, s] = fn[f, s]
            fb[g] = fb[f]
    alive[:k] = True
    alive[k:nf] = False
    return k


@_jit
def _slot(key, size):  # pragma: no cover - compiled
    """A key's home in a table of ``size`` (a power of 2): its bits mixed (splitmix64's
    finaliser), so that keys differing only in their high bits spread too."""
    x = np.uint64(key)
    x ^= x >> np.uint64(30)
    x *= np.uint64(0xBF58476D1CE4E5B9)
    x ^= x >> np.uint64(27)
    x *= np.uint64(0x94D049BB133111EB)
    x ^= x >> np.uint64(31)
    return np.int64(x & np.uint64(size - 1))


@_jit
def _grown(a, cap):  # pragma: no cover - compiled
    out = np.zeros((cap,) + a.shape[1:], a.dtype)
    out[: a.shape[0]] = a
    return out


@_jit
def add(pts, p, hint, fv, nb, fn, fb, alive, nf, centre):  # pragma: no cover - compiled
    """Add point pts[p] to the hull (see the module's docstring); ``hint``, a facet it is
    known to be beyond (or -1: the facets are searched). The visible facets are found by
    a walk from the first over neighbours. Returns the arrays (new ones when they had to
    grow), the facet count and the status."""
    D = pts.shape[1]
    if p >= MAX_POINTS or D > MAX_DIM:
        return fv, nb, fn, fb, alive, nf, BROKEN
    scale = 0.0
    for a in range(D):
        scale = max(scale, abs(pts[p, a]), abs(centre[a]))
    tol = VISIBLE_RTOL * max(scale, 1e-300)
    x = pts[p]
    f0 = -1
    if hint >= 0 and hint < nf and alive[hint] and _dot(fn[hint], x) - fb[hint] > tol:
        f0 = hint
    else:
        for f in range(nf):
            if alive[f] and _dot(fn[f], x) - fb[f] > tol:
                f0 = f
                break
    if f0 < 0:
        return fv, nb, fn, fb, alive, nf, OK
    mark = np.zeros(nf, np.int8)  # 1 visible, 2 hidden
    vis = np.empty(nf, np.int64)
    mark[f0] = 1
    vis[0] = f0
    seen, head = 1, 0
    while head < seen:
        v = vis[head]
        head += 1
        for s in range(D):
            g = nb[v, s]
            if mark[g] == 0:
                if _dot(fn[g], x) - fb[g] > tol:
                    mark[g] = 1
                    vis[seen] = g
                    seen += 1
                else:
                    mark[g] = 2
    if nf + seen * D > fv.shape[0]:
        cap = 2 * (nf + seen * D)
        fv, nb, fn, fb, alive = _grown(fv, cap), _grown(nb, cap), _grown(fn, cap), _grown(fb, cap), _grown(alive, cap)
    first = nf
    # the ridges through p, by key in an open-addressing table: the first facet of a ridge
    # waits there for the second (owner -2 once paired)
    size = 1
    while size < 2 * seen * D * (D - 1):
        size *= 2
    keys = np.full(size, -1, np.int64)
    owner = np.empty(size, np.int64)
    slot = np.empty(size, np.int64)
    nk, paired = 0, 0
    ridge = np.empty(max(D - 2, 1), np.int64)
    V, vv = np.empty((D, max(D - 1, 1))), np.empty(max(D - 1, 1))
    for i in range(seen):
        v = vis[i]
        for s in range(D):
            g = nb[v, s]
            if mark[g] == 1:
                continue
            h = nf
            nf += 1
            for t in range(D):
                fv[h, t] = fv[v, t]
            fv[h, s] = p
            nb[h, s] = g
            found = False
            for t in range(D):
                if nb[g, t] == v:
                    nb[g, t] = h
                    found = True
                    break
            if not found:
                return fv, nb, fn, fb, alive, nf, BROKEN
            b, good = _pivot(pts, fv[h], s, fn[v], fn[g], centre, fn[h])
            if not good:  # (v and g nearly opposite: the plane from the points themselves)
                b, good = plane_into(pts, fv[h], centre, fn[h], V, vv)
            if not good:
                return fv, nb, fn, fb, alive, nf, BROKEN
            fb[h] = b
            alive[h] = True
            for r in range(D):  # the ridges through p: leave out fv[h, r] (r != s) and p
                if r == s:
                    continue
                q = 0
                for t in range(D):
                    if t != r and t != s:
                        ridge[q] = fv[h, t]
                        q += 1
                key = 0
                if D > 2:
                    for t in range(1, D - 2):  # insertion sort of D - 2 <= 4 indices
                        r0, q = ridge[t], t - 1
                        while q >= 0 and ridge[q] > r0:
                            ridge[q + 1] = ridge[q]
                            q -= 1
                        ridge[q + 1] = r0
                    for t in range(D - 2):
                        key = (key << 15) | ridge[t]
                nk += 1
                e = _slot(key, size)
                while keys[e] != -1 and keys[e] != key:
                    e = (e + 1) & (size - 1)
                if keys[e] == -1:
                    keys[e], owner[e], slot[e] = key, h, r
                elif owner[e] >= 0:
                    nb[h, r] = owner[e]
                    nb[owner[e], slot[e]] = h
                    owner[e] = -2
                    paired += 1
                else:  # a third facet on one ridge
                    return fv, nb, fn, fb, alive, nf, BROKEN
    for i in range(seen):
        alive[vis[i]] = False
    if nf == first or 2 * paired != nk:  # (a ridge left unpaired)
        return fv, nb, fn, fb, alive, nf, BROKEN
    return fv, nb, fn, fb, alive, nf, OK


@_jit
def outside_by(pts, n, fn, fb, alive, nf):  # pragma: no cover - compiled
    """The largest ``u . x - b`` over points pts[:n] and live facets, over the points'
    scale: :func:`solvers.hull.holds` passes when it is at most its rtol. The products
    in one matrix product of the live facets' normals (copied out) and the points."""
    D = pts.shape[1]
    scale = 1e-300
    for i in range(n):
        for a in range(D):
            scale = max(scale, abs(pts[i, a]))
    live = 0
    for f in range(nf):
        if alive[f]:
            live += 1
    U = np.empty((live, D))
    b = np.empty(live)
    k = 0
    for f in range(nf):
        if alive[f]:
            U[k] = fn[f]
            b[k] = fb[f]
            k += 1
    X = np.ascontiguousarray(pts[:n].T)
    d = U @ X  # (live, n)
    worst = -np.inf
    for f in range(live):
        for i in range(n):
            v = d[f, i] - b[f]
            if v > worst:
                worst = v
    return worst / scale
