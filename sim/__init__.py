"""Physics simulation of parallel-jaw grasps on MuJoCo: does the grasp hold?

- :func:`simulate_grasps` (:mod:`graspq.sim.run`): simulate N gripper poses on one mesh
  through the protocol (close, gravity on, lift, shake, hold) and report per grasp
  success, slip, where contact was lost, contact points and timings.
- :class:`Protocol` (:mod:`graspq.sim.protocol`): every number of the test.
- :func:`convex_parts` (:mod:`graspq.sim.decompose`): the object's collision geometry
  (CoACD, or its convex hull as a fallback), cached by mesh content.

See docs/simulation.md.
"""

from .decompose import Decomposition, DecompositionParams, convex_parts
from .protocol import PHASES, Protocol
from .run import GraspOutcome, Simulation, simulate_grasps

__all__ = ["PHASES", "Decomposition", "DecompositionParams", "GraspOutcome", "Protocol", "Simulation",
           "convex_parts", "simulate_grasps"]
