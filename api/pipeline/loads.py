"""The loads of a forces request (:class:`~graspq.api.schemas.ForcesRequest`): given
external wrenches, or a rigid body with motion states (whose Newton-Euler wrench the
grasp must balance), and the frictionless environment contacts."""

from __future__ import annotations

import numpy as np

from graspq import solvers
from graspq.errors import InvalidInput
from graspq.meshes.mass import rigid_body as mesh_body
from graspq.solvers.dynamics import MotionState, RigidBody

from .. import schemas as S
from ..mesh_source import MeshSource
from .core_fields import request_fields
from .poses import rotation


def external_wrenches(req: S.ForcesRequest, grasp: solvers.Grasp) -> np.ndarray:
    """The request's external wrenches (n, D), each of the grasp's wrench dimension D."""
    D = grasp.wrench_dim
    for i, w in enumerate(req.external_wrenches):
        if len(w) != D:
            raise InvalidInput(f"external_wrenches[{i}]", "wrong_length",
                               f"must have {D} numbers ([force; torque] in {grasp.dim}-D)")
    return np.array(req.external_wrenches, float)


def environment_contacts(req: S.ForcesRequest, grasp: solvers.Grasp) -> tuple[np.ndarray, np.ndarray] | None:
    """Positions and normals (m, d) of the environment contacts, or None."""
    if req.environment is None:
        return None
    for i, e in enumerate(req.environment):
        for f in ("position", "normal"):
            if len(getattr(e, f)) != grasp.dim:
                raise InvalidInput(f"environment[{i}].{f}", "dimension", f"must have {grasp.dim} numbers")
    return (np.array([e.position for e in req.environment], float),
            np.array([e.normal for e in req.environment], float))


_BODY = {"mass": "body.mass", "density": "body.density", "inertia": "body.inertia",
         "center_of_mass": "body.center_of_mass"}


def rigid_body(req: S.ForcesRequest, meshes: MeshSource | None) -> tuple[RigidBody, bool]:
    """The RigidBody of ``req.body`` (from the mesh when there is one) and whether its
    mass properties are approximate (a mesh that is not closed)."""
    b = req.body
    where = "body.inertia" if b.inertia is not None else "body"
    if req.mesh_id is not None:
        lm = meshes.get(req.mesh_id)
        with request_fields(where, _BODY):
            return mesh_body(lm, mass=b.mass, density=b.density, inertia=b.inertia,
                             center_of_mass=b.center_of_mass)
    if b.density is not None:
        raise InvalidInput("body.density", "needs_mesh", "density needs a mesh_id (for the volume); "
                           "give mass and inertia instead")
    if b.inertia is None:
        raise InvalidInput("body.inertia", "required", "required without a mesh_id")
    com = np.zeros(3) if b.center_of_mass is None else b.center_of_mass
    with request_fields(where, _BODY):
        return RigidBody(b.mass, b.inertia, com), False


_STATE = ("linear_acceleration", "angular_velocity", "angular_acceleration", "gravity")


def motion_states(req: S.ForcesRequest) -> tuple[MotionState, str]:
    """All motion states of the request (``motion``, or each of ``trajectory``) as one
    batched MotionState, and the field they came from."""
    name = "motion" if req.motion is not None else "trajectory"
    specs = [req.motion] if req.motion is not None else req.trajectory
    R = np.array([np.eye(3) if st.rotation is None else
                  rotation(st.rotation, f"{name if name == 'motion' else f'trajectory[{i}]'}.rotation")
                  for i, st in enumerate(specs)])
    return MotionState(R, *(np.array([getattr(st, f) for st in specs], float) for f in _STATE)), name
