"""Core errors in the request's terms.

The core names an error by its own argument (``normals`` with ``contact=j``,
``friction``, ``max_opening``); the pipeline knows which request field fed that
argument, so it renames the error on the way out. Errors the core still raises as a
plain ``ValueError`` are given the field of the input that was being processed.
"""

from __future__ import annotations

from contextlib import contextmanager
from typing import Callable, Iterator, Mapping

from graspq.errors import GraspQError, InvalidInput, NotFound, Pending, Unavailable

#: how a core error's field becomes a request field: a table, or a function (None: the default)
Names = Mapping[str, str] | Callable[[GraspQError], "str | None"]


def renamed(e: GraspQError, default: str, names: Names | None = None, prefix: str | None = None) -> GraspQError:
    """``e`` with its public field: under ``prefix`` when the core's names are the
    request's own (a gripper's ``max_opening`` is ``gripper.max_opening``), else looked
    up in ``names``, else ``default``.

    >>> e = InvalidInput("normals", "not_unit", "must have unit length", contact=2)
    >>> renamed(e, "contacts", lambda e: f"contacts[{e.details['contact']}].normal").field
    'contacts[2].normal'
    >>> renamed(InvalidInput("samples", "out_of_range", "at most 1000"), "robust", prefix="robust").field
    'robust.samples'
    >>> renamed(InvalidInput("w", "invalid", "bad"), "objective", {"friction": "friction"}).field
    'objective'
    """
    if prefix is not None:
        return e.at(prefix)
    name = names(e) if callable(names) else (names or {}).get(e.field)
    return e.with_field(name or default)


@contextmanager
def request_fields(default: str, names: Names | None = None, prefix: str | None = None) -> Iterator[None]:
    """Run core code, renaming what it rejects (see :func:`renamed`). A missing mesh
    or an unavailable store (or a result another request is computing) is not the
    input's fault and passes unchanged."""
    try:
        yield
    except (NotFound, Unavailable, Pending):
        raise
    except GraspQError as e:
        raise renamed(e, default, names, prefix) from None
    except ValueError as e:
        raise InvalidInput(prefix or default, "invalid", str(e)) from None
