"""Domain function behind POST /v1/grasps/plot: a grasp in, a PNG of its wrench space out.

The math (primitive wrenches, the projected hulls, epsilon_l1 and the worst wrench)
comes from ``solvers``; :mod:`graspq.api.plots` only draws it.
"""

from __future__ import annotations

import numpy as np

from graspq import solvers
from graspq.errors import InvalidInput
from graspq.solvers.projection import projected_hull

from . import pipeline as P
from . import plots
from .mesh_source import MeshSource
from .schemas_viewer import PlotRequest


def wrench_space_plot(req: PlotRequest, meshes: MeshSource, width: int, height: int) -> bytes:
    """PNG (exactly width x height pixels) of the grasp's GWS projected on force space
    and on torque space, with the epsilon ball and the worst disturbance direction."""
    g = P.grasp_input(req, meshes)
    grasp, m = g.grasp, g.cone_edges
    if grasp.dim != 3:
        raise InvalidInput("dimension", "needs_3d",
                          "the wrench-space plot is drawn for 3-D grasps (force and torque spaces are 3-D)")
    W = np.asarray(solvers.primitive_wrenches(grasp, m))
    if not np.isfinite(np.linalg.norm(W, axis=0)).all():  # e.g. tau / rho overflows for a tiny rho
        raise InvalidInput("torque_scale", "out_of_range",
                          "the scaled torques (p - c) x f / rho overflow; use a larger torque_scale")
    q = solvers.wrench_space_quality(grasp, m)
    worst = np.asarray(q.worst_wrench, float)
    return plots.wrench_space_png(projected_hull(W, "force"), projected_hull(W, "torque"),
                                  float(q.epsilon_l1), worst if np.isfinite(worst).all() else None,
                                  width, height)
