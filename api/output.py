"""Answers as plain JSON data: every number a Python float or int (JSON has no NaN:
an absent or non-finite value is null), arrays as nested lists."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from graspq import solvers


def plain(x) -> Any:
    """``x`` with numpy arrays and scalars as lists and Python numbers.

    >>> plain({"a": np.array([1.0, np.nan]), "b": np.float64(-0.0), "c": (np.int64(2), True)})
    {'a': [1.0, None], 'b': 0.0, 'c': [2, True]}
    """
    if isinstance(x, dict):
        return {k: plain(v) for k, v in x.items()}
    if isinstance(x, np.ndarray):
        return [plain(v) for v in x.tolist()] if x.ndim else plain(x.item())
    if isinstance(x, (list, tuple)):
        return [plain(v) for v in x]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (float, np.floating)):
        return None if not math.isfinite(float(x)) else float(x) + 0.0  # + 0.0: no "-0" in JSON
    if isinstance(x, (int, np.integer)):
        return int(x)
    return x


def frame(grasp: solvers.Grasp) -> dict:
    """The torque reference every answer echoes: ``center`` c and ``torque_scale`` rho."""
    return {"center": np.asarray(grasp.center[0]).tolist(), "torque_scale": float(grasp.torque_scale[0])}
