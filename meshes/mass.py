"""Mass properties of a loaded mesh as a :class:`solvers.dynamics.RigidBody`.

The mesh gives the volume V, the centre of mass and the inertia about it for unit
density (:class:`meshes.loading.LoadedMesh`); a uniform body of density rho [kg/m^3]
has mass rho V and inertia rho I_1, and one of given mass m has density m / V. When
the mesh is not a closed volume, the loader computed these from its convex hull and
flagged them approximate; :func:`rigid_body` passes that flag on.
"""

from __future__ import annotations

import numpy as np

from graspq.errors import InvalidInput
from graspq.solvers.dynamics import RigidBody

from .loading import LoadedMesh


def rigid_body(lm: LoadedMesh, mass: float | None = None, density: float | None = None,
               inertia=None, center_of_mass=None) -> tuple[RigidBody, bool]:
    """A uniform body shaped like the mesh, from exactly one of ``mass`` [kg] or
    ``density`` [kg/m^3]. ``inertia`` (3, 3) [kg m^2, about the centre of mass, object
    frame] and ``center_of_mass`` (3,) [m] override the mesh's.

    Returns ``(body, approximate)``, approximate when the mass properties come from
    the convex hull.
    """
    if (mass is None) == (density is None):
        raise InvalidInput("mass", "exclusive", "give exactly one of mass or density")
    if mass is not None:
        if not (np.isfinite(mass) and mass > 0):
            raise InvalidInput("mass", "out_of_range", f"must be positive and finite, got {mass!r}")
        density = float(mass) / lm.volume
    elif not (np.isfinite(density) and density > 0):
        raise InvalidInput("density", "out_of_range", f"must be positive and finite, got {density!r}")
    m = float(density) * lm.volume if mass is None else float(mass)
    I = np.array(lm.inertia) * float(density) if inertia is None else np.asarray(inertia, dtype=float)
    com = np.array(lm.center_of_mass) if center_of_mass is None else np.asarray(center_of_mass, dtype=float)
    return RigidBody(m, I, com), bool(lm.mass_properties_approximate)
