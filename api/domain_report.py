"""The grasp report behind ``graspq analyze``: one grasp in, its closure tests, every
quality measure and, with external wrenches, the optimal contact forces out (plain
data; absent values are null)."""

from __future__ import annotations

from graspq import solvers
from graspq.meshes.metrics import Evaluation, names

from . import pipeline as P
from .mesh_source import MeshSource
from .output import plain
from .schemas_report import ReportRequest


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
    """Closure tests, every quality measure of the registry and optional optimal forces of
    one grasp; also the volumes of the force and torque projections, which the HTTP
    measures do not report."""
    g = P.grasp_input(req, meshes)
    grasp, m = g.grasp, g.cone_edges
    ev = Evaluation(names("quality"), grasp, cone_edges=m)
    ws = ev.wrench_space()
    report = {"wrench_dim": grasp.wrench_dim, "center": grasp.center[0], "torque_scale": grasp.torque_scale[0],
              "cone_edges": m, **{name: ev.value(name)[0] for name in ev.names},
              "volume_force": ws.volume_force[0], "volume_torque": ws.volume_torque[0]}
    if req.external_wrenches is not None:
        report["forces"] = _forces(req, grasp)
    return plain(report)
