"""The grasp report behind ``graspq analyze``: one grasp in, its closure tests, every
quality measure and, with external wrenches, the optimal contact forces out (plain
data; absent values are null)."""

from __future__ import annotations

import numpy as np

from graspq import solvers

from . import pipeline as P
from .mesh_source import MeshSource
from .output import plain
from .schemas_report import ReportRequest


def _closure(res: solvers.ClosureResult) -> dict:
    cert = None if np.isnan(res.certificate).any() else res.certificate
    return {"closed": res.closed, "margin": res.margin, "rank": res.rank, "certificate": cert,
            "status": str(res.status)}


def _forces(req: ReportRequest, grasp: solvers.Grasp) -> list[dict]:
    W = P.external_wrenches(req, grasp)
    with P.request_fields("objective", {"objective": "objective", "max_normal_force": "max_normal_force"}):
        results = solvers.optimal_forces(grasp, W, objective=req.objective, max_normal_force=req.max_normal_force)
    return [{"status": r.status, "objective_value": r.objective_value,
             "contact_frame": r.per_contact, "object_frame": r.object_forces,
             "internal_part": r.internal, "friction_margins": r.friction_margins,
             "residual": r.residual, "solve_ms": r.solve_ms, "certificate": r.certificate}
            for r in results]


def analysis_report(req: ReportRequest, meshes: MeshSource | None = None) -> dict:
    """Closure tests, quality measures and optional optimal forces of one grasp."""
    g = P.grasp_input(req, meshes)
    grasp, m = g.grasp, g.cone_edges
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
    if req.external_wrenches is not None:
        report["forces"] = _forces(req, grasp)
    return plain(report)
