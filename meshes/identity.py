"""The content identity of an uploaded mesh: the same bytes, format, units and scale
always give the same id, so a mesh id names one geometry everywhere (store, batch
output, caches).

>>> mesh_id_for(b"solid x", "stl", "m", 1.0) == mesh_id_for(b"solid x", "stl", "m", 1.0)
True
>>> import re; bool(re.match(MESH_ID_PATTERN, mesh_id_for(b"", "obj", "mm", 2.0)))
True
"""

from __future__ import annotations

import hashlib

MESH_ID_PATTERN = r"^[0-9a-f]{64}$"


def mesh_id_for(data: bytes, fmt: str, units: str, scale: float) -> str:
    """The sha-256 of a versioned header (format, units, scale) and the file bytes."""
    h = hashlib.sha256()
    h.update(f"graspq-mesh-v1\0{fmt}\0{units}\0{float(scale)!r}\0".encode())
    h.update(data)
    return h.hexdigest()
