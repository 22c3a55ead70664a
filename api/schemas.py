"""Request and response models of the REST API v1 (they are the OpenAPI schema).

Conventions (docs/conventions.md): SI units (m, N, N m); contact normals point INTO
the object; a wrench is [force; torque] ([fx, fy, fz, tx, ty, tz] in 3-D, [fx, fy, tz]
in the plane); quality measures use torques about ``center`` divided by
``torque_scale`` (rho, metres), contact forces are in SI.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from graspq.errors import InvalidInput
from graspq.meshes.identity import MESH_ID_PATTERN

UNIT_TOL = 1e-6

Vec = list[float]
MAX_COORD = 1e7  # metres: positions farther from the origin are refused (a sanity bound)
Coord = Annotated[float, Field(ge=-MAX_COORD, le=MAX_COORD)]
Point = list[Coord]
ContactModelName = Literal["frictionless", "hard", "soft"]
QUALITY_METRICS = ("force_closure", "force_closure_linearized", "form_closure", "epsilon_l1",
                   "epsilon_linf", "signed_epsilon_l1", "volume_l1", "delta_l1",
                   "epsilon_force", "epsilon_torque", "worst_wrench", "sigma_min", "isotropy",
                   "ellipsoid_volume", "exact_cone_epsilon")
QualityMetric = Literal[QUALITY_METRICS]  # type: ignore[valid-type]
SYNTHESIS_QUALITY_METRICS = ("epsilon_l1", "force_closure")
MeshId = Annotated[str, Field(pattern=MESH_ID_PATTERN, description=(
    "Id of an uploaded mesh: 64 lowercase hex digits (SHA-256 of the bytes and load options)."),
    examples=["3f" * 32])]


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class Contact(Strict):
    """One contact. Position in the object frame [m]; unit normal pointing INTO the object."""

    position: Point = Field(min_length=2, max_length=3, description=(
        "Contact point in the object frame, metres: [x, y, z] (or [x, y] when dimension = 2); "
        f"each coordinate within +-{MAX_COORD:g} m."),
        examples=[[0.05, 0.0, 0.0]])
    normal: Vec = Field(min_length=2, max_length=3, description=(
        "Unit contact normal pointing INTO the object (minus the outward surface normal); "
        f"its length must be 1 within {UNIT_TOL:g}. Dimensionless."),
        examples=[[-1.0, 0.0, 0.0]])
    friction: float | None = Field(None, ge=0, le=100, description=(
        "Coulomb friction coefficient mu (dimensionless); default: the request's `friction`."),
        examples=[0.5])
    torsional_friction: float | None = Field(None, ge=0, le=10, description=(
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
        norm = math.sqrt(sum(x * x for x in v))
        if norm == 0.0:
            raise ValueError("normal is the zero vector; it must be a unit vector pointing into the object")
        if abs(norm - 1.0) > UNIT_TOL:
            raise ValueError(f"normal has length {norm:.6g}; it must be a unit vector (length 1)")
        return v


class GraspRequest(Strict):
    """The fields every analysis endpoint shares."""

    contacts: list[Contact] = Field(min_length=1, description=(
        "The contacts (at most the server's `max_contacts`, 64 by default)."),
        examples=[[{"position": [0.05, 0, 0], "normal": [-1, 0, 0]},
                   {"position": [-0.05, 0, 0], "normal": [1, 0, 0]},
                   {"position": [0, 0.05, 0.01], "normal": [0, -1, 0]},
                   {"position": [0, -0.05, -0.01], "normal": [0, 1, 0]}]])
    friction: float = Field(0.5, ge=0, le=100, description="Default friction coefficient mu (dimensionless).",
                            examples=[0.5])
    torsional_friction: float = Field(0.0, ge=0, le=10, description=(
        "Default torsional friction gamma of soft fingers, metres."), examples=[0.0])
    contact_model: ContactModelName = Field("hard", description="Default contact model.",
                                            examples=["hard"])
    cone_edges: int = Field(8, ge=3, le=256, description=(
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


class GraspMapRequest(GraspRequest):
    primitive_wrenches: bool = Field(False, description=(
        "Also return the primitive wrenches of the linearised cones (scaled coordinates)."))


class GraspMapResponse(BaseModel):
    grasp_map: list[list[float]] = Field(description=(
        "G as rows (wrench_dim x force coordinates); torque rows divided by rho."))
    rank: int = Field(description="Numerical rank of G.")
    wrench_dim: int = Field(description="6 in 3-D, 3 in the plane.")
    force_coordinates: list[int] = Field(description="Width of each contact's wrench basis B_c.")
    primitive_wrenches: list[list[float]] | None = Field(None, description=(
        "Primitive wrenches, one per row, [force; torque / rho]."))
    center: list[float] = Field(description="Torque reference point used, metres.")
    torque_scale: float = Field(description="Torque scale used, metres.")
    contacts: list[Contact] | None = Field(None, description="The contacts after snapping (snap: true).")
    timings_ms: dict[str, float] = Field(description="Computation time per part, milliseconds.")


class QualityRequest(GraspRequest):
    metrics: list[QualityMetric] | None = Field(None, description=(
        "Which measures to compute (default: all). " + ", ".join(QUALITY_METRICS) + "."),
        examples=[["force_closure", "epsilon_l1"]])


class Closure(BaseModel):
    closed: bool = Field(description="Whether the grasp is closed.")
    margin: float | None = Field(None, description="Closure margin (LP or SOCP optimum; see conventions).")
    rank: int = Field(description="Rank of the grasp (or frictionless) map.")
    certificate: list[float] | None = Field(None, description=(
        "When not closed: a unit wrench (scaled coordinates) no admissible contact forces can balance."))
    status: str = Field("optimal", description=(
        "The solver's status: optimal, or time_limit / numerical_failure when it did not finish "
        "(then `closed` is false and `margin` null: undecided, not a proof)."), examples=["optimal"])


class Interval(BaseModel):
    lower: float | None = Field(None, description="epsilon_l1 with the inscribed pyramid (lower bound).")
    upper: float | None = Field(None, description="epsilon_l1 with the circumscribed pyramid (upper bound).")
    cone_edges: int | None = Field(None, description="Pyramid edges at which the bracket stopped.")
    converged: bool | None = Field(None, description="Relative gap at most 1%.")


class QualityMeasures(BaseModel):
    """The measures of POST /v1/quality; only those asked for are present."""
    force_closure: Closure | None = Field(None, description="Exact-cone force closure (SOCP).")
    force_closure_linearized: Closure | None = Field(None, description="Linearised force closure (LP).")
    form_closure: Closure | None = Field(None, description="Form closure (frictionless).")
    epsilon_l1: float | None = Field(None, description="Ferrari-Canny epsilon (L1 GWS), scaled units per unit total normal force.")
    epsilon_linf: float | None = Field(None, description="epsilon of the L-infinity GWS, per unit largest normal force.")
    signed_epsilon_l1: float | None = Field(None, description="epsilon_l1 if closed, else minus the distance from the origin to the GWS.")
    volume_l1: float | None = Field(None, description="Volume of the L1 grasp wrench space (scaled units^D).")
    delta_l1: float | None = Field(None, description="Radius of the D-ball with the GWS volume.")
    epsilon_force: float | None = Field(None, description="epsilon of the GWS projected onto force space.")
    epsilon_torque: float | None = Field(None, description="epsilon of the GWS projected onto (scaled) torque space.")
    worst_wrench: list[float] | None = Field(None, description="Unit outward normal of the nearest GWS facet.")
    sigma_min: float | None = Field(None, description="Smallest singular value of G.")
    isotropy: float | None = Field(None, description="sigma_min / sigma_max of G.")
    ellipsoid_volume: float | None = Field(None, description="sqrt(det(G G^T)).")
    exact_cone_epsilon: Interval | None = Field(None, description="Bracket of the exact-cone epsilon_l1.")


class QualityResponse(QualityMeasures):
    wrench_dim: int = Field(description="6 in 3-D, 3 in the plane.")
    cone_edges: int = Field(description="Pyramid edges m used.")
    center: list[float] = Field(description="Torque reference point used, metres.")
    torque_scale: float = Field(description="Torque scale rho used, metres.")
    contacts: list[Contact] | None = Field(None, description="The contacts after snapping (snap: true).")
    timings_ms: dict[str, float] = Field(description="Computation time per measure and in total, milliseconds.")


Objective = Literal["min_normal_sum", "min_max_normal", "max_margin", "min_norm"]


class BodySpec(Strict):
    """Mass properties of the moving object (uniform density when taken from the mesh)."""

    mass: float | None = Field(None, gt=0, le=1e6, description=(
        "Mass, kg. Give exactly one of mass or density."), examples=[0.895])
    density: float | None = Field(None, gt=0, le=1e6, description=(
        "Uniform density, kg/m^3 (needs mesh_id: mass = density x mesh volume)."), examples=[1000.0])
    inertia: list[Vec] | None = Field(None, min_length=3, max_length=3, description=(
        "3x3 inertia tensor about the centre of mass in the object frame, kg m^2. Default: the "
        "mesh's, for the given mass or density; required without mesh_id."),
        examples=[[[1e-3, 0, 0], [0, 1e-3, 0], [0, 0, 1e-3]]])
    center_of_mass: Vec | None = Field(None, min_length=3, max_length=3, description=(
        "Centre of mass in the object frame, m. Default: the mesh's, else the origin."),
        examples=[[0.0, 0.0, 0.0]])


class MotionStateSpec(Strict):
    """One instant of the object's motion. Vectors in the world frame, SI."""

    rotation: list[Vec] | None = Field(None, min_length=3, max_length=4, description=(
        "Object orientation: 3x3 rotation or 4x4 pose (object to world; the translation does "
        "not enter). Default: identity (world axes = object axes)."),
        examples=[[[1, 0, 0], [0, 1, 0], [0, 0, 1]]])
    linear_acceleration: Vec = Field([0.0, 0.0, 0.0], min_length=3, max_length=3, description=(
        "Acceleration of the centre of mass, m/s^2, world frame."), examples=[[3.0, 0.0, 0.0]])
    angular_velocity: Vec = Field([0.0, 0.0, 0.0], min_length=3, max_length=3, description=(
        "Angular velocity omega, rad/s, world frame."), examples=[[0.0, 0.0, 0.0]])
    angular_acceleration: Vec = Field([0.0, 0.0, 0.0], min_length=3, max_length=3, description=(
        "Angular acceleration, rad/s^2, world frame."), examples=[[0.0, 0.0, 0.0]])
    gravity: Vec = Field([0.0, 0.0, -9.81], min_length=3, max_length=3, description=(
        "Gravity vector, m/s^2, world frame."), examples=[[0.0, 0.0, -9.81]])


