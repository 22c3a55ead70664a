"""The grasp report behind ``graspq analyze``: one grasp in, its closure tests, every
quality measure and, with external wrenches, the optimal contact forces out (plain
data; absent measures are null). The forces are POST /v1/forces's answer for the same
grasp and wrenches, key for key."""

from __future__ import annotations

from graspq.meshes.metrics import Evaluation, names

from . import domain
from . import pipeline as P
from . import schemas as S
from .mesh_source import MeshSource
from .output import plain
from .schemas_report import ReportRequest


def _forces(req: ReportRequest, meshes: MeshSource | None) -> dict:
    """The body of POST /v1/forces for the report's grasp, wrenches and objective (as the
    route answers it: no null fields)."""
    fields = req.model_dump(include=set(S.ForcesRequest.model_fields), exclude_unset=True)
    answer = domain.forces(S.ForcesRequest.model_validate(fields), meshes)
    return S.ForcesResponse.model_validate(answer).model_dump(mode="json", exclude_none=True)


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
    report = plain(report)
    if req.external_wrenches is not None:
        report["forces"] = _forces(req, meshes)
    return report
