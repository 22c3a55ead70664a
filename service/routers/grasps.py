"""/v1/grasps/synthesize and /v1/grasps/rank."""

from __future__ import annotations

import json

from fastapi import APIRouter, Depends, Request
from fastapi.responses import StreamingResponse

from graspq.api import domain
from graspq.api import schemas as S
from ..errors import StrictJSONRoute
from ..request_limits import check_batch, check_synthesis
from ..runtime import Runtime, runtime

router = APIRouter(prefix="/v1/grasps", tags=["grasps"], route_class=StrictJSONRoute)
NDJSON = "application/x-ndjson"


@router.post("/synthesize", response_model=S.SynthesizeResponse, response_model_exclude_none=True,
             summary="Synthesize grasps on a mesh, ranked best first")
async def synthesize(req: S.SynthesizeRequest, rt: Runtime = Depends(runtime)):
    check_synthesis(req, rt.settings)
    return await rt.run(domain.synthesize, req, rt.store)


@router.post("/rank", response_model=S.RankResponse,
             summary="Rank grasps on a mesh (NDJSON with Accept: application/x-ndjson)",
             responses={200: {"content": {NDJSON: {"schema": {"$ref": "#/components/schemas/RankedGrasp"}}},
                              "description": "Sorted results (JSON, or one RankedGrasp per line as NDJSON)."},
                        413: {"description": "More grasps than the limit: use the `graspq rank` command."}})
async def rank(req: S.RankRequest, request: Request, rt: Runtime = Depends(runtime)):
    check_batch(req, rt.settings)
    result = await rt.run(domain.rank, req, rt.store)
    if NDJSON in request.headers.get("accept", ""):
        def lines():
            for r in result["results"]:
                yield json.dumps(r, allow_nan=False) + "\n"
        return StreamingResponse(lines(), media_type=NDJSON)
    return result
