"""/v1/grasps/synthesize and /v1/grasps/rank."""

from __future__ import annotations

import json

from fastapi import APIRouter, Depends, Request
from fastapi.responses import StreamingResponse

from graspq.api import domain
from graspq.api import schemas as S
from ..errors import ProblemError, StrictJSONRoute, field_error
from ..runtime import Runtime, runtime

router = APIRouter(prefix="/v1/grasps", tags=["grasps"], route_class=StrictJSONRoute)
NDJSON = "application/x-ndjson"


@router.post("/synthesize", response_model=S.SynthesizeResponse, response_model_exclude_none=True,
             summary="Synthesize grasps on a mesh, ranked best first")
async def synthesize(req: S.SynthesizeRequest, rt: Runtime = Depends(runtime)):
    if req.count > rt.settings.max_synthesis:
        raise ProblemError(422, "too-many-grasps", "count above the limit",
                           [field_error("count", "too_many", f"at most {rt.settings.max_synthesis}")])
    if req.robust is not None and req.robust.samples > rt.settings.max_robust_samples:
        raise ProblemError(422, "too-many-samples", "robust.samples above the limit",
                           [field_error("robust.samples", "too_many", f"at most {rt.settings.max_robust_samples}")])
    return await rt.run(domain.synthesize, req, rt.store)


@router.post("/rank", response_model=S.RankResponse,
             summary="Rank grasps on a mesh (NDJSON with Accept: application/x-ndjson)",
             responses={200: {"content": {NDJSON: {"schema": {"$ref": "#/components/schemas/RankedGrasp"}}},
                              "description": "Sorted results (JSON, or one RankedGrasp per line as NDJSON)."},
                        413: {"description": "More grasps than the limit: use the `graspq rank` command."}})
async def rank(req: S.RankRequest, request: Request, rt: Runtime = Depends(runtime)):
    limit = rt.settings.max_batch
    if len(req.grasps) > limit:
        raise ProblemError(413, "batch-too-large",
                           f"{len(req.grasps)} grasps, more than the limit of {limit}; rank larger "
                           "batches offline with the `graspq rank` command",
                           [field_error("grasps", "too_many", f"at most {limit} grasps per request")],
                           limit=limit, see="graspq rank")
    result = await rt.run(domain.rank, req, rt.store)
    if NDJSON in request.headers.get("accept", ""):
        def lines():
            for r in result["results"]:
                yield json.dumps(r, allow_nan=False) + "\n"
        return StreamingResponse(lines(), media_type=NDJSON)
    return result
