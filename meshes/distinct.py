"""Distinct grasps: non-maximum suppression in contact and pose space.

Two grasps are the same grasp when every contact of each lies within ``distance`` of a
contact of the other (their contact sets' symmetric Hausdorff distance is below
``distance``) and, for parallel jaws, their approach directions differ by less than
``approach_angle``. A parallel-jaw grasp's contacts are its two patch centroids, so the
jaws swapped count as the same grasp; its pose is fixed by those contacts and the
approach, so the two tests together compare poses too. The default angle, 180°, lets
no approach alone make a grasp distinct: the same two contacts reached from another
side are one grasp (a planner that wants them as alternatives lowers the angle).

Suppression walks the candidates best first and keeps one unless a kept one is the
same grasp (greedy NMS, as in object detection).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspq.errors import InvalidInput
from graspq.limits import DEFAULTS


@dataclass(frozen=True)
class Separation:
    """How far apart two returned grasps must be: ``distance`` [m] between their contact
    sets (0 keeps every candidate), ``approach_angle`` [rad] between their approaches
    (parallel jaws; pi: the approach alone never separates)."""

    distance: float = DEFAULTS.separation_distance
    approach_angle: float = DEFAULTS.separation_angle

    def __post_init__(self):
        if not (np.isfinite(self.distance) and self.distance >= 0):
            raise InvalidInput("separation.distance", "out_of_range", "must be a finite number >= 0")
        if not (0 <= self.approach_angle <= np.pi):
            raise InvalidInput("separation.approach_angle", "out_of_range", "must be between 0 and pi")


def hausdorff(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Symmetric Hausdorff distance between contact sets: A (..., k, 3) and B (..., j, 3)
    broadcast over the leading axes; the largest distance from a contact of one set to
    the nearest contact of the other.

    >>> A = np.array([[0.0, 0, 0], [0.1, 0, 0]])
    >>> float(hausdorff(A, A[::-1]))  # the same contacts in another order
    0.0
    >>> float(hausdorff(A, A + [0.0, 0.003, 0]))
    0.003
    """
    d = np.linalg.norm(A[..., :, None, :] - B[..., None, :, :], axis=-1)
    return np.maximum(d.min(axis=-1).max(axis=-1), d.min(axis=-2).max(axis=-1))


def distinct_first(order, contacts: np.ndarray, approach: np.ndarray | None = None,
                   separation: Separation = Separation(), limit: int | None = None) -> np.ndarray:
    """The candidates of ``order`` (indices, best first) that no better one duplicates,
    in that order, at most ``limit``. ``contacts`` (N, k, 3): each candidate's contact
    points; ``approach`` (N, 3): unit approach directions (parallel jaws) or None.

    >>> c = np.array([[[0.0, 0, 0], [0.05, 0, 0]], [[0.002, 0, 0], [0.052, 0, 0]],
    ...               [[0.0, 0.03, 0], [0.05, 0.03, 0]]])
    >>> distinct_first([0, 1, 2], c, separation=Separation(0.01)).tolist()
    [0, 2]
    """
    order = np.asarray(order, dtype=int)
    limit = len(order) if limit is None else limit
    if separation.distance <= 0 or len(order) == 0:
        return order[:limit]
    cos_limit = np.cos(separation.approach_angle)
    kept: list[int] = []
    for i in order:
        if len(kept) == limit:
            break
        if kept:
            same = hausdorff(contacts[kept], contacts[i][None]) < separation.distance
            if approach is not None and separation.approach_angle < np.pi:
                same &= approach[kept] @ approach[i] > cos_limit
            if same.any():
                continue
        kept.append(int(i))
    return np.array(kept, dtype=int)
