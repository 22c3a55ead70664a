"""The hand and the models of ``POST /v1/hand/analyze`` (docs/hands.md).

The hand (:class:`HandSpec`: fingers as joints or Jacobians, the object pose) is also
what ``POST /v1/forces`` takes for its joint torque limits. Conventions: SI; twists
``[v; w]``, wrenches ``[f; tau]``; contact normals INTO the object; the grasp map's
torques about ``center`` divided by ``torque_scale`` rho, so object twists are reported
as ``[v; rho w]``.
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import BaseModel, Field, field_validator, model_validator

from graspq.errors import InvalidInput

from .schemas_grasp import UNIT_TOL, GraspRequest, Strict, Vec, unit_length, unit_vector

HAND_LENGTH_MAX = 1e3  # m: bound on joint points and rigid-motion translations
HAND_VALUE_MAX = 1e6  # bound on joint values (rad, m) and Jacobian entries
HAND_JOINTS_MAX = 256  # bound on the total number of joints of a hand (columns of J_h)


def _within(bound: float, what: str):
    """A field validator: every number of a list (or of a list of rows) at most ``bound`` in
    absolute value; None passes."""
    def check(cls, values):
        if values is None:
            return values
        flat = [x for row in values for x in (row if isinstance(row, list) else [row])]
        if any(abs(x) > bound for x in flat):
            raise ValueError(f"{what} must be at most {bound:g} in absolute value")
        return values
    return check


class JointSpec(Strict):
    """One finger joint at the finger's reference configuration (all joint angles 0), palm frame."""

    type: Literal["revolute", "prismatic"] = Field("revolute", description=(
        "revolute (angle in rad about `axis` through `point`) or prismatic (slide in m along `axis`)."),
        examples=["revolute"])
    axis: Vec = Field(min_length=3, max_length=3, description=(
        f"Unit joint axis in the palm frame (length 1 within {UNIT_TOL:g}, then normalised). Dimensionless."),
        examples=[[0.0, 0.0, 1.0]])
    point: Vec | None = Field(None, min_length=3, max_length=3, description=(
        "A point on a revolute joint's axis, palm frame, metres (required for revolute)."),
        examples=[[0.06, 0.0, 0.0]])

    @field_validator("axis")
    @classmethod
    def _unit_axis(cls, v: Vec) -> Vec:
        return unit_vector(v, "axis")

    _point_range = field_validator("point")(_within(HAND_LENGTH_MAX, "point coordinates (m)"))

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

    _value_range = field_validator("joint_angles", "jacobian")(_within(HAND_VALUE_MAX, "values"))

    _tip_range = field_validator("tip")(_within(HAND_LENGTH_MAX, "entries (m)"))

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

    _pose_range = field_validator("object_pose")(_within(HAND_LENGTH_MAX, "entries (m)"))

    @field_validator("fingers")
    @classmethod
    def _joint_count(cls, v):
        # the answer holds n_q x n_q matrices (internal motions, stiffness): keep them small
        n = sum(len(f.joints) if f.joints is not None else len(f.jacobian[0]) for f in v)
        if n > HAND_JOINTS_MAX:
            raise ValueError(f"the hand has {n} joints in all; at most {HAND_JOINTS_MAX} are allowed")
        return v


CURVATURE_MAX = 1e6  # 1/m: a radius of curvature of 1 micrometre
RADIUS_MIN, FINGERTIP_RADIUS_MAX, OBJECT_RADIUS_MAX = 1e-6, 10.0, 1e3  # m