class EnvironmentContact(Strict):
    """A frictionless contact with the environment (a table, a wall): it only pushes."""

    position: Vec = Field(min_length=2, max_length=3, description=(
        "Contact point in the object frame, metres."), examples=[[0.0, 0.0, -0.05]])
    normal: Vec = Field(min_length=2, max_length=3, description=(
        "Unit normal pointing INTO the object (for a table under the object: up). Dimensionless."),
        examples=[[0.0, 0.0, 1.0]])

    _unit = field_validator("normal")(Contact._unit.__func__)


class MaxAccelerationSpec(Strict):
    """Ask for the largest extra acceleration the grasp sustains along a direction."""

    direction: Vec = Field(min_length=3, max_length=6, description=(
        "World-frame direction of the linear acceleration (3 numbers, normalised), or [linear "
        "m/s^2; angular rad/s^2] per unit of the answer (6 numbers, used as given)."),
        examples=[[1.0, 0.0, 0.0]])
    max_normal_force: float | None = Field(None, gt=0, description=(
        "Bound on every finger's normal force, N. Default: the request's max_normal_force."),
        examples=[70.0])

    @field_validator("direction")
    @classmethod
    def _length(cls, v: Vec) -> Vec:
        if len(v) not in (3, 6):
            raise ValueError("direction must have 3 or 6 numbers")
        if not any(v):
            raise ValueError("direction must not be the zero vector")
        return v


