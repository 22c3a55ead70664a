"""The grasp map G and the measures read off it (Murray, Li and Sastry, section 5.2).

    G = [Ad^T_{g_oc1^{-1}} B_c1, ..., Ad^T_{g_ock^{-1}} B_ck]

with positions taken relative to the reference point c and the torque rows divided
by the torque scale rho. ``G f`` is the object wrench produced by contact forces f
(stacked per contact in the coordinates of each B_c).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np
from scipy.linalg.lapack import dgeqrf, dorgqr

from .contacts import ContactModel, Grasp, normal_index, wrench_basis
from .frames import conditioned
from .screws import cross_rows, torque_scaling, wrench_transform


@dataclass(frozen=True)
class ForceLayout:
    """Where each contact's force coordinates sit in the stacked vector f."""

    models: tuple[ContactModel, ...]
    dim: int
    offsets: tuple[int, ...]
    sizes: tuple[int, ...]

    @property
    def size(self) -> int:
        return self.offsets[-1] + self.sizes[-1]

    def normal(self, i: int) -> int:
        return self.offsets[i] + normal_index(self.models[i], self.dim)

    def tangential(self, i: int) -> list[int]:
        if self.models[i] is ContactModel.FRICTIONLESS:
            return []
        return [self.offsets[i] + j for j in range(self.dim - 1)]

    def torsion(self, i: int) -> int | None:
        return self.offsets[i] + 3 if self.models[i] is ContactModel.SOFT else None

    def block(self, i: int) -> slice:
        return slice(self.offsets[i], self.offsets[i] + self.sizes[i])

    @cached_property
    def local_force(self) -> np.ndarray:
        """Selection S (k, d, n_f): ``S[i] @ f`` is contact i's force in its own frame,
        ``[f_t1, f_t2, f_n]`` (``[f_t, f_n]`` in the plane; zeros for missing parts)."""
        k, d = len(self.models), self.dim
        S = np.zeros((k, d, self.size))
        for i in range(k):
            for row, j in enumerate(self.tangential(i)):
                S[i, row, j] = 1.0
            S[i, d - 1, self.normal(i)] = 1.0
        S.setflags(write=False)
        return S

    @cached_property
    def blocks(self) -> tuple[slice, ...]:
        """Each contact's :meth:`block` of f."""
        return tuple(self.block(i) for i in range(len(self.models)))

    @cached_property
    def frictionless(self) -> np.ndarray:
        """(k,) True for the frictionless contacts (read-only)."""
        out = np.array([m is ContactModel.FRICTIONLESS for m in self.models])
        out.setflags(write=False)
        return out

    @cached_property
    def normal_indices(self) -> np.ndarray:
        return np.array([self.normal(i) for i in range(len(self.models))])


@lru_cache(maxsize=1024)
def force_layout(models: tuple[ContactModel, ...], dim: int) -> ForceLayout:
    sizes = tuple(wrench_basis(m, dim).shape[1] for m in models)
    offsets = tuple(int(x) for x in np.concatenate([[0], np.cumsum(sizes)[:-1]]))
    return ForceLayout(tuple(models), dim, offsets, sizes)


def contact_wrench_maps(grasp: Grasp) -> np.ndarray:
    """``Ad^T_{g_oc_i^{-1}}`` per contact with p_i - c and torque rows over rho.

    Shapes: ``(N, k, D, D)``, D = 6 (3-D) or 3 (planar).
    """
    rel = grasp.positions - grasp.center[:, None, :]
    T = wrench_transform(rel, grasp.frames)
    scale = torque_scaling(grasp.dim, grasp.torque_scale)  # (N, D)
    return T * scale[:, None, :, None]


def grasp_map(grasp: Grasp) -> np.ndarray:
    """The grasp map ``G`` of every grasp in the batch.

    Shapes: ``(D, n_f)`` for one grasp or ``(N, D, n_f)`` for a batch, n_f the number
    of contact force coordinates (sum of the B_c widths).

    Example (the planar box of Murray, Li and Sastry, contacts at (-r, 0) and (r, 0)):

    >>> from graspq.solvers import make_grasp
    >>> g = make_grasp([[-1.0, 0], [1.0, 0]], [[1.0, 0], [-1.0, 0]])
    >>> grasp_map(g)
    array([[ 0.,  1.,  0., -1.],
           [-1.,  0.,  1.,  0.],
           [ 1.,  0.,  1.,  0.]])
    """
    if grasp.dim == 3:
        return grasp.unbatch(_grasp_map_3d(grasp))
    T = contact_wrench_maps(grasp)
    contact, column = _basis_columns(grasp.models, grasp.dim)
    # every B_c column is a unit wrench e_j, so T_i B_c picks columns of T_i
    return grasp.unbatch(np.swapaxes(np.swapaxes(T, -1, -2)[:, contact, column], -1, -2))


