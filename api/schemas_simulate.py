"""Request and response models of POST /v1/grasps/simulate (the OpenAPI schema).

The simulation is :func:`graspq.sim.simulate_grasps` (docs/simulation.md). The
``protocol`` model is made from the dataclass :class:`graspq.sim.Protocol`: its fields,
types and defaults are the dataclass's, so there is one place for the defaults; this
module adds each field's description (with its unit) and its bounds. The lower bounds
are the dataclass's own checks; the upper bounds keep one request's work bounded.
:class:`graspq.sim.Protocol` checks the values again (and the relations between them),
naming ``protocol.<field>``.
"""

from __future__ import annotations

from dataclasses import MISSING, fields
from typing import Literal, Optional

from pydantic import BaseModel, Field, create_model, model_validator

from graspq.errors import InvalidInput
from graspq.limits import DEFAULTS, LIMITS
from graspq.sim import Protocol
from graspq.sim.protocol import INTEGRATORS, PHASES, SHAKE_AXES

from .schemas import POSE_FRAME_ABOUT, ParallelJawSpec, PoseFrame, RankPose
from .schemas_grasp import MeshId, Number, OptionalNumber, Strict

#: simulated steps per grasp (the protocol's duration / timestep) a request may ask for;
#: the default protocol takes about 1,030
MAX_STEPS = 20_000

ShakeAxis = Literal[SHAKE_AXES]  # type: ignore[valid-type]
Integrator = Literal[INTEGRATORS]  # type: ignore[valid-type]

#: each protocol field: its description (unit named) and bounds beyond its type
PROTOCOL_FIELDS: dict[str, tuple[str, dict]] = {
    "grip_force": ("Motor force pressing each finger, N; default (null) the gripper's grip_force (70 for "
                   "the Franka Hand, its continuous force). The response gives the force used.",
                   {"gt": 0, "le": 1e4}),
    "close_speed": ("Free closing speed of each finger, m/s.", {"gt": 0, "le": 10}),
    "close_time": ("Longest the closing phase may take, s.", {"gt": 0, "le": 5}),
    "settle_speed": ("Fingers slower than this count as stopped, m/s.", {"gt": 0, "le": 1}),
    "settle_time": ("How long the fingers must stay stopped to end closing, s.", {"ge": 0, "le": 1}),
    "load_time": ("Gravity on, gripper still, s.", {"ge": 0, "le": 5}),
    "lift_height": ("How far the gripper rises, m.", {"ge": 0, "le": 2}),
    "lift_time": ("Duration of the lift (minimum-jerk profile), s.", {"gt": 0, "le": 10}),
    "shake_axes": ("Shakes in order: translations along the world axes x, y, z, rotations about the "
                   "gripper axes rx, ry, rz through the grasp centre; [] for none.", {"max_length": 12}),
    "shake_amplitude": ("Peak translation of a shake, m.", {"ge": 0, "le": 0.5}),
    "shake_angle": ("Peak rotation of a shake, rad.", {"ge": 0, "le": 3.2}),
    "shake_frequency": ("Frequency of a shake cycle, Hz.", {"ge": 0.1, "le": 100}),
    "shake_cycles": ("Cycles per shake axis.", {"ge": 1, "le": 20}),
    "hold_time": ("Gripper still at the top at the end, s.", {"ge": 0, "le": 10}),
    "max_slip": ("Largest displacement of the object's centre of mass relative to the gripper "
                 "for success, m.", {"gt": 0, "le": 1}),
    "max_rotation": ("Largest rotation of the object relative to the gripper for success, rad.",
                     {"gt": 0, "le": 3.2}),
    "approach_distance": ("Length of the approach path checked for collisions behind the pose, m.",
                          {"ge": 0, "le": 1}),
    "approach_steps": ("Poses checked along the approach path (besides the grasp pose).",
                       {"ge": 0, "le": 100}),
    "gravity": ("Gravity along the object frame's -z, m/s^2.", {"ge": 0, "le": 100}),
    "finger_mass": ("Moving mass of each finger with its drive's reflected inertia, kg.",
                    {"gt": 0, "le": 100}),
    "timestep": ("MuJoCo's time step, s (at most 0.01).", {"ge": 1e-4, "le": 0.01}),
    "integrator": ("MuJoCo's integrator.", {}),
    "impratio": ("MuJoCo's impratio: friction stiffer than the normal force's softness.",
                 {"gt": 0, "le": 1000}),
    "iterations": ("Constraint solver iterations per step.", {"ge": 1, "le": 200}),
    "tolerance": ("Constraint solver tolerance.", {"gt": 0, "le": 1}),
    "noslip_iterations": ("Noslip solver iterations per step (0: off).", {"ge": 0, "le": 100}),
    "contact_timeconst": ("Contacts' solref time constant, s (at least twice the timestep).",
                          {"gt": 0, "le": 1}),
    "contact_solimp": ("Contacts' solimp impedance (d0, dmax, width in m): 0 < d0 <= dmax < 1, width > 0.",
                       {"min_length": 3, "max_length": 3}),
    "multiccd": ("Several contact points per convex pair (flat faces on flat pads).", {}),
    "max_hull_vertices": ("Hull vertices kept per convex part of the object (MuJoCo's maxhullvert).",
                          {"ge": 4, "le": 256}),
    "contact_check_every": ("Steps between checks for lost contact.", {"ge": 1, "le": 100}),
    "contact_grace": ("A pad that touched nothing this long has lost the object, s.", {"ge": 0, "le": 1}),
}