HAND_LENGTH_MAX = 1e3  # m: bound on joint points and rigid-motion translations
HAND_VALUE_MAX = 1e6  # bound on joint values (rad, m) and Jacobian entries
HAND_JOINTS_MAX = 256  # bound on the total number of joints of a hand (columns of J_h)


def _bounded(values, bound: float, what: str):
    flat = [x for row in values for x in (row if isinstance(row, list) else [row])]
    if any(abs(x) > bound for x in flat):
        raise ValueError(f"{what} must be at most {bound:g} in absolute value")
    return values


class JointSpec(Strict):
    """One finger joint at the finger's reference configuration (all joint angles 0), palm frame."""

    type: Literal["revolute", "prismatic"] = Field("revolute", description=(
        "revolute (angle in rad about `axis` through `point`) or prismatic (slide in m along `axis`)."),
        examples=["revolute"])
    axis: Vec = Field(min_length=3, max_length=3, description=(
        f"Unit joint axis in the palm frame (length 1 within {UNIT_TOL:g}). Dimensionless."),
        examples=[[0.0, 0.0, 1.0]])
    point: Vec | None = Field(None, min_length=3, max_length=3, description=(
        "A point on a revolute joint's axis, palm frame, metres (required for revolute)."),
        examples=[[0.06, 0.0, 0.0]])

    @field_validator("axis")
    @classmethod
    def _unit_axis(cls, v: Vec) -> Vec:
        norm = math.sqrt(sum(x * x for x in v))
        if abs(norm - 1.0) > UNIT_TOL:
            raise ValueError(f"axis has length {norm:.6g}; it must be a unit vector (length 1)")
        return v

    @field_validator("point")
    @classmethod
    def _point_range(cls, v):
        return v if v is None else _bounded(v, HAND_LENGTH_MAX, "point coordinates (m)")

    @model_validator(mode="after")
    def _point(self):
        if self.type == "revolute" and self.point is None:
            raise InvalidInput("point", "required", "required for a revolute joint")
        return self