def _grasp_map_3d(grasp: Grasp) -> np.ndarray:
    """(N, 6, n_f) in 3-D, written from the contact frames' columns R_j = (t1, t2, n): a
    force column is ``[R_j; (p - c) x R_j / rho]``, a soft finger's torsion column
    ``[0; n / rho]`` (the columns of Ad^T B_c that :func:`contact_wrench_maps` would give,
    with a few array operations for one grasp or many)."""
    N, k = grasp.batch_size, grasp.num_contacts
    cols = np.swapaxes(grasp.frames, -1, -2)  # (N, k, 3, 3): cols[..., j, :] = R_j
    rho = grasp.torque_scale[:, None, None]
    rel = (grasp.positions - grasp.center[:, None, :]) / rho  # (p - c) / rho
    soft = ContactModel.SOFT in grasp.models
    E = np.zeros((N, k, 4 if soft else 3, 6))
    E[..., :3, :3] = cols
    cross_rows(rel, cols, out=E[..., :3, 3:])
    if soft:
        E[..., 3, 3:] = cols[..., 2, :] / rho
    if all(model is ContactModel.HARD for model in grasp.models):
        return E.reshape(N, 3 * k, 6).transpose(0, 2, 1)
    contact, slot = _frame_slots(grasp.models)
    return E[:, contact, slot].transpose(0, 2, 1)


