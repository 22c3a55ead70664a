"""Parallel-jaw grasps and a simple gripper: poses, jaw contacts, collision checks.

Gripper frame (the grasp frame): origin at the grasp centre, midway between the
jaws; x the closing axis; z the approach direction (from the palm towards the
object); y = z x x. The pose of a grasp is the 4x4 transform from this frame to the
object frame, also given as position plus quaternion (x, y, z, w).

Default geometry: a hand shaped like the Franka Emika Panda's, approximated by boxes.
The figures are approximate and can be configured:
- maximum opening 80 mm;
- fingers 20 mm thick (along x), 20 mm wide (along y) and 54 mm long (along z), reaching
  10 mm beyond the grasp centre;
- palm 204 x 63 x 60 mm (x, y, z) behind the fingers.

Jaw contacts are soft fingers with torsional friction from a circular pad of radius a
under uniform pressure: |tau_n| <= (2/3) mu a f_n, so gamma = 2 mu a / 3 (default
a = 5 mm).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from graspq.errors import InvalidInput
from graspq.solvers.kinematics import rigid
from graspq.solvers.rotations import quaternion_from_matrix


@dataclass(frozen=True)
class ParallelJawGripper:
    max_opening: float = 0.08
    finger_thickness: float = 0.02
    finger_width: float = 0.02
    finger_length: float = 0.054
    tip_depth: float = 0.01
    palm_width: float = 0.204
    palm_depth: float = 0.063
    palm_height: float = 0.06
    pad_radius: float = 0.005

    def __post_init__(self):
        for name, value in self.__dict__.items():
            if not (np.isfinite(value) and value > 0):
                raise InvalidInput(name, "out_of_range", "must be a positive length in metres", value=float(value))
        if self.palm_width < self.max_opening + 2 * self.finger_thickness:
            raise InvalidInput("palm_width", "out_of_range", "must span both fingers at the maximum opening",
                               minimum=self.max_opening + 2 * self.finger_thickness)

    def torsional_friction(self, mu) -> np.ndarray:
        """gamma = 2 mu a / 3: the torsion limit of a uniformly loaded disc pad of radius a."""
        return 2.0 * np.asarray(mu, float) * self.pad_radius / 3.0

    def boxes(self, opening: float) -> list[tuple[np.ndarray, np.ndarray]]:
        """(extents, 4x4 transform in the gripper frame) of the two fingers and the palm."""
        z_tip = self.tip_depth
        z_mid = z_tip - self.finger_length / 2
        out = []
        for side in (-1.0, 1.0):
            T = np.eye(4)
            T[:3, 3] = [side * (opening / 2 + self.finger_thickness / 2), 0.0, z_mid]
            out.append((np.array([self.finger_thickness, self.finger_width, self.finger_length]), T))
        T = np.eye(4)
        T[:3, 3] = [0.0, 0.0, z_tip - self.finger_length - self.palm_height / 2]
        out.append((np.array([self.palm_width, self.palm_depth, self.palm_height]), T))
        return out

    def meshes(self, opening: float) -> list[trimesh.Trimesh]:
        return [trimesh.creation.box(extents=e, transform=T) for e, T in self.boxes(opening)]


def grasp_frame(axis: np.ndarray, approach: np.ndarray) -> np.ndarray:
    """Rotation [x y z] of the gripper frame from a closing axis and an approach direction.

    The approach is made orthogonal to the axis. Shapes: ``(..., 3), (..., 3) -> (..., 3, 3)``.
    """
    x = np.asarray(axis, float)
    x = x / np.linalg.norm(x, axis=-1, keepdims=True)
    z = np.asarray(approach, float)
    z = z - np.sum(z * x, axis=-1, keepdims=True) * x
    nz = np.linalg.norm(z, axis=-1, keepdims=True)
    if np.any(nz < 1e-9):
        raise InvalidInput("approach", "parallel_to_axis", "approach direction must not be parallel to the closing axis")
    z = z / nz
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=-1)


def pose_matrix(center: np.ndarray, axis: np.ndarray, approach: np.ndarray) -> np.ndarray:
    """4x4 transforms from the gripper frame to the object frame. Shape ``(..., 4, 4)``."""
    return rigid(grasp_frame(axis, approach), center)


# batch/jobs.py and the tests name the conversion after its output
quaternion_xyzw = quaternion_from_matrix


class CollisionChecker:
    """Gripper-object collision by FCL: the object as a bounding-volume hierarchy of its
    triangles (built once), the gripper as exact box primitives."""

    def __init__(self, mesh: trimesh.Trimesh, gripper: ParallelJawGripper):
        import fcl

        self._fcl = fcl
        self.gripper = gripper
        bvh = trimesh.collision.mesh_to_BVH(mesh)
        self.object = fcl.CollisionObject(bvh, fcl.Transform())

    def collides(self, poses: np.ndarray, openings: np.ndarray) -> np.ndarray:
        """True where the gripper at pose (4x4, object frame), jaws at ``opening``, touches
        the object. Shapes: ``(N, 4, 4), (N,) -> (N,)``."""
        fcl = self._fcl
        poses = np.asarray(poses, float).reshape(-1, 4, 4)
        openings = np.broadcast_to(np.asarray(openings, float), (len(poses),))
        hit = np.zeros(len(poses), bool)
        request = fcl.CollisionRequest()
        for i, (T, w) in enumerate(zip(poses, openings)):
            for extents, B in self.gripper.boxes(float(w)):
                M = T @ B
                box = fcl.CollisionObject(fcl.Box(*extents), fcl.Transform(M[:3, :3], M[:3, 3]))
                if fcl.collide(self.object, box, request, fcl.CollisionResult()) > 0:
                    hit[i] = True
                    break
        return hit
