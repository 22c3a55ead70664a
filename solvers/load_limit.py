"""The largest load a grasp can sustain along a direction, in one convex program.

Given a base external wrench w0 and a load rate w1 (both SI, torques about c), find
the largest s with contact forces that balance ``w0 + s w1`` inside the cones and
below the normal-force bound:

    maximise s   subject to   G f + J_f^T sigma = -(w0 + s w1),  f in the cones,
                              f_n,i <= f_max,i,  sigma >= 0.

With w1 the wrench per m/s^2 of linear acceleration (:func:`solvers.dynamics.acceleration_wrench_rate`)
s is the largest extra acceleration the grasp can give the object. The feasible set
of s is an interval (a projection of a convex set), so s* is also what a bisection
over feasibility finds; the tests check one against the other. Without a force bound
s is unbounded whenever the grasp is force closed, hence ``max_normal_force`` is
required. ``status`` is ``infeasible`` when no s at all works, ``unbounded`` when the
environment alone can take the load.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspq.errors import InvalidInput
from graspq.limits import DEFAULTS

from . import dispatch
from .constraints import constraint_jacobian
from .contacts import Grasp
from .force_programs import CONES, ForceProblem, structure_program
from .forces import environment_contacts, normal_force_bounds, torque_limit_inputs
from .frames import conditioned
from .grasp_map import force_layout, grasp_map
from .screws import torque_scaling

LOAD_BACKENDS = dispatch.backends("max_load")


@dataclass
class LoadLimit:
    """``value`` s* (units of s: m/s^2 for an acceleration); at s*, ``contact_forces``
    (n_f,) stacked B_c coordinates, ``normal_forces`` (k,) [N] and ``constraint_forces``
    sigma (n_e,) [N] or None; ``residual`` |G f + J_f^T sigma + w0 + s* w1| in SI."""

    status: str
    value: float
    contact_forces: np.ndarray | None
    normal_forces: np.ndarray | None
    constraint_forces: np.ndarray | None
    residual: float
    solve_ms: float
    backend: str


def max_load(grasp: Grasp, w0, w1, max_normal_force, cone: str = "exact", m: int = DEFAULTS.cone_edges,
             backend: str = "auto", environment=None, time_limit: float = DEFAULTS.solver_time_limit_s,
             hand_jacobian=None, torque_limits=None):
    """The largest s such that the grasp balances ``w0 + s w1`` (one SOCP, or an LP on
    pyramid cones).

    ``hand_jacobian`` J_h (n_f, n_q) with ``torque_limits`` tau_max (n_q,) adds the joint
    torque limits ``|J_h^T f| <= tau_max`` of :func:`solvers.optimal_forces`.

    ``w0``, ``w1``: (D,) or (T, D) SI wrenches (torques about the grasp's centre; rows
    paired, one broadcast against the other); one grasp only. Returns a
    :class:`LoadLimit`, or a list of T.

    A 1 kg block squeezed by two soft fingers along x, hanging from them: how much
    upward acceleration can 10 N per finger give it, at mu = 0.5? Each finger holds
    mu f_n = 5 N, so m (g + a) <= 10 N: a = 0.19 m/s^2.

    >>> from graspq.solvers import make_grasp
    >>> g = make_grasp([[0.05, 0, 0], [-0.05, 0, 0]], [[-1.0, 0, 0], [1.0, 0, 0]],
    ...                friction=0.5, torsional_friction=0.01, model="soft", torque_scale=0.05)
    >>> r = max_load(g, [0, 0, -9.81, 0, 0, 0], [0, 0, -1.0, 0, 0, 0], max_normal_force=10.0)
    >>> r.status, round(r.value, 6)
    ('optimal', 0.19)
    """
    if not grasp.single:
        raise InvalidInput("grasp", "batch", "max_load takes one grasp")
    if cone not in CONES:
        raise InvalidInput("cone", "unknown_cone", f"unknown cone {cone!r}; expected one of {CONES}")
    chosen = dispatch.choose("max_load", backend, cones=cone == "exact")
    solve = dispatch.solver("max_load", chosen)
    if cone != "exact" and not (isinstance(m, (int, np.integer)) and m >= 3):
        raise InvalidInput("m", "out_of_range", f"cone_edges must be an integer of at least 3, got {m!r}")
    if max_normal_force is None:
        raise InvalidInput("max_normal_force", "required", "max_load needs max_normal_force: without a bound "
                           "the load grows without limit on a force-closed grasp")
    f_max = normal_force_bounds(grasp, max_normal_force)
    D = grasp.wrench_dim
    W0, W1 = np.asarray(w0, dtype=float), np.asarray(w1, dtype=float)
    one = W0.ndim == 1 and W1.ndim == 1
    W0, W1 = np.atleast_2d(W0), np.atleast_2d(W1)
    if W0.shape[-1] != D or W1.shape[-1] != D or W0.ndim != 2 or W1.ndim != 2:
        raise InvalidInput("w0" if W0.shape[-1] != D or W0.ndim != 2 else "w1", "shape",
                           f"w0 and w1 must have {D} entries each, got {W0.shape} and {W1.shape}")
    if not (np.isfinite(W0).all() and np.isfinite(W1).all()):
        raise InvalidInput("w0" if not np.isfinite(W0).all() else "w1", "not_finite", "w0 and w1 must be finite")
    W0, W1 = np.broadcast_arrays(W0, W1)

    env_points, env_normals = environment_contacts(environment, grasp.dim)
    n_env = 0 if env_points is None else len(env_points)
    G = grasp_map(grasp)
    framed, A = conditioned(grasp)  # solved about the well-conditioned frame: w' = A w
    Gc, A = grasp_map(framed), A[0]
    rho = float(grasp.torque_scale[0])
    scale = torque_scaling(grasp.dim, rho)
    J_f = None if not n_env else constraint_jacobian(env_points, env_normals, grasp.center[0], rho)
    env = None if J_f is None else A @ J_f.T
    layout = force_layout(grasp.models, grasp.dim)
    Jt, tau_max = torque_limit_inputs(hand_jacobian, torque_limits, grasp, layout.size)
    n_q = 0 if tau_max is None else len(tau_max)
    torques = {} if Jt is None else {"joint_torques": Jt[0], "torque_limits": tau_max}
    key = ("max_load", grasp.models, grasp.dim, cone, m, n_env, n_q)
    structure = lambda: structure_program(layout, D, "max_load", True, cone, m, n_env, n_q)
    out = []
    for a, b in zip(W0, W1):
        ws0, ws1 = a * scale, b * scale
        problem = ForceProblem(grasp, 0, Gc, layout, A @ ws0, "max_load", f_max, cone, m, env=env, load_rate=A @ ws1,
                               key=key, structure=structure, **torques)
        sol = solve(problem, time_limit)
        out.append(_finish(G, layout, ws0, ws1, scale, J_f, sol, chosen))
    return out[0] if one else out


def _finish(G, layout, ws0, ws1, scale, J_f, sol, backend) -> LoadLimit:
    if sol.status != "optimal" or sol.x is None:
        return LoadLimit(sol.status, float("nan"), None, None, None, float("nan"), sol.solve_ms, backend)
    nf = layout.size
    f = sol.x[:nf].copy()
    s = float(sol.x[nf])
    sigma = None if J_f is None else sol.x[nf + 1:].copy()
    supplied = G @ f + (0.0 if sigma is None else J_f.T @ sigma)
    residual = float(np.linalg.norm((supplied + ws0 + s * ws1) / scale))
    return LoadLimit("optimal", s, f, f[layout.normal_indices].copy(), sigma, residual, sol.solve_ms, backend)
