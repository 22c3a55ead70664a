"""Errors as application/problem+json (RFC 9457) and strict request input.

Every problem has ``type``, ``title``, ``status``, ``detail`` and an ``errors`` list,
one entry per failing input: ``{"field": "contacts[0].normal", "in": "body",
"reason": "...", "message": "..."}``. A :class:`~graspq.errors.GraspQError` from any
layer becomes a problem in one place (:func:`graspq_problem`): its status from its
class, its entry from its field, reason, message and details.
:class:`ProblemError` is only for what HTTP itself refuses (limits, body, auth, load).

Strict input, in one place for every route (:class:`StrictJSONRoute`):

* **Media type.** An operation with a JSON body takes ``application/json`` (or a
  ``+json`` type) only: any other body is ``415 unsupported-media-type``.
* **JSON.** Bodies are parsed by :func:`strict_loads`: NaN, Infinity, numbers that
  overflow to infinity and integers beyond a 64-bit float's range are refused with
  ``422``, naming each field where one occurs; bodies that are not UTF-8, or nested too
  deeply, are ``400``. (The types of the numbers are the schemas' business:
  :mod:`graspq.api.schemas_json`.)
* **Query strings.** A parameter the operation does not take is ``422`` naming it, as an
  unknown body field is; the values of enumerated parameters are case-insensitive
  (``format=OBJ`` is ``obj``).
"""

from __future__ import annotations

import json
import logging
import math
import sys
import typing
from typing import Any, Callable, Iterator
from urllib.parse import parse_qsl, urlencode

from fastapi import HTTPException, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from fastapi.routing import APIRoute
from starlette.exceptions import HTTPException as StarletteHTTPException

from graspq.api.fields import loc_to_field, schema_error
from graspq.errors import GraspQError, MeshError, NotFound, Pending, Unavailable

PROBLEM = "application/problem+json"
#: the media type of JSON bodies (RFC 6839 ``+json`` types are JSON too)
JSON_MEDIA = "application/json"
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


# ----------------------------------------------------------------------- strict input

class _Refused:
    """A number of the body that no field can take (kept as text, to name its field)."""

    reason = ""

    def __init__(self, text: str):
        self.text = text


class _NonFinite(_Refused):
    reason = "non_finite"
    message = "NaN and infinite numbers are not allowed (JSON has none)"


class _TooLarge(_Refused):
    reason = "number_too_large"
    message = "the number is too large: beyond the range of a 64-bit float (about 1.8e308)"


#: integers with more digits than this are beyond a float's range (10**309 > 1.8e308)
_FLOAT_DIGITS = 309


def _parse_float(text: str):
    v = float(text)
    return v if math.isfinite(v) else _NonFinite(text)


def _parse_int(text: str):
    # checked before int(): converting a huge literal is slow and, past Python's digit
    # limit, an error that would not name the field
    if len(text.lstrip("-")) > _FLOAT_DIGITS:
        return _TooLarge(text)
    v = int(text)
    return _TooLarge(text) if abs(v) > sys.float_info.max else v