class FingerSpec(Strict):
    """A finger: a serial chain (joint twists and angles, product of exponentials) or its
    spatial Jacobian at the current configuration, in the palm frame."""

    joints: list[JointSpec] | None = Field(None, min_length=1, max_length=32, description=(
        "Joints from the palm outwards, at joint angles 0. Give exactly one of joints or jacobian."),
        examples=[[{"type": "revolute", "axis": [0, 0, 1], "point": [0.06, 0, 0]}]])
    joint_angles: list[float] | None = Field(None, description=(
        "Current joint values, rad (revolute) or m (prismatic), one per joint; default all 0."),
        examples=[[0.1]])
    tip: list[Vec] | None = Field(None, min_length=4, max_length=4, description=(
        "Optional fingertip frame g_st(0) at joint angles 0 (4x4, palm frame, m): the answer then "
        "reports the fingertip's current position by the product of exponentials."),
        examples=[[[1, 0, 0, 0.03], [0, 1, 0, 0], [0, 0, 1, 0.05], [0, 0, 0, 1]]])
    jacobian: list[Vec] | None = Field(None, min_length=6, max_length=6, description=(
        "Instead of joints: the spatial Jacobian J^s (6 rows [v; w] by n joint columns) in the palm "
        "frame at the current configuration; units m/s and rad/s per unit joint rate."),
        examples=[[[0.0], [0.0], [1.0], [0.0], [0.0], [0.0]]])

    @field_validator("joint_angles", "jacobian")
    @classmethod
    def _value_range(cls, v):
        return v if v is None else _bounded(v, HAND_VALUE_MAX, "values")

    @field_validator("tip")
    @classmethod
    def _tip_range(cls, v):
        return v if v is None else _bounded(v, HAND_LENGTH_MAX, "entries (m)")

    @model_validator(mode="after")
    def _one_form(self):
        if (self.joints is None) == (self.jacobian is None):
            raise InvalidInput("joints", "conflict", "give exactly one of joints or jacobian")
        if self.joints is not None:
            if self.joint_angles is not None and len(self.joint_angles) != len(self.joints):
                raise InvalidInput("joint_angles", "invalid", f"must have one value per joint ({len(self.joints)}), "
                                   f"got {len(self.joint_angles)}")
            if self.tip is not None and any(len(r) != 4 for r in self.tip):
                raise InvalidInput("tip", "invalid", "must be a 4x4 matrix")
        else:
            if self.joint_angles is not None or self.tip is not None:
                raise InvalidInput("joint_angles", "conflict", "only with joints (a Jacobian is already at its configuration)")
            n = len(self.jacobian[0])
            if n < 1 or n > 32 or any(len(r) != n for r in self.jacobian):
                raise InvalidInput("jacobian", "invalid", "must be 6 rows of the same length (1 to 32 joint columns)")
        return self


class HandSpec(Strict):
    """The hand: its fingers in the palm frame and where the object sits."""

    fingers: list[FingerSpec] = Field(min_length=1, max_length=64, description=(
        "The fingers (at most 256 joints in all). Contact i is on finger i unless `contact_fingers` "
        "says otherwise."),
        examples=[[{"joints": [{"type": "prismatic", "axis": [0, 0, 1]}], "joint_angles": [0.0]}]])
    object_pose: list[Vec] | None = Field(None, min_length=4, max_length=4, description=(
        "g_so: the object frame (in which the contacts are given) in the palm frame, a 4x4 rigid "
        "motion in metres. Default: identity (the contacts are in the palm frame)."),
        examples=[[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0.05], [0, 0, 0, 1]]])
    contact_fingers: list[int] | None = Field(None, description=(
        "The finger index (0-based) of each contact; default contact i on finger i (then there must "
        "be as many fingers as contacts)."), examples=[[0, 1, 2]])

    @field_validator("object_pose")
    @classmethod
    def _pose_range(cls, v):
        return v if v is None else _bounded(v, HAND_LENGTH_MAX, "entries (m)")

    @field_validator("fingers")
    @classmethod
    def _joint_count(cls, v):
        # the answer holds n_q x n_q matrices (internal motions, stiffness): keep them small
        n = sum(len(f.joints) if f.joints is not None else len(f.jacobian[0]) for f in v)
        if n > HAND_JOINTS_MAX:
            raise ValueError(f"the hand has {n} joints in all; at most {HAND_JOINTS_MAX} are allowed")
        return v


