"""Request and response models of the viewer's endpoints: mesh geometry, gripper boxes,
and the wrench-space plot (same conventions as :mod:`api.schemas`)."""

from __future__ import annotations

from pydantic import BaseModel, Field

from .schemas import ParallelJawSpec
from .schemas_grasp import GraspRequest, Strict


class MeshGeometry(BaseModel):
    """The stored mesh as loaded (after its repairs), in metres, object frame."""

    mesh_id: str = Field(description="Content hash of the mesh (64 hex digits).",
                         examples=["3f" * 32])
    vertices: list[list[float]] = Field(description="Vertex positions [x, y, z], metres, object frame.",
                                        examples=[[[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0]]])
    faces: list[list[int]] = Field(description=(
        "Triangles as three 0-based vertex indices, counter-clockwise seen from outside "
        "(outward surface normals)."), examples=[[[0, 1, 2]]])
    center_of_mass: list[float] = Field(description="Centre of mass (uniform density), metres.",
                                        examples=[[0.0, 0.0, 0.0]])
    characteristic_length: float = Field(description=(
        "Largest centre-of-mass-to-vertex distance, metres (the default torque scale rho)."),
        examples=[0.1])
    bounds: list[list[float]] = Field(description="Axis-aligned bounds [[xmin, ymin, zmin], [xmax, ymax, zmax]], metres.",
                                      examples=[[[0.0, 0.0, 0.0], [0.1, 0.1, 0.1]]])


class GripperBoxesRequest(Strict):
    gripper: ParallelJawSpec = Field(description=(
        "The parallel-jaw gripper's geometry, as in /v1/grasps/synthesize (omitted lengths take "
        "their defaults)."), examples=[{"type": "parallel_jaw"}])
    opening: float = Field(description="Jaw opening, metres (0 < opening <= max_opening).", gt=0, le=2,
                           examples=[0.05])


class GripperBox(BaseModel):
    name: str = Field(description="left_finger, right_finger or palm.", examples=["palm"])
    extents: list[float] = Field(description="Box side lengths along the gripper frame's x, y, z, metres.",
                                 examples=[[0.204, 0.063, 0.06]])
    transform: list[list[float]] = Field(description=(
        "4x4 transform from the box's centred frame to the gripper frame (metres). The gripper "
        "frame: origin at the grasp centre, x the closing axis, z the approach direction; a "
        "grasp's pose.matrix maps it to the object frame."),
        examples=[[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, -0.104], [0, 0, 0, 1]]])


class GripperBoxesResponse(BaseModel):
    boxes: list[GripperBox] = Field(description="The gripper's boxes at this opening.")
    opening: float = Field(description="Jaw opening used, metres.", examples=[0.05])
    max_opening: float = Field(description="The gripper's maximum opening, metres.", examples=[0.08])
    pad_radius: float = Field(description="Finger pad radius a, metres (gamma = 2 mu a / 3).",
                              examples=[0.005])


class PlotRequest(GraspRequest):
    """A grasp, with the same fields as /v1/quality (without `metrics`)."""
