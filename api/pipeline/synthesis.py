"""The inputs of synthesis and ranking: the Monte Carlo perturbation, the parallel-jaw
gripper and the candidates to rank (contact sets or jaw poses)."""

from __future__ import annotations

import numpy as np

from graspq.errors import InvalidInput
from graspq.meshes.distinct import Separation
from graspq.meshes.gripper import ParallelJawGripper
from graspq.meshes.parallel_jaw import JawGrasps
from graspq.meshes.mass import rigid_body
from graspq.meshes.metrics import Task
from graspq.meshes.ranking import DEFAULT_DENSITY
from graspq.meshes.robust import Perturbation

from .. import schemas as S
from .core_fields import request_fields
from .poses import pose_matrix


def task(req, lm):
    """The task of a rank or synthesis request on the loaded mesh ``lm``: the object's mass
    (``mass``, or ``density`` times the volume, by default water's), its centre of mass
    and ``gravity``."""
    mass, density = req.mass, req.density
    if mass is None and density is None:
        density = DEFAULT_DENSITY
    with request_fields("mass"):
        body, _ = rigid_body(lm, mass=mass, density=density)
        return Task(body.mass, tuple(body.center_of_mass), gravity=tuple(req.gravity))


def perturbation(spec: S.RobustSpec | None) -> Perturbation | None:
    """The robust-quality perturbation of the request's ``robust`` (its errors are ``robust.*``)."""
    if spec is None:
        return None
    with request_fields("robust", prefix="robust"):
        return Perturbation(samples=spec.samples, position_sigma=spec.position_sigma,
                            normal_sigma=spec.normal_sigma, friction_sigma=spec.friction_sigma,
                            pose_translation_sigma=spec.pose_translation_sigma,
                            pose_rotation_sigma=spec.pose_rotation_sigma,
                            object_translation_sigma=spec.object_translation_sigma,
                            object_rotation_sigma=spec.object_rotation_sigma)


DEFAULT_GRIPPER = S.ParallelJawSpec(type="parallel_jaw")


def gripper(spec: S.ParallelJawSpec | None) -> ParallelJawGripper:
    """The gripper of the request's ``gripper`` (None: the Franka Hand): its preset with
    the fields given, or the custom box model (errors ``gripper.*``).

    >>> gripper(S.ParallelJawSpec(type="parallel_jaw", preset="robotiq_2f85", grip_force=50)).grip_force
    50.0
    """
    spec = spec or DEFAULT_GRIPPER
    given = {k: v for k, v in spec.model_dump(exclude={"type", "preset"}).items() if v is not None}
    with request_fields("gripper", prefix="gripper"):
        if spec.preset == "custom":
            return ParallelJawGripper.custom(**given)
        return ParallelJawGripper.preset(spec.preset, **given)


def grasp_center_poses(T: np.ndarray, g: ParallelJawGripper, pose_frame: str) -> np.ndarray:
    """Poses (N, 4, 4) read in ``pose_frame`` as grasp-centre poses (T_grasp = T_hand @ hand_from_grasp)."""
    return g.grasp_from_hand_poses(T) if pose_frame == "hand" else np.asarray(T, float)


def framed_poses(T: np.ndarray, g: ParallelJawGripper, pose_frame: str) -> np.ndarray:
    """Grasp-centre poses (N, 4, 4) written in ``pose_frame`` (T_hand = T_grasp @ inv(hand_from_grasp))."""
    return g.hand_from_grasp_poses(T) if pose_frame == "hand" else np.asarray(T, float)


def rank_candidates(req: S.RankRequest, g: ParallelJawGripper | None = None) -> tuple[np.ndarray, np.ndarray] | JawGrasps:
    """The grasps to rank: contact sets as positions and unit normals (N, k, 3), or jaw
    poses as :class:`JawGrasps` (read in the request's ``pose_frame`` with the gripper
    ``g``, default the request's). All grasps are of one kind and contact sets of one size."""
    kinds = {type(g) for g in req.grasps}
    if len(kinds) != 1:
        raise InvalidInput("grasps", "mixed", "give either contact sets or poses, not both")
    if kinds == {S.RankContacts}:
        k = len(req.grasps[0].contacts)
        for i, g in enumerate(req.grasps):
            if len(g.contacts) != k:
                raise InvalidInput(f"grasps[{i}].contacts", "count", f"every contact set needs {k} contacts")
            for j, c in enumerate(g.contacts):
                if len(c.position) != 3 or len(c.normal) != 3:
                    raise InvalidInput(f"grasps[{i}].contacts[{j}]", "dimension", "needs 3-D position and normal")
        P = np.array([[c.position for c in g.contacts] for g in req.grasps], float)
        N = np.array([[c.normal for c in g.contacts] for g in req.grasps], float)
        return P, N / np.linalg.norm(N, axis=-1, keepdims=True)
    T = np.array([pose_matrix(p, f"grasps[{i}]") for i, p in enumerate(req.grasps)])
    T = grasp_center_poses(T, g or gripper(req.gripper), req.pose_frame)
    return JawGrasps(T[:, :3, 3].copy(), T[:, :3, 0].copy(),
                     np.array([p.opening for p in req.grasps], float), T[:, :3, 2].copy())


def separation(spec: S.SeparationSpec) -> Separation:
    """The non-maximum suppression of the request's ``separation``."""
    with request_fields("separation", prefix="separation"):
        return Separation(spec.distance, spec.approach_angle)
