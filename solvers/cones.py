"""Friction cones: linearised pyramids, primitive wrenches and cone support functions.

Inscribed pyramid (the GraspIt! convention) with m edges, in contact coordinates:

    f_j = n + mu (cos a_j t1 + sin a_j t2),   a_j = 2 pi j / m,   j = 0..m-1

so every edge has unit normal component. The circumscribed pyramid scales the
tangential part by 1 / cos(pi / m); the exact cone lies between the two. In the
plane the friction cone has exactly two edges ``n +- mu t`` and no linearisation.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from graspq.errors import InvalidInput
from graspq.limits import DEFAULTS

from .contacts import ContactModel, Grasp
from .grasp_map import contact_wrench_maps, force_layout
from .screws import cross_rows

PYRAMIDS = ("inscribed", "circumscribed")


def friction_cone_edges(mu: float | np.ndarray, m: int = DEFAULTS.cone_edges, pyramid: str = "inscribed",
                        dim: int = 3) -> np.ndarray:
    """Edges of the linearised friction cone in contact-frame coordinates.

    Shapes: ``mu (...,) -> (..., m, 3)`` in 3-D as ``[f_t1, f_t2, f_n]``, and
    ``(..., 2, 2)`` in the plane as ``[f_t, f_n]`` (m is ignored there).

    >>> friction_cone_edges(0.5, m=4).round(12)
    array([[ 0.5,  0. ,  1. ],
           [ 0. ,  0.5,  1. ],
           [-0.5,  0. ,  1. ],
           [-0. , -0.5,  1. ]])
    """
    mu = np.asarray(mu, dtype=float)
    if pyramid not in PYRAMIDS:
        raise InvalidInput("pyramid", "unknown_pyramid", f"must be one of {PYRAMIDS}, got {pyramid!r}")
    if dim == 2:
        e = np.array([[1.0, 1.0], [-1.0, 1.0]])
        edges = np.broadcast_to(e, mu.shape + (2, 2)).copy()
        edges[..., 0] *= mu[..., None]
        return edges
    c, s = _unit_circle(m, pyramid)
    r = mu[..., None]
    return np.stack([r * c, r * s, np.ones(mu.shape + (m,))], axis=-1)


def contact_wrench_counts(models: tuple[ContactModel, ...], m: int, dim: int) -> list[int]:
    """Number of primitive wrenches per contact: 1 (frictionless), m (hard), 2m (soft)."""
    hard = m if dim == 3 else 2
    return [1 if c is ContactModel.FRICTIONLESS else hard if c is ContactModel.HARD else 2 * m
            for c in models]


def primitive_wrenches(grasp: Grasp, m: int = DEFAULTS.cone_edges, pyramid: str = "inscribed") -> np.ndarray:
    """Primitive contact wrenches ``w_ij = G_i f_ij`` of every contact, stacked as columns.

    For a hard contact ``w_ij = [f_ij; (p_i - c) x f_ij / rho]``; a soft contact
    adds torsion ``+- gamma_i n_i / rho`` to each edge (2m wrenches); a frictionless
    contact contributes its normal wrench only. Columns are ordered contact by
    contact. Shapes: ``(D, M)`` for one grasp or ``(N, D, M)`` for a batch.

    >>> from graspq.solvers import make_grasp
    >>> g = make_grasp([[0.0, 0, 1]], [[0.0, 0, -1]], friction=0.5, torque_scale=2.0)
    >>> primitive_wrenches(g, m=4)[:, 0].round(12)  # f = -z + 0.5 t1 at p = (0, 0, 1), over rho = 2
    array([ 0.5 ,  0.  , -1.  ,  0.  ,  0.25,  0.  ])
    """
    if grasp.dim == 3:
        return grasp.unbatch(_wrenches_3d(grasp, m, pyramid))
    T = contact_wrench_maps(grasp)  # (N, k, D, D)
    N = grasp.batch_size
    blocks = []
    for i, model in enumerate(grasp.models):
        if model is ContactModel.FRICTIONLESS:
            local = np.zeros((N, 1, 3))
            local[:, 0, 1] = 1.0  # the normal force coordinate
        else:
            edges = friction_cone_edges(grasp.friction[:, i], m, pyramid, 2)  # (N, 2, 2)
            local = np.zeros(edges.shape[:2] + (3,))
            local[..., :2] = edges
        blocks.append(np.einsum("nab,nmb->nam", T[:, i], local))
    return grasp.unbatch(np.concatenate(blocks, axis=-1))


def _unit_circle(m: int, pyramid: str) -> tuple[np.ndarray, np.ndarray]:
    """cos a_j and sin a_j of the m pyramid edges, scaled for the pyramid (read-only):
    the pyramid's edges in contact coordinates are ``mu (c_j, s_j)`` with normal part 1."""
    return _circle(*_circle_key(m, pyramid))


