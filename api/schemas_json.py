"""JSON's own types for the numbers and booleans of every request schema.

pydantic's lax mode reads ``true`` as 1, ``"0.5"`` as 0.5 and ``"yes"`` as true: a
request that says ``"friction": true`` would be computed with mu = 1. The request
schemas take the JSON types as the OpenAPI document states them instead:

* a ``number`` is a JSON number; an integer is one too (``"friction": 1``);
* an ``integer`` is a JSON number without a fractional part (``8`` or ``8.0``, as JSON
  Schema's ``integer`` is), never a boolean or a string;
* a ``boolean`` is ``true`` or ``false``, never ``1`` or ``"true"``.

:func:`strict_json_numbers` rewrites a model's pydantic core schema to that effect, once,
for every field, list item and nested model it holds (:class:`api.schemas_grasp.Strict`
applies it to every request model). The JSON Schema of a field does not change.
"""

from __future__ import annotations

import numbers
from typing import Any

from pydantic_core import core_schema as cs

#: the keys of a core schema under which nested schemas sit
_NESTED = ("schema", "items_schema", "choices", "fields", "definitions", "values_schema",
           "keys_schema", "prefix_items", "steps", "return_schema")


def _integral(v: Any) -> Any:
    """An integral number as an int (8.0 -> 8; numpy integers too); anything else as given,
    for the strict ``int`` validator to accept or refuse."""
    if isinstance(v, float) and v.is_integer():
        return int(v)
    if isinstance(v, numbers.Integral) and not isinstance(v, (bool, int)):
        return int(v)
    return v


def strict_json_numbers(schema: Any) -> Any:
    """``schema`` (a pydantic core schema) with strict ``float`` and ``bool`` validators
    and ``int`` validators that take integral numbers only; changed in place where it can
    be, returned.

    >>> strict_json_numbers({"type": "list", "items_schema": {"type": "bool"}})
    {'type': 'list', 'items_schema': {'type': 'bool', 'strict': True}}
    >>> strict_json_numbers({"type": "int", "ge": 3})["type"]
    'function-before'
    """
    if isinstance(schema, list):
        return [strict_json_numbers(s) for s in schema]
    if isinstance(schema, tuple):  # a union's (schema, label) choice
        return tuple(strict_json_numbers(s) for s in schema)
    if not isinstance(schema, dict):
        return schema
    kind = schema.get("type")
    if kind in ("float", "bool"):
        schema["strict"] = True
        return schema
    if kind == "int":
        if schema.get("strict"):
            return schema
        schema["strict"] = True
        return cs.no_info_before_validator_function(_integral, schema)
    for key in _NESTED:
        if key not in schema:
            continue
        nested = schema[key]
        if isinstance(nested, dict) and key in ("fields", "choices"):  # name -> schema
            schema[key] = {name: strict_json_numbers(s) for name, s in nested.items()}
        else:
            schema[key] = strict_json_numbers(nested)
    return schema