_TYPES = {"float": Number, "float | None": OptionalNumber, "int": int, "bool": bool, "str": Integrator,
          "tuple[str, ...]": list[ShakeAxis], "tuple[float, float, float]": list[Number]}


def _protocol_field(f):
    about, bounds = PROTOCOL_FIELDS[f.name]
    default = f.default if f.default is not MISSING else f.default_factory()
    if isinstance(default, tuple):
        default = list(default)
    examples = {"examples": [default]} if default is not None else {}
    return _TYPES[f.type], Field(default, description=about, **examples, **bounds)


ProtocolUsed = create_model(
    "ProtocolUsed", __base__=Strict, __doc__="Every number of the simulated test (docs/simulation.md), SI units.",
    **{f.name: _protocol_field(f) for f in fields(Protocol)})


class ProtocolSpec(ProtocolUsed):  # type: ignore[valid-type, misc]
    """The simulated test, phase by phase (docs/simulation.md); every field optional,
    defaults as shown. SI units."""

    @model_validator(mode="after")
    def _checked(self):
        try:  # the relations between fields (contact_timeconst >= 2 timestep, ...)
            p = self.protocol()
        except InvalidInput as e:  # named relative to this model (it sits at `protocol`)
            raise InvalidInput(e.field.removeprefix("protocol").lstrip("."), e.reason, e.message,
                               **e.details) from None
        steps = p.duration_s / p.timestep
        if steps > MAX_STEPS:
            raise InvalidInput("", "too_long", f"{steps:.0f} simulated steps per grasp, more than "
                               f"{MAX_STEPS} (duration / timestep)", steps=round(steps), maximum=MAX_STEPS)
        return self

    def protocol(self) -> Protocol:
        """The :class:`graspq.sim.Protocol` (raises InvalidInput naming ``protocol.<field>``)."""
        values = {k: tuple(v) if isinstance(v, list) else v for k, v in self.model_dump().items()}
        return Protocol(**values)


class DecompositionSpec(Strict):
    """How the object's collision geometry is made (MuJoCo collides convex shapes only)."""

    method: Literal["coacd", "convex_hull"] = Field("coacd", description=(
        "coacd: CoACD's approximate convex decomposition with fixed parameters and seed, computed "
        "once per mesh and cached (the first time can take from 0.3 s to minutes on a large scan); "
        "convex_hull: the object's single convex hull (fast, fills concavities)."), examples=["coacd"])


class SimulateSettings(Strict):
    """The simulation's settings: everything but the mesh and the grasps (also the batch
    manifest's ``simulate``)."""

    mass: OptionalNumber = Field(None, ge=1e-4, le=1e3, description=(
        "Mass of the object, kg (1e-4 to 1e3). Give exactly one of mass or density; the inertia is "
        "the mesh's, scaled to it."), examples=[0.603])
    density: OptionalNumber = Field(None, ge=1.0, le=1e5, description=(
        "Uniform density, kg/m^3 (1 to 1e5): mass = density x mesh volume (of the convex hull when "
        "the mesh is not closed)."), examples=[1000.0])
    friction: Number = Field(DEFAULTS.friction, **LIMITS.bounds("friction"), description=(
        "Coulomb friction mu of the pads on the object (dimensionless, > 0); the pads' torsional "
        "friction is 2 mu a / 3 as in the analytic model."), examples=[0.5])
    gripper: ParallelJawSpec | None = Field(None, description=(
        "The parallel-jaw gripper (as in POST /v1/grasps/synthesize: a preset or the custom box "
        "model); default {type: parallel_jaw}, the Franka Emika Hand."), examples=[{"type": "parallel_jaw"}])
    protocol: ProtocolSpec | None = Field(None, description=(
        "The test's phases and MuJoCo settings; omitted fields take the defaults shown."),
        examples=[{"shake_axes": ["x", "rz"], "hold_time": 0.05}])
    decomposition: DecompositionSpec | None = Field(None, description=(
        "The object's collision geometry; default CoACD (cached)."), examples=[{"method": "coacd"}])

    @model_validator(mode="after")
    def _one_of_mass_density(self):
        if (self.mass is None) == (self.density is None):
            field = "density" if self.mass is not None else "mass"
            raise InvalidInput(field, "conflict", "give exactly one of mass or density")
        return self


