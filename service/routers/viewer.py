"""GET /viewer (the 3-D grasp viewer page) and the gripper geometry it draws."""

from __future__ import annotations

from importlib.resources import files

from fastapi import APIRouter, Depends
from fastapi.responses import HTMLResponse

from graspq.api import domain_viewer
from ..errors import StrictJSONRoute
from ..runtime import Runtime, runtime
from graspq.api.schemas_viewer import GripperBoxesRequest, GripperBoxesResponse

STATIC = files("graspq.service") / "static" / "viewer"
router = APIRouter(route_class=StrictJSONRoute)


@router.get("/viewer", include_in_schema=False, response_class=HTMLResponse)
async def viewer() -> HTMLResponse:
    return HTMLResponse((STATIC / "index.html").read_text(encoding="utf-8"))


@router.post("/v1/grippers/parallel-jaw/boxes", response_model=GripperBoxesResponse, tags=["grasps"],
             summary="The parallel-jaw gripper's boxes (fingers and palm) at an opening")
async def gripper_boxes(req: GripperBoxesRequest, rt: Runtime = Depends(runtime)):
    return await rt.run(domain_viewer.gripper_boxes, req)
