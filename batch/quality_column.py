"""The ``quality`` column: the service's per-grasp ``quality`` object as an Arrow struct.

The struct's fields are those of :class:`graspq.api.schemas.QualityMeasures` (one place
for the measures: a measure added there is a field here), each null when not asked
with ``quality_metrics``; closure tests are structs of ``closed``, ``margin``, ``rank``,
``certificate`` and ``status``. Files written before the column was a struct hold it as
JSON text; :func:`from_json_text` reads those.
"""

from __future__ import annotations

import json
import types
import typing

import pyarrow as pa
from pydantic import BaseModel

from graspq.api import schemas as S

_SCALARS = {float: pa.float64(), int: pa.int32(), bool: pa.bool_(), str: pa.string()}


def arrow_type(annotation) -> pa.DataType:
    """The Arrow type of a field of the API's response models (``X | None`` is ``X``,
    nullable).

    >>> arrow_type(list[float] | None)
    ListType(list<item: double>)
    >>> arrow_type(S.Interval).names
    ['lower', 'upper', 'cone_edges', 'converged']
    """
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    if isinstance(annotation, types.UnionType) or typing.get_origin(annotation) is typing.Union:
        (inner,) = args
        return arrow_type(inner)
    if typing.get_origin(annotation) is list:
        return pa.list_(arrow_type(args[0]))
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return pa.struct([(n, arrow_type(f.annotation)) for n, f in annotation.model_fields.items()])
    return _SCALARS[annotation]


QUALITY = arrow_type(S.QualityMeasures)


def from_json_text(column: pa.ChunkedArray | pa.Array) -> pa.Array:
    """An old file's JSON-text ``quality`` column as the struct column."""
    return pa.array([None if t is None else json.loads(t) for t in column.to_pylist()], type=QUALITY)
