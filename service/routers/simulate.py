"""/v1/grasps/simulate: does the grasp hold? MuJoCo lift-and-shake of parallel-jaw poses.

The first simulation of a mesh computes its convex decomposition (seconds, minutes for
a large scan) and caches it under the data directory (``<data_dir>/sim-cache``). If
that outlasts the time limit, the answer is a 503 ``time-limit`` with Retry-After,
and the computation goes on in its thread until the decomposition is cached, so the
retry is fast. Meanwhile a request for the same mesh does not wait in a thread: it
gets a 503 ``computation-pending`` with Retry-After.
"""

from __future__ import annotations

from fastapi import APIRouter, Depends

from graspq.api import domain_simulate
from graspq.api import schemas_simulate as SS
from ..errors import StrictJSONRoute
from ..request_limits import check_simulate
from ..runtime import Runtime, runtime

router = APIRouter(prefix="/v1/grasps", tags=["grasps"], route_class=StrictJSONRoute)


@router.post("/simulate", response_model=SS.SimulateResponse,
             summary="Simulate parallel-jaw grasps on a mesh (MuJoCo: close, lift, shake, hold)",
             responses={413: {"description": "More grasps than the limit: use `graspq rank --simulate`."},
                        503: {"description": "Past the time limit (time-limit), or this mesh's first convex "
                                             "decomposition is being computed (computation-pending): retry "
                                             "after Retry-After."}})
async def simulate(req: SS.SimulateRequest, rt: Runtime = Depends(runtime)):
    check_simulate(req, rt.settings)
    return await rt.run(domain_simulate.simulate, req, rt.store, rt.store.sim_cache, False)
