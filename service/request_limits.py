"""The server's size limits on one request (``Settings.max_*``), checked by the routes
before any work is queued. Each refusal is a problem document naming the field."""

from __future__ import annotations

from graspq.api import schemas as S
from graspq.api import schemas_simulate as SS

from .errors import ProblemError, field_error
from .settings import Settings


def check_contacts(req: S.GraspRequest, settings: Settings) -> None:
    limit = settings.max_contacts
    if len(req.contacts) > limit:
        raise ProblemError(422, "too-many-contacts",
                           f"{len(req.contacts)} contacts, more than the limit of {limit}",
                           [field_error("contacts", "too_many", f"at most {limit} contacts per grasp")])


def check_loads(req: S.ForcesRequest, settings: Settings) -> None:
    loads = "external_wrenches" if req.external_wrenches is not None else "trajectory"
    if len(getattr(req, loads) or ()) > settings.max_wrenches:
        raise ProblemError(422, "too-many-wrenches", f"too many {loads.replace('_', ' ')}",
                           [field_error(loads, "too_many", f"at most {settings.max_wrenches}")])


def check_synthesis(req: S.SynthesizeRequest, settings: Settings) -> None:
    if req.count > settings.max_synthesis:
        raise ProblemError(422, "too-many-grasps", "count above the limit",
                           [field_error("count", "too_many", f"at most {settings.max_synthesis}")])
    if req.robust is not None and req.robust.samples > settings.max_robust_samples:
        raise ProblemError(422, "too-many-samples", "robust.samples above the limit",
                           [field_error("robust.samples", "too_many", f"at most {settings.max_robust_samples}")])


def _too_many(n: int, limit: int, what: str, command: str) -> ProblemError:
    return ProblemError(413, "batch-too-large",
                        f"{n} grasps, more than the limit of {limit}; {what} larger batches offline with "
                        f"the `{command}` command",
                        [field_error("grasps", "too_many", f"at most {limit} grasps per request")],
                        limit=limit, see=command)


def check_batch(req: S.RankRequest, settings: Settings) -> None:
    if len(req.grasps) > settings.max_batch:
        raise _too_many(len(req.grasps), settings.max_batch, "rank", "graspq rank")


def check_simulate(req: SS.SimulateRequest, settings: Settings) -> None:
    if len(req.grasps) > settings.max_simulate:
        raise _too_many(len(req.grasps), settings.max_simulate, "simulate", "graspq rank --simulate")
