"""GraspQ's one error hierarchy: every input the math, the geometry or an operation
rejects raises a :class:`GraspQError` carrying the input at fault as data.

- ``field``: the public name of the input at fault, in the request's own terms
  (``contacts[2].normal``, ``gripper.max_opening``, ``data``); dotted and indexed like
  a JSON path, so the HTTP layer reports it as is;
- ``reason``: a stable machine code (``not_unit``, ``out_of_range``, ``too_many_faces``);
- ``message``: for people; it never has to be parsed;
- ``details``: the numbers behind it (limits, measured values), JSON-serialisable.

The HTTP layer maps each class to one status once (``status`` below); nothing reads an
error's text to decide what it means. Solver trouble is not an error: it is a result
status (``infeasible``, ``numerical_failure``, ``time_limit``) of closure and force results.

>>> e = InvalidInput("contacts[1].normal", "not_unit", "must have unit length", norm=0.9)
>>> (e.field, e.reason, e.status, e.details)
('contacts[1].normal', 'not_unit', 422, {'norm': 0.9})
>>> isinstance(e, ValueError), str(e)
(True, 'contacts[1].normal: must have unit length')
>>> e.at("grasps[3]").field
'grasps[3].contacts[1].normal'
>>> import pickle; pickle.loads(pickle.dumps(e)).as_dict()
{'field': 'contacts[1].normal', 'reason': 'not_unit', 'message': 'must have unit length', 'norm': 0.9}
"""

from __future__ import annotations

from typing import Any


class GraspQError(Exception):
    """Base class: an input GraspQ cannot work with, named by ``field``."""

    status = 422  # the HTTP status this kind of error maps to

    def __init__(self, field: str, reason: str, message: str, **details: Any):
        super().__init__(f"{field}: {message}" if field else message)
        self.field, self.reason, self.message, self.details = field, reason, message, details

    def with_field(self, field: str) -> GraspQError:
        """A copy of the same class naming ``field`` instead (subclasses with their own
        constructor arguments are copied, not rebuilt)."""
        out = _copy(type(self), self.__dict__, ())
        out.field = field
        out.args = (f"{field}: {self.message}" if field else self.message,)
        return out

    def at(self, prefix: str) -> GraspQError:
        """A copy whose field sits under ``prefix`` (an enclosing request's path)."""
        if not self.field:
            return self.with_field(prefix)
        return self.with_field(f"{prefix}{self.field}" if self.field.startswith("[") else f"{prefix}.{self.field}")

    def __reduce__(self):  # pickles across worker processes with its fields intact
        return (_copy, (type(self), self.__dict__, self.args))

    def as_dict(self) -> dict[str, Any]:
        """``{field, reason, message}`` plus the details: one entry of a problem document."""
        return {"field": self.field, "reason": self.reason, "message": self.message, **self.details}


class InvalidInput(GraspQError, ValueError):
    """A value of the wrong shape, range or kind (422). Also a ValueError, so numeric
    code that catches ValueError keeps working."""


class MeshError(InvalidInput):
    """A mesh that cannot be loaded or used (422; over a budget, ``too_many_faces``,
    ``too_many_vertices`` and ``too_large``, is 413 and ``unsupported_format`` 415:
    ``status`` below)."""

    _STATUS = {"too_many_faces": 413, "too_many_vertices": 413, "too_large": 413,
               "unsupported_format": 415}

    @property
    def status(self) -> int:  # type: ignore[override]
        return self._STATUS.get(self.reason, 422)


class NotFound(GraspQError, KeyError):
    """A named resource (a mesh id) that does not exist (404)."""

    status = 404

    def __str__(self) -> str:  # KeyError quotes its argument; keep the plain message
        return Exception.__str__(self)


class Unavailable(GraspQError):
    """A resource GraspQ needs is unavailable: storage read-only or failing (503), or
    full (``reason == "full"``: 507)."""

    @property
    def status(self) -> int:  # type: ignore[override]
        return 507 if self.reason == "full" else 503


class Pending(GraspQError):
    """What the request needs is being computed by another request (a mesh's first
    convex decomposition): retry later (503 with Retry-After). Nothing is wrong with
    the input."""

    status = 503


def _copy(cls, state: dict, args: tuple) -> GraspQError:
    out = Exception.__new__(cls)
    out.__dict__.update(state)
    out.args = args
    return out