def _refused(obj, path=()) -> Iterator[tuple[tuple, _Refused]]:
    if isinstance(obj, _Refused):
        yield path, obj
    elif isinstance(obj, dict):
        for k, v in obj.items():
            yield from _refused(v, path + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _refused(v, path + (i,))


#: the body with every digit as b"0" and E as e, to look for refusable numbers in C
_DIGITS_AS_ZERO = bytes.maketrans(b"123456789E", b"000000000e")
_LONG_DIGITS = b"0" * 200


def _may_refuse(body: bytes) -> bool:
    """Whether a UTF-8 body may hold a number strict_loads refuses: NaN or Infinity, an
    exponent of three or more digits, or 200 or more digits in a row (also inside strings,
    which then only take the checked parse). Without them every number is finite and
    below 1e299. Substring tests on a translated copy: about 6 us for a 760-byte body."""
    if b"NaN" in body or b"Infinity" in body:
        return True
    t = body.translate(_DIGITS_AS_ZERO)
    return b"e000" in t or b"e+000" in t or b"e-000" in t or _LONG_DIGITS in t


def strict_loads(body: bytes) -> Any:
    """json.loads that rejects NaN, Infinity, numbers that overflow to infinity and
    integers beyond a float's range, naming each field where one occurs (raises
    ProblemError 422; 400 for a body that is not UTF-8 or nested too deeply).

    >>> strict_loads(b'{"friction": 0.5, "seed": 3}')
    {'friction': 0.5, 'seed': 3}
    >>> try:
    ...     strict_loads(b'{"cone_edges": 1' + b'0' * 5000 + b'}')
    ... except ProblemError as e:
    ...     print(e.status_code, e.kind, e.errors[0]["field"])
    422 number-too-large cone_edges
    """
    try:
        if json.detect_encoding(body) == "utf-8" and not _may_refuse(body):  # nothing to refuse: C alone
            return json.loads(body)
        obj = json.loads(body, parse_constant=_NonFinite, parse_float=_parse_float, parse_int=_parse_int)
        bad = list(_refused(obj))
    except UnicodeDecodeError as exc:
        raise ProblemError(400, "malformed-json", f"the body is not UTF-8: {exc.reason}",
                           [field_error("body", "malformed_json", "not UTF-8")]) from None
    except RecursionError:
        raise ProblemError(400, "malformed-json", "the JSON body is nested too deeply",
                           [field_error("body", "too_deep", "JSON nested too deeply")]) from None
    if bad:
        errors = [field_error(loc_to_field(("body",) + path)[0], v.reason, v.message) for path, v in bad[:50]]
        kinds = {type(v) for _, v in bad}
        kind = "non-finite-number" if _NonFinite in kinds else "number-too-large"
        what = "non-finite" if kinds == {_NonFinite} else ("too large" if kinds == {_TooLarge}
                                                             else "non-finite or too large")
        raise ProblemError(422, kind, f"{len(bad)} {what} number(s) in the body", errors)
    return obj


def is_json_media(content_type: str) -> bool:
    """Whether a Content-Type names JSON.

    >>> [is_json_media(t) for t in ("application/json; charset=utf-8", "application/problem+json",
    ...                             "text/plain", "application/xml", "")]
    [True, True, False, False, False]
    """
    media = content_type.split(";", 1)[0].strip().lower()
    return media == JSON_MEDIA or (media.startswith("application/") and media.endswith("+json"))


def check_media_type(content_type: str | None, body: bytes) -> None:
    """415 for a body that is not declared JSON (no Content-Type with a body, too)."""
    if content_type is None and not body:
        return  # no body at all: the schema says what is missing
    if content_type is not None and is_json_media(content_type):
        return
    given = content_type.split(";", 1)[0].strip() if content_type else "none"
    raise ProblemError(415, "unsupported-media-type",
                       f"the body must be JSON, sent as {JSON_MEDIA} (Content-Type: {given[:80]})",
                       [field_error("content-type", "unsupported_media_type",
                                    f"send the body as {JSON_MEDIA}", "header")])


class StrictJSONRequest(Request):
    async def json(self) -> Any:
        if not hasattr(self, "_json"):
            self._json = strict_loads(await self.body())
        return self._json


# ------------------------------------------------------------------- query strings

def _choices(annotation) -> tuple[str, ...]:
    """The string values of a Literal annotation (also inside Optional/Annotated), else ().

    >>> _choices(typing.Optional[typing.Literal["stl", "obj"]])
    ('stl', 'obj')
    """
    if typing.get_origin(annotation) is typing.Literal:
        return tuple(a for a in typing.get_args(annotation) if isinstance(a, str))
    return tuple(c for a in typing.get_args(annotation) for c in _choices(a))


def _query_fields(dependant) -> Iterator:
    yield from dependant.query_params
    for sub in dependant.dependencies:
        yield from _query_fields(sub)


class QueryRules:
    """The query parameters an operation takes, and its enumerations' canonical values."""

    def __init__(self, dependant):
        fields = list(_query_fields(dependant))
        self.names = tuple(f.alias for f in fields)
        self.canonical = {f.alias: {c.casefold(): c for c in _choices(f.field_info.annotation)} for f in fields}
        self.canonical = {k: v for k, v in self.canonical.items() if v}

    def check(self, query_string: bytes) -> bytes | None:
        """The query string with enumerated values in their canonical case (None when
        unchanged); a ProblemError 422 naming every parameter the operation does not take."""
        pairs = parse_qsl(query_string.decode("latin-1"), keep_blank_values=True)
        unknown = list(dict.fromkeys(k for k, _ in pairs if k not in self.names))
        if unknown:
            takes = ", ".join(self.names) if self.names else "no query parameters"
            raise ProblemError(422, "validation-error", f"unknown query parameter(s): {', '.join(unknown)[:200]}",
                               [field_error(k[:100], "extra_forbidden",
                                            f"unknown query parameter; this operation takes {takes}", "query")
                                for k in unknown[:20]])
        fixed = [(k, self.canonical.get(k, {}).get(v.casefold(), v)) for k, v in pairs]
        return None if fixed == pairs else urlencode(fixed).encode("latin-1")


class StrictJSONRoute(APIRoute):
    """Routes whose input is checked as this module says: JSON bodies only, parsed by
    :func:`strict_loads`; no unknown query parameters; case-insensitive enumerations."""

    def get_route_handler(self) -> Callable:
        handler = super().get_route_handler()
        query = QueryRules(self.dependant)
        takes_json = self.body_field is not None

        async def strict_handler(request: Request) -> Response:
            scope = request.scope
            fixed = query.check(scope.get("query_string", b""))
            if fixed is not None:
                scope = {**scope, "query_string": fixed}
            strict = StrictJSONRequest(scope, request.receive)
            if takes_json:
                check_media_type(strict.headers.get("content-type"), await strict.body())
            return await handler(strict)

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
