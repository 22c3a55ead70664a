"""One grasp in, one report out: the domain function behind ``graspq analyze``.

It validates a JSON-like request, builds the :class:`solvers.Grasp` and calls the
core; every number in the report is a plain float (JSON has no NaN: absent values
are null).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from graspq import solvers
from graspq.errors import GraspQError

DEFAULTS = {"friction": 0.5, "torsional_friction": 0.0, "contact_model": "hard", "cone_edges": 8}


class AnalyzeError(ValueError):
    """A request that cannot be analysed; the message names the field."""


def _field(obj: dict, name: str, default=None, required=False, where: str = ""):
    if name in obj:
        return obj[name]
    if required:
        raise AnalyzeError(f"{where + '.' if where else ''}{name}: required")
    return default


def _vector(value, name: str, dim: int | None = None) -> np.ndarray:
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise AnalyzeError(f"{name}: must be a list of numbers") from None
    if v.ndim != 1 or (dim is not None and v.size != dim):
        raise AnalyzeError(f"{name}: must have {dim} numbers" if dim else f"{name}: must be a list")
    if not np.isfinite(v).all():
        raise AnalyzeError(f"{name}: numbers must be finite")
    return v


def build_grasp(request: dict) -> tuple[solvers.Grasp, int]:
    if not isinstance(request, dict):
        raise AnalyzeError("request: must be a JSON object")
    contacts = _field(request, "contacts", required=True)
    if not isinstance(contacts, list) or not contacts:
        raise AnalyzeError("contacts: must be a non-empty list")
    dim = int(_field(request, "dimension", len(contacts[0].get("position", [])) if isinstance(contacts[0], dict) else 3))
    if dim not in (2, 3):
        raise AnalyzeError("dimension: must be 2 or 3")
    m = _field(request, "cone_edges", DEFAULTS["cone_edges"])
    if not isinstance(m, int) or not 3 <= m <= 256:
        raise AnalyzeError("cone_edges: must be an integer from 3 to 256")
    p, n, t, mu, gamma, models = [], [], [], [], [], []
    for i, c in enumerate(contacts):
        where = f"contacts[{i}]"
        if not isinstance(c, dict):
            raise AnalyzeError(f"{where}: must be an object")
        p.append(_vector(_field(c, "position", required=True, where=where), f"{where}.position", dim))
        n.append(_vector(_field(c, "normal", required=True, where=where), f"{where}.normal", dim))
        tang = _field(c, "tangent")
        t.append(np.full(dim, np.nan) if tang is None else _vector(tang, f"{where}.tangent", dim))
        mu.append(_field(c, "friction", _field(request, "friction", DEFAULTS["friction"])))
        gamma.append(_field(c, "torsional_friction",
                            _field(request, "torsional_friction", DEFAULTS["torsional_friction"])))
        models.append(_field(c, "model", _field(request, "contact_model", DEFAULTS["contact_model"])))
    center = _field(request, "center")
    try:
        grasp = solvers.make_grasp(
            np.array(p), np.array(n), friction=np.array(mu, dtype=float),
            torsional_friction=np.array(gamma, dtype=float), model=models,
            tangents=np.array(t) if any(np.isfinite(x).all() for x in t) else None,
            center=None if center is None else _vector(center, "center", dim),
            torque_scale=float(_field(request, "torque_scale", 1.0)),
        )
    except (TypeError, ValueError) as exc:
        raise AnalyzeError(exc.message if isinstance(exc, GraspQError) else str(exc)) from None
    return grasp, m


def _plain(x) -> Any:
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, np.ndarray):
        return [_plain(v) for v in x.tolist()] if x.ndim else _plain(x.item())
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (float, np.floating)):
        return None if not math.isfinite(float(x)) else float(x) + 0.0  # + 0.0: no "-0" in JSON
    if isinstance(x, (int, np.integer)):
        return int(x)
    return x


def _closure(res: solvers.ClosureResult) -> dict:
    cert = None if np.isnan(res.certificate).any() else res.certificate
    return {"closed": res.closed, "margin": res.margin, "rank": res.rank, "certificate": cert,
            "status": str(res.status)}


def analyze(request: dict) -> dict:
    """Closure tests, quality measures and optional optimal forces of one grasp."""
    grasp, m = build_grasp(request)
    q = solvers.wrench_space_quality(grasp, m, signed=True, volume=True, projections=True)
    gm = solvers.grasp_matrix_measures(grasp)
    bounds = solvers.exact_cone_epsilon(grasp, m0=m)
    report = {
        "wrench_dim": grasp.wrench_dim,
        "center": grasp.center[0],
        "torque_scale": grasp.torque_scale[0],
        "cone_edges": m,
        "form_closure": _closure(solvers.form_closure(grasp)),
        "force_closure": _closure(solvers.force_closure_exact(grasp)),
        "force_closure_linearized": _closure(solvers.force_closure_linear(grasp, m)),
        "epsilon_l1": q.epsilon_l1,
        "epsilon_linf": solvers.epsilon_linf(grasp, m),
        "signed_epsilon_l1": q.signed_epsilon_l1,
        "worst_wrench": q.worst_wrench,
        "volume_l1": q.volume_l1,
        "delta_l1": q.delta_l1,
        "epsilon_force": q.epsilon_force,
        "volume_force": q.volume_force,
        "epsilon_torque": q.epsilon_torque,
        "volume_torque": q.volume_torque,
        "sigma_min": gm.sigma_min,
        "isotropy": gm.isotropy,
        "ellipsoid_volume": gm.ellipsoid_volume,
        "exact_cone_epsilon": {"lower": bounds.lower, "upper": bounds.upper,
                               "cone_edges": bounds.edges, "converged": bounds.converged},
    }
    wrenches = _field(request, "external_wrenches")
    if wrenches is not None:
        D = grasp.wrench_dim
        if not isinstance(wrenches, list) or not wrenches:
            raise AnalyzeError("external_wrenches: must be a non-empty list of wrenches")
        W = np.array([_vector(w, f"external_wrenches[{i}]", D) for i, w in enumerate(wrenches)])
        objective = _field(request, "objective", "min_normal_sum")
        f_max = _field(request, "max_normal_force")
        try:
            results = solvers.optimal_forces(grasp, W, objective=objective, max_normal_force=f_max)
        except ValueError as exc:
            raise AnalyzeError(str(exc)) from None
        report["forces"] = [{
            "status": r.status, "objective_value": r.objective_value,
            "contact_frame": r.per_contact, "object_frame": r.object_forces,
            "internal_part": r.internal, "friction_margins": r.friction_margins,
            "residual": r.residual, "solve_ms": r.solve_ms, "certificate": r.certificate,
        } for r in results]
    return _plain(report)
