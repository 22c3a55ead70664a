"""GraspQ: grasp quality and synthesis by convex optimisation.

One import package; its subpackages are layered, each importing only those below it
(docs/architecture.md):

- :mod:`graspq.errors`, :mod:`graspq.limits`: the error hierarchy and the shared defaults;
- :mod:`graspq.solvers`: the math (grasp maps, cones, closure, quality, forces);
- :mod:`graspq.meshes`: geometry on top of it (loading, surfaces, grippers, metrics, synthesis);
- :mod:`graspq.sim`: physics simulation of grasps on MuJoCo, on top of both;
- :mod:`graspq.api`: request schemas and the operations behind them, transport-free;
- :mod:`graspq.service` (HTTP), :mod:`graspq.batch` (offline runs) and :mod:`graspq.cli`;
- :mod:`graspq.client`: a REST client that depends on none of the above.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("graspq")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0+unknown"
