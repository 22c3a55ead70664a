"""/v1/grasp-map, /v1/quality, /v1/forces."""

from __future__ import annotations

from fastapi import APIRouter, Depends

from graspq.api import domain
from graspq.api import schemas as S
from ..errors import StrictJSONRoute
from ..request_limits import check_contacts, check_loads
from ..runtime import Runtime, runtime

router = APIRouter(prefix="/v1", tags=["analysis"], route_class=StrictJSONRoute)


@router.post("/grasp-map", response_model=S.GraspMapResponse, response_model_exclude_none=True,
             summary="Grasp map G, its rank and (optionally) the primitive wrenches")
async def grasp_map(req: S.GraspMapRequest, rt: Runtime = Depends(runtime)):
    check_contacts(req, rt.settings)
    return await rt.run(domain.grasp_map, req, rt.store)


@router.post("/quality", response_model=S.QualityResponse, response_model_exclude_none=True,
             summary="Closure tests and quality measures")
async def quality(req: S.QualityRequest, rt: Runtime = Depends(runtime)):
    check_contacts(req, rt.settings)
    return await rt.run(domain.quality, req, rt.store, rt.settings.solver_time_limit_s)


@router.post("/forces", response_model=S.ForcesResponse, response_model_exclude_none=True,
             summary="Optimal contact forces balancing external wrenches")
async def forces(req: S.ForcesRequest, rt: Runtime = Depends(runtime)):
    check_contacts(req, rt.settings)
    check_loads(req, rt.settings)
    return await rt.run(domain.forces, req, rt.store, rt.settings.solver_time_limit_s)
