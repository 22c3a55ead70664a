"""Request and response models of the REST API v1 (they are the OpenAPI schema).

Conventions (docs/conventions.md): SI units (m, N, N m); contact normals point INTO
the object; a wrench is [force; torque] ([fx, fy, fz, tx, ty, tz] in 3-D, [fx, fy, tz]
in the plane); quality measures use torques about ``center`` divided by
``torque_scale`` (rho, metres), contact forces are in SI.

The contact and the common grasp fields are in :mod:`api.schemas_grasp`, the hand in
:mod:`api.schemas_hand`; metric names and their descriptions come from the metric
registry (:mod:`meshes.metrics`), defaults and bounds from :mod:`graspq.limits`.
"""

from __future__ import annotations

import math

from typing import Annotated, Literal, Union

from pydantic import BaseModel, Field, WrapValidator, field_validator, model_validator

from graspq.errors import InvalidInput
from graspq.limits import DEFAULTS, LIMITS
from graspq.meshes.metrics import DEFAULT_METRIC, DEFAULT_POINT_METRIC, METRICS, names, needs_robust
from graspq.meshes.ranking import DEFAULT_DENSITY
from graspq.solvers.force_programs import OBJECTIVES

from .schemas_grasp import Contact, GraspRequest, MeshId, OptionalNumber, Strict, Vec
from .schemas_hand import HandSpec

QUALITY_METRICS = names("quality")
#: /v1/quality without a ``metrics`` list: every measure that answers in milliseconds; the
#: whole-hull volume, the L-infinity epsilon and the exact-cone bracket only when asked for
EXPENSIVE_QUALITY_METRICS = ("volume_l1", "delta_l1", "epsilon_linf", "exact_cone_epsilon")
DEFAULT_QUALITY_METRICS = tuple(n for n in QUALITY_METRICS if n not in EXPENSIVE_QUALITY_METRICS)
QualityMetric = Literal[QUALITY_METRICS]  # type: ignore[valid-type]
SYNTHESIS_QUALITY_METRICS = ("epsilon_l1", "force_closure")
SynthMetric = Literal[names("synthesis")]  # type: ignore[valid-type]
RANK_METRICS = names("rank")
RankMetric = Literal[RANK_METRICS]  # type: ignore[valid-type]


def _about(metric: str) -> str:
    return METRICS[metric].description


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
        "Which measures to compute: any of " + ", ".join(QUALITY_METRICS) + ". Default: the ones "
        "that answer in milliseconds, every measure but " + ", ".join(EXPENSIVE_QUALITY_METRICS) + "."),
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
    lower: float | None = Field(None, description="A lower bound on the exact-cone epsilon_l1: epsilon of a hull of "
                                "exact-cone wrenches (the inscribed pyramid's, refined by support points).")
    upper: float | None = Field(None, description="An upper bound: the exact cones' least support along that hull's "
                                "facet normals (the circumscribed pyramid's epsilon when the inscribed one is not closed).")
    cone_edges: int | None = Field(None, description="Pyramid edges the bracket started from (or, bracketed by "
                                   "pyramids, stopped at).")
    converged: bool | None = Field(None, description="Relative gap at most 1%.")


class QualityMeasures(BaseModel):
    """The measures of POST /v1/quality; only those asked for are present."""
    force_closure: Closure | None = Field(None, description=_about("force_closure"))
    force_closure_linearized: Closure | None = Field(None, description=_about("force_closure_linearized"))
    form_closure: Closure | None = Field(None, description=_about("form_closure"))
    epsilon_l1: float | None = Field(None, description=_about("epsilon_l1"))
    epsilon_linf: float | None = Field(None, description=_about("epsilon_linf"))
    signed_epsilon_l1: float | None = Field(None, description=_about("signed_epsilon_l1"))
    volume_l1: float | None = Field(None, description=_about("volume_l1"))
    delta_l1: float | None = Field(None, description=_about("delta_l1"))
    epsilon_force: float | None = Field(None, description=_about("epsilon_force"))
    epsilon_torque: float | None = Field(None, description=_about("epsilon_torque"))
    worst_wrench: list[float] | None = Field(None, description=_about("worst_wrench"))
    sigma_min: float | None = Field(None, description=_about("sigma_min"))
    isotropy: float | None = Field(None, description=_about("isotropy"))
    ellipsoid_volume: float | None = Field(None, description=_about("ellipsoid_volume"))
    exact_cone_epsilon: Interval | None = Field(None, description=_about("exact_cone_epsilon"))


