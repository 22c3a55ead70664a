"""Errors as application/problem+json (RFC 9457) and strict JSON parsing.

Every problem has ``type``, ``title``, ``status``, ``detail`` and an ``errors`` list,
one entry per failing input: ``{"field": "contacts[0].normal", "in": "body",
"reason": "...", "message": "..."}``. A :class:`~graspq.errors.GraspQError` from any
layer becomes a problem in one place (:func:`graspq_problem`): its status from its
class, its entry from its field, reason, message and details.
:class:`ProblemError` is only for what HTTP itself refuses (limits, body, auth, load).
"""

from __future__ import annotations

import json
import logging
import math
from typing import Any, Callable

from fastapi import HTTPException, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from fastapi.routing import APIRoute
from starlette.exceptions import HTTPException as StarletteHTTPException

from graspq.api.fields import loc_to_field, schema_error
from graspq.errors import GraspQError, MeshError, NotFound, Pending, Unavailable

PROBLEM = "application/problem+json"
TYPE_BASE = "https://graspq.dev/problems/"
log = logging.getLogger("graspq.service")

_TITLES = {400: "Bad request", 401: "Unauthorized", 404: "Not found", 405: "Method not allowed",
           406: "Not acceptable", 413: "Content too large", 415: "Unsupported media type",
           422: "Invalid input", 500: "Internal server error", 503: "Service unavailable",
           504: "Time limit exceeded", 507: "Insufficient storage"}


class ProblemError(HTTPException):
    """An HTTPException that is rendered as a problem document."""

    def __init__(self, status: int, kind: str, detail: str, errors: list[dict] | None = None,
                 title: str | None = None, headers: dict[str, str] | None = None, **extra: Any):
        super().__init__(status_code=status, detail=detail, headers=headers)
        self.kind = kind
        self.errors = errors or []
        self.title = title or _TITLES.get(status, "Error")
        self.extra = extra


def field_error(field: str, reason: str, message: str, where: str = "body") -> dict:
    return {"field": field, "in": where, "reason": reason, "message": message}


def problem_response(status: int, kind: str, title: str, detail: str,
                     errors: list[dict] | None = None, headers: dict[str, str] | None = None,
                     **extra: Any) -> JSONResponse:
    body = {"type": TYPE_BASE + kind, "title": title, "status": status, "detail": detail,
            "errors": errors or [], **extra}
    return JSONResponse(body, status_code=status, media_type=PROBLEM, headers=headers)


async def send_problem(send, status: int, kind: str, title: str, detail: str, errors: list[dict],
                       headers: list[tuple[bytes, bytes]] = (), **extra) -> None:
    """Send a whole problem+json response on a raw ASGI ``send`` (for middleware)."""
    body = problem_response(status, kind, title, detail, errors, **extra).body
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", PROBLEM.encode()),
                            (b"content-length", str(len(body)).encode()), *headers]})
    await send({"type": "http.response.body", "body": body})


# ----------------------------------------------------------------------- strict JSON

class _NonFinite:
    def __init__(self, text: str):
        self.text = text


def _parse_float(text: str):
    v = float(text)
    return v if math.isfinite(v) else _NonFinite(text)


