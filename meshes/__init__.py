"""Mesh loading, surface queries and grasp synthesis on top of :mod:`solvers`.

- :mod:`meshes.loading`: :func:`load_mesh` (STL, OBJ, PLY, OFF, GLB/glTF; units; repairs;
  checks; mass properties) returning a :class:`LoadedMesh`, or raising :class:`MeshError`.
- :mod:`meshes.surface`: :func:`closest_points`, :func:`snap_contacts`, :func:`cast_rays`,
  :func:`principal_curvatures` (batch-first; contact normals point into the object).
"""

from .loading import (
    DEFAULT_MAX_FACES,
    FORMATS,
    UNITS,
    LoadedMesh,
    MeshError,
    load_mesh,
)
from .surface import (
    Curvatures,
    RayHits,
    SurfacePoints,
    available_ray_engines,
    cast_rays,
    closest_points,
    default_curvature_radius,
    principal_curvatures,
    snap_contacts,
)

__all__ = [
    "DEFAULT_MAX_FACES", "FORMATS", "UNITS", "Curvatures", "LoadedMesh", "MeshError",
    "RayHits", "SurfacePoints", "available_ray_engines", "cast_rays", "closest_points",
    "default_curvature_radius", "load_mesh", "principal_curvatures", "snap_contacts",
]