class ForcesRequest(GraspRequest):
    external_wrenches: list[Vec] | None = Field(None, min_length=1, description=(
        "External wrenches to balance, SI: [fx, fy, fz, tx, ty, tz] (N, N m; torque about "
        "`center`), or [fx, fy, tz] in the plane. The contacts apply G f = -w. Give exactly "
        "one of external_wrenches, motion or trajectory."),
        examples=[[[0, 0, -9.81, 0, 0, 0]]])
    body: BodySpec | None = Field(None, description=(
        "Mass properties; required with motion or trajectory."), examples=[{"mass": 0.895}])
    motion: MotionStateSpec | None = Field(None, description=(
        "A motion state instead of external_wrenches: the wrench is the Newton-Euler load "
        "-(M_o v_dot + C_o v + G_o), shifted to `center` (docs/dynamics.md)."),
        examples=[{"linear_acceleration": [3.0, 0, 0]}])
    trajectory: list[MotionStateSpec] | None = Field(None, min_length=1, description=(
        "A list of motion states (one result each), instead of external_wrenches."),
        examples=[[{}, {"linear_acceleration": [0, 0, 2.0]}, {"angular_velocity": [0, 0, 3.0]}]])
    environment: list[EnvironmentContact] | None = Field(None, min_length=1, description=(
        "Frictionless contacts with the environment, solved for together with the fingers: "
        "forces sigma >= 0, not bounded by max_normal_force, not in the objective."),
        examples=[[{"position": [0.0, 0.0, -0.05], "normal": [0.0, 0.0, 1.0]}]])
    max_acceleration: MaxAccelerationSpec | None = Field(None, description=(
        "Also report, per motion state, the largest extra acceleration along a direction "
        "(needs body and motion or trajectory)."), examples=[{"direction": [1, 0, 0],
                                                               "max_normal_force": 70.0}])
    objective: Objective = Field("min_normal_sum", description=(
        "min_normal_sum, min_max_normal, max_margin (needs max_normal_force) or min_norm."))
    max_normal_force: float | None = Field(None, gt=0, description="Bound on every normal force, N.",
                                           examples=[50.0])
    hand: HandSpec | None = Field(None, description=(
        "The hand holding the object (as in /v1/hand/analyze); with joint_torque_limits the joint "
        "torques tau = J_h^T f are limited (docs/hands.md)."),
        examples=[{"fingers": [{"joints": [{"type": "prismatic", "axis": [0, 0, 1]}]}]}])
    joint_torque_limits: list[float] | None = Field(None, min_length=1, description=(
        "Joint torque limits |tau_j| <= limit_j, N m (N for prismatic joints), one per joint of "
        "`hand`, fingers in order. Needs hand."), examples=[[0.5, 0.5, 0.3]])

    @model_validator(mode="after")
    def _torque_limits(self):
        if (self.hand is None) != (self.joint_torque_limits is None):
            raise InvalidInput("joint_torque_limits", "conflict", "give both hand and joint_torque_limits, or neither")
        if self.joint_torque_limits is not None and any(not 0 < x <= 1e9 for x in self.joint_torque_limits):
            raise InvalidInput("joint_torque_limits", "invalid", "every limit must be positive and at most 1e9 (N m, N)")
        return self

    @model_validator(mode="after")
    def _wrench_dims(self):
        if self.objective == "max_margin" and self.max_normal_force is None:
            raise InvalidInput("max_normal_force", "required", "required with objective max_margin")
        given = [n for n in ("external_wrenches", "motion", "trajectory") if getattr(self, n) is not None]
        if len(given) != 1:
            raise InvalidInput(given[-1] if given else "external_wrenches", "conflict",
                               f"give exactly one of external_wrenches, motion or trajectory (got {len(given)})")
        if given[0] != "external_wrenches" and self.body is None:
            raise InvalidInput("body", "required", f"required with {given[0]} (mass or density)")
        if self.body is not None:  # checked here: errors of a model named "body" would lose their path
            if (self.body.mass is None) == (self.body.density is None):
                raise InvalidInput("body.mass", "conflict", "give exactly one of mass or density")
            if self.body.inertia is not None and any(len(r) != 3 for r in self.body.inertia):
                raise InvalidInput("body.inertia", "invalid", "must be 3x3")
        if self.max_acceleration is not None:
            if given[0] == "external_wrenches":
                raise InvalidInput("max_acceleration", "required", "needs body and motion or trajectory")
            if self.max_acceleration.max_normal_force is None and self.max_normal_force is None:
                raise InvalidInput("max_acceleration.max_normal_force", "required", "required (or the request's "
                                   "max_normal_force)")
        return self


class ContactForce(BaseModel):
    contact_frame: list[float] = Field(description=(
        "Force coordinates in the contact frame: [f_t1, f_t2, f_n] (+ tau_n, N m, for a soft "
        "finger), [f_t, f_n] in the plane, [f_n] frictionless; newtons."))
    object_frame: list[float] = Field(description="The contact force in the object frame, N.")


class MaxAccelerationResult(BaseModel):
    status: str = Field(description="optimal, infeasible (not even the base state), unbounded, "
                                    "numerical_failure or time_limit.")
    value: float | None = Field(None, description=(
        "Largest extra acceleration s along the direction, m/s^2 (the state's acceleration "
        "plus s times the unit direction is still held)."), examples=[12.3])
    total_acceleration: float | None = Field(None, description=(
        "For a 3-number direction: the state's linear acceleration along it plus value, m/s^2."),
        examples=[15.3])
    max_normal_force: float = Field(description="Normal-force bound used, N.")
    normal_forces: list[float] | None = Field(None, description="Finger normal forces at the limit, N.",
                                              examples=[[70.0, 69.2]])
    constraint_forces: list[float] | None = Field(None, description="Environment forces at the limit, N.",
                                                  examples=[[4.9, 4.9]])
    residual: float | None = Field(None, description="Equilibrium residual at the limit, SI.", examples=[1e-12])
    solve_ms: float | None = Field(None, description="Solver time, milliseconds.")


