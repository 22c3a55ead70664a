"""Public field names of request errors: pydantic's locations and a validator's own
:class:`~graspq.errors.GraspQError` as ``contacts[0].normal``-style paths.

Every front end (the HTTP problem documents, the batch manifest, the command line)
names a failing input the same way, through these two functions.
"""

from __future__ import annotations

from typing import Iterable, NamedTuple

from graspq.errors import GraspQError

WHERE = ("body", "query", "path", "header")


def loc_to_field(loc) -> tuple[str, str]:
    """A pydantic location as (field, where).

    >>> loc_to_field(("body", "contacts", 0, "normal"))
    ('contacts[0].normal', 'body')
    >>> loc_to_field(("query", "width"))
    ('width', 'query')
    """
    loc = list(loc)
    where = str(loc.pop(0)) if loc and loc[0] in WHERE else "body"
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif str(part).startswith(("function-", "tagged-union")):
            continue
        else:
            out += ("." if out else "") + str(part)
    return out or where, where


class FieldError(NamedTuple):
    """One failing input of a request, named as in the API."""

    field: str
    where: str
    reason: str
    message: str
    details: dict = {}  # the numbers behind it (a validator's GraspQError details)


VALUE_ERROR = "Value error, "
#: the JSON type a strict field wants (api.schemas_json), by pydantic's error type
_WANTED = {"float_type": "a number", "int_type": "an integer", "bool_type": "true or false"}


def _given(v) -> str:
    """What a JSON value is, for a message.

    >>> [_given(v) for v in (True, "0.5", 8.5, 10 ** 30, None, {})]
    ['true', "the string '0.5'", '8.5', 'a 31-digit integer', 'null', 'an object']
    """
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f"the string {v[:20]!r}"
    if isinstance(v, (int, float)):
        text = repr(v)
        if len(text) <= 20:
            return text
        return f"a {len(text)}-digit integer" if isinstance(v, int) else f"{v:.3g}"
    return {dict: "an object", list: "an array", type(None): "null"}.get(type(v), type(v).__name__)


def schema_error(e: dict) -> FieldError:
    """One entry of ``ValidationError.errors()`` as a :class:`FieldError`. A validator
    that raises a GraspQError names the field itself, relative to where it runs; the
    reason stays pydantic's error type (``value_error``), as for every schema error.

    >>> from graspq.errors import InvalidInput
    >>> err = InvalidInput("max_normal_force", "required", "required with max_margin")
    >>> schema_error({"loc": ("body",), "type": "value_error", "msg": "Value error, ...",
    ...               "ctx": {"error": err}})
    FieldError(field='max_normal_force', where='body', reason='value_error', message='required with max_margin', details={})
    """
    field, where = loc_to_field(e.get("loc", ()))
    cause = (e.get("ctx") or {}).get("error")
    if isinstance(cause, GraspQError):
        inner = cause if field == where else cause.at(field)
        return FieldError(inner.field, where, e.get("type", "value_error"), cause.message, cause.details)
    msg = e.get("msg", "invalid")
    if e.get("type") in _WANTED and "input" in e:
        msg = f"must be {_WANTED[e['type']]}, not {_given(e['input'])}"
    if msg.startswith(VALUE_ERROR):
        msg = msg[len(VALUE_ERROR):]
    return FieldError(field, where, e.get("type", "invalid"), msg)


def schema_errors(errors: Iterable[dict]) -> list[FieldError]:
    return [schema_error(e) for e in errors]