class QualityResponse(QualityMeasures):
    wrench_dim: int = Field(description="6 in 3-D, 3 in the plane.")
    cone_edges: int = Field(description="Pyramid edges m used.")
    center: list[float] = Field(description="Torque reference point used, metres.")
    torque_scale: float = Field(description="Torque scale rho used, metres.")
    contacts: list[Contact] | None = Field(None, description="The contacts after snapping (snap: true).")
    timings_ms: dict[str, float] = Field(description="Computation time per measure and in total, milliseconds.")


Objective = Literal[OBJECTIVES]  # type: ignore[valid-type]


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
    binding: list[bool] | None = Field(None, description=(
        "Joints at the scaled limit t* limit_j (utilisation within 0.01 % of t*, the solvers' accuracy): the "
        "ones to strengthen."), examples=[[False, True, False]])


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
    pose_translation_sigma: float = Field(0.003, ge=0, le=1, description=(
        "Parallel jaws: gripper position error (std per axis), m; every sample finds the patches again."))
    pose_rotation_sigma: float = Field(0.05, ge=0, le=3.2, description="Parallel jaws: gripper rotation error (std of the angle), rad.")
    object_translation_sigma: float = Field(0.0, ge=0, le=1, description="Parallel jaws: object position error (std per axis), m.")
    object_rotation_sigma: float = Field(0.0, ge=0, le=3.2, description="Parallel jaws: object rotation error (std of the angle), rad.")


class SeparationSpec(Strict):
    distance: float = Field(DEFAULTS.separation_distance, ge=0, le=10, description=(
        "m. Two returned grasps whose contact sets lie within this distance of each other (symmetric "
        "Hausdorff distance; for parallel jaws the two patch centroids, either jaw first) are the same "
        "grasp, and only the better is returned (non-maximum suppression, docs/synthesis.md). 0 returns "
        "near-duplicates too."))
    approach_angle: float = Field(DEFAULTS.separation_angle, ge=0, le=math.pi, description=(
        "rad. Parallel jaws: grasps on the same contacts whose approaches differ by at least this angle "
        "are distinct. The default, pi, lets no approach alone separate two grasps."))


GripperPreset = Literal["franka_panda", "robotiq_2f85", "custom"]
#: the dimensions of the custom box gripper (meshes/gripper.py ParallelJawGripper.custom);
#: a preset's geometry is fixed, so they are refused with any other preset
CUSTOM_DIMENSIONS = ("pad_width", "pad_height", "finger_thickness", "finger_width", "finger_length",
                     "tip_depth", "palm_width", "palm_depth", "palm_height")
PoseFrame = Literal["grasp_center", "hand"]
POSE_FRAME_ABOUT = (
    "The frame of the jaw poses taken and returned: grasp_center (default; origin midway between "
    "the pads' centres, x the closing axis, z the approach) or hand (the hand/flange frame a "
    "planner commands: T_hand = T_grasp_center @ inv(hand_from_grasp), hand_from_grasp being the "
    "gripper's, as POST /v1/grippers/parallel-jaw/boxes gives it; see docs/grippers.md).")


TASK_ABOUT = ("The task metrics (gravity_resistance, max_disturbance) hold the object's weight: give its "
              f"`mass` (kg) or `density` (kg/m^3; default {DEFAULT_DENSITY:g}, water, when neither is given: the order "
              "of grasps on one object does not depend on it, the values in g do). `gravity` is in the "
              "object frame.")


class TaskFields(Strict):
    """The object's weight for the task metrics (mixed into rank and synthesis requests)."""

    mass: float | None = Field(None, gt=0, le=1e4, description="Object mass, kg. " + TASK_ABOUT)
    density: float | None = Field(None, gt=0, le=1e5, description="Object density, kg/m^3 (instead of mass).")
    gravity: Vec = Field([0.0, 0.0, -9.81], min_length=3, max_length=3,
                         description="Gravity in the object frame, m/s^2.")

    @model_validator(mode="after")
    def _one_of_mass_density(self):
        if self.mass is not None and self.density is not None:
            raise InvalidInput("density", "exclusive", "give mass or density, not both")
        return self