class PrincipalCurvatureSpec(Strict):
    """The object's principal curvatures at a contact and the direction of k1."""

    k1: float = Field(description=(
        "First principal curvature, 1/m (convex positive: +1/R on a sphere of radius R, 0 on a plane)."),
        examples=[50.0])
    k2: float = Field(description="Second principal curvature, 1/m (convex positive).", examples=[0.0])
    d1: Vec = Field(description=(
        f"Unit direction (object frame, dimensionless; length 1 within {UNIT_TOL:g}, then normalised) "
        "along which the curvature is k1, in the "
        "contact's tangent plane: |d1 . n| <= 0.1 (it is projected onto the plane, so that it "
        "survives snap's new normal). k2 is along d2 = n x d1."), examples=[[0.0, 1.0, 0.0]])

    @model_validator(mode="after")
    def _values(self):
        for name in ("k1", "k2"):
            if abs(getattr(self, name)) > CURVATURE_MAX:
                raise InvalidInput(name, "invalid", f"must be at most {CURVATURE_MAX:g} 1/m in absolute value")
        if len(self.d1) != 3:
            raise InvalidInput("d1", "invalid", "must be a 3-vector")
        norm = math.hypot(*self.d1)
        unit_length(norm, "d1", "d1")
        self.d1 = [x / norm for x in self.d1]
        return self


class ObjectCurvatureSpec(Strict):
    """The object's curvature at one contact: exactly one of radius, principal, form, mesh."""

    radius: float | None = Field(None, description=(
        "Locally a sphere of this radius, m (negative for a concave surface)."), examples=[0.02])
    principal: PrincipalCurvatureSpec | None = Field(None, description=(
        "Principal curvatures k1, k2 (1/m, convex positive) and the direction d1 of k1."),
        examples=[{"k1": 50.0, "k2": 0.0, "d1": [0.0, 0.0, 1.0]}])
    form: list[Vec] | None = Field(None, description=(
        "The curvature form (second fundamental form, 1/m, convex positive) as a symmetric 2x2 "
        "matrix in the contact frame's tangent basis [t1, t2] (the frame of contact_forces: "
        "t1 from the contact's `tangent`, or from the axis least aligned with the normal; "
        "t2 = n x t1)."), examples=[[[50.0, 0.0], [0.0, 50.0]]])
    mesh: bool | None = Field(None, description=(
        "true: the principal curvatures of the request's mesh (mesh_id) at the contact point "
        "(meshes/surface.py principal_curvatures, normal-cycle estimate averaged over a ball of "
        "radius `curvature_radius`); the contact must be on the surface (or use snap)."),
        examples=[True])

    @model_validator(mode="after")
    def _one(self):
        given = [k for k in ("radius", "principal", "form", "mesh") if getattr(self, k) not in (None, False)]
        if len(given) != 1:
            raise InvalidInput("radius", "conflict", "give exactly one of radius, principal, form and mesh: true"
                               + (f" (got {', '.join(given)})" if given else ""))
        if self.radius is not None and not RADIUS_MIN <= abs(self.radius) <= OBJECT_RADIUS_MAX:
            raise InvalidInput("radius", "invalid", f"must be between {RADIUS_MIN:g} and {OBJECT_RADIUS_MAX:g} m in absolute value")
        if self.form is not None:
            F = self.form
            if len(F) != 2 or any(len(r) != 2 for r in F):
                raise InvalidInput("form", "invalid", "must be a 2x2 matrix (rows in the tangent basis t1, t2)")
            if any(abs(x) > CURVATURE_MAX for r in F for x in r):
                raise InvalidInput("form", "invalid", f"entries must be at most {CURVATURE_MAX:g} 1/m in absolute value")
            if abs(F[0][1] - F[1][0]) > 1e-9 * max(1.0, abs(F[0][1]), abs(F[1][0])):
                raise InvalidInput("form", "invalid", "must be symmetric")
        return self


