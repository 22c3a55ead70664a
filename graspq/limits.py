"""Defaults and limits shared by every layer: one place for each number.

The math (solvers/, meshes/) takes these as keyword defaults, the schemas use them as
field defaults and bounds, and the service's settings (``GRASPQ_*``) start from them.
Change a number here and every layer, the OpenAPI document and the docs follow.

>>> DEFAULTS.cone_edges, LIMITS.cone_edges
(8, (3, 64))
>>> MESH_LIMITS.faces, MESH_LIMITS.vertices
(500000, 1500000)
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Defaults:
    """What an omitted field means."""

    friction: float = 0.5            # Coulomb μ
    torsional_friction: float = 0.0  # soft-finger γ (m)
    contact_model: str = "hard"
    cone_edges: int = 8              # m of the inscribed pyramid
    solver_time_limit_s: float = 10.0  # each LP/SOCP call; beyond it a result has status time_limit
    # |‖n‖ - 1| of a unit vector, a unit quaternion or a rotation's singular values that is
    # accepted and normalised (a direction typed or stored with 3 or 4 digits); beyond, refused
    unit_tolerance: float = 1e-3
    # a pose given twice (matrix and position / quaternion_xyzw) must agree this closely
    pose_position_tolerance: float = 1e-4  # m, between `position` and the matrix's translation
    pose_angle_tolerance: float = 2e-3     # rad, between the quaternion's and the matrix's rotation
    rotation_tolerance: float = 1e-6  # |RᵀR - I| accepted for a rotation, absolute part
    rotation_rtol: float = 1e-5      # and relative part, as numpy.allclose(RᵀR, I)
    separation_distance: float = 0.01  # m: synthesised grasps' contacts at least this far apart
    separation_angle: float = math.pi  # rad: approaches this far apart also separate (pi: never)


@dataclass(frozen=True)
class Limits:
    """The ranges a request may ask for (inclusive)."""

    cone_edges: tuple[int, int] = (3, 64)
    friction: tuple[float, float] = (0.0, 100.0)
    torsional_friction: tuple[float, float] = (0.0, 10.0)  # γ (m) of a contact or a request
    seed: tuple[int, int] = (0, 2**32 - 1)  # random seeds: 32 bits

    def bounds(self, name: str) -> dict:
        """``{"ge": low, "le": high}`` of a limit, for a pydantic ``Field``.

        >>> LIMITS.bounds("cone_edges")
        {'ge': 3, 'le': 64}
        """
        low, high = getattr(self, name)
        return {"ge": low, "le": high}


@dataclass(frozen=True)
class MeshLimits:
    """The budget of one mesh, checked before it is parsed (the loader's defaults and the
    service's ``GRASPQ_MAX_FACES``, ``GRASPQ_MAX_VERTICES``, ``GRASPQ_MAX_MESH_BYTES``).

    The counts a file declares (headers, or its ``v``/``f`` lines and facets, counted
    without parsing) are checked first, the exact counts again after parsing. The vertex
    budget allows a triangle soup (three vertices per triangle) at the face budget, the
    byte budget an ASCII STL at the face budget (about 260 bytes a facet); it bounds the
    text a parser scans. Over HTTP the body limit (64 MiB) comes first.
    """

    faces: int = 500_000
    vertices: int = 1_500_000
    bytes: int = 256 * 1024 * 1024


DEFAULTS = Defaults()
LIMITS = Limits()
MESH_LIMITS = MeshLimits()
