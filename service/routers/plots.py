"""POST /v1/grasps/plot: a PNG of the grasp wrench space (force and torque projections)."""

from __future__ import annotations

from fastapi import APIRouter, Depends, Query
from fastapi.responses import Response

from graspq.api import domain_plots
from graspq.api.schemas_viewer import PlotRequest
from ..errors import StrictJSONRoute
from ..request_limits import check_contacts
from ..runtime import Runtime, runtime

router = APIRouter(prefix="/v1/grasps", tags=["grasps"], route_class=StrictJSONRoute)

MIN_SIDE, MAX_SIDE = 200, 4096
_PNG = {200: {"content": {"image/png": {"schema": {"type": "string", "format": "binary"}}},
              "description": "A PNG of exactly width x height pixels."}}


@router.post("/plot", response_class=Response, responses=_PNG,
             summary="PNG of the grasp wrench space projected on force and torque space",
             description=(
                 "Two 3-D panels: the hull of the primitive wrenches projected onto force space "
                 "[f_x, f_y, f_z] and onto scaled torque space [tau / rho], each with the epsilon "
                 "ball (the projection of the 6-D ball of radius epsilon_l1 is the 3-D ball of the "
                 "same radius) and the worst disturbance direction's part in that space. The body "
                 "is a grasp with the fields of /v1/quality. 3-D grasps only (a planar grasp gets "
                 "422 on `dimension`)."))
async def plot(req: PlotRequest,
               width: int = Query(800, ge=MIN_SIDE, le=MAX_SIDE, description="Image width, pixels."),
               height: int = Query(400, ge=MIN_SIDE // 2, le=MAX_SIDE, description="Image height, pixels."),
               rt: Runtime = Depends(runtime)):
    check_contacts(req, rt.settings)
    png = await rt.run(domain_plots.wrench_space_plot, req, rt.store, width, height)
    return Response(png, media_type="image/png")
