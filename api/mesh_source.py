"""Where the operations get meshes from: anything with ``get(mesh_id)``.

The HTTP service passes its store, the batch runner a one-mesh source over a file; the
operations only ever ask for a mesh by id, so they depend on neither.
"""

from __future__ import annotations

from typing import Protocol

from graspq.meshes.loading import LoadedMesh


class MeshSource(Protocol):
    def get(self, mesh_id: str) -> LoadedMesh:
        """The loaded mesh with this id; raises :class:`graspq.errors.NotFound` when there is none."""
        ...
