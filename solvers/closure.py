"""Form closure and force closure (Murray, Li and Sastry, section 5.3).

Every test returns, per grasp, whether it holds, a margin, and when it does not hold
a certificate: a unit wrench d that no admissible contact forces can balance as an
external wrench. Equivalently every wrench the contacts can apply has
``d . (G f) >= 0``, so ``G f = -d`` is impossible.

* Form closure: the frictionless contact wrenches positively span the wrench space.
* Force closure, linearised: rank G = D and the origin lies strictly inside the
  convex hull of the primitive wrenches (friction pyramids).
* Force closure, exact: rank G = D and an internal force G f = 0 lies strictly inside
  the exact cones (second-order cones, soft-finger torsion bound).

The rank test comes first: two hard contacts in 3-D, whose wrenches only span five
dimensions (no moment about the line through them), are never closed whatever an LP
margin would say.

Closure, the rank and the margins do not depend on the reference point c or the torque
scale rho, so every test (each backend) runs about the grasp's well-conditioned frame
(:mod:`solvers.frames`: the contacts' centroid and RMS spread) and only the certificate,
a wrench direction, is mapped back to c and rho. The margins are in force units (the
normal force that every contact could lose), which no frame change alters.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np

from graspq.limits import DEFAULTS

from . import dispatch
from .closure_result import EXACT_CLOSURE_TOL, ClosureResult
from .contacts import Grasp
from .frames import conditioned, covector_back

__all__ = ["ClosureResult", "force_closure_exact", "force_closure_linear", "form_closure"]


def form_closure(grasp: Grasp, backend: str = "highs", time_limit: float = DEFAULTS.solver_time_limit_s) -> ClosureResult:
    """Form closure: the frictionless wrenches ``[n_i; (p_i - c) x n_i / rho]`` positively
    span the wrench space (at least 7 contacts in 3-D, 4 in the plane). Backends
    ``highs`` (LP) or ``cvxpy`` (:mod:`solvers.dispatch`).

    >>> from graspq.solvers import make_grasp
    >>> sq = make_grasp([[-1, 0.5], [1, -0.5], [0.5, -1], [-0.5, 1]],
    ...                 [[1, 0], [-1, 0], [0, 1], [0, -1]])
    >>> bool(form_closure(sq).closed)
    True
    """
    return frame_invariant(grasp, lambda g: dispatch.solver("form_closure", backend)(g, time_limit=time_limit))


def force_closure_linear(grasp: Grasp, m: int = DEFAULTS.cone_edges, pyramid: str = "inscribed",
                         backend: str = "highs", time_limit: float = DEFAULTS.solver_time_limit_s) -> ClosureResult:
    """Force closure with linearised cones: rank test, then the positive-span LP on
    the primitive wrenches (m-edge pyramids). Margin ``M t*`` in [0, 1]."""
    solve = dispatch.solver("force_closure_linear", backend)
    return frame_invariant(grasp, lambda g: solve(g, m, pyramid, time_limit=time_limit))


def force_closure_exact(grasp: Grasp, backend: str = "clarabel", tol: float = EXACT_CLOSURE_TOL,
                        time_limit: float = DEFAULTS.solver_time_limit_s) -> ClosureResult:
    """Force closure with the exact cones.

    SOCP (Clarabel): max s s.t. G f = 0, every contact margin
    (mu f_n - ||f_t||; (gamma f_n - |tau_n|) / rho for a soft finger; f_n when
    frictionless or mu = 0) >= s >= 0 and f_n <= 1. Closed when rank G = D and
    s* > tol (default 1e-7, above the interior-point accuracy); the margin s* is in
    units of the largest normal force.
    """
    solve = dispatch.solver("force_closure_exact", backend)
    return frame_invariant(grasp, lambda g: solve(g, tol, time_limit=time_limit))


def frame_invariant(grasp: Grasp, test: Callable[[Grasp], ClosureResult]) -> ClosureResult:
    """``test`` run on the grasp about its well-conditioned frame, its certificates mapped
    back: a direction d' with ``d' . w' >= 0`` for every w' = A w is ``A^T d'`` here."""
    framed, A = conditioned(grasp)
    r = test(framed)
    cert, _ = covector_back(A, np.atleast_2d(r.certificate))
    return dataclasses.replace(r, certificate=grasp.unbatch(cert))