class TorqueLimitModel(BaseModel):
    """Why a torque-limited problem is infeasible and what to change (docs/hands.md)."""

    cause: str = Field(description=(
        "torque_limits (raise the limits: scaling them all by required_scaling admits a plan), "
        "contacts (no plan exists whatever the torques) or none (the limits are not the cause)."),
        examples=["torque_limits"])
    required_scaling: float | None = Field(None, description=(
        "t*: the smallest factor by which every joint torque limit must be multiplied for a plan to "
        "exist (dimensionless; null when no plan exists at all)."), examples=[1.09])
    torques: list[float] | None = Field(None, description="Joint torques of that lightest plan, N m (N for prismatic).",
                                        examples=[[0.0, -0.0467, 0.02]])
    utilisation: list[float] | None = Field(None, description="|tau_j| / limit_j of that plan (dimensionless).",
                                            examples=[[0.0, 2.33, 1.0]])
    binding: list[bool] | None = Field(None, description="Joints at the scaled limit t* limit_j: the ones to strengthen.",
                                       examples=[[False, True, False]])


class ForceResultModel(BaseModel):
    status: str = Field(description="optimal, infeasible, numerical_failure or time_limit.")
    objective_value: float | None = Field(None, description="Optimal objective value.")
    external_wrench: list[float] | None = Field(None, description=(
        "The external wrench w balanced (given, or from the motion state), SI, torque about center."),
        examples=[[-2.685, 0.0, -8.78, 0.0, 0.0, 0.0]])
    forces: list[ContactForce] | None = Field(None, description="One entry per contact.")
    manipulating_part: list[float] | None = Field(None, description=(
        "Q_s^+ F_os = G^+ (-w - J_f^T sigma): the minimum-norm stacked forces that produce the "
        "hand's share of the load (same units as the stacked forces: N, N m for torsion)."),
        examples=[[0.0, 0.0, 4.9, 0.0, 0.0, 4.9]])
    internal_part: list[float] | None = Field(None, description="N lambda: the internal (null-space) part of the stacked forces.")
    internal_coordinates: list[float] | None = Field(None, description=(
        "f_cl = lambda: the internal part in the basis `internal_basis` (S): internal_part = S f_cl. "
        "Stacked forces = manipulating_part + internal_part."), examples=[[39.6, -82.0]])
    hand_wrench: list[float] | None = Field(None, description="G f: the wrench the fingers apply, SI, torque about center.",
                                            examples=[[2.0, 0.0, 0.0, 0.0, 0.04, 0.0]])
    constraint_forces: list[float] | None = Field(None, description="sigma: the environment contacts' normal forces, N.",
                                                  examples=[[4.7, 4.7, 5.1, 5.1]])
    environment_wrench: list[float] | None = Field(None, description="J_f^T sigma: the environment's wrench, SI.",
                                                   examples=[[0.0, 0.0, 19.62, 0.0, -0.04, 0.0]])
    force_controlled_wrench: list[float] | None = Field(None, description=(
        "Part of hand_wrench in the force-controlled subspace range(J_f^T), SI."),
        examples=[[0.0, 0.0, 0.0, 0.0, 0.04, 0.0]])
    position_controlled_wrench: list[float] | None = Field(None, description=(
        "Part of hand_wrench in the position-controlled subspace range(J_p^T), SI; the two sum to hand_wrench."),
        examples=[[2.0, 0.0, 0.0, 0.0, 0.0, 0.0]])
    max_acceleration: MaxAccelerationResult | None = Field(None, description="With max_acceleration in the request.",
                                                           examples=[{"status": "optimal", "value": 2.568, "total_acceleration": 5.568,
                                                                      "max_normal_force": 70.0}])
    joint_torques: list[float] | None = Field(None, description=(
        "With hand and joint_torque_limits: tau = J_h^T f, N m (N for prismatic joints)."),
        examples=[[0.0, -0.0467, 0.02]])
    torque_limit: TorqueLimitModel | None = Field(None, description=(
        "With joint torque limits, when infeasible: the torque scaling needed and the binding joints."),
        examples=[{"cause": "torque_limits", "required_scaling": 2.33, "binding": [False, True, False]}])
    friction_margins: list[float] | None = Field(None, description=(
        "Slip margin per contact, f_n - |f_t| / mu (f_n when frictionless or mu = 0; for a soft finger "
        "also at most f_n - |tau_n| / gamma), N: how far f_n could drop before the contact slips."),
        examples=[[1.2, 0.8]])
    torsion_margins: list[float | None] | None = Field(None, description=(
        "f_n - |tau_n| / gamma for soft fingers (null for other models), N."), examples=[[0.5, None]])
    residual: float | None = Field(None, description=(
        "|G f + w| (|G f + J_f^T sigma + w| with an environment), SI (N and N m)."), examples=[1e-12])
    certificate: list[float] | None = Field(None, description="When infeasible: a separating unit wrench.")
    solve_ms: float | None = Field(None, description="Solver time, milliseconds.")