class RollingStiffnessSpec(Strict):
    """Fingertips on cartesian springs rolling on the object (solvers/stiffness.py,
    rolling_contact_stiffness): spherical fingertips, hard contacts, preloaded by the
    request's contact_forces; the object's curvature at each contact given as a radius,
    principal curvatures or a 2x2 form, or taken from the mesh."""

    finger_stiffness: list[Vec] = Field(min_length=1, description=(
        "Diagonal of each fingertip's cartesian spring K_dp at its centre, 6 numbers "
        "[k_x, k_y, k_z (N/m), k_rx, k_ry, k_rz (N m/rad)], fingertip frame = object axes; one "
        "entry for every contact, or one per contact."), examples=[[[1000, 1000, 1000, 0.1, 0.1, 0.1]]])
    fingertip_radius: float | list[float] = Field(description=(
        "Radius of the spherical fingertips, m (1e-6 to 10): one for every contact, or one per "
        "contact; each fingertip's centre is p_i - r_i n_i."), examples=[0.005])
    object_radius: float | None = Field(None, description=(
        "Radius of curvature of the object at every contact, m (a sphere; negative for a concave "
        "surface; 1e-6 to 1e3 in absolute value). Give this or object_curvature."), examples=[0.02])
    object_curvature: list[ObjectCurvatureSpec] | None = Field(None, min_length=1, description=(
        "The object's curvature at the contacts, one entry for every contact or one per contact: "
        "each a radius, principal curvatures, a 2x2 form or mesh: true. Give this or object_radius."),
        examples=[[{"mesh": True}]])
    curvature_radius: float | None = Field(None, description=(
        "Radius of the ball that mesh curvatures are averaged over, m (at most the mesh's "
        "characteristic length); default about four triangles across "
        "(meshes/surface.py default_curvature_radius)."), examples=[0.005])

    @model_validator(mode="after")
    def _values(self):
        if any(len(k) != 6 or any(not 0 <= x <= 1e12 for x in k) for k in self.finger_stiffness):
            raise InvalidInput("finger_stiffness", "invalid", "each entry must be 6 numbers from 0 to 1e12")
        r = self.fingertip_radius
        radii = r if isinstance(r, list) else [r]
        if not radii or any(not RADIUS_MIN <= x <= FINGERTIP_RADIUS_MAX for x in radii):
            raise InvalidInput("fingertip_radius", "invalid", f"must be between {RADIUS_MIN:g} and {FINGERTIP_RADIUS_MAX:g} m "
                               "(one number, or a non-empty list)")
        if (self.object_radius is None) == (self.object_curvature is None):
            raise InvalidInput("object_radius", "conflict", "give exactly one of object_radius and object_curvature")
        if self.object_radius is not None and not RADIUS_MIN <= abs(self.object_radius) <= OBJECT_RADIUS_MAX:
            raise InvalidInput("object_radius", "invalid", f"must be between {RADIUS_MIN:g} and {OBJECT_RADIUS_MAX:g} m "
                               "in absolute value")
        if self.curvature_radius is not None:
            if not 0 < self.curvature_radius <= 1e3:
                raise InvalidInput("curvature_radius", "invalid", "must be positive and at most 1e3 m")
            if not any(c.mesh for c in self.object_curvature or []):
                raise InvalidInput("curvature_radius", "conflict", "only used with object_curvature entries mesh: true")
        return self