def _circle_key(m: int, pyramid: str) -> tuple[int, bool]:
    """``(m, circumscribed)`` of a 3-D pyramid, validated: the key of the cached circles."""
    if pyramid not in PYRAMIDS:
        raise InvalidInput("pyramid", "unknown_pyramid", f"must be one of {PYRAMIDS}, got {pyramid!r}")
    if not isinstance(m, (int, np.integer)) or m < 3:
        raise InvalidInput("m", "out_of_range", f"a 3-D friction pyramid needs an integer of at least 3 edges, got {m!r}")
    return int(m), pyramid == "circumscribed"


@lru_cache(maxsize=64)
def _circle(m: int, circumscribed: bool) -> tuple[np.ndarray, np.ndarray]:
    a = 2.0 * np.pi * np.arange(m) / m
    r = 1.0 / np.cos(np.pi / m) if circumscribed else 1.0
    c, s = r * np.cos(a), r * np.sin(a)
    c.flags.writeable = s.flags.writeable = False
    return c, s


@lru_cache(maxsize=64)
def _pairs(m: int, circumscribed: bool) -> np.ndarray:
    """(m, 2) rows [c_j, s_j] of :func:`_circle` (read-only)."""
    out = np.stack(_circle(m, circumscribed), axis=1)
    out.flags.writeable = False
    return out


def _wrenches_3d(grasp: Grasp, m: int, pyramid: str) -> np.ndarray:
    """(N, 6, M) primitive wrenches in 3-D, written out from the contact frames' columns
    (t1, t2, n) instead of through 6x6 wrench transforms: the same numbers with a few
    array operations for one grasp or many (a single call's cost is these calls)."""
    pairs = _pairs(*_circle_key(m, pyramid))  # (m, 2) rows [c_j, s_j]
    R = grasp.frames  # (N, k, 3, 3), columns t1, t2, n
    mu = grasp.friction[..., None, None]  # (N, k, 1, 1)
    # f_ij = n_i + mu_i (cos a_j t1_i + sin a_j t2_i) = n_i + mu_i [c_j, s_j] [t1_i; t2_i]: (N, k, m, 3)
    N, k = grasp.batch_size, grasp.num_contacts
    edges = np.empty((N, k, m, 6))
    F = edges[..., :3]
    np.multiply(mu, np.matmul(pairs, np.swapaxes(R[..., :2], -1, -2)), out=F)
    F += R[..., None, :, 2]
    rel = (grasp.positions - grasp.center[:, None, :]) / grasp.torque_scale[:, None, None]  # (p - c) / rho
    cross_rows(rel, F, out=edges[..., 3:])
    if all(model is ContactModel.HARD for model in grasp.models):
        return edges.reshape(N, k * m, 6).transpose(0, 2, 1)
    inv_rho = 1.0 / grasp.torque_scale[:, None, None]
    blocks = []
    for i, model in enumerate(grasp.models):
        if model is ContactModel.HARD:
            blocks.append(edges[:, i])
        elif model is ContactModel.FRICTIONLESS:
            n = R[:, i, :, 2]
            blocks.append(np.concatenate([n, np.cross(rel[:, i], n)], axis=-1)[:, None])
        else:  # soft: torsion +- gamma n / rho on every edge, the + edges first
            twist = (grasp.torsion[:, i, None] * R[:, i, :, 2] * inv_rho[:, 0])[:, None]  # (N, 1, 3)
            plus, minus = edges[:, i].copy(), edges[:, i].copy()
            plus[..., 3:] += twist
            minus[..., 3:] -= twist
            blocks.append(np.concatenate([plus, minus], axis=1))
    return np.concatenate(blocks, axis=1).transpose(0, 2, 1)


def frictionless_wrenches(grasp: Grasp) -> np.ndarray:
    """The normal wrench ``[n_i; (p_i - c) x n_i / rho]`` of each contact (form closure)."""
    return primitive_wrenches(grasp.as_frictionless())


def cone_support_min(grasp_index: int, grasp: Grasp, G: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Per contact, min over its exact cone section (f_n = 1) of ``d . (G_i f_i)``.

    ``d`` is a wrench direction (D,) and G the (D, n_f) grasp map of grasp
    ``grasp_index``. Every value >= 0 means that no admissible contact force
    produces a wrench with a negative component along d. Shape: ``(k,)``.
    """
    layout = force_layout(grasp.models, grasp.dim)
    a = G.T @ d
    out = np.empty(grasp.num_contacts)
    for i, model in enumerate(grasp.models):
        value = a[layout.normal(i)]
        if model is not ContactModel.FRICTIONLESS:
            value -= grasp.friction[grasp_index, i] * np.linalg.norm(a[layout.tangential(i)])
        if model is ContactModel.SOFT:
            value -= grasp.torsion[grasp_index, i] * abs(a[layout.torsion(i)])
        out[i] = value
    return out
