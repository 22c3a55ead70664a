"""A small convex program, in the one form every fast backend reads.

    minimise    1/2 x^T diag(p) x + q^T x
    subject to  A_eq x  = b_eq
                A_in x <= b_in
                b_k - A_k x in SOC   (second-order cones: ||s[1:]|| <= s[0])

Clarabel takes all of it; HiGHS the linear part (no p, no cones); qpsolvers the
linear part with p. Building the dense matrices per problem is cheap at grasp sizes;
the solvers are then set up once per problem *structure* and only their data change.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class ConvexProgram:
    n: int
    q: np.ndarray
    p: np.ndarray | None = None
    A_eq: np.ndarray = None
    b_eq: np.ndarray = None
    A_in: np.ndarray = None
    b_in: np.ndarray = None
    socs: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)
    below: tuple[np.ndarray, np.ndarray] | None = None  # A_in and the cones' A stacked, with their b, if built already

    def __post_init__(self):
        if self.A_eq is None:
            self.A_eq, self.b_eq = np.zeros((0, self.n)), np.zeros(0)
        if self.A_in is None:
            self.A_in, self.b_in = np.zeros((0, self.n)), np.zeros(0)

    @property
    def has_cones(self) -> bool:
        return bool(self.socs)

    def stacked(self) -> tuple[np.ndarray, np.ndarray, list[int]]:
        """``A, b`` of all rows in the order eq, in, cones; and the cone sizes."""
        if self.below is not None:
            A, b = self.below
            return np.vstack([self.A_eq, A]), np.concatenate([self.b_eq, b]), [len(b) for _, b in self.socs]
        blocks = [self.A_eq, self.A_in] + [A for A, _ in self.socs]
        rhs = [self.b_eq, self.b_in] + [b for _, b in self.socs]
        return np.vstack(blocks), np.concatenate(rhs), [len(b) for _, b in self.socs]

    def violation(self, x: np.ndarray) -> float:
        """Largest violation of any constraint at x (0 when feasible)."""
        worst = 0.0
        if len(self.b_eq):
            worst = max(worst, float(np.abs(self.A_eq @ x - self.b_eq).max()))
        if len(self.b_in):
            worst = max(worst, float((self.A_in @ x - self.b_in).max(initial=0.0)))
        for A, b in self.socs:
            s = b - A @ x
            worst = max(worst, float(np.linalg.norm(s[1:]) - s[0]))
        return worst


@dataclass
class Solution:
    """What a backend returns: a status string, the primal x, the duals of the
    equality rows (``y``; a Farkas certificate when infeasible), the solve time of the
    call and, where it is timed, the time in the solver library's own calls
    (``solver_ms``: Clarabel's set-up or data update and its solve)."""

    status: str  # optimal | infeasible | unbounded | numerical_failure | time_limit
    x: np.ndarray | None
    y: np.ndarray | None
    objective: float
    solve_ms: float
    detail: str = ""
    solver_ms: float = float("nan")
