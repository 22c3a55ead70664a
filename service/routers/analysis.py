"""/v1/grasp-map, /v1/quality, /v1/forces."""

from __future__ import annotations

from fastapi import APIRouter, Depends

from graspq.api import domain
from graspq.api import schemas as S
from ..errors import ProblemError, StrictJSONRoute, field_error
from ..limits import coincident_pair
from ..runtime import Runtime, runtime

router = APIRouter(prefix="/v1", tags=["analysis"], route_class=StrictJSONRoute)


def check_contacts(req: S.GraspRequest, rt: Runtime) -> None:
    limit = rt.settings.max_contacts
    if len(req.contacts) > limit:
        raise ProblemError(422, "too-many-contacts",
                           f"{len(req.contacts)} contacts, more than the limit of {limit}",
                           [field_error("contacts", "too_many", f"at most {limit} contacts per grasp")])
    pair = coincident_pair([c.position for c in req.contacts], [c.normal for c in req.contacts])
    if pair is not None:
        i, j = pair
        raise ProblemError(422, "coincident-contacts",
                           f"contacts {i} and {j} are at the same point with the same or opposite normal",
                           [field_error(f"contacts[{j}]", "coincident",
                                        f"coincides with contacts[{i}] (same position, parallel normal)")])


@router.post("/grasp-map", response_model=S.GraspMapResponse, response_model_exclude_none=True,
             summary="Grasp map G, its rank and (optionally) the primitive wrenches")
async def grasp_map(req: S.GraspMapRequest, rt: Runtime = Depends(runtime)):
    check_contacts(req, rt)
    return await rt.run(domain.grasp_map, req, rt.store)


@router.post("/quality", response_model=S.QualityResponse, response_model_exclude_none=True,
             summary="Closure tests and quality measures")
async def quality(req: S.QualityRequest, rt: Runtime = Depends(runtime)):
    check_contacts(req, rt)
    return await rt.run(domain.quality, req, rt.store, rt.settings.solver_time_limit_s)


@router.post("/forces", response_model=S.ForcesResponse, response_model_exclude_none=True,
             summary="Optimal contact forces balancing external wrenches")
async def forces(req: S.ForcesRequest, rt: Runtime = Depends(runtime)):
    check_contacts(req, rt)
    loads = "external_wrenches" if req.external_wrenches is not None else "trajectory"
    if len(getattr(req, loads) or ()) > rt.settings.max_wrenches:
        raise ProblemError(422, "too-many-wrenches", f"too many {loads.replace('_', ' ')}",
                           [field_error(loads, "too_many",
                                        f"at most {rt.settings.max_wrenches}")])
    return await rt.run(domain.forces, req, rt.store, rt.settings.solver_time_limit_s)