class BodyUsed(BaseModel):
    mass: float = Field(description="Mass, kg.", examples=[0.895])
    center_of_mass: list[float] = Field(description="Object frame, m.", examples=[[-0.0307, 0.0244, 0.0236]])
    inertia: list[list[float]] = Field(description="About the centre of mass, object frame, kg m^2.",
                                       examples=[[[3.6e-3, 0, 0], [0, 1.5e-3, 0], [0, 0, 4.8e-3]]])
    approximate: bool = Field(description="Mass properties from the mesh's convex hull (mesh not closed).",
                              examples=[False])


class ForcesResponse(BaseModel):
    results: list[ForceResultModel] = Field(description="One result per external wrench or motion state, in order.")
    objective: str
    internal_basis: list[list[float]] | None = Field(None, description=(
        "S: orthonormal basis of null(G) (= null(Q_s)), n_f rows by n_f - rank G columns; dimensionless."),
        examples=[[[0.7071], [0.7071]]])
    constraint_jacobian: list[list[float]] | None = Field(None, description=(
        "J_f: one row [n; (p - c) x n / rho] per environment contact (scaled like the grasp map; "
        "dimensionless)."), examples=[[[0.0, 0.0, 1.0, -0.5, 0.5, 0.0]]])
    allowed_motions: list[list[float]] | None = Field(None, description=(
        "J_p: orthonormal rows spanning the twists [v_c; rho omega] that keep every environment "
        "contact (J_p J_f^T = 0); dimensionless unit rows."), examples=[[[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]]])
    body: BodyUsed | None = Field(None, description="Mass properties used for motion or trajectory.",
                                 examples=[{"mass": 0.895, "center_of_mass": [0, 0, 0],
                                            "inertia": [[1e-3, 0, 0], [0, 1e-3, 0], [0, 0, 1e-3]], "approximate": False}])
    center: list[float] = Field(description="Torque reference point used, metres.")
    torque_scale: float = Field(description="Torque scale used, metres.")
    contacts: list[Contact] | None = None
    timings_ms: dict[str, float]


# ------------------------------------------------------------------------- meshes

class MeshSummary(BaseModel):
    mesh_id: str = Field(description="Content hash of the bytes and options (64 hex digits).")
    filename: str | None = None
    format: str = Field(description="stl, obj, ply, off or glb.")
    units: str = Field(description="Unit of the file's coordinates (m, cm, mm, in); stored geometry is in metres.")
    scale: float = 1.0
    size_bytes: int
    created: float = Field(description="Upload time, seconds since the epoch.")
    vertices: int
    faces: int
    watertight: bool
    volume: float = Field(description="Volume, m^3.")
    center_of_mass: list[float] = Field(description="Centre of mass (uniform density), m.")
    extents: list[float] = Field(description="Bounding-box extents, m.")
    characteristic_length: float = Field(description="Largest centre-of-mass-to-vertex distance, m (the default torque scale).")
    repairs: list[dict] = Field(description="Each repair step applied, in order.")
    mass_properties_approximate: bool | None = None
    bodies: int | None = None
    open_edges: int | None = None
    bounds: list[list[float]] | None = None


class MeshPage(BaseModel):
    items: list[MeshSummary]
    total: int
    offset: int
    limit: int


# ------------------------------------------------------------------------- grasps

class RobustSpec(Strict):
    samples: int = Field(10, ge=1, le=1000, description="Monte Carlo samples per grasp.")
    position_sigma: float = Field(0.005, ge=0, le=1, description="Contact position noise (std), m.")
    normal_sigma: float = Field(0.1, ge=0, le=3.2, description="Normal direction noise (std), rad.")
    friction_sigma: float = Field(0.1, ge=0, le=10, description="Friction coefficient noise (std).")


class ParallelJawSpec(Strict):
    type: Literal["parallel_jaw"]
    max_opening: float | None = Field(None, gt=0, le=2, description="Maximum jaw opening, m (default 0.08).")
    finger_thickness: float | None = Field(None, gt=0, le=1, description="m (default 0.02)")
    finger_width: float | None = Field(None, gt=0, le=1, description="m (default 0.02)")
    finger_length: float | None = Field(None, gt=0, le=1, description="m (default 0.054)")
    tip_depth: float | None = Field(None, gt=0, le=1, description="m (default 0.01)")
    palm_width: float | None = Field(None, gt=0, le=4, description="m (default 0.204)")
    palm_depth: float | None = Field(None, gt=0, le=2, description="m (default 0.063)")
    palm_height: float | None = Field(None, gt=0, le=2, description="m (default 0.06)")
    pad_radius: float | None = Field(None, gt=0, le=1, description="Finger pad radius a, m (gamma = 2 mu a / 3).")


class PointContactsSpec(Strict):
    type: Literal["point_contacts"]
    count: int = Field(3, ge=3, le=6, description="Contacts per grasp k (3 to 6).")
    model: Literal["hard", "soft"] = "hard"
    torsional_friction: float = Field(0.0, ge=0, le=1, description="gamma for soft contacts, m.")


