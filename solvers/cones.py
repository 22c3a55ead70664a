"""Friction cones: linearised pyramids, primitive wrenches and cone support functions.

Inscribed pyramid (the GraspIt! convention) with m edges, in contact coordinates:

    f_j = n + mu (cos a_j t1 + sin a_j t2),   a_j = 2 pi j / m,   j = 0..m-1

so every edge has unit normal component. The circumscribed pyramid scales the
tangential part by 1 / cos(pi / m); the exact cone lies between the two. In the
plane the friction cone has exactly two edges ``n +- mu t`` and no linearisation.
"""

from __future__ import annotations

import numpy as np

from graspq.errors import InvalidInput
from graspq.limits import DEFAULTS

from .contacts import ContactModel, Grasp
from .grasp_map import contact_wrench_maps, force_layout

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
    if not isinstance(m, (int, np.integer)) or m < 3:
        raise InvalidInput("m", "out_of_range", f"a 3-D friction pyramid needs an integer of at least 3 edges, got {m!r}")
    a = 2.0 * np.pi * np.arange(m) / m
    radius = mu / np.cos(np.pi / m) if pyramid == "circumscribed" else mu
    r = np.asarray(radius)[..., None]
    return np.stack([r * np.cos(a), r * np.sin(a), np.ones(mu.shape + (m,))], axis=-1)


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
    """
    T = contact_wrench_maps(grasp)  # (N, k, D, D)
    dim = grasp.dim
    N = grasp.batch_size
    blocks = []
    for i, model in enumerate(grasp.models):
        Ti = T[:, i]
        if model is ContactModel.FRICTIONLESS:
            local = np.zeros((N, 1, grasp.wrench_dim))
            local[:, 0, dim - 1] = 1.0  # the normal force coordinate
        else:
            edges = friction_cone_edges(grasp.friction[:, i], m, pyramid, dim)  # (N, m, dim)
            local = np.zeros(edges.shape[:2] + (grasp.wrench_dim,))
            local[..., :dim] = edges
            if model is ContactModel.SOFT:
                twist = np.zeros_like(local)
                twist[..., 5] = grasp.torsion[:, i, None]
                local = np.concatenate([local + twist, local - twist], axis=1)
        blocks.append(np.einsum("nab,nmb->nam", Ti, local))
    return grasp.unbatch(np.concatenate(blocks, axis=-1))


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