class ParallelJawSpec(Strict):
    """A parallel-jaw gripper: a preset of a real hand, or a custom box model
    (docs/grippers.md). ``{type: parallel_jaw}`` alone is the Franka Emika Hand."""

    type: Literal["parallel_jaw"]
    preset: GripperPreset = Field("franka_panda", description=(
        "franka_panda (the Franka Emika Hand: 0.08 m opening, 70 N), robotiq_2f85 (the Robotiq "
        "2F-85: 0.085 m, 100 N by default of its 20-235 N) or custom (a box model from the "
        "dimensions below)."), examples=["franka_panda"])
    grip_force: OptionalNumber = Field(None, gt=0, le=1e4, description=(
        "Force with which each finger presses, N (default the preset's: 70 Franka, 100 Robotiq, "
        "70 custom)."), examples=[70.0])
    max_opening: OptionalNumber = Field(None, gt=0, le=2, description=(
        "Maximum jaw opening (the gap between the pads), m (default the preset's: 0.08 Franka, "
        "0.085 Robotiq, 0.08 custom)."), examples=[0.08])
    compliance: OptionalNumber = Field(None, gt=0, le=0.05, description=(
        "Pad compliance, m: surface points within this depth of the first touch form the contact "
        "patch (default 0.001)."), examples=[0.001])
    pad_width: OptionalNumber = Field(None, gt=0, le=1, description="custom only: pad width (along the grasp y), m (default 0.02).")
    pad_height: OptionalNumber = Field(None, gt=0, le=1, description="custom only: pad height (along the approach), m (default 0.02).")
    finger_thickness: OptionalNumber = Field(None, gt=0, le=1, description="custom only: m (default 0.02)")
    finger_width: OptionalNumber = Field(None, gt=0, le=1, description="custom only: m (default 0.02)")
    finger_length: OptionalNumber = Field(None, gt=0, le=1, description="custom only: m (default 0.054)")
    tip_depth: OptionalNumber = Field(None, gt=0, le=1, description=(
        "custom only: how far the finger reaches beyond the pad centre, m (default 0.01)"))
    palm_width: OptionalNumber = Field(None, gt=0, le=4, description="custom only: m (default 0.204)")
    palm_depth: OptionalNumber = Field(None, gt=0, le=2, description="custom only: m (default 0.063)")
    palm_height: OptionalNumber = Field(None, gt=0, le=2, description="custom only: m (default 0.06)")

    @model_validator(mode="after")
    def _custom_only(self):
        if self.preset != "custom":
            for name in CUSTOM_DIMENSIONS:
                if getattr(self, name) is not None:
                    raise InvalidInput(name, "custom_only", f"is a dimension of the custom gripper; the "
                                       f"{self.preset} preset's geometry is fixed (give preset: custom)",
                                       preset=self.preset)
        return self


class PointContactsSpec(Strict):
    type: Literal["point_contacts"]
    count: int = Field(3, ge=3, le=6, description="Contacts per grasp k (3 to 6).")
    model: Literal["hard", "soft"] = DEFAULTS.contact_model
    torsional_friction: float = Field(DEFAULTS.torsional_friction, ge=0, le=1, description="gamma for soft contacts, m.")


GRIPPERS = {"parallel_jaw": ParallelJawSpec, "point_contacts": PointContactsSpec}


def _gripper_kind(value, handler, info):
    # a known `type` is validated as its model directly, so that errors name gripper.<field>
    # (a tagged union would put the tag in the path: gripper.parallel_jaw.grip_force)
    if isinstance(value, dict) and isinstance(value.get("type"), str) and value["type"] in GRIPPERS:
        return GRIPPERS[value["type"]].model_validate(value, context=info.context)
    return handler(value)


Gripper = Annotated[Union[ParallelJawSpec, PointContactsSpec], Field(discriminator="type"),
                    WrapValidator(_gripper_kind)]


class SynthesizeRequest(TaskFields):
    mesh_id: MeshId
    gripper: Gripper = Field(description=(
        "{type: parallel_jaw, preset?, ...} (docs/grippers.md; {type: parallel_jaw} is the Franka "
        "Emika Hand) or {type: point_contacts, count, model}."), examples=[{"type": "parallel_jaw"}])
    pose_frame: PoseFrame = Field("grasp_center", description=POSE_FRAME_ABOUT + " Parallel jaws only.",
                                  examples=["grasp_center"])
    count: int = Field(10, ge=1, description="Grasps to return.")
    friction: float = Field(DEFAULTS.friction, **LIMITS.bounds("friction"), description="Friction coefficient mu.")
    metric: SynthMetric | None = Field(None, description=(
        f"Ranking metric (robust ones need `robust`). Default: for parallel jaws {DEFAULT_METRIC}, the one "
        f"that predicts simulated success best (bench/validity.py); for point contacts {DEFAULT_POINT_METRIC} "
        "(the task metrics are for parallel jaws)."))
    robust: RobustSpec | None = Field(None, description="Monte Carlo perturbation for robust statistics.")
    separation: SeparationSpec = Field(default_factory=SeparationSpec, description=(
        "How different the returned grasps must be: distinct contacts, optionally distinct approaches."))
    cone_edges: int = Field(DEFAULTS.cone_edges, **LIMITS.bounds("cone_edges"))
    seed: int = Field(0, **LIMITS.bounds("seed"), description="Random seed: the same request gives the same answer.")
    quality_metrics: list[QualityMetric] = Field(
        list(SYNTHESIS_QUALITY_METRICS), max_length=len(QUALITY_METRICS), description=(
            "The /v1/quality measures to report for every returned grasp (names as in "
            "POST /v1/quality's `metrics`)."), examples=[["epsilon_l1", "force_closure", "delta_l1"]])

    @model_validator(mode="after")
    def _robust(self):
        if needs_robust(self.ranking_metric) and self.robust is None:
            raise InvalidInput("robust", "required", f"required with metric {self.metric}")
        return self


    @property
    def ranking_metric(self) -> str:
        """The metric synthesis ranks by: ``metric``, or the default of the gripper's kind."""
        if self.metric is not None:
            return self.metric
        return DEFAULT_METRIC if isinstance(self.gripper, ParallelJawSpec) else DEFAULT_POINT_METRIC


