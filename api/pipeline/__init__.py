"""The one input pipeline: validated request models in, the core's objects out.

Every front end (the HTTP operations of :mod:`graspq.api.domain`, the command line's
report, the batch jobs) turns a request into a :class:`~graspq.solvers.Grasp`, a rigid
body, motion states, rotations, fingers, a perturbation or a gripper here, straight
from the pydantic model. What only the math can reject is raised as a
:class:`~graspq.errors.GraspQError` named by the request's own field
(``contacts[2].normal``, ``robust.samples``), whichever core argument it reached.
"""

from .core_fields import request_fields
from .grasp import GraspInput, coincident_pair, grasp_input
from .hand import build_fingers, hand_jacobian
from .loads import environment_contacts, external_wrenches, motion_states, rigid_body
from .poses import pose_matrix, pose_rotation, rigid_motion, rotation
from .simulation import decomposition, jaw_poses, protocol, simulation_field
from .synthesis import framed_poses, grasp_center_poses, gripper, perturbation, rank_candidates, separation, task

__all__ = ["GraspInput", "build_fingers", "coincident_pair", "decomposition", "environment_contacts",
           "external_wrenches", "framed_poses", "grasp_center_poses", "grasp_input", "gripper", "hand_jacobian", "jaw_poses", "motion_states",
           "perturbation", "pose_matrix", "pose_rotation", "protocol", "rank_candidates", "request_fields",
           "rigid_body", "rigid_motion", "rotation", "separation", "simulation_field", "task"]
