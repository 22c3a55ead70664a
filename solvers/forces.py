"""Optimal and internal contact forces (Murray, Li and Sastry, section 5.4).

Given an external wrench w on the object, find contact forces f inside the friction
cones with ``G f = -w``, optimal for one objective (see :mod:`solvers.force_programs`).
Every solution is decomposed as

    f = G^+ (-w) + N lambda,     N an orthonormal basis of null(G)

into the particular (minimum-norm) part and the internal forces ``N lambda``, which
squeeze the object without moving it. Infeasible is an answer, with a certificate.

In the notation of multi-robot manipulation this is ``F_s = Q_s^+ F_os + S f_cl``
(Q_s = G, S = N, f_cl = lambda): the manipulating part moves the object, the internal
part can be commanded on its own. With frictionless environment contacts
(``environment``, :mod:`solvers.constraints`) the equilibrium is
``G f + J_f^T sigma = -w``, the hand's share is ``F_os = -w - J_f^T sigma`` and the
manipulating part is ``G^+ F_os``.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass

import numpy as np

from graspq.errors import InvalidInput
from graspq.limits import DEFAULTS

from . import dispatch
from .backends import clarabel_backend
from .backends.highs_backend import INF, solve_lp
from .cones import cone_support_min, primitive_wrenches
from .constraints import allowed_motions, constraint_jacobian, split_wrench
from .contacts import ContactModel, Grasp, all_hard, make_grasp
from .frames import conditioned, covector_back
from .force_programs import CONES, OBJECTIVES, ForceProblem, frozen, program_rows, structure_program
from .grasp_map import canonical_basis, force_layout, grasp_map, null_space_basis, svd_rank
from .program import Solution
from .screws import torque_scaling

FORCE_BACKENDS = dispatch.backends("optimal_forces")


@dataclass
class ForceResult:
    """Contact forces for one grasp and one external wrench.

    ``contact_forces`` (n_f,) stacked B_c coordinates; ``per_contact`` a list of k
    arrays ([f_t1, f_t2, f_n] (+ tau_n), [f_t, f_n] in the plane, [f_n]);
    ``object_forces`` (k, d) contact forces in the object frame [N];
    ``particular`` G^+(-w) and ``internal`` N lambda (n_f,), ``internal_coordinates``
    lambda; ``friction_margins`` (k,) slip margins [N]: f_n - |f_t| / mu (f_n when
    frictionless or mu = 0; for a soft finger also at most f_n - |tau_n| / gamma), how
    far the normal force could drop before the contact slips; ``torsion_margins`` (k,)
    f_n - |tau_n| / gamma [N] for soft fingers, NaN for other models;
    ``objective_value`` the optimum (for ``max_margin``, the smallest slip margin);
    ``residual`` |G f + w| (|G f + J_f^T sigma + w| with an environment) in SI units;
    ``certificate`` a unit wrench d with d . (G f) >= 0 for every admissible f (and
    d . J_f^T sigma >= 0 for every sigma >= 0) and d . w > 0 when infeasible.

    With an environment: ``constraint_forces`` sigma (n_e,) [N];
    ``constraint_jacobian`` J_f (n_e, D) and ``allowed_motions`` J_p (rows), scaled like
    G; ``hand_wrench`` G f and ``environment_wrench`` J_f^T sigma (D,) in SI; and the hand
    wrench split into its ``force_controlled`` part (in range(J_f^T)) and its
    ``position_controlled`` part (in range(J_p^T)), SI, which sum to ``hand_wrench``.
    Without one these are None; ``hand_wrench`` is always set when optimal.
    """

    status: str
    objective_value: float
    contact_forces: np.ndarray | None
    per_contact: list | None
    object_forces: np.ndarray | None
    normal_forces: np.ndarray | None
    particular: np.ndarray | None
    internal: np.ndarray | None
    internal_coordinates: np.ndarray | None
    friction_margins: np.ndarray | None
    torsion_margins: np.ndarray | None
    residual: float
    solve_ms: float
    certificate: np.ndarray | None
    backend: str
    detail: str = ""
    constraint_forces: np.ndarray | None = None
    constraint_jacobian: np.ndarray | None = None
    allowed_motions: np.ndarray | None = None
    hand_wrench: np.ndarray | None = None
    environment_wrench: np.ndarray | None = None
    force_controlled: np.ndarray | None = None
    position_controlled: np.ndarray | None = None
    joint_torques: np.ndarray | None = None
    torque_limit: TorqueLimitReport | None = None
    solver_ms: float = float("nan")  # the time in the solver library's own calls (Clarabel: update and solve)


def normal_force_bounds(grasp: Grasp, max_normal_force) -> np.ndarray:
    """``max_normal_force`` as an array: one bound for every contact, or one per contact (N)."""
    f_max = np.asarray(max_normal_force, dtype=float)
    if f_max.ndim > 1 or (f_max.ndim == 1 and len(f_max) != grasp.num_contacts):
        raise InvalidInput("max_normal_force", "shape", f"must be one number or one per contact "
                           f"({grasp.num_contacts}), got shape {f_max.shape}")
    if not (np.isfinite(f_max).all() and (f_max > 0).all()):
        raise InvalidInput("max_normal_force", "out_of_range", "must be positive and finite")
    return f_max


def optimal_forces(grasp: Grasp, wrenches, objective: str = "min_normal_sum",
                   max_normal_force: float | None = None, cone: str = "exact", m: int = DEFAULTS.cone_edges,
                   backend: str = "auto", qp_solver: str = dispatch.DEFAULT_QP_SOLVER, time_limit: float = DEFAULTS.solver_time_limit_s,
                   environment=None, hand_jacobian=None, torque_limits=None):
    """Optimal contact forces that balance external wrenches.

    ``wrenches``: one SI wrench (D,) ``[f; tau]`` (torque about the grasp's centre) or
    R wrenches (R, D), each solved for every grasp in the batch. The solver is set up
    once per problem structure; each further grasp or wrench only updates its data.
    ``cone="inscribed"``/``"circumscribed"`` uses m-edge pyramids: linear objectives go
    to HiGHS, ``min_norm`` to qpsolvers (``qp_solver``, default "clarabel"; "osqp" and
    others are checked: an answer that violates a constraint comes back as
    ``numerical_failure``).

    ``environment``: optional ``(points, normals)``, each (n_e, d) in the object frame
    with normals INTO the object: frictionless constraint surfaces (a table, a wall)
    solved for together with f, their forces sigma >= 0 neither bounded by
    ``max_normal_force`` nor counted in the objective (see :mod:`solvers.constraints`).

    ``hand_jacobian`` J_h (n_f, n_q) (or (N, n_f, n_q) per grasp, :func:`solvers.hand.
    hand_jacobian`) with ``torque_limits`` tau_max (n_q,) [N m, N for prismatic joints]
    adds the joint torque limits ``|J_h^T f| <= tau_max`` to every objective. Results then
    carry ``joint_torques`` tau = J_h^T f, and an infeasible one a
    :class:`TorqueLimitReport`: the smallest factor by which all limits must be scaled
    (the lightest plan's need), that plan's torques and which joints bind.

    Returns a :class:`ForceResult` for one grasp and one wrench, a list over wrenches
    for one grasp, and a list over grasps of such lists for a batch.
    """
    if objective not in OBJECTIVES:
        raise InvalidInput("objective", "unknown_objective",
                           f"unknown objective {objective!r}; expected one of {OBJECTIVES}")
    if cone not in CONES:
        raise InvalidInput("cone", "unknown_cone", f"unknown cone {cone!r}; expected one of {CONES}")
    if objective == "max_margin" and max_normal_force is None:
        raise InvalidInput("max_normal_force", "required", "objective 'max_margin' needs max_normal_force: "
                           "the margin grows without bound with the internal force")
    if max_normal_force is not None:
        max_normal_force = normal_force_bounds(grasp, max_normal_force)
    if cone != "exact" and not (isinstance(m, (int, np.integer)) and m >= 3):
        raise InvalidInput("m", "out_of_range", f"cone_edges must be an integer of at least 3, got {m!r}")
    W = np.asarray(wrenches, dtype=float)
    one_wrench = W.ndim == 1
    if one_wrench:
        W = W[None]
    D = grasp.wrench_dim
    if W.shape[-1] != D or W.ndim != 2:
        raise InvalidInput("wrenches", "shape", f"external wrenches must have {D} entries each, got shape {W.shape}")
    flat = W.ravel()  # a finite sum of squares has finite terms (one dot product: cheaper than isfinite)
    if not math.isfinite(flat @ flat) and not np.isfinite(W).all():
        raise InvalidInput("wrenches", "not_finite", "external wrenches must be finite")
    chosen = dispatch.choose("optimal_forces", backend, cones=cone == "exact", quadratic=objective == "min_norm")
    if (chosen == "clarabel" and cone == "exact" and environment is None and hand_jacobian is None
            and torque_limits is None and _lean_applies(grasp)):
        out = _optimal_forces_lean(grasp, W, objective, max_normal_force, m, time_limit)
        if out is not None:
            return out[0] if one_wrench else out
    solve = dispatch.solver("optimal_forces", chosen, qp_solver)
    env_points, env_normals = environment_contacts(environment, grasp.dim)
    n_env = 0 if env_points is None else len(env_points)

    # the programs are solved about the well-conditioned frame (w' = A w; the same forces
    # balance the same load in every frame), the answers are reported about c over rho
    framed, A_all = conditioned(grasp)
    G_all = grasp_map(grasp)  # about c over rho: the residual and the hand wrench are checked there
    G_all = G_all[None] if G_all.ndim == 2 else G_all
    # G about the conditioned frame taken anew, not as A G: with c far from the contacts A G's
    # torque rows are differences of terms |c - c'| / rho' large, and its rank test fails
    Gc_all = grasp_map(framed)
    Gc_all = Gc_all[None] if Gc_all.ndim == 2 else Gc_all
    layout = force_layout(grasp.models, grasp.dim)
    key = ("forces", grasp.models, grasp.dim, objective, max_normal_force is not None, cone, m, n_env)
    structure = lambda: structure_program(layout, D, objective, max_normal_force is not None, cone, m,  # noqa: E731
                                          n_env)
    Jt_all, tau_max = torque_limit_inputs(hand_jacobian, torque_limits, grasp, layout.size)
    n_q = 0 if tau_max is None else len(tau_max)
    if n_q:
        key = key + ("joint_torques", n_q)
        structure = lambda: structure_program(layout, D, objective, max_normal_force is not None, cone, m,  # noqa: E731
                                              n_env, n_q)
    out = []
    for g in range(grasp.batch_size):
        G, Gc, A = G_all[g], Gc_all[g], A_all[g]
        scale = torque_scaling(grasp.dim, grasp.torque_scale[g])
        pinv, N = _pinv_and_null_space(Gc)  # the least-norm f of G f = b is that of (A G) f = A b
        J_f = None if not n_env else constraint_jacobian(env_points, env_normals, grasp.center[g],
                                                         float(grasp.torque_scale[g]))
        env = None if J_f is None else A @ J_f.T
        Jt = None if Jt_all is None else Jt_all[g]
        torques = {} if Jt is None else {"joint_torques": Jt, "torque_limits": tau_max}
        per_grasp = []
        for w in W:
            ws = w * scale
            b_c = A @ ws if J_f is not None else conditioned_load(A, ws, Gc, pinv)
            problem = ForceProblem(grasp, g, Gc, layout, b_c, objective, max_normal_force, cone, m, env=env,
                                   key=key, structure=structure, **torques)
            sol = solve(problem, time_limit)
            res = _finish(grasp, g, G, pinv, N, layout, ws, scale, sol, chosen,
                          max_normal_force, cone, m, objective, J_f=J_f, problem=problem, frame=A)
            if Jt is not None:
                _add_torques(res, problem, chosen, time_limit)
            per_grasp.append(res)
        out.append(per_grasp)
    if grasp.single:
        out = out[0]
        return out[0] if one_wrench else out
    return [r[0] for r in out] if one_wrench else out


def warm_up() -> None:
    """Compile the single-grasp paths' kernels (:mod:`solvers.single_grasp`, and the
    L-infinity loop's, :mod:`solvers.linf_loop`), or load them from numba's cache, by
    running each once on a small grasp: a server calls it at start-up
    so that its first single-grasp request does not pay the compile (tens of seconds on a
    new machine)."""
    from .quality import epsilon_l1, epsilon_linf

    g = make_grasp([[0.03, 0, 0], [-0.03, 0, 0], [0, 0.03, 0]], [[-1.0, 0, 0], [1.0, 0, 0], [0, -1.0, 0]],
                   friction=0.5, model="hard")  # force closed: every kernel runs
    optimal_forces(g, np.array([0.0, 0.0, -1.0, 0.0, 0.0, 0.0]))
    epsilon_l1(g)
    epsilon_linf(g)


def _lean_applies(grasp: Grasp) -> bool:
    """One 3-D grasp of hard contacts: :mod:`solvers.single_grasp` computes its maps and results."""
    return grasp.single and grasp.dim == 3 and all_hard(grasp.models)


def _optimal_forces_lean(grasp: Grasp, W: np.ndarray, objective: str, f_max, m: int, time_limit: float):
    """:func:`optimal_forces` of one 3-D grasp of hard contacts, exact cones, Clarabel, no
    environment or hand: the same program and formulas, the work around the solver in four
    compiled calls (:mod:`solvers.single_grasp`: maps, program values, load, finish). A
    list over the wrenches W (R, 6), or None when the program needs equilibrating (the
    general path then scales it)."""
    lean = _compiled()
    k = grasp.num_contacts
    nf = 3 * k
    P, R, c, mu = grasp.positions[0], grasp.frames[0], grasp.center[0], grasp.friction[0]
    rho = float(grasp.torque_scale[0])
    G, Gc, A, pinv, N = lean.maps(P, R, c, rho, lean.probe_flat(nf, nf), nf)
    layout, runner, rows = _lean_program(grasp.models, objective, m, time_limit, mu.tobytes(),
                                         None if f_max is None else np.asarray(f_max, float).tobytes())
    p = rows.p
    values, balanced = lean.program_values(Gc, rows.below[0], runner.rows, runner.cols,
                                      _NO_P if p is None else p, clarabel_backend.RUIZ_BALANCED)
    if not balanced:
        return None
    out = []
    for w in W:
        ws, scale, b_c, rhs = lean.load(A, w, rho, Gc, pinv, _ROUNDING, rows.below[1])
        t0 = time.perf_counter()
        sol = clarabel_backend.solution(runner.run(values, p, rows.q, rhs), 6, t0)
        if sol.status != "optimal" or sol.x is None:  # statuses and certificates as the general path gives them
            problem = ForceProblem(grasp, 0, Gc, layout, b_c, objective, f_max, "exact", m,
                                   key=("forces", grasp.models, 3, objective, f_max is not None, "exact", m, 0),
                                   structure=lambda: structure_program(layout, 6, objective, f_max is not None,
                                                                       "exact", m))
            out.append(_finish(grasp, 0, G, pinv, N, layout, ws, scale, sol, "clarabel", f_max, "exact", m,
                               objective, problem=problem, frame=A))
            continue
        f, per, particular, internal, lam, obj, normals, margins, torsion, hand, residual = lean.finish(
            sol.x, G, pinv, N, b_c, ws, scale, R, mu)
        value = -sol.objective if objective == "max_margin" else sol.objective
        out.append(ForceResult("optimal", value, f, list(per), obj, normals, particular, internal, lam, margins,
                               torsion, float(residual), sol.solve_ms, None, "clarabel", sol.detail,
                               hand_wrench=hand, solver_ms=sol.solver_ms))
    return out


_NO_P = np.zeros(0)


def _lean_program(models: tuple, objective: str, m: int, time_limit: float, mu_bytes: bytes, f_max_bytes):
    """The layout, a solver and the program's rows for one structure, friction and force
    limit (``mu_bytes``, ``f_max_bytes``: the arrays' bytes, or None): what every call with
    the same ones shares, looked up once per call. Per thread, as Clarabel's solvers are
    (:func:`clarabel_backend.persistent`)."""
    cache = getattr(_lean_local, "cache", None)
    if cache is None:
        cache = _lean_local.cache = {}
    key = (models, objective, m, time_limit, mu_bytes, f_max_bytes)
    hit = cache.get(key)
    if hit is not None:
        return hit
    k = len(models)
    has_max = f_max_bytes is not None
    layout = force_layout(models, 3)
    runner = clarabel_backend.persistent(("forces", models, 3, objective, has_max, "exact", m, 0),
                                         lambda: structure_program(layout, 6, objective, has_max, "exact", m),
                                         time_limit)
    # hard contacts: neither rho nor the torsion coefficients enter the rows (one cache entry for all)
    f_max = None if not has_max else np.broadcast_to(np.frombuffer(f_max_bytes), (k,))
    rows = program_rows(layout, objective, "exact", m, 0, frozen(np.frombuffer(mu_bytes)), None, 1.0,
                        None if f_max is None else frozen(f_max), None, None)
    if len(cache) > 256:
        cache.clear()
    hit = cache[key] = (layout, runner, rows)
    return hit


_lean_local = threading.local()


def _compiled():
    """:mod:`solvers.single_grasp`, imported on first use (it imports numba)."""
    global _single_grasp
    if _single_grasp is None:
        from . import single_grasp

        _single_grasp = single_grasp
    return _single_grasp


_single_grasp = None


def environment_contacts(environment, dim: int):
    """``(points, normals)`` of the environment contacts as (n_e, dim) arrays, or Nones."""
    if environment is None:
        return None, None
    try:
        points, normals = (np.asarray(a, dtype=float) for a in environment)
    except (TypeError, ValueError):
        raise InvalidInput("environment", "shape",
                           "must be a pair (points, normals) of (n_e, d) arrays") from None
    if points.ndim != 2 or points.shape != normals.shape or points.shape[1] != dim or len(points) == 0:
        raise InvalidInput("environment", "shape", f"environment points and normals must both be (n_e, {dim}) "
                           f"with n_e >= 1, got {points.shape} and {normals.shape}")
    return points, normals


def conditioned_load(A: np.ndarray, ws: np.ndarray, Gc: np.ndarray, pinv: np.ndarray) -> np.ndarray:
    """The load ``A ws`` about the conditioned frame, less its part outside range(Gc) when
    that part is no larger than the rounding of the product.

    With c far from the contacts the torque rows of A ws are differences of terms of size
    |c - c'| / rho' |F|, so a load the grasp balances exactly (a force through the two
    fingers' line, say) comes out with a sliver G cannot balance, about eps times those
    terms, and the program would call it infeasible. Shapes: A (D, D), ws (D,), Gc (D, n_f),
    pinv = Gc^+ (n_f, D); the result (D,).

    >>> A, Gc = np.eye(2), np.array([[1.0], [0.0]])
    >>> conditioned_load(A, np.array([1.0, 1e-17]), Gc, np.linalg.pinv(Gc)).tolist()
    [1.0, 0.0]
    """
    b = A @ ws
    off = b - Gc @ (pinv @ b)
    bound = _ROUNDING * (np.abs(A) @ np.abs(ws))  # the size of the terms each row sums
    return b - off if off @ off <= bound @ bound else b


#: relative rounding of a D-term dot product (and of the load's own torque), with room
_ROUNDING = 16 * np.finfo(float).eps


def _pinv_and_null_space(G: np.ndarray, rtol: float = 1e-9):
    """G^+ and the canonical orthonormal basis of null(G) from one SVD."""
    U, s, Vt, r = svd_rank(G, rtol)
    pinv = (Vt[:r].T / s[:r]) @ U[:, :r].T
    return pinv, canonical_basis(Vt[r:].T)


def _finish(grasp, g, G, pinv, N, layout, ws, scale, sol: Solution, backend, f_max, cone, m,
            objective, J_f=None, problem: ForceProblem | None = None, frame=None) -> ForceResult:
    """The result about c over rho (G, ws, J_f) of a program solved about the conditioned
    frame (``problem``: its G, w and environment; ``frame``: the map A there)."""
    nf = layout.size
    if sol.status != "optimal" or sol.x is None:
        cert = None
        if sol.status == "infeasible" and f_max is None:
            J_fc = None if problem.env is None else problem.env.T
            cert = (_infeasibility_certificate(grasp, g, problem.G, problem.w, sol.y, J_fc, frame)
                    if cone == "exact" else _pyramid_certificate(grasp, g, problem.w, cone, m, J_fc, frame))
        return ForceResult(sol.status, sol.objective, None, None, None, None, None, None, None,
                           None, None, float("nan"), sol.solve_ms, cert, backend, sol.detail,
                           solver_ms=sol.solver_ms)
    f = sol.x[:nf].copy()
    sigma = None
    if J_f is None:
        env_ws, particular = 0.0, pinv @ -problem.w  # Q_s^+ F_os: the manipulating part (pinv of problem.G)
    else:
        sigma = sol.x[-len(J_f):].copy()
        env_ws = J_f.T @ sigma
        particular = pinv @ (-problem.w - problem.env @ sigma)
    internal = f - particular
    lam = N.T @ internal
    k = grasp.num_contacts
    per_contact = [f[b].copy() for b in layout.blocks]
    local = layout.local_force @ f  # (k, d) in contact frames
    obj_forces = np.matmul(grasp.frames[g], local[:, :, None])[:, :, 0]
    normals = local[:, -1].copy()
    tangential = local[:, :-1]
    tangential = np.sqrt((tangential * tangential).sum(axis=1))
    mu = grasp.friction[g]
    frictionless = layout.frictionless | (mu == 0)
    # slip margin [N]: how far the normal force could drop before the contact slips
    fmargin = np.where(frictionless, normals, normals - tangential / np.where(mu > 0, mu, 1.0))
    tmargin = np.full(k, np.nan)
    if ContactModel.SOFT in layout.models:
        for i, model in enumerate(layout.models):
            if model is ContactModel.SOFT:
                tmargin[i] = normals[i] - abs(f[layout.torsion(i)]) / grasp.torsion[g, i]
                fmargin[i] = min(fmargin[i], tmargin[i])
    hand = G @ f
    residual = hand + env_ws + ws
    residual /= scale
    residual = float(np.sqrt(residual @ residual))
    value = -sol.objective if objective == "max_margin" else sol.objective  # programs minimise -s
    extra = {"hand_wrench": hand / scale, "solver_ms": sol.solver_ms}
    if J_f is not None:
        force_part, position_part = split_wrench(J_f, hand)
        extra.update(constraint_forces=sigma, constraint_jacobian=J_f, allowed_motions=allowed_motions(J_f),
                     environment_wrench=env_ws / scale, force_controlled=force_part / scale,
                     position_controlled=position_part / scale)
    return ForceResult("optimal", value, f, per_contact, obj_forces, normals, particular,
                       internal, lam, fmargin, tmargin, residual, sol.solve_ms, None, backend,
                       sol.detail, **extra)


def _infeasibility_certificate(grasp, g, G, ws, y, J_f=None, frame=None):
    """An unbalanceable wrench direction from the equilibrium duals y of a program on G, ws
    and J_f written about the conditioned frame (``frame``: A), in SI coordinates about c."""
    if y is None or not np.isfinite(y).all() or np.linalg.norm(y) == 0:
        return None
    y = y / np.linalg.norm(y)
    tol = 1e-6 * max(np.abs(G).max(), 1.0)
    for d in (y, -y):
        env_ok = J_f is None or (J_f @ d).min() >= -tol  # no sigma >= 0 pushes against d
        if env_ok and cone_support_min(g, grasp, G, d).min() >= -tol and d @ ws > 0:
            if frame is not None:
                d = covector_back(frame, d)[0]  # d . (A w) = (A^T d) . w
            # d . (S G_si f) = (S d) . (G_si f): back to SI wrench coordinates.
            d_si = d * torque_scaling(grasp.dim, grasp.torque_scale[g])
            return d_si / np.linalg.norm(d_si)
    return None


def _pyramid_certificate(grasp, g, ws, cone, m, J_f=None, frame=None):
    """For pyramid cones, G f = -w is infeasible exactly when -w is outside the cone
    spanned by the primitive wrenches W. LP (HiGHS): maximise d . w over d in [-1, 1]^D
    with d . w_j >= 0 for every column; a positive optimum is the certificate. ws and
    J_f about the conditioned frame (``frame``: A, mapping the wrenches about c there)."""
    one = grasp.select(g)
    W = primitive_wrenches(one if frame is None else conditioned(one)[0], m, cone)[0]
    if J_f is not None:  # the environment's wrenches join the cone
        W = np.concatenate([W, J_f.T], axis=1)
    D = W.shape[0]
    status, d, _, value, _ = solve_lp(-ws, W.T, np.zeros(W.shape[1]), np.full(W.shape[1], INF),
                                      -np.ones(D), np.ones(D))
    if status != "optimal" or -value <= 1e-9:
        return None
    if frame is not None:
        d = covector_back(frame, d)[0]
    d_si = d * torque_scaling(grasp.dim, grasp.torque_scale[g])
    return d_si / np.linalg.norm(d_si)


def internal_force_basis(grasp: Grasp) -> np.ndarray:
    """Orthonormal bases N of null(G): the internal forces of each grasp, the canonical
    ones (:func:`grasp_map.canonical_basis`), in which ``optimal_forces`` gives their
    coordinates: the same on every machine.

    Shapes: ``(n_f, n_f - rank G)``, or a list of them for a batch (ranks differ).
    """
    G = grasp_map(conditioned(grasp)[0])  # null(A G) = null(G): computed where G is well scaled
    if G.ndim == 2:
        return canonical_basis(null_space_basis(G))
    return [canonical_basis(null_space_basis(Gi)) for Gi in G]


# ------------------------------------------------------------------ joint torque limits

@dataclass
class TorqueLimitReport:
    """Why a torque-limited problem is infeasible, and what to change.

    ``required_scaling`` t*: the smallest factor such that limits ``t* tau_max`` admit a
    plan (balance, cones, force bounds; the objective ignored), from
    ``min t  s.t.  |J_h^T f| <= t tau_max``. ``cause`` is ``"torque_limits"`` when t* > 1
    (raise every limit by t*, or the binding joints'), ``"contacts"`` when no plan exists
    whatever the torques (then the result's certificate, if any, explains it), and
    ``"none"`` when t* <= 1 (the limits are not what makes the problem infeasible).
    ``torques`` tau (n_q,) of that lightest plan [N m], ``utilisation`` |tau| / tau_max,
    ``binding`` the joints at the scaled limit (|tau_j| = t* tau_max,j within
    :data:`BINDING_RTOL`, :func:`binding_joints`), ``forces`` its stacked contact forces (n_f,).
    """

    cause: str
    required_scaling: float
    torques: np.ndarray | None
    utilisation: np.ndarray | None
    binding: np.ndarray | None
    forces: np.ndarray | None


#: A joint binds when its utilisation is within this fraction of t*: the lightest plan
#: comes from an interior-point or simplex solve, whose joints that share the limit agree
#: only to the solver's accuracy (about 1e-6 relative, 1e-5 to 1e-4 when a conic solve
#: stops at its reduced tolerances), not to the last digit.
BINDING_RTOL = 1e-4


def binding_joints(utilisation, scaling: float, rtol: float = BINDING_RTOL) -> np.ndarray:
    """The joints at the scaled limit: ``utilisation_j >= (1 - rtol) t*`` (booleans, (n_q,)).

    >>> binding_joints([2.33333698, 2.33334, 2.33334, 1.2], 2.33334).tolist()
    [True, True, True, False]
    """
    return np.asarray(utilisation, float) >= scaling * (1.0 - rtol)


def torque_limit_inputs(hand_jacobian, torque_limits, grasp: Grasp, n_f: int):
    """``(J_h^T per grasp (N, n_q, n_f), tau_max (n_q,))`` validated, or ``(None, None)``."""
    if hand_jacobian is None and torque_limits is None:
        return None, None
    if hand_jacobian is None or torque_limits is None:
        raise InvalidInput("hand_jacobian" if hand_jacobian is None else "torque_limits", "required",
                           "joint torque limits need both hand_jacobian and torque_limits")
    J = np.asarray(hand_jacobian, dtype=float)
    J = J[None] if J.ndim == 2 else J
    if J.ndim != 3 or J.shape[1] != n_f or J.shape[0] not in (1, grasp.batch_size):
        raise InvalidInput("hand_jacobian", "shape", f"hand_jacobian must be (n_f, n_q) with n_f = {n_f} force "
                           f"coordinates (or one per grasp), got shape {np.shape(hand_jacobian)}")
    tau = np.asarray(torque_limits, dtype=float).reshape(-1)
    if tau.shape != (J.shape[2],):
        raise InvalidInput("torque_limits", "shape", f"must have one limit per joint ({J.shape[2]}), got {tau.shape[0]}")
    if not (np.isfinite(J).all() and np.isfinite(tau).all() and (tau > 0).all()):
        raise InvalidInput("hand_jacobian" if not np.isfinite(J).all() else "torque_limits", "out_of_range",
                           "hand_jacobian must be finite and torque_limits positive and finite")
    Jt = np.broadcast_to(np.swapaxes(J, 1, 2), (grasp.batch_size, J.shape[2], n_f))
    return Jt, tau


def _add_torques(res: ForceResult, problem: ForceProblem, backend: str, time_limit: float) -> None:
    """tau = J_h^T f for an optimal result; the :class:`TorqueLimitReport` of an infeasible one."""
    Jt, tau_max, layout = problem.joint_torques, problem.torque_limits, problem.layout
    if res.contact_forces is not None:
        res.joint_torques = Jt @ res.contact_forces
        return
    if res.status != "infeasible":
        return
    scaling = dispatch.follow_up("torque_scaling", backend)
    sol = scaling(problem.with_objective("torque_scaling"), time_limit)
    if sol.status == "infeasible":
        res.torque_limit = TorqueLimitReport("contacts", float("inf"), None, None, None, None)
        return
    if sol.status != "optimal" or sol.x is None:
        return
    f = sol.x[:layout.size]
    t = float(sol.x[layout.size])
    tau = Jt @ f
    use = np.abs(tau) / tau_max
    cause = "torque_limits" if t > 1.0 + 1e-7 else "none"
    res.torque_limit = TorqueLimitReport(cause, t, tau, use, binding_joints(use, t), f)
