"""What every closure test returns, whichever backend solved it.

A :class:`ClosureResult` per batch of grasps, filled from blank per-grasp outputs;
the span of the exact cones (its rank test) and the sign choice that turns a dual
vector into a certificate: a unit wrench d that no admissible contact forces can
balance as an external wrench (``d . (G f) >= 0`` for every f in the cones).

>>> closed, margin, cert, status = blank_closure(2, 3)
>>> closed.tolist(), margin.tolist(), bool(np.isnan(cert).all()), status.tolist()
([False, False], [0.0, 0.0], True, ['optimal', 'optimal'])
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .cones import cone_support_min
from .contacts import Grasp
from .grasp_map import force_layout

CLOSURE_TOL = 1e-9  # LP margins (simplex: exact zeros when not closed)
EXACT_CLOSURE_TOL = 1e-7  # SOCP margins (interior point: accurate to about 1e-8)


@dataclass(frozen=True)
class ClosureResult:
    """Per grasp: ``closed`` (bool), ``margin`` (float), ``rank`` of the wrench set,
    ``certificate`` (D,) unit unresisted wrench, NaN where closed; ``status`` of the
    solver ("optimal", or a failure status)."""

    closed: np.ndarray
    margin: np.ndarray
    rank: np.ndarray
    certificate: np.ndarray
    status: np.ndarray


def blank_closure(N: int, D: int):
    """Per-grasp outputs before any test: not closed, zero margin, no certificate.
    ``(closed (N,), margin (N,), certificate (N, D), status (N,))``."""
    return (np.zeros(N, bool), np.zeros(N), np.full((N, D), np.nan),
            np.array(["optimal"] * N, dtype=object))


def closure_result(grasp: Grasp, closed, margin, rank, cert, status) -> ClosureResult:
    """The per-grasp outputs as a :class:`ClosureResult`, unbatched for a single grasp."""
    u = grasp.unbatch
    return ClosureResult(u(np.asarray(closed)), u(np.asarray(margin)), u(np.asarray(rank)),
                         u(np.asarray(cert)), u(np.asarray(status)))


def cone_span(grasp: Grasp, g: int, G: np.ndarray) -> np.ndarray:
    """The columns of G (D, n_f) that span G(K): a contact with mu = 0 has no tangential
    force, so its tangential columns drop out (its cone is the ray of its normal)."""
    layout = force_layout(grasp.models, grasp.dim)
    drop = [j for i in range(grasp.num_contacts) if grasp.friction[g, i] == 0
            for j in layout.tangential(i)]
    return np.delete(G, drop, axis=1) if drop else G


def cone_certificate(grasp: Grasp, g: int, G: np.ndarray, y) -> np.ndarray | None:
    """The sign of a dual vector y (D,) that makes it an unresisted wrench for the exact
    cones of grasp g, normalised; None when neither sign is one."""
    if y is None or not np.isfinite(y).all() or np.linalg.norm(y) == 0:
        return None
    y = y / np.linalg.norm(y)
    scale = max(np.abs(G).max(), 1.0)
    for d in (y, -y):
        if cone_support_min(g, grasp, G, d).min() >= -1e-6 * scale:
            return d
    return None