@lru_cache(maxsize=1024)
def _frame_slots(models: tuple[ContactModel, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Per force coordinate (3-D): its contact and its slot in :func:`_grasp_map_3d`'s E
    (0, 1, 2 the frame columns t1, t2, n; 3 a soft finger's torsion column)."""
    contact, column = _basis_columns(models, 3)
    return contact, np.where(column < 3, column, 3)


@lru_cache(maxsize=1024)
def _basis_columns(models: tuple[ContactModel, ...], dim: int) -> tuple[np.ndarray, np.ndarray]:
    """Per force coordinate: its contact and the wrench coordinate its B_c column selects."""
    contact, column = [], []
    for i, m in enumerate(models):
        B = wrench_basis(m, dim)
        contact += [i] * B.shape[1]
        column += [int(np.argmax(B[:, j])) for j in range(B.shape[1])]
    return np.array(contact), np.array(column)


def _as_batch(G: np.ndarray) -> np.ndarray:
    return G[None] if G.ndim == 2 else G


def numerical_rank(G: np.ndarray, rtol: float = 1e-9) -> np.ndarray:
    """Rank of G (or of each G in a batch), singular values below rtol * sigma_max dropped."""
    s = np.linalg.svd(_as_batch(G), compute_uv=False)
    r = (s > rtol * np.maximum(s[:, :1], 1e-300)).sum(axis=-1)
    return r[0] if G.ndim == 2 else r


def grasp_rank(grasp: Grasp, rtol: float = 1e-9):
    """rank G of each grasp: the same about every c with every rho, so computed about the
    grasp's well-conditioned frame (:mod:`solvers.frames`). An int, or (N,) for a batch.

    >>> from graspq.solvers import make_grasp
    >>> g = make_grasp([[0.05, 0, 0], [-0.05, 0, 0]], [[-1.0, 0, 0], [1.0, 0, 0]], center=[1e7, 0, 0])
    >>> int(grasp_rank(g))  # no moment about the line through the contacts
    5
    >>> int(numerical_rank(grasp_map(g)))  # the SVD of G about c itself loses two more
    3
    """
    return numerical_rank(grasp_map(conditioned(grasp)[0]), rtol)


def svd_rank(G: np.ndarray, rtol: float = 1e-9):
    """Full SVD ``U, s, Vt`` of one G and its rank (singular values above rtol * sigma_max)."""
    U, s, Vt = np.linalg.svd(G)
    rank = int((s > rtol * max(s[0], 1e-300)).sum()) if s.size else 0
    return U, s, Vt, rank


def null_space_basis(G: np.ndarray, rtol: float = 1e-9) -> np.ndarray:
    """Orthonormal basis N of the null space of one G: ``G N = 0``, as the SVD gives it (a
    null space of dimension 2 or more has a rotation's worth of such bases and LAPACK
    builds differ in theirs: :func:`canonical_basis` gives one that does not depend on it).

    Shapes: ``(D, n_f) -> (n_f, n_f - rank G)``.

    >>> G = np.array([[1.0, 1.0, 0.0]])
    >>> N = null_space_basis(G)
    >>> N.shape, bool(np.allclose(G @ N, 0)), bool(np.allclose(N.T @ N, np.eye(2)))
    ((3, 2), True, True)
    """
    _, _, Vt, rank = svd_rank(G, rtol)
    return Vt[rank:].T.copy()


@lru_cache(maxsize=64)
def _probe(n: int, r: int) -> np.ndarray:
    """A fixed generic (n, r) matrix (no structure a grasp's null space could be orthogonal
    to): entries cos(1 + sqrt(2) (i + 1) + sqrt(3) (i + 1)(j + 1)), read-only."""
    i, j = np.arange(1, n + 1)[:, None], np.arange(1, r + 1)[None, :]
    out = np.cos(1.0 + np.sqrt(2.0) * i + np.sqrt(3.0) * i * j)
    out.flags.writeable = False
    return out


def canonical_basis(N: np.ndarray) -> np.ndarray:
    """The orthonormal basis of span(N) that depends on the subspace only, not on which
    orthonormal N (n, r) a LAPACK build returned: an r-dimensional null space (r >= 2)
    has a rotation's worth of them, and another BLAS gave another one, hence other
    internal-force coordinates for the same forces.

    It is N Q_c for the QR factorisation C = Q_c R_c, R_c's diagonal positive, of the
    r x r matrix C = N^T X with a fixed generic X (:func:`_probe`): then N C = P X with
    P = N N^T the unique projector onto the subspace, so N Q_c = P X R_c^-1 is the same
    for every orthonormal N of it; and as a product of orthonormal N and orthogonal
    Q_c it is orthonormal and in span(N) to rounding, however C is conditioned (only its
    canonicity needs C well conditioned, as it is for a generic X).

    Shapes: ``(n, r) -> (n, r)``.

    >>> N = np.linalg.qr(np.random.default_rng(0).normal(size=(5, 2)))[0]
    >>> turned = N @ np.array([[0.6, 0.8], [0.8, -0.6]])  # another orthonormal basis of the plane
    >>> bool(np.allclose(canonical_basis(N), canonical_basis(turned)))
    True
    """
    n, r = N.shape
    if r == 0:
        return np.zeros((n, 0))
    # LAPACK's QR directly (what np.linalg.qr calls, at less than half its overhead per call)
    qr, tau, _, _ = dgeqrf(N.T @ _probe(n, r))
    Q, _, _ = dorgqr(qr, tau)
    return N @ (Q * np.where(np.diagonal(qr) < 0, -1.0, 1.0))


def left_null_vector(G: np.ndarray, rtol: float = 1e-9) -> np.ndarray | None:
    """A unit wrench u with ``u^T G = 0`` (no contact force produces it), or None."""
    U, _, _, rank = svd_rank(G, rtol)
    if rank >= G.shape[0]:
        return None
    return U[:, -1].copy()


@dataclass(frozen=True)
class GraspMatrixMeasures:
    """sigma_min(G), isotropy sigma_min / sigma_max, and sqrt(det(G G^T)) per grasp."""

    sigma_min: np.ndarray
    isotropy: np.ndarray
    ellipsoid_volume: np.ndarray


def grasp_matrix_measures(grasp: Grasp) -> GraspMatrixMeasures:
    """Quality measures of the grasp map itself (Li and Sastry's sigma-type measures).

    ``ellipsoid_volume = sqrt(det(G G^T)) = prod(sigma_i)``: the volume (up to the
    unit-ball constant) of the wrench ellipsoid {G f : |f| <= 1}.
    """
    G = _as_batch(grasp_map(grasp))
    s = np.linalg.svd(G, compute_uv=False)
    if s.shape[1] < G.shape[1]:  # fewer force coordinates than wrench dimensions
        s = np.pad(s, ((0, 0), (0, G.shape[1] - s.shape[1])))
    smin, smax = s[:, -1], s[:, 0]
    iso = np.where(smax > 0, smin / np.where(smax > 0, smax, 1.0), 0.0)
    vol = np.prod(s, axis=-1)
    return GraspMatrixMeasures(grasp.unbatch(smin), grasp.unbatch(iso), grasp.unbatch(vol))