Gripper = Annotated[Union[ParallelJawSpec, PointContactsSpec], Field(discriminator="type")]
SynthMetric = Literal["epsilon_l1", "robust_epsilon", "robust_lower", "force_closure_probability"]


class SynthesizeRequest(Strict):
    mesh_id: MeshId
    gripper: Gripper = Field(description="{type: parallel_jaw, ...geometry} or {type: point_contacts, count, model}.",
                             examples=[{"type": "parallel_jaw"}])
    count: int = Field(10, ge=1, description="Grasps to return.")
    friction: float = Field(0.5, ge=0, le=100, description="Friction coefficient mu.")
    metric: SynthMetric = Field("epsilon_l1", description="Ranking metric (robust ones need `robust`).")
    robust: RobustSpec | None = Field(None, description="Monte Carlo perturbation for robust statistics.")
    cone_edges: int = Field(8, ge=3, le=64)
    seed: int = Field(0, ge=0, le=2**32 - 1, description="Random seed: the same request gives the same answer.")
    quality_metrics: list[QualityMetric] = Field(
        list(SYNTHESIS_QUALITY_METRICS), max_length=len(QUALITY_METRICS), description=(
            "The /v1/quality measures to report for every returned grasp (names as in "
            "POST /v1/quality's `metrics`)."), examples=[["epsilon_l1", "force_closure", "delta_l1"]])

    @model_validator(mode="after")
    def _robust(self):
        if self.metric != "epsilon_l1" and self.robust is None:
            raise InvalidInput("robust", "required", f"required with metric {self.metric}")
        return self


class Pose(BaseModel):
    matrix: list[list[float]] = Field(description="4x4 gripper-to-object transform (m).")
    position: list[float] = Field(description="Grasp centre, m.")
    quaternion_xyzw: list[float] = Field(description="Orientation as a unit quaternion (x, y, z, w).")
    opening: float | None = Field(None, description="Jaw opening, m.")


class RobustStats(BaseModel):
    mean_epsilon: float | None = Field(None, description="Mean epsilon_l1 over the samples (absent when undefined).")
    lower_epsilon: float | None = Field(None, description="Lower-tail epsilon_l1 over the samples.")
    std_epsilon: float | None = Field(None, description="Standard deviation of epsilon_l1 over the samples.")
    force_closure_probability: float | None = Field(None, description="Fraction of samples that are force closed, 0 to 1.")
    samples: int = Field(description="Monte Carlo samples per grasp.")


class SynthesizedGrasp(BaseModel):
    rank: int
    contacts: list[Contact]
    pose: Pose | None = None
    quality: QualityMeasures = Field(description=(
        "The /v1/quality measures named in the request's `quality_metrics`, for this grasp's "
        "contacts (about the mesh's centre of mass, divided by its torque scale)."))
    robust: RobustStats | None = None


class SynthesizeResponse(BaseModel):
    grasps: list[SynthesizedGrasp]
    metric: str
    center: list[float]
    torque_scale: float
    candidates_considered: int | None = None
    timings_ms: dict[str, float]


class RankContacts(Strict):
    contacts: list[Contact] = Field(min_length=1)


class RankPose(Strict):
    position: Vec = Field(min_length=3, max_length=3, description="Grasp centre, m.")
    quaternion_xyzw: Vec | None = Field(None, min_length=4, max_length=4, description="Unit quaternion (x, y, z, w).")
    matrix: list[Vec] | None = Field(None, min_length=3, max_length=4, description="3x3 rotation or 4x4 transform.")
    opening: float = Field(0.08, gt=0, le=2, description="Jaw opening, m.")

    @model_validator(mode="after")
    def _orientation(self):
        if (self.quaternion_xyzw is None) == (self.matrix is None):
            raise ValueError("give exactly one of quaternion_xyzw or matrix")
        return self


RankMetric = Literal["epsilon_l1", "signed_epsilon_l1", "delta_l1", "force_closure_margin",
                     "robust_epsilon", "robust_lower", "force_closure_probability"]


class RankRequest(Strict):
    mesh_id: MeshId
    grasps: list[Union[RankContacts, RankPose]] = Field(min_length=1, description=(
        "Up to 10,000 grasps: all contact sets {contacts: [...]} with the same count, or all "
        "parallel-jaw poses {position, quaternion_xyzw | matrix, opening}."))
    metric: RankMetric = "epsilon_l1"
    friction: float = Field(0.5, ge=0, le=100)
    contact_model: Literal["hard", "soft"] = "hard"
    torsional_friction: float = Field(0.0, ge=0, le=1)
    robust: RobustSpec | None = None
    cone_edges: int = Field(8, ge=3, le=64)
    seed: int = Field(0, ge=0, le=2**32 - 1)


class RankedGrasp(BaseModel):
    index: int = Field(description="Index of the grasp in the request.")
    value: float | None = Field(description="Metric value (null for invalid grasps).")
    valid: bool = Field(description="False when a jaw pose touches nothing.")


class RankResponse(BaseModel):
    metric: str
    results: list[RankedGrasp]
    timings_ms: dict[str, float]