class StiffnessSpec(Strict):
    """Contact and joint stiffnesses for the classical grasp stiffness K = G (K_c^-1 + J_h K_q^-1 J_h^T)^-1 G^T,
    and/or fingertip springs for the rolling-contact object stiffness K_obj."""

    contact: float | list[float] | list[list[float]] | None = Field(None, description=(
        "Contact stiffness K_c in the stacked B_c coordinates of all contacts (e.g. [f_t1, f_t2, "
        "f_n] of a hard contact, + tau_n soft, [f_n] frictionless; n_c of them): one number for "
        "every coordinate, a diagonal (one per coordinate), or the full symmetric positive "
        "definite n_c x n_c matrix (rows and columns in that stacked order, coupling the "
        "coordinates); N/m (N m/rad for a soft finger's torsion, N/rad across)."),
        examples=[1000.0, [1000.0, 1000.0, 2000.0],
                  [[1000.0, 200.0, 0.0], [200.0, 1000.0, 0.0], [0.0, 0.0, 2000.0]]])
    joint: float | list[float] | list[list[float]] | None = Field(None, description=(
        "Joint stiffness K_q over all n_q joints (fingers in order, each finger's joints in "
        "order): one number for every joint, a diagonal (one per joint), or the full symmetric "
        "positive definite n_q x n_q matrix (e.g. tendon-coupled joints); N m/rad (N/m for "
        "prismatic joints, N/rad between a prismatic and a revolute joint). Omit for rigid "
        "joints (then K = G K_c G^T)."),
        examples=[5.0, [2.0, 2.0, 1.0], [[2.0, 0.5, 0.0], [0.5, 2.0, 0.5], [0.0, 0.5, 1.0]]])
    rolling: RollingStiffnessSpec | None = Field(None, description=(
        "Fingertip springs and curvatures for the rolling-contact K_obj (needs contact_forces, hard "
        "contacts)."), examples=[{"finger_stiffness": [[1000, 1000, 1000, 0.1, 0.1, 0.1]],
                                  "fingertip_radius": 0.005, "object_radius": 0.03},
                                 {"finger_stiffness": [[1000, 1000, 1000, 0.1, 0.1, 0.1]],
                                  "fingertip_radius": [0.004, 0.005, 0.006],
                                  "object_curvature": [{"mesh": True}]}])

    @field_validator("contact", "joint", mode="before")
    @classmethod
    def _shape(cls, v):
        """Name the field (not a union member) when the value is neither a number, a list of
        numbers nor a list of lists of numbers."""
        def num(x):
            return isinstance(x, (int, float)) and not isinstance(x, bool)
        if v is None or num(v) or (isinstance(v, list) and (all(num(x) for x in v) or all(
                isinstance(r, list) and all(num(x) for x in r) for r in v))):
            return v
        raise ValueError("must be one number, a list of numbers (a diagonal) or a square matrix (a list "
                         "of rows of numbers)")

    @model_validator(mode="after")
    def _positive(self):
        if self.contact is None and self.rolling is None:
            raise InvalidInput("contact", "conflict", "give contact (classical stiffness) and/or rolling")
        if self.contact is None and self.joint is not None:
            raise InvalidInput("contact", "required", "required with joint")
        for name in ("contact", "joint"):
            v = getattr(self, name)
            if isinstance(v, list) and v and isinstance(v[0], list):  # a full matrix
                if any(len(row) != len(v) for row in v):
                    raise InvalidInput(name, "invalid", f"a matrix must be square (n rows of n numbers), got rows of "
                                       f"lengths {sorted({len(row) for row in v})} for {len(v)} rows")
                if any(abs(x) > 1e12 for row in v for x in row):
                    raise InvalidInput(name, "invalid", "matrix entries must be at most 1e12 in absolute value")
                continue  # size, symmetry and positive definiteness: domain_hand (it knows n_c, n_q)
            values = [] if v is None else (v if isinstance(v, list) else [v])
            if any(not 0 < x <= 1e12 for x in values) or (isinstance(v, list) and not v):
                raise InvalidInput(name, "invalid", "stiffnesses must be positive and at most 1e12 (a non-empty list, "
                                   "one number or a square matrix)")
        return self


class HandAnalyzeRequest(GraspRequest):
    hand: HandSpec = Field(description="The fingers (joint twists and angles, or Jacobians) and the object pose.",
                           examples=[{"fingers": [{"joints": [{"type": "prismatic", "axis": [0, 0, 1]}]}]}])
    contact_forces: list[Vec] | None = Field(None, description=(
        "Optional contact forces, one list per contact in its B_c coordinates ([f_t1, f_t2, f_n] "
        "hard, + tau_n soft, [f_n] frictionless), N (N m for tau_n): the answer gives the joint "
        "torques tau = J_h^T f that hold them."), examples=[[[0.0, 0.0, 3.27]]])
    @field_validator("contact_forces")
    @classmethod
    def _force_range(cls, v):
        if v is not None and any(abs(x) > 1e9 for row in v for x in row):
            raise ValueError("contact forces must be at most 1e9 (N, N m) in absolute value")
        return v

    stiffness: StiffnessSpec | None = Field(None, description=(
        "Optional contact and joint stiffnesses: the answer then includes the grasp stiffness K."),
        examples=[{"contact": 1000.0, "joint": 5.0}])