#: what a jaw pose is, in every request and response that has one
POSE_ABOUT = (
    "A parallel-jaw pose, the same object in every request and response: `matrix` (the 4x4 transform "
    "from the pose frame to the object frame, m) or `position` (its origin, m) with `quaternion_xyzw` "
    "(a unit quaternion, x, y, z, w) or a 3x3 rotation `matrix`; `opening` (m). Give either form or both: "
    "a synthesised grasp's `pose` has every field and is taken back as is. When both are given they "
    f"must agree: position with the matrix's translation within {DEFAULTS.pose_position_tolerance:g} m, "
    f"the quaternion with the matrix's rotation within {DEFAULTS.pose_angle_tolerance:g} rad. A quaternion "
    f"of length 1 within {DEFAULTS.unit_tolerance:g} is normalised, a rotation matrix within "
    f"{DEFAULTS.unit_tolerance:g} of orthonormal (its singular values) is replaced by the nearest rotation; "
    "beyond, 422 naming the field.")


class Pose(BaseModel):
    __doc__ = POSE_ABOUT
    matrix: list[list[float]] = Field(description=(
        "4x4 transform from the pose frame (the request's pose_frame) to the object frame (m)."))
    position: list[float] = Field(description=(
        "The pose frame's origin, m: the grasp centre (pose_frame grasp_center) or the hand "
        "frame's origin (hand)."))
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
    value: float | None = Field(None, description="The ranking metric's value, when synthesis computed it.")
    patches: list[JawPatch] | None = Field(None, description="Parallel jaws: the left and the right pad's patch.")
    quality: QualityMeasures = Field(description=(
        "The /v1/quality measures named in the request's `quality_metrics`, for this grasp's "
        "contacts (about the mesh's centre of mass, divided by its torque scale)."))
    robust: RobustStats | None = None


class SynthesizeResponse(BaseModel):
    grasps: list[SynthesizedGrasp]
    metric: str
    pose_frame: PoseFrame = Field("grasp_center", description="The frame of the grasps' `pose` (as asked).")
    center: list[float] = Field(description=(
        "c: the point every reported torque (and so every epsilon) is taken about, the mesh's centre of "
        "mass. To reproduce a grasp's numbers with POST /v1/quality, send its `contacts` with this "
        "`center`, this `torque_scale` and this `cone_edges` (or with the same `mesh_id`): without them "
        "/v1/quality takes c at the origin and rho = 1, and epsilon changes."))
    torque_scale: float = Field(description="rho: torques are divided by it, the mesh's characteristic length, m.")
    cone_edges: int = Field(description="The edges of the linearised friction cones the numbers were computed with.")
    separation: SeparationSpec = Field(description="The suppression of near-duplicates applied (as asked).")
    candidates_considered: int | None = None
    timings_ms: dict[str, float]


class RankContacts(Strict):
    contacts: list[Contact] = Field(min_length=1)


class RankPose(Strict):
    __doc__ = POSE_ABOUT
    position: Vec | None = Field(None, min_length=3, max_length=3, description=(
        "The pose frame's origin, m: the grasp centre, or the hand frame's origin with pose_frame hand. "
        "Default: the translation of a 4x4 `matrix`."))
    quaternion_xyzw: Vec | None = Field(None, min_length=4, max_length=4, description="Unit quaternion (x, y, z, w).")
    matrix: list[Vec] | None = Field(None, min_length=3, max_length=4, description="3x3 rotation or 4x4 transform.")
    opening: float = Field(0.08, gt=0, le=2, description="Jaw opening, m.")

    @model_validator(mode="after")
    def _given(self):
        # which fields make a pose; their values (unit length, agreement) are checked by api.pipeline.poses
        if self.quaternion_xyzw is None and self.matrix is None:
            raise InvalidInput("matrix", "required", "give the orientation: matrix (a 4x4 transform), or "
                               "position and quaternion_xyzw")
        if self.position is None and (self.matrix is None or len(self.matrix) != 4):
            raise InvalidInput("position", "required", "required unless matrix is a 4x4 transform (its "
                               "translation is the position)")
        return self


