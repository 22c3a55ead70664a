"""The contact and the grasp fields that every analysis request shares (the OpenAPI schema).

Conventions (docs/conventions.md): SI units (m, N, N m); contact normals point INTO
the object; quality measures use torques about ``center`` divided by ``torque_scale``
(rho, metres). Defaults and bounds come from :mod:`graspq.limits`.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, Optional

from pydantic import BaseModel, ConfigDict, Field, field_validator

from graspq.errors import InvalidInput
from graspq.limits import DEFAULTS, LIMITS
from graspq.meshes.identity import MESH_ID_PATTERN

from .schemas_json import strict_json_numbers

UNIT_TOL = DEFAULTS.unit_tolerance

#: a number (or an optional one); like every number of a :class:`Strict` model it refuses
#: JSON true/false and strings (:mod:`api.schemas_json`)
Number = float
OptionalNumber = Optional[float]
Vec = list[float]
MAX_COORD = 1e7  # metres: positions farther from the origin are refused (a sanity bound)
Coord = Annotated[float, Field(ge=-MAX_COORD, le=MAX_COORD)]
Point = list[Coord]
ContactModelName = Literal["frictionless", "hard", "soft"]
MeshId = Annotated[str, Field(pattern=MESH_ID_PATTERN, description=(
    "Id of an uploaded mesh: 64 lowercase hex digits (SHA-256 of the bytes and load options)."),
    examples=["3f" * 32])]


def unit_length(norm: float, name: str, field: str = "") -> None:
    """Refuse a length farther than UNIT_TOL from 1: an InvalidInput naming ``field``
    (relative to the validator's own place), with the length found as data."""
    if not abs(norm - 1.0) <= UNIT_TOL:
        found = {"length": norm} if math.isfinite(norm) else {}  # details are JSON: no infinity
        raise InvalidInput(field, "not_unit", f"{name} has length {norm:.6g} (off by {abs(norm - 1.0):.3g}); it "
                           f"must be a unit vector: length 1 within {UNIT_TOL:g}, then it is normalised",
                           **found, tolerance=UNIT_TOL)


def unit_vector(v: Vec, name: str) -> Vec:
    """``v`` normalised when its length is 1 within UNIT_TOL (a direction typed or stored
    with 3 or 4 digits); else an InvalidInput that says the length found.

    >>> unit_vector([0.5, -0.866, 0.0], "normal")[1]
    -0.8660190526287391
    """
    norm = math.hypot(*v)
    unit_length(norm, name)
    return [x / norm for x in v]


class Strict(BaseModel):
    """A request model: unknown fields are refused, and numbers and booleans take JSON's
    types only (:mod:`api.schemas_json`: ``true`` is not 1, ``"0.5"`` is not a number)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    @classmethod
    def __get_pydantic_core_schema__(cls, source, handler):
        return strict_json_numbers(handler(source))


class Contact(Strict):
    """One contact. Position in the object frame [m]; unit normal pointing INTO the object."""

    position: Point = Field(min_length=2, max_length=3, description=(
        "Contact point in the object frame, metres: [x, y, z] (or [x, y] when dimension = 2); "
        f"each coordinate within +-{MAX_COORD:g} m."),
        examples=[[0.05, 0.0, 0.0]])
    normal: Vec = Field(min_length=2, max_length=3, description=(
        "Unit contact normal pointing INTO the object (minus the outward surface normal); "
        f"its length must be 1 within {UNIT_TOL:g} (it is then normalised; responses echo the "
        "normalised vector). Dimensionless."),
        examples=[[-1.0, 0.0, 0.0]])
    friction: float | None = Field(None, **LIMITS.bounds("friction"), description=(
        "Coulomb friction coefficient mu (dimensionless); default: the request's `friction`."),
        examples=[0.5])
    torsional_friction: float | None = Field(None, **LIMITS.bounds("torsional_friction"), description=(
        "Torsional friction gamma of a soft finger, metres: |tau_n| <= gamma f_n. "
        "Required (> 0) for model `soft`."), examples=[0.002])
    model: ContactModelName | None = Field(None, description=(
        "Contact model: frictionless (f_n), hard (point contact with friction: f_t1, f_t2, f_n) "
        "or soft (soft finger: adds tau_n). Default: the request's `contact_model`."),
        examples=["hard"])
    tangent: Vec | None = Field(None, min_length=2, max_length=3, description=(
        "Optional direction for the contact frame's first tangent t1 (projected onto the "
        "tangent plane and normalised; in the plane only its sign matters)."),
        examples=[[0.0, 1.0, 0.0]])

    @field_validator("normal")
    @classmethod
    def _unit(cls, v: Vec) -> Vec:
        if math.sqrt(sum(x * x for x in v)) == 0.0:
            raise ValueError("normal is the zero vector; it must be a unit vector pointing into the object")
        return unit_vector(v, "normal")


class GraspRequest(Strict):
    """The fields every analysis endpoint shares."""

    contacts: list[Contact] = Field(min_length=1, description=(
        "The contacts (at most the server's `max_contacts`, 64 by default)."),
        examples=[[{"position": [0.05, 0, 0], "normal": [-1, 0, 0]},
                   {"position": [-0.05, 0, 0], "normal": [1, 0, 0]},
                   {"position": [0, 0.05, 0.01], "normal": [0, -1, 0]},
                   {"position": [0, -0.05, -0.01], "normal": [0, 1, 0]}]])
    friction: float = Field(DEFAULTS.friction, **LIMITS.bounds("friction"),
                            description="Default friction coefficient mu (dimensionless).", examples=[0.5])
    torsional_friction: float = Field(DEFAULTS.torsional_friction, **LIMITS.bounds("torsional_friction"), description=(
        "Default torsional friction gamma of soft fingers, metres."), examples=[0.0])
    contact_model: ContactModelName = Field(DEFAULTS.contact_model, description="Default contact model.",
                                            examples=["hard"])
    cone_edges: int = Field(DEFAULTS.cone_edges, **LIMITS.bounds("cone_edges"), description=(
        "Edges m of the inscribed friction pyramid used by the linearised measures."), examples=[8])
    center: Point | None = Field(None, min_length=2, max_length=3, description=(
        "Reference point c for torques, metres, object frame (each coordinate within "
        f"+-{MAX_COORD:g} m). Default: the mesh's centre of mass with `mesh_id`, else the origin."),
        examples=[[0.0, 0.0, 0.0]])
    torque_scale: float | None = Field(None, ge=1e-6, le=1e6, description=(
        "Torque scale rho, metres (1e-6 to 1e6): torques about c are divided by rho. Default: the mesh's "
        "characteristic length (largest centre-of-mass-to-vertex distance) with `mesh_id`, "
        "else 1."), examples=[0.0866])
    mesh_id: MeshId | None = Field(None, description=(
        "Optional uploaded mesh: supplies the default center (centre of mass) and torque_scale, "
        "and the surface for `snap`."))
    snap: bool = Field(False, description=(
        "With mesh_id: move each contact to the closest surface point and replace its normal "
        "by the inward surface normal there."))
    dimension: Literal[2, 3] | None = Field(None, description=(
        "3 for spatial grasps, 2 for planar ones (wrenches [fx, fy, tz]). Default: the length "
        "of the first contact's position."), examples=[3])
