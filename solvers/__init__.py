"""GraspQ's grasp analysis core: pure math on numpy, scipy and solver libraries.

Screw theory and the grasp map as in Murray, Li and Sastry: contact models and
their wrench bases B_c, the grasp map G, friction cones, form and force closure,
the epsilon and delta quality measures, optimal and internal contact forces, and the
task measures (gravity resistance, worst-direction disturbance, perturbation closure).
Conventions: docs/conventions.md. Nothing here imports web or mesh code.
"""

from .closure import ClosureResult, force_closure_exact, force_closure_linear, form_closure
from .cones import friction_cone_edges, frictionless_wrenches, primitive_wrenches
from .contacts import ContactModel, Grasp, contact_frames, make_grasp, wrench_basis
from .forces import ForceResult, internal_force_basis, optimal_forces, warm_up
from .exact_cone import exact_cone_epsilon
from .grasp_map import grasp_map, grasp_matrix_measures, grasp_rank, null_space_basis, numerical_rank
from .quality import (
    delta_from_volume,
    epsilon_l1,
    epsilon_linf,
    signed_epsilon_l1,
    wrench_space_quality,
)
from .screws import skew, wrench_transform
from .rolling_stiffness import rolling_contact_stiffness
from .stiffness import grasp_stiffness

__all__ = [
    "ClosureResult", "ContactModel", "ForceResult", "Grasp", "contact_frames",
    "delta_from_volume", "epsilon_l1", "epsilon_linf", "exact_cone_epsilon",
    "force_closure_exact", "force_closure_linear", "form_closure", "friction_cone_edges",
    "frictionless_wrenches", "grasp_map", "grasp_matrix_measures", "grasp_rank", "internal_force_basis",
    "make_grasp", "null_space_basis", "numerical_rank", "optimal_forces", "primitive_wrenches", "warm_up",
    "signed_epsilon_l1", "skew", "wrench_basis", "wrench_space_quality", "wrench_transform",
]
__all__ += ["grasp_stiffness", "rolling_contact_stiffness"]
from .hand import analyze_hand, hand_jacobian, jacobian_finger, joint_torques, serial_finger  # noqa: E402

__all__ += ["analyze_hand", "hand_jacobian", "jacobian_finger", "joint_torques", "serial_finger"]
from .task_quality import Task, gravity_resistance, max_disturbance  # noqa: E402
from .perturbation_closure import perturbation_closure  # noqa: E402

__all__ += ["Task", "gravity_resistance", "max_disturbance", "perturbation_closure"]