def _grasp_kind(value, handler, info):
    """A rank request's grasp, validated as the model its keys name (a contact set has
    ``contacts``; anything else is a jaw pose), so that errors name the public fields
    (``grasps[0].matrix``) rather than each model the grasp could have been."""
    if isinstance(value, (RankContacts, RankPose)):
        return value
    if not isinstance(value, dict):
        raise InvalidInput("", "invalid", "must be an object: a contact set {contacts} or a jaw pose "
                           "{matrix | position + quaternion_xyzw, opening}")
    return (RankContacts if "contacts" in value else RankPose).model_validate(value, context=info.context)


RankGrasp = Annotated[Union[RankContacts, RankPose], WrapValidator(_grasp_kind)]


class RankRequest(TaskFields):
    mesh_id: MeshId
    grasps: list[RankGrasp] = Field(min_length=1, description=(
        "Up to 10,000 grasps: all contact sets {contacts: [...]} with the same count, or all "
        "parallel-jaw poses {matrix | position + quaternion_xyzw, opening} (in `pose_frame`; a "
        "synthesised grasp's `pose` as is)."))
    gripper: ParallelJawSpec | None = Field(None, description=(
        "The parallel-jaw gripper of the poses (as in POST /v1/grasps/synthesize); default "
        "{type: parallel_jaw}, the Franka Emika Hand. Not used for contact sets."),
        examples=[{"type": "parallel_jaw", "preset": "franka_panda"}])
    pose_frame: PoseFrame = Field("grasp_center", description=POSE_FRAME_ABOUT, examples=["grasp_center"])
    metric: RankMetric = Field(DEFAULT_METRIC, description=(
        "The metric to sort by; default the one that predicts simulated success best (bench/validity.py)."))
    metrics: list[RankMetric] = Field([], max_length=len(RANK_METRICS), description=(
        "Further metrics to report for every grasp, in each result's `metrics` (names as `metric`, "
        "robust ones need `robust`; as the batch manifest's `metrics`). The order uses `metric`."),
        examples=[["epsilon_l1", "delta_l1"]])
    friction: float = Field(DEFAULTS.friction, **LIMITS.bounds("friction"))
    contact_model: Literal["hard", "soft"] = DEFAULTS.contact_model
    torsional_friction: float = Field(DEFAULTS.torsional_friction, ge=0, le=1)
    robust: RobustSpec | None = None
    cone_edges: int = Field(DEFAULTS.cone_edges, **LIMITS.bounds("cone_edges"))
    seed: int = Field(0, **LIMITS.bounds("seed"))


class JawPatch(BaseModel):
    """Where one jaw's pad touches the object (docs/grippers.md, meshes/patches.py)."""

    area: float = Field(description="Patch area, m^2 (0 when the jaw touches nothing).")
    centroid: list[float] | None = Field(None, description="Patch centroid, object frame, m.")
    points: list[list[float]] = Field(description="The pad-grid points in the patch, object frame, m.")


class RankedGrasp(BaseModel):
    index: int = Field(description="Index of the grasp in the request.")
    value: float | None = Field(description="Metric value (null for invalid grasps).")
    valid: bool = Field(description="False when a jaw pose is invalid (see `reason`).")
    reason: Literal["too_wide", "collision", "no_contact"] | None = Field(None, description=(
        "Why a jaw pose is invalid: too_wide (beyond the opening, or the open jaws cut the object), "
        "collision (the gripper at the pose or on its 2 cm approach), no_contact (a pad touches nothing)."))
    patches: list[JawPatch] | None = Field(None, description="Jaw poses: the left and the right pad's patch.")
    metrics: dict[str, float | None] | None = Field(None, description=(
        "The request's `metrics` for this grasp, by name (null for invalid grasps)."),
        examples=[{"epsilon_l1": 0.0133, "delta_l1": 0.087}])


class RankResponse(BaseModel):
    metric: str
    pose_frame: PoseFrame = Field("grasp_center", description="The frame the poses were read in (as asked).")
    results: list[RankedGrasp]
    timings_ms: dict[str, float]
