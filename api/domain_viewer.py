"""Domain functions behind the viewer's data endpoints: a stored mesh's geometry and a
parallel-jaw gripper's boxes (plain data in, plain data out, no HTTP)."""

from __future__ import annotations

from graspq.errors import InvalidInput

from . import pipeline as P
from .mesh_source import MeshSource
from .output import plain
from .schemas_viewer import GripperBoxesRequest

BOX_NAMES = ("left_finger", "right_finger", "palm")


def mesh_geometry(meshes: MeshSource, mesh_id: str) -> dict:
    """Vertices (m) and triangles of a stored mesh as loaded and repaired: the same
    geometry that synthesis and snapping use."""
    lm = meshes.get(mesh_id)
    out = plain({"mesh_id": mesh_id, "center_of_mass": lm.center_of_mass,
                  "characteristic_length": lm.characteristic_length, "bounds": lm.bounds})
    # plain lists straight from numpy (finite by construction of the loader)
    out["vertices"] = lm.mesh.vertices.astype(float).tolist()
    out["faces"] = lm.mesh.faces.astype(int).tolist()
    return out


def gripper_boxes(req: GripperBoxesRequest) -> dict:
    """The boxes of meshes/gripper.py's ParallelJawGripper at one opening, in the gripper frame."""
    gripper = P.gripper(req.gripper)
    if req.opening > gripper.max_opening:
        raise InvalidInput("opening", "too_wide",
                          f"must be at most the gripper's max_opening ({gripper.max_opening:g} m)")
    boxes = [{"name": name, "extents": e, "transform": T}
             for name, (e, T) in zip(BOX_NAMES, gripper.boxes(req.opening))]
    return plain({"boxes": boxes, "opening": req.opening, "max_opening": gripper.max_opening,
                  "pad_radius": gripper.pad_radius})