class HandMeasuresModel(BaseModel):
    sigma_min: float = Field(description=(
        "Smallest of the D singular values of H_O = (G^+)^T J_h, m/s of [v; rho w] per unit joint "
        "rate; 0 when the grasp is not manipulable (some object motion needs infinite joint rates)."),
        examples=[0.008])
    ellipsoid_volume: float = Field(description=(
        "sqrt(det(H_O H_O^T)): the product of the D singular values, (m/s)^D; 0 when not manipulable."),
        examples=[4.7e-11])
    uniformity: float | None = Field(None, description=(
        "sigma_max / sigma_min of H_O (dimensionless); left out when sigma_min = 0."), examples=[6.4])
    singular_values: list[float] = Field(description="The D singular values of H_O, largest first, m/s per unit joint rate.",
                                         examples=[[0.038, 0.038, 0.024, 0.017, 0.017, 0.017]])


class PrincipalCurvatureModel(BaseModel):
    k1: float = Field(description="Larger principal curvature, 1/m (convex positive).", examples=[50.3])
    k2: float = Field(description="Smaller principal curvature, 1/m (convex positive).", examples=[49.6])
    d1: list[float] = Field(description="Unit direction of k1 in the tangent plane, object frame.",
                            examples=[[0.0, 0.0, 1.0]])
    d2: list[float] = Field(description="Unit direction of k2, d2 = n x d1 (object frame).",
                            examples=[[0.0, 1.0, 0.0]])
    source: str = Field(description="Where it came from: object_radius, radius, principal, form or mesh.",
                        examples=["mesh"])


class RollingStiffnessModel(BaseModel):
    K: list[list[float]] | None = Field(description=(
        "K_obj (6 x 6), SI (N/m, N/rad, N m/rad), about center in object axes: dW = -K_obj [dp; dphi]. "
        "Null when singular."), examples=[[[2000.0, 0, 0, 0, 0, 0]]])
    status: str = Field(description="ok, singular_xi_dp or singular_relative_curvature.", examples=["ok"])
    message: str = Field(description="What was singular, naming the contact; empty when ok.", examples=[""])
    object_curvatures: list[PrincipalCurvatureModel] = Field(description=(
        "The object's curvature used at each contact, as principal curvatures and directions."),
        examples=[[{"k1": 50.3, "k2": 49.6, "d1": [0.0, 0.0, 1.0], "d2": [0.0, 1.0, 0.0], "source": "mesh"}]])
    curvature_radius: float | None = Field(None, description=(
        "Ball radius the mesh curvatures were averaged over, m; only when some came from the mesh."),
        examples=[0.0019])


class StiffnessModel(BaseModel):
    K: list[list[float]] | None = Field(None, description=(
        "Grasp stiffness (D x D), wrench change per object displacement [dp; dphi] about center: "
        "N/m in the force block; torque rows and rotation columns in G's scaled coordinates "
        "(torque / rho per rho x rotation, i.e. N/m too). Null when singular."),
        examples=[[[1802.2, 0, 0, 0, 303.0, 0]]])
    status: str | None = Field(None, description=(
        "Classical stiffness: ok, or singular_compliance (some contact displacement is rigid)."),
        examples=["ok"])
    form: str | None = Field(None, description="Which equivalent formula was used (docs/stiffness.md).",
                             examples=["woodbury"])
    rolling: RollingStiffnessModel | None = Field(None, description="With stiffness.rolling: the rolling-contact K_obj.",
                                                  examples=[{"status": "singular_xi_dp", "message": "contact 2: Xi_dp is not invertible"}])