def _find_non_finite(obj, path=()) -> list[tuple]:
    if isinstance(obj, _NonFinite):
        return [path]
    found = []
    if isinstance(obj, dict):
        for k, v in obj.items():
            found += _find_non_finite(v, path + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            found += _find_non_finite(v, path + (i,))
    return found


def strict_loads(body: bytes) -> Any:
    """json.loads that rejects NaN, Infinity and numbers that overflow to infinity,
    naming each field where one occurs (raises ProblemError 422)."""
    try:
        obj = json.loads(body, parse_constant=_NonFinite, parse_float=_parse_float)
        bad = _find_non_finite(obj)
    except UnicodeDecodeError as exc:
        raise ProblemError(400, "malformed-json", f"the body is not UTF-8: {exc.reason}",
                           [field_error("body", "malformed_json", "not UTF-8")]) from None
    except RecursionError:
        raise ProblemError(400, "malformed-json", "the JSON body is nested too deeply",
                           [field_error("body", "too_deep", "JSON nested too deeply")]) from None
    if bad:
        errors = []
        for path in bad[:50]:
            field, _ = loc_to_field(("body",) + tuple(path))
            errors.append(field_error(field, "non_finite",
                                      "NaN and infinite numbers are not allowed (JSON has none)"))
        raise ProblemError(422, "non-finite-number",
                           f"{len(bad)} non-finite number(s) in the body", errors)
    return obj


class StrictJSONRequest(Request):
    async def json(self) -> Any:
        if not hasattr(self, "_json"):
            self._json = strict_loads(await self.body())
        return self._json


class StrictJSONRoute(APIRoute):
    """Routes whose JSON bodies are parsed by :func:`strict_loads`."""

    def get_route_handler(self) -> Callable:
        handler = super().get_route_handler()

        async def strict_handler(request: Request) -> Response:
            return await handler(StrictJSONRequest(request.scope, request.receive))

        return strict_handler


# --------------------------------------------------------------------------- handlers

def _validation_errors(exc: RequestValidationError) -> tuple[int, str, str, list[dict]]:
    errors, malformed = [], None
    for e in exc.errors():
        if e.get("type") == "json_invalid":
            pos = e["loc"][-1] if e.get("loc") else "?"
            malformed = f"malformed JSON at character {pos}: {e.get('ctx', {}).get('error', '')}"
            errors.append(field_error("body", "malformed_json", malformed))
            continue
        f = schema_error(e)
        errors.append(field_error(f.field, f.reason, f.message, f.where))
        if f.details:  # a validator's numbers (the length of a vector that is not unit)
            errors[-1]["details"] = f.details
    if malformed:
        return 400, "malformed-json", malformed, errors
    return 422, "validation-error", "; ".join(f"{x['field']}: {x['message']}" for x in errors[:5]), errors


#: mesh load options are query parameters of the upload
_QUERY_FIELDS = ("format", "units", "scale")


def _kind(e: GraspQError) -> str:
    """The problem type of an error (the last part of its ``type`` URI)."""
    if isinstance(e, MeshError):
        return "mesh-" + e.reason.replace("_", "-")
    if isinstance(e, NotFound):
        return "unknown-mesh" if e.field == "mesh_id" else "not-found"
    if isinstance(e, Unavailable):
        return "store-full" if e.status == 507 else "store-unavailable"
    if isinstance(e, Pending):
        return "computation-pending"
    return "invalid-input"


def _where(e: GraspQError) -> str:
    if isinstance(e, (Unavailable, Pending)):
        return "server"
    return "query" if isinstance(e, MeshError) and e.field in _QUERY_FIELDS else "body"


def graspq_problem(e: GraspQError) -> JSONResponse:
    """The problem document of an error raised by any layer below HTTP."""
    entry = field_error(e.field, e.reason, e.message, _where(e))
    details = {k: v for k, v in e.details.items() if isinstance(v, (int, float, str, bool))}
    if details:
        entry["details"] = details
    headers = {"Retry-After": "30"} if e.status == 503 else None
    return problem_response(e.status, _kind(e), _TITLES.get(e.status, "Error"), str(e), [entry], headers=headers)


def install_handlers(app, on_unhandled: Callable[[], None] | None = None,
                     on_store_error: Callable[[str], None] | None = None) -> None:
    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError):
        status, kind, detail, errors = _validation_errors(exc)
        return problem_response(status, kind, _TITLES[status], detail, errors)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException):
        if isinstance(exc, ProblemError):
            return problem_response(exc.status_code, exc.kind, exc.title, str(exc.detail),
                                    exc.errors, headers=exc.headers, **exc.extra)
        status = exc.status_code
        kind = {404: "not-found", 405: "method-not-allowed"}.get(status, f"http-{status}")
        where = "path" if status == 404 else ("method" if status == 405 else "body")
        return problem_response(status, kind, _TITLES.get(status, "Error"), str(exc.detail),
                                [field_error(where, kind.replace("-", "_"), str(exc.detail), where)],
                                headers=getattr(exc, "headers", None))

    async def _graspq(request: Request, e: GraspQError):
        if isinstance(e, Unavailable):
            log.error("store failure: %s (%s)", e, e.reason)
            if on_store_error is not None:
                on_store_error(e.reason)
        return graspq_problem(e)

    app.add_exception_handler(GraspQError, _graspq)

    @app.exception_handler(Exception)
    async def _unhandled(request: Request, exc: Exception):
        log.exception("unhandled exception on %s %s", request.method, request.url.path)
        if on_unhandled is not None:
            on_unhandled()
        return problem_response(500, "internal-error", _TITLES[500],
                                "an unexpected error occurred; it has been logged")


# ------------------------------------------------------------- OpenAPI: problem bodies

PROBLEM_SCHEMA = {
    "title": "Problem",
    "type": "object",
    "description": "An error (RFC 9457 problem details), sent as application/problem+json.",
    "properties": {
        "type": {"type": "string", "description": "URI naming the kind of problem.",
                 "examples": [TYPE_BASE + "validation-error"]},
        "title": {"type": "string", "description": "Short summary of the kind of problem."},
        "status": {"type": "integer", "description": "The HTTP status code."},
        "detail": {"type": "string", "description": "What went wrong with this request."},
        "errors": {"type": "array", "description": "One entry per failing input.", "items": {
            "type": "object",
            "properties": {
                "field": {"type": "string", "description": "The failing input, e.g. contacts[0].normal."},
                "in": {"type": "string", "description": "Where it is: body, query, path, header, method or server."},
                "reason": {"type": "string", "description": "A stable code, e.g. non_finite, too_many, missing."},
                "message": {"type": "string", "description": "Human-readable reason."},
                "details": {"type": "object", "description": (
                    "The numbers behind it, when there are some: e.g. `length` and `tolerance` of "
                    "a normal that is not a unit vector.")},
            },
            "required": ["field", "in", "reason", "message"]}},
    },
    "required": ["type", "title", "status", "detail", "errors"],
}

_PROBLEM_RESPONSE = {"description": "Error: application/problem+json naming each failing field "
                                    "(400, 401, 404, 405, 413, 415, 422, 503 with Retry-After, 507).",
                     "content": {PROBLEM: {"schema": {"$ref": "#/components/schemas/Problem"}}}}


def document_problems(spec: dict) -> dict:
    """Document the problem+json errors of every operation in an OpenAPI document (in
    place): FastAPI's default 422 body is replaced by the Problem schema, and a
    ``default`` response covers every other error status."""
    schemas = spec.setdefault("components", {}).setdefault("schemas", {})
    schemas["Problem"] = PROBLEM_SCHEMA
    for item in spec.get("paths", {}).values():
        for op in item.values():
            if not isinstance(op, dict) or "responses" not in op:
                continue
            responses = op["responses"]
            for code, resp in list(responses.items()):
                if code.startswith(("4", "5")) or code == "default":
                    responses[code] = {**_PROBLEM_RESPONSE, "description": resp.get("description")
                                       or _PROBLEM_RESPONSE["description"]}
            responses.setdefault("default", _PROBLEM_RESPONSE)
    text = json.dumps(spec.get("paths", {}))
    for name in ("HTTPValidationError", "ValidationError"):
        if f"#/components/schemas/{name}" not in text:
            schemas.pop(name, None)
    return spec
