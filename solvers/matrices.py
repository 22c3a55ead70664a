"""Guarded linear algebra of the stiffness models: a finite-input check, a conditioning
test and solves that never factorise a singular matrix.

Shapes broadcast over leading batch axes: ``A (..., n, n)``.

>>> A = np.array([[[2.0, 0], [0, 1]], [[1.0, 1], [1, 1]]])   # the second is singular
>>> ok = well_conditioned(A)
>>> ok.tolist(), solve_where(A, np.eye(2), ok)[0].tolist(), bool(np.isnan(solve_where(A, np.eye(2), ok)[1]).all())
([True, False], [[0.5, 0.0], [0.0, 1.0]], True)
"""

from __future__ import annotations

import numpy as np

from graspq.errors import InvalidInput

RCOND = 1e-10


def require_finite(name: str, *arrays) -> None:
    """Raise InvalidInput for ``name`` unless every given array (None skipped) is finite."""
    for a in arrays:
        if a is not None and not np.isfinite(a).all():
            raise InvalidInput(name, "not_finite", "must be finite")


def well_conditioned(A: np.ndarray, rcond: float = RCOND) -> np.ndarray:
    """True per matrix of ``A (..., n, n)`` when sigma_min > rcond * max(sigma_max, tiny)."""
    s = np.linalg.svd(A, compute_uv=False)
    if s.shape[-1] == 0:
        return np.ones(A.shape[:-2], dtype=bool)
    return s[..., -1] > rcond * np.maximum(s[..., 0], 1e-300)


def solve_where(A: np.ndarray, B: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """``A^{-1} B`` where ``ok``; NaN elsewhere (the singular ones are never factorised)."""
    n = A.shape[-1]
    A_ok = np.where(ok[..., None, None], A, np.eye(n))
    X = np.linalg.solve(A_ok, np.broadcast_to(B, A.shape[:-2] + B.shape[-2:]))
    return np.where(ok[..., None, None], X, np.nan)
