"""The well-conditioned frame of a grasp, where its frame-invariant answers are computed.

Moving the torque reference from c to c' and the torque scale from rho to rho' maps
every wrench by one invertible matrix (Murray, Li and Sastry's Ad^T with no rotation,
and the torque rows rescaled):

    w' = A w,   A = [[I, 0], [(c - c')^ / rho', (rho / rho') I]]

(in the plane the torque row is ``[-(c - c')_y, (c - c')_x, rho] / rho'``). So
closure, the rank of G, its null space (the internal forces) and the closure margins
are the same about any c with any rho, but their numerics are not: with contacts 10 cm
apart and c 10 km away the torque rows are 1e5 times the force rows and the rank
test's singular values fall below its tolerance. They are therefore computed about
the contacts' centroid c' with rho' their RMS distance from it
(:func:`conditioned_frame`), where force and torque rows have the same size whatever
the units or the reference point, and the answers that do depend on the frame
(certificates, facet normals and offsets, hence epsilon) are mapped back through A:
a half-space ``u' . w' <= h'`` is ``(A^T u') . w <= h'``.
"""

from __future__ import annotations

import numpy as np

from .contacts import Grasp
from .screws import skew


def conditioned_frame(positions) -> tuple[np.ndarray, np.ndarray]:
    """The reference point and torque scale in which a grasp's wrenches are well scaled:
    the centroid c' of the contact positions and their RMS distance rho' from it (1 when
    all contacts coincide, a grasp that cannot be closed in any frame).

    Shapes: positions ``(k, d) -> ((d,), ())`` or ``(N, k, d) -> ((N, d), (N,))``.

    >>> c, rho = conditioned_frame([[1e4 + 0.5, 0, 0], [1e4 - 0.5, 0, 0]])
    >>> c.tolist(), float(rho)
    ([10000.0, 0.0, 0.0], 0.5)
    """
    p = np.asarray(positions, dtype=float)
    k = p.shape[-2]
    center = p.sum(axis=-2) / k
    d = p - center[..., None, :]
    d *= d
    spread = np.sqrt(d.sum(axis=(-2, -1)) / k)
    return center, np.where(spread > 0, spread, 1.0)


_EYE3 = np.eye(3)
_EYE3.flags.writeable = False


def frame_change(dim: int, center, scale, new_center, new_scale) -> np.ndarray:
    """The matrix A with ``w' = A w``: a wrench about ``center`` over ``scale`` (rho) written
    about ``new_center`` over ``new_scale`` (rho'). Shapes: centers ``(..., d)``, scales
    ``(...)``; A ``(..., 6, 6)`` in 3-D, ``(..., 3, 3)`` in the plane.

    >>> A = frame_change(2, [0.0, 0.0], 1.0, [1.0, 0.0], 2.0)
    >>> A @ np.array([0.0, 1.0, 0.0])  # a y-force through the origin has torque -1 about x = 1
    array([ 0. ,  1. , -0.5])
    """
    r = np.asarray(center, float) - np.asarray(new_center, float)
    rho, rho2 = np.asarray(scale, float), np.asarray(new_scale, float)
    if dim == 3:
        t, ratio = r / rho2[..., None], rho / rho2
        batch = t.shape[:-1] if t.shape[:-1] == ratio.shape else np.broadcast_shapes(t.shape[:-1], ratio.shape)
        A = np.zeros(batch + (6, 6))
        A[..., :3, :3] = _EYE3
        A[..., 3:, :3] = skew(t)
        A[..., 3:, 3:] = ratio[..., None, None] * _EYE3
        return A
    batch = np.broadcast_shapes(r.shape[:-1], rho.shape, rho2.shape)
    A = np.zeros(batch + (3, 3))
    A[..., 0, 0] = A[..., 1, 1] = 1.0
    A[..., 2, 0] = -r[..., 1] / rho2
    A[..., 2, 1] = r[..., 0] / rho2
    A[..., 2, 2] = rho / rho2
    return A


def conditioned(grasp: Grasp) -> tuple[Grasp, np.ndarray]:
    """The same grasp about its :func:`conditioned_frame`, and A (N, D, D) mapping its
    wrenches there: ``w' = A w``. Everything else (contacts, cones, models) is unchanged."""
    center, scale = conditioned_frame(grasp.positions)
    A = frame_change(grasp.dim, grasp.center, grasp.torque_scale, center, scale)
    framed = Grasp(grasp.positions, grasp.normals, grasp.frames, grasp.friction, grasp.torsion, grasp.models,
                   center, scale, grasp.single)
    return framed, A


def covector_back(A: np.ndarray, u) -> tuple[np.ndarray, np.ndarray]:
    """A unit covector u' of the conditioned frame (a certificate, a facet normal) in the
    original frame: ``A^T u'`` normalised, and its norm (to divide a facet's offset by).

    Shapes: A ``(D, D)`` with u ``(..., D)``, or A ``(N, D, D)`` with u ``(N, D)``;
    NaN rows (no certificate) stay NaN.

    >>> A = frame_change(2, [0.0, 0.0], 1.0, [1.0, 0.0], 2.0)
    >>> u, norm = covector_back(A, np.array([0.0, 0.0, 1.0]))
    >>> u.tolist(), float(norm)
    ([0.0, -0.7071067811865475, 0.7071067811865475], 0.7071067811865476)
    """
    u = np.asarray(u, float)
    v = np.einsum("...ji,...j->...i", A, u) if A.ndim == u.ndim + 1 else u @ A
    norm = np.linalg.norm(v, axis=-1)
    return v / np.where(norm > 0, norm, 1.0)[..., None], norm