class HandAnalyzeResponse(BaseModel):
    hand_jacobian: list[list[float]] = Field(description=(
        "J_h (n_f x n_q): each contact's finger velocity in its contact frame along the B_c "
        "coordinates, per unit joint rate (m/s, rad/s for a soft finger's spin)."),
        examples=[[[-0.03, 0.0, 0.0], [0.0, -0.03, -0.03], [0.0, -0.05, 0.0]]])
    grasp_map: list[list[float]] = Field(description="G (D x n_f), torque rows divided by rho (dimensionless force rows, 1/rho times metres torque rows).",
                                       examples=[[[0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]])
    rank: int = Field(description="Numerical rank of J_h (dimensionless).", examples=[9])
    manipulable: bool = Field(description=(
        "R(G^T) within R(J_h): every object motion can be produced by the fingers (J_h theta_dot = G^T v~)."),
        examples=[True])
    unreachable_motions: list[list[float]] = Field(description=(
        "Orthonormal object twists [v; rho w] (D each, m/s, unit length) the hand cannot produce; empty when "
        "manipulable."), examples=[[[0.0, 0.0, 0.0, 1.0, 0.0, 0.0]]])
    internal_motions: list[list[float]] = Field(description=(
        "Orthonormal basis of N(J_h), one joint-rate vector (n_q, rad/s or m/s, unit length) per entry: finger "
        "motions that move no contact."), examples=[[[0.0, 0.2, -0.4, 0.0, 0.0, -0.4, 0.8, 0.0]]])
    structural_forces: list[list[float]] = Field(description=(
        "Orthonormal basis of N(J_h^T), one stacked contact-force vector (n_f) per entry: forces the "
        "hand's structure holds with zero joint torque (N, N m for torsion; unit length)."),
        examples=[[[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]]])
    measures: HandMeasuresModel = Field(description="Hand-configuration measures of H_O = (G^+)^T J_h.",
                                         examples=[{"sigma_min": 0.017, "ellipsoid_volume": 1.8e-10, "uniformity": 2.25,
                                                    "singular_values": [0.038, 0.038, 0.024, 0.017, 0.017, 0.017]}])
    joint_torques: list[float] | None = Field(None, description=(
        "tau = J_h^T f for the given contact_forces, N m (N for prismatic joints), fingers in order."),
        examples=[[0.0, -0.0467, 0.02]])
    stiffness: StiffnessModel | None = Field(None, description="With `stiffness` in the request.",
                                            examples=[{"K": [[1802.2, 0, 0, 0, 303.0, 0]], "status": "ok", "form": "woodbury"}])
    joints_per_finger: list[int] = Field(description="Number of joints (columns of J_h) of each finger.",
                                         examples=[[3, 3, 3]])
    force_coordinates: list[int] = Field(description="Width of each contact's wrench basis B_c (rows of J_h).",
                                         examples=[[3, 3, 3]])
    contacts_in_palm: list[list[float]] = Field(description="Contact positions in the palm frame, m.",
                                              examples=[[[0.03, 0.0, 0.05]]])
    fingertips: list[list[float] | None] = Field(description=(
        "Each finger's current fingertip position by the product of exponentials (palm frame, m), "
        "null when the finger has no `tip` or is given by its Jacobian."), examples=[[[0.03, 0.0, 0.05], None]])
    center: list[float] = Field(description="Torque reference point used, metres (object frame).",
                              examples=[[0.0, 0.0, 0.0]])
    torque_scale: float = Field(description="Torque scale rho used, metres.", examples=[0.03])
    timings_ms: dict[str, float] = Field(description="Computation time, milliseconds.",
                                         examples=[{"total": 2.1}])