class SimulateRequest(SimulateSettings):
    mesh_id: MeshId
    grasps: list[RankPose] = Field(min_length=1, description=(
        "Parallel-jaw grasp poses, as POST /v1/grasps/rank takes them and as "
        "POST /v1/grasps/synthesize returns them (each grasp's `pose`, as is): `matrix` (4x4, pose frame "
        "to object frame, m) or `position` (m, object frame) with `quaternion_xyzw` or a 3x3 `matrix`, "
        "or both agreeing (in `pose_frame`: the grasp-centre frame, x the closing axis, z the approach, "
        "or the hand frame), and `opening` (the jaws' start opening, m; default the gripper's maximum). At most "
        "the server's `max_simulate` (200 by default); more: `graspq rank --simulate`."),
        examples=[[{"position": [0.0, 0.0, 0.0], "quaternion_xyzw": [0.0, 0.0, 0.0, 1.0], "opening": 0.06}]])
    pose_frame: PoseFrame = Field("grasp_center", description=POSE_FRAME_ABOUT, examples=["grasp_center"])


class SimulatedGrasp(BaseModel):
    """What happened to one grasp."""

    success: bool = Field(description="Held to the end, within max_slip and max_rotation.", examples=[True])
    reason: Optional[Literal["approach_collision", "no_contact", "contact_lost", "slipped"]] = Field(
        description=("null on success; approach_collision (the open gripper hits the object at the pose "
                     "or on its approach), no_contact (closing did not bring both pads onto the object), "
                     "contact_lost (a pad lost the object, in phase lost_at) or slipped (held, but moved "
                     "or turned too much)."), examples=[None])
    slip_distance: float | None = Field(description=(
        "Displacement of the object's centre of mass relative to the gripper from the end of closing "
        "to the end (or to the loss of contact), m; null when not closed on the object."), examples=[0.0012])
    slip_rotation: float | None = Field(description=(
        "Rotation angle of the object relative to the gripper over the same span, rad."), examples=[0.004])
    lost_at: Optional[Literal[PHASES]] = Field(description=(  # type: ignore[valid-type]
        "The phase in which a pad lost the object (close for no_contact), or null."), examples=[None])
    contact_points: int = Field(description="Object-pad contact points at the end of closing.", examples=[8])
    approach_collision: bool = Field(description="The open gripper hit the object on its approach.",
                                     examples=[False])
    opening: float | None = Field(description="Jaw opening at the end of closing, m (null when not simulated).",
                                  examples=[0.052])
    sim_time_s: float = Field(description="Simulated time, s.", examples=[2.05])
    wall_ms: float = Field(description="Wall-clock time of this grasp, ms.", examples=[31.0])


class DecompositionUsed(BaseModel):
    method: Literal["coacd", "convex_hull"] = Field(description=(
        "coacd, or convex_hull (asked for, or the fallback: see fallback_reason)."), examples=["coacd"])
    parts: int = Field(description="Convex parts of the collision geometry.", examples=[4])
    fallback_reason: str | None = Field(description=(
        "Why the convex hull was used: requested, coacd_unavailable, coacd_failed: <error> or coacd_empty; "
        "null for coacd."), examples=[None])
    seconds: float = Field(description="Time the decomposition took when it was computed, s.", examples=[4.6])
    cached: bool = Field(description="Read from the cache (computed by an earlier request).", examples=[True])
    key: str = Field(description="Cache key: SHA-256 of the mesh's geometry and the parameters.",
                     examples=["ab" * 32])


class SimulateResponse(BaseModel):
    results: list[SimulatedGrasp] = Field(description="One result per grasp, in the request's order.")
    decomposition: DecompositionUsed = Field(description="The collision geometry used.")
    mass: float = Field(description="Mass of the object, kg (given, or density x volume).", examples=[0.603])
    friction: float = Field(description="Pad friction mu used.", examples=[0.5])
    protocol: ProtocolUsed = Field(description=(  # type: ignore[valid-type]
        "The protocol used, every field (grip_force: the force used, the gripper's when not given)."))
    pose_frame: PoseFrame = Field("grasp_center", description="The frame the poses were read in (as asked).")
    center: list[float] = Field(description="The mesh's centre of mass (torque reference of the analytic "
                                            "measures), m.", examples=[[0.0, 0.0, 0.05]])
    torque_scale: float = Field(description="The mesh's torque scale rho, m.", examples=[0.1])
    mujoco_version: str = Field(description="MuJoCo version that simulated.", examples=["3.3.7"])
    timings_ms: dict[str, float] = Field(description=(
        "model (building and compiling the MuJoCo model), grasps (the sum of the grasps' wall_ms) and "
        "total, ms."))
