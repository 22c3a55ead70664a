"""The contact-force programs, written once for every objective and cone model.

Variables ``x = [f, s]``: the stacked contact forces f (coordinates of each B_c; a
soft finger's torsion tau_n in N m) and, for some objectives, one auxiliary s.

    equilibrium      G f = -w                         (w scaled like G: torques / rho)
    pushing          f_n,i >= s_m
    exact cones      ||f_t,i|| <= mu_i (f_n,i - s_m)     (second-order cone)
    pyramid cones    u_j . f_t,i <= mu_i c (f_n,i - s_m), u_j at angles (2j+1) pi / m,
                     c = cos(pi/m) inscribed, 1 circumscribed
    torsion (soft)   |tau_n,i| <= gamma_i (f_n,i - s_m)
    bounds           f_n,i <= f_max,i (optional, one bound or one per contact; 1 in the closure test)

with ``s_m = s`` for the margin objectives and 0 otherwise. s is the *slip margin*
in newtons: every contact would still hold with its normal force lowered by s. It
does not depend on the sizes of mu or gamma, so a threshold on it means the same for
every grasp. Objectives:
``min_normal_sum`` (sum f_n), ``min_max_normal`` (s >= f_n,i, min s),
``max_margin`` (max s >= 0, the most robust force), ``min_norm``
(sum of squared forces, torsion counted as tau_n / rho), and ``closure`` (max_margin
with w = 0 and f_max = 1: the force-closure margin).

Two optional extensions (docs/dynamics.md):

    environment      G f + J_f^T sigma = -w, sigma >= 0   (frictionless constraint surfaces,
                     variables after s; not bounded by f_max, not in the objective)
    max_load         max s  s.t.  G f = -(w + s w1)   (``load_rate`` w1; needs f_max: the
                     largest multiple of a load the grasp can add, e.g. an acceleration)
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import lru_cache
from typing import Callable

import numpy as np

from graspq.errors import InvalidInput
from graspq.limits import DEFAULTS

from .contacts import ContactModel, Grasp
from .grasp_map import ForceLayout
from .program import ConvexProgram

OBJECTIVES = ("min_normal_sum", "min_max_normal", "max_margin", "min_norm")
CONES = ("exact", "inscribed", "circumscribed")
_AUX = {"min_max_normal", "max_margin", "closure", "max_load", "torque_scaling"}
_MARGIN = {"max_margin", "closure"}


def forces_program(G: np.ndarray, layout: ForceLayout, mu: np.ndarray, gamma: np.ndarray,
                   rho: float, w: np.ndarray, objective: str, f_max: float | None,
                   cone: str = "exact", m: int = DEFAULTS.cone_edges, structural: bool = False,
                   env: np.ndarray | None = None, load_rate: np.ndarray | None = None,
                   joint_torques: np.ndarray | None = None,
                   torque_limits: np.ndarray | None = None) -> ConvexProgram:
    """The program for one grasp and one (scaled) external wrench w.

    ``env`` (D, n_e): J_f^T of frictionless environment contacts (scaled like G), whose
    forces sigma follow s in x. ``load_rate`` (D,): w1 of objective ``max_load``.
    ``joint_torques`` (n_q, n_f): J_h^T, the joint torques tau = J_h^T f of the contact
    forces (SI); with ``torque_limits`` (n_q,) it adds |tau_j| <= tau_max,j to any
    objective, and objective ``torque_scaling`` minimises s with |tau_j| <= s tau_max,j
    (the smallest factor by which every limit must be scaled for a plan to exist).

    ``structural=True`` gives every coefficient that some grasp of this structure may
    use a nonzero value (the sparsity pattern for a persistent solver).
    """
    if objective not in OBJECTIVES and objective not in ("closure", "max_load", "torque_scaling"):
        raise InvalidInput("objective", "unknown_objective",
                           f"unknown objective {objective!r}; expected one of {OBJECTIVES}")
    if cone not in CONES:
        raise InvalidInput("cone", "unknown_cone", f"unknown cone {cone!r}; expected one of {CONES}")
    k = len(layout.models)
    fixed = program_rows(layout, objective, cone, m, 0 if env is None else env.shape[1],
                         frozen(mu), frozen(gamma), float(rho),
                         None if f_max is None else frozen(np.broadcast_to(np.asarray(f_max, float), (k,))),
                         frozen(joint_torques), frozen(torque_limits))
    nf, n, sig, s = layout.size, fixed.n, fixed.sig, layout.size
    A_eq = np.zeros((G.shape[0], n))
    A_eq[:, :nf] = G
    if n > sig:
        A_eq[:, sig:] = env
    if objective == "max_load":
        A_eq[:, s] = load_rate
    return ConvexProgram(n, fixed.q, fixed.p, A_eq, -np.asarray(w, float), fixed.A_in, fixed.b_in, fixed.socs,
                         below=fixed.below)


def frozen(a) -> tuple | None:
    """A hashable copy of an array argument (its shape and bytes), for :func:`program_rows`."""
    if a is None:
        return None
    a = np.ascontiguousarray(a, dtype=float)
    return a.shape, a.tobytes()


def _thawed(a: tuple | None) -> np.ndarray | None:
    return None if a is None else np.frombuffer(a[1]).reshape(a[0])


@dataclass(frozen=True)
class _Rows:
    """Everything of a force program but its equality rows: the same for every grasp of a
    structure with the same friction (and bounds, torque limits), so built once
    (read-only arrays; ``below`` the inequality and cone rows stacked, with their b)."""

    n: int
    sig: int
    q: np.ndarray
    p: np.ndarray | None
    A_in: np.ndarray
    b_in: np.ndarray
    socs: tuple
    below: tuple


@lru_cache(maxsize=256)
def program_rows(layout: ForceLayout, objective: str, cone: str, m: int, n_env: int, mu_key, gamma_key,
                 rho: float, f_max_key, joint_key, limits_key) -> _Rows:
    mu, gamma, f_max = _thawed(mu_key), _thawed(gamma_key), _thawed(f_max_key)
    joint_torques, torque_limits = _thawed(joint_key), _thawed(limits_key)
    nf = layout.size
    aux = objective in _AUX
    sig = nf + int(aux)  # index of the first environment force sigma
    n = sig + n_env
    s = nf  # index of the auxiliary variable
    margin = objective in _MARGIN
    rows: list[np.ndarray] = []
    rhs: list[float] = []
    socs: list[tuple[np.ndarray, np.ndarray]] = []

    def row(entries: dict[int, float], b: float = 0.0):
        r = np.zeros(n)
        for j, v in entries.items():
            r[j] += v
        rows.append(r)
        rhs.append(b)

    if cone != "exact":
        c = np.cos(np.pi / m) if cone == "inscribed" else 1.0
        angles = (2 * np.arange(m) + 1) * np.pi / m
    for i, model in enumerate(layout.models):
        fn = layout.normal(i)
        sm = {s: 1.0} if margin else {}
        row({fn: -1.0, **sm})  # contacts only push: f_n >= s
        if f_max is not None:
            row({fn: 1.0}, float(np.broadcast_to(f_max, (len(layout.models),))[i]))
        if objective == "min_max_normal":
            row({fn: 1.0, s: -1.0})
        if model is ContactModel.FRICTIONLESS:
            continue
        # slip margin s: the contact holds with its normal force lowered by s
        mu_s = {s: mu[i]} if margin else {}
        if layout.dim == 2:
            ft = layout.tangential(i)[0]
            for sign in (1.0, -1.0):
                row({ft: sign, fn: -mu[i], **mu_s})
        elif cone == "exact":
            t1, t2 = layout.tangential(i)
            A = np.zeros((3, n))
            A[0, fn] = -mu[i]
            if margin:
                A[0, s] = mu[i]
            A[1, t1] = -1.0
            A[2, t2] = -1.0
            socs.append((A, np.zeros(3)))
        else:
            t1, t2 = layout.tangential(i)
            for a in angles:
                row({t1: np.cos(a), t2: np.sin(a), fn: -mu[i] * c,
                     **({s: mu[i] * c} if margin else {})})
        if model is ContactModel.SOFT:
            # torsion rows divided by rho, so that they are in force units like the others
            tau = layout.torsion(i)
            for sign in (1.0, -1.0):
                row({tau: sign / rho, fn: -gamma[i] / rho, **({s: gamma[i] / rho} if margin else {})})
    if margin:
        row({s: -1.0})
    for j in range(n_env):
        row({sig + j: -1.0})  # the environment only pushes: sigma >= 0
    if joint_torques is not None:  # |J_h^T f| <= tau_max (or <= s tau_max for torque_scaling)
        scaling = objective == "torque_scaling"
        for j, (tau_row, limit) in enumerate(zip(joint_torques, torque_limits)):
            for sign in (1.0, -1.0):
                r = np.zeros(n)
                r[:nf] = sign * tau_row
                if scaling:
                    r[s] = -limit
                rows.append(r)
                rhs.append(0.0 if scaling else float(limit))

    q = np.zeros(n)
    p = None
    if objective == "min_normal_sum":
        for i in range(len(layout.models)):
            q[layout.normal(i)] = 1.0
    elif objective == "min_max_normal":
        q[s] = 1.0
    elif margin or objective == "max_load":
        q[s] = -1.0
    elif objective == "torque_scaling":
        q[s] = 1.0
    elif objective == "min_norm":
        p = np.full(n, 2.0)
        p[sig:] = 0.0  # sigma is not penalised
        for i in range(len(layout.models)):
            tau = layout.torsion(i)
            if tau is not None:
                p[tau] = 2.0 / rho**2
    A_in, b_in = np.array(rows).reshape(-1, n), np.array(rhs)
    below = (np.vstack([A_in] + [A for A, _ in socs]), np.concatenate([b_in] + [b for _, b in socs]))
    for a in (q, p, A_in, b_in, *below, *(x for pair in socs for x in pair)):
        if a is not None:
            a.flags.writeable = False
    return _Rows(n, sig, q, p, A_in, b_in, tuple(socs), below)  # shared: nothing may append to it


def structure_program(layout: ForceLayout, D: int, objective: str, has_f_max: bool,
                      cone: str, m: int, n_env: int = 0, n_joints: int = 0) -> ConvexProgram:
    """A program whose nonzeros mark every entry any grasp of this structure can use."""
    k = len(layout.models)
    return forces_program(np.ones((D, layout.size)), layout, np.ones(k), np.ones(k), 1.0,
                          np.ones(D), objective, 1.0 if has_f_max else None, cone, m,
                          structural=True, env=np.ones((D, n_env)) if n_env else None,
                          load_rate=np.ones(D) if objective == "max_load" else None,
                          joint_torques=np.ones((n_joints, layout.size)) if n_joints else None,
                          torque_limits=np.ones(n_joints) if n_joints else None)


@dataclass(frozen=True)
class ForceProblem:
    """One contact-force program to solve, whatever the backend: grasp ``g`` of a batch
    (its grasp map ``G`` (D, n_f) and force ``layout``), one scaled external wrench ``w``
    (D,), the objective, cones and optional extensions of :func:`forces_program`; and for
    a persistent solver the structure ``key`` with a function building its
    :func:`structure_program`. Fast backends solve :meth:`program`; the cvxpy reference
    writes the same problem from the fields.
    """

    grasp: Grasp
    g: int
    G: np.ndarray
    layout: ForceLayout
    w: np.ndarray
    objective: str
    f_max: np.ndarray | None = None
    cone: str = "exact"
    m: int = DEFAULTS.cone_edges
    env: np.ndarray | None = None
    load_rate: np.ndarray | None = None
    joint_torques: np.ndarray | None = None
    torque_limits: np.ndarray | None = None
    key: tuple | None = None
    structure: Callable[[], ConvexProgram] | None = None

    def program(self) -> ConvexProgram:
        gr, g = self.grasp, self.g
        return forces_program(self.G, self.layout, gr.friction[g], gr.torsion[g], float(gr.torque_scale[g]),
                              self.w, self.objective, self.f_max, self.cone, self.m, env=self.env,
                              load_rate=self.load_rate, joint_torques=self.joint_torques,
                              torque_limits=self.torque_limits)

    def with_objective(self, objective: str) -> "ForceProblem":
        """The same constraints under another objective (no persistent structure)."""
        return replace(self, objective=objective, key=None, structure=None)
