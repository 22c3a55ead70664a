"""/v1/hand/analyze: hand Jacobian, manipulability, structural forces, joint torques, stiffness."""

from __future__ import annotations

from fastapi import APIRouter, Depends

from graspq.api import domain_hand
from graspq.api import schemas_hand as SH
from ..errors import StrictJSONRoute
from ..request_limits import check_contacts
from ..runtime import Runtime, runtime

router = APIRouter(prefix="/v1/hand", tags=["hands"], route_class=StrictJSONRoute)


@router.post("/analyze", response_model=SH.HandAnalyzeResponse, response_model_exclude_none=True,
             summary="Hand Jacobian, manipulability, internal motions, structural forces, torques, stiffness")
async def analyze(req: SH.HandAnalyzeRequest, rt: Runtime = Depends(runtime)):
    check_contacts(req, rt.settings)
    return await rt.run(domain_hand.hand_analysis, req, rt.store)
