"""Domain functions behind the routes: plain data in, plain data out, no HTTP.

Each takes a validated request model and the mesh store, and raises
:class:`DomainError` (a field and a reason) for inputs only the math can reject.
Solver trouble is reported as a result status, never raised.
"""

from __future__ import annotations

import time

import numpy as np

from graspq import solvers
from graspq.meshes.gripper import ParallelJawGripper
from graspq.meshes.loading import LoadedMesh
from graspq.meshes.mass import rigid_body
from graspq.meshes.parallel_jaw import JawGrasps
from graspq.meshes.metrics import needs_robust
from graspq.meshes.ranking import rank_grasps
from graspq.meshes.robust import Perturbation
from graspq.meshes.surface import snap_contacts
from graspq.meshes.synthesis import computed_quality, synthesize_parallel_jaw, synthesize_point_contacts
from graspq.solvers.constraints import allowed_motions, constraint_jacobian
from graspq.solvers.dynamics import (
    MotionState,
    RigidBody,
    acceleration_wrench_rate,
    dynamic_external_wrench,
)
from graspq.solvers.load_limit import max_load

from . import schemas as S
from .analyze import AnalyzeError, _plain, build_grasp
from .measures import timer, quality_measures
from graspq.service.store import MeshStore  # TODO(arch): a mesh-source protocol


class DomainError(ValueError):
    def __init__(self, field: str, reason: str, message: str, status: int = 422):
        super().__init__(f"{field}: {message}")
        self.field, self.reason, self.message, self.status = field, reason, message, status


def upload_mesh(store: MeshStore, data: bytes, fmt: str, units: str, scale: float,
                filename: str | None) -> tuple[dict, bool]:
    return store.put(data, fmt, units, scale, filename)


def _grasp(req: S.GraspRequest, store: MeshStore):
    """(grasp, cone_edges, snapped contacts or None) from the common grasp fields."""
    d = req.model_dump(exclude_none=True, exclude={"mesh_id", "snap", "metrics", "primitive_wrenches",
                                                  "external_wrenches", "objective",
                                                  "max_normal_force"})
    snapped = None
    if req.mesh_id is not None:
        lm: LoadedMesh = store.get(req.mesh_id)
        if any(len(c.position) != 3 for c in req.contacts) or req.dimension == 2:
            raise DomainError("dimension", "mesh_needs_3d", "a mesh_id needs 3-D contacts")
        defaults = lm.grasp_defaults()
        d.setdefault("center", defaults["center"].tolist())
        d.setdefault("torque_scale", defaults["torque_scale"])
        if req.snap:
            p, n = snap_contacts(lm.mesh, np.array([c.position for c in req.contacts]))
            for c, pi, ni in zip(d["contacts"], p, n):
                c["position"], c["normal"] = pi.tolist(), (ni / np.linalg.norm(ni)).tolist()
            snapped = [S.Contact(**c) for c in d["contacts"]]
    elif req.snap:
        raise DomainError("snap", "needs_mesh", "snap: true needs a mesh_id")
    try:
        grasp, m = build_grasp(d)
    except AnalyzeError as exc:
        field, _, msg = str(exc).partition(": ")
        if not msg:
            field, msg = "contacts", str(exc)
        raise DomainError(field.split(" ")[0] if " " not in field else "contacts", "invalid", msg) from None
    return grasp, m, snapped


def _frame(grasp: solvers.Grasp) -> dict:
    return {"center": np.asarray(grasp.center[0]).tolist(), "torque_scale": float(grasp.torque_scale[0])}


def grasp_map(req: S.GraspMapRequest, store: MeshStore) -> dict:
    t: dict = {}
    with timer(t, "total"):
        grasp, m, snapped = _grasp(req, store)
        G = solvers.grasp_map(grasp)
        out = {"grasp_map": G, "rank": int(solvers.numerical_rank(G)), "wrench_dim": grasp.wrench_dim,
               "force_coordinates": [int(solvers.wrench_basis(mo, grasp.dim).shape[1])
                                     for mo in grasp.models],
               **_frame(grasp), "contacts": snapped}
        if req.primitive_wrenches:
            out["primitive_wrenches"] = np.asarray(solvers.primitive_wrenches(grasp, m)).T
    out["timings_ms"] = t
    return _plain(out)


def quality(req: S.QualityRequest, store: MeshStore, time_limit: float = 10.0) -> dict:
    """The /v1/quality measures; each closure solver call stops after ``time_limit`` s."""
    t: dict = {}
    t0 = time.perf_counter()
    grasp, m, snapped = _grasp(req, store)
    out: dict = {"wrench_dim": grasp.wrench_dim, "cone_edges": m, **_frame(grasp), "contacts": snapped}
    out.update(quality_measures(grasp, m, set(req.metrics or S.QUALITY_METRICS), t, time_limit)[0])
    t["total"] = (time.perf_counter() - t0) * 1e3
    out["timings_ms"] = t
    return _plain(out)


def _body(req: S.ForcesRequest, store: MeshStore) -> tuple[RigidBody, bool]:
    """The RigidBody of ``req.body``, from the mesh when there is one."""
    b = req.body
    where = "body.inertia" if b.inertia is not None else "body"
    try:
        if req.mesh_id is not None:
            return rigid_body(store.get(req.mesh_id), mass=b.mass, density=b.density,
                              inertia=b.inertia, center_of_mass=b.center_of_mass)
        if b.density is not None:
            raise DomainError("body.density", "needs_mesh", "density needs a mesh_id (for the volume); "
                              "give mass and inertia instead")
        if b.inertia is None:
            raise DomainError("body.inertia", "required", "required without a mesh_id")
        com = np.zeros(3) if b.center_of_mass is None else b.center_of_mass
        return RigidBody(b.mass, b.inertia, com), False
    except ValueError as exc:
        if isinstance(exc, DomainError):
            raise
        raise DomainError(where, "invalid", str(exc)) from None


def _motion_states(req: S.ForcesRequest) -> tuple[MotionState, str]:
    """All motion states of the request as one batched MotionState, and the field name."""
    name = "motion" if req.motion is not None else "trajectory"
    specs = [req.motion] if req.motion is not None else req.trajectory
    rotations = []
    for i, st in enumerate(specs):
        where = name if name == "motion" else f"trajectory[{i}]"
        rows = st.rotation or []
        if any(len(r) != len(rows) for r in rows):  # ragged rows: no array to check
            raise DomainError(f"{where}.rotation", "shape", "must be 3x3 or 4x4")
        R = np.eye(3) if st.rotation is None else np.array(st.rotation, float)
        if R.shape not in ((3, 3), (4, 4)):
            raise DomainError(f"{where}.rotation", "shape", "must be 3x3 or 4x4")
        R = R[:3, :3]
        if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) <= 0:
            raise DomainError(f"{where}.rotation", "not_rotation", "is not a proper rotation (R^T R = I, det R = 1)")
        rotations.append(R)
    return MotionState(np.array(rotations), *(np.array([getattr(st, f) for st in specs], float)
                                              for f in ("linear_acceleration", "angular_velocity",
                                                        "angular_acceleration", "gravity"))), name


def _max_acceleration(req, grasp, body, states, environment, time_limit, torque_kw=None) -> list[dict]:
    spec = req.max_acceleration
    f_max = spec.max_normal_force if spec.max_normal_force is not None else req.max_normal_force
    c = grasp.center[0]
    W0 = dynamic_external_wrench(body, states, c)
    W1 = np.array([acceleration_wrench_rate(body, R, spec.direction, c) for R in states.rotation])
    limits = max_load(grasp, W0, W1, f_max, environment=environment, time_limit=time_limit,
                      **(torque_kw or {}))  # the hand's joint torque limits hold here too
    d = np.array(spec.direction, float)
    # along a 3-D direction: the state's own acceleration along it plus s
    along = states.linear_acceleration @ (d / np.linalg.norm(d)) if len(d) == 3 else np.full(len(limits), np.nan)
    return [{"status": r.status, "value": r.value, "total_acceleration": r.value + a0, "max_normal_force": f_max,
             "normal_forces": r.normal_forces, "constraint_forces": r.constraint_forces, "residual": r.residual,
             "solve_ms": r.solve_ms} for r, a0 in zip(limits, along)]


def _torque_limits(req: S.ForcesRequest, grasp) -> dict:
    """``hand_jacobian`` and ``torque_limits`` for optimal_forces from ``hand`` and ``joint_torque_limits``."""
    if req.hand is None:
        return {}
    from .domain_hand import hand_jacobian_of

    J, _, _ = hand_jacobian_of(req, grasp)
    if len(req.joint_torque_limits) != J.shape[1]:
        raise DomainError("joint_torque_limits", "wrong_length",
                          f"must have one limit per joint of the hand ({J.shape[1]}), got {len(req.joint_torque_limits)}")
    return {"hand_jacobian": J, "torque_limits": np.array(req.joint_torque_limits, float)}


def _torque_report(rep) -> dict | None:
    if rep is None:
        return None
    return {"cause": rep.cause, "required_scaling": rep.required_scaling, "torques": rep.torques,
            "utilisation": rep.utilisation, "binding": rep.binding}


def forces(req: S.ForcesRequest, store: MeshStore, time_limit: float = 10.0) -> dict:
    """Optimal contact forces; each solver call stops after ``time_limit`` s (status time_limit)."""
    t: dict = {}
    t0 = time.perf_counter()
    grasp, m, snapped = _grasp(req, store)
    D = grasp.wrench_dim
    extra: dict = {}
    body = states = environment = None
    if req.external_wrenches is not None:
        for i, w in enumerate(req.external_wrenches):
            if len(w) != D:
                raise DomainError(f"external_wrenches[{i}]", "wrong_length",
                                  f"must have {D} numbers ([force; torque] in {grasp.dim}-D)")
        W = np.array(req.external_wrenches, float)
    else:
        if grasp.dim != 3:
            raise DomainError("motion" if req.motion is not None else "trajectory", "needs_3d",
                              "motion states need 3-D contacts")
        body, approximate = _body(req, store)
        states, where = _motion_states(req)
        with np.errstate(over="ignore", invalid="ignore"):
            W = dynamic_external_wrench(body, states, grasp.center[0])
        if not np.isfinite(W).all():
            raise DomainError(where, "out_of_range", "the Newton-Euler wrench of this motion and body "
                              "overflows; check the accelerations, angular velocity, gravity and body")
        extra["body"] = {"mass": body.mass, "center_of_mass": body.center_of_mass,
                         "inertia": body.inertia, "approximate": approximate}
    if req.environment is not None:
        for i, e in enumerate(req.environment):
            for f in ("position", "normal"):
                if len(getattr(e, f)) != grasp.dim:
                    raise DomainError(f"environment[{i}].{f}", "dimension", f"must have {grasp.dim} numbers")
        environment = (np.array([e.position for e in req.environment], float),
                       np.array([e.normal for e in req.environment], float))
    torque_kw = _torque_limits(req, grasp)
    try:
        results = solvers.optimal_forces(grasp, W,
                                         objective=req.objective, max_normal_force=req.max_normal_force,
                                         time_limit=time_limit, environment=environment, **torque_kw)
    except ValueError as exc:
        raise DomainError("objective", "invalid", str(exc)) from None
    limits = [None] * len(results)
    if req.max_acceleration is not None:
        try:
            limits = _max_acceleration(req, grasp, body, states, environment, time_limit, torque_kw)
        except ValueError as exc:
            raise DomainError("max_acceleration", "invalid", str(exc)) from None
    extra["internal_basis"] = solvers.internal_force_basis(grasp)
    if environment is not None:
        J_f = constraint_jacobian(*environment, grasp.center[0], float(grasp.torque_scale[0]))
        extra.update(constraint_jacobian=J_f, allowed_motions=allowed_motions(J_f))
    out = []
    for r, w, lim in zip(results, W, limits):
        forces_ = None
        if r.per_contact is not None and r.object_forces is not None:
            forces_ = [{"contact_frame": pc, "object_frame": of}
                       for pc, of in zip(r.per_contact, r.object_forces)]
        out.append({"status": r.status, "objective_value": r.objective_value, "forces": forces_,
                    "internal_part": r.internal, "friction_margins": r.friction_margins,
                    "torsion_margins": r.torsion_margins, "residual": r.residual,
                    "certificate": getattr(r, "certificate", None), "solve_ms": r.solve_ms,
                    "external_wrench": w, "manipulating_part": r.particular,
                    "internal_coordinates": r.internal_coordinates, "hand_wrench": r.hand_wrench,
                    "constraint_forces": r.constraint_forces, "environment_wrench": r.environment_wrench,
                    "force_controlled_wrench": r.force_controlled,
                    "position_controlled_wrench": r.position_controlled, "max_acceleration": lim,
                    "joint_torques": r.joint_torques, "torque_limit": _torque_report(r.torque_limit)})
    t["total"] = (time.perf_counter() - t0) * 1e3
    return _plain({"results": out, "objective": req.objective, **_frame(grasp),
                   "contacts": snapped, "timings_ms": t, **extra})


# ------------------------------------------------------------------------ grasps

def _perturbation(spec: S.RobustSpec | None) -> Perturbation | None:
    if spec is None:
        return None
    return Perturbation(samples=spec.samples, position_sigma=spec.position_sigma,
                        normal_sigma=spec.normal_sigma, friction_sigma=spec.friction_sigma)


def _robust_stats(rq, i: int):
    if rq is None:
        return None
    return {"mean_epsilon": rq.mean_epsilon[i], "lower_epsilon": rq.lower_epsilon[i],
            "std_epsilon": rq.std_epsilon[i],
            "force_closure_probability": rq.force_closure_probability[i], "samples": rq.samples}


def _contacts(P, N, model, mu, gamma) -> list[dict]:
    return [{"position": p, "normal": (n / np.linalg.norm(n)), "model": model, "friction": mu,
             "torsional_friction": gamma} for p, n in zip(P, N)]


def _fill_quality(grasps: list[dict], dflt: dict, m: int, wanted: set[str], known: dict) -> None:
    """Set each synthesised grasp's ``quality`` to the /v1/quality measures of its contacts:
    those synthesis computed (``known``, per grasp in order) as they are, the others in
    one batched call per measure (every grasp of a synthesis has the same contact models)."""
    cs = [g["contacts"] for g in grasps]
    field = lambda name: np.array([[c[name] for c in contacts] for contacts in cs], float)  # noqa: E731
    batch = solvers.make_grasp(field("position"), field("normal"), friction=field("friction"),
                               torsional_friction=field("torsional_friction"), model=cs[0][0]["model"],
                               center=dflt["center"], torque_scale=dflt["torque_scale"])
    for g, q in zip(grasps, quality_measures(batch, m, wanted, known=known)):
        g["quality"] = q


def synthesize(req: S.SynthesizeRequest, store: MeshStore) -> dict:
    t: dict = {}
    t0 = time.perf_counter()
    lm = store.get(req.mesh_id)
    dflt = lm.grasp_defaults()
    rob = _perturbation(req.robust)
    grasps = []
    considered = None
    g = req.gripper
    try:
        if isinstance(g, S.ParallelJawSpec):
            geometry = {k: v for k, v in g.model_dump(exclude={"type"}).items() if v is not None}
            try:
                gripper = ParallelJawGripper(**geometry)
            except ValueError as exc:
                raise DomainError("gripper", "invalid", str(exc)) from None
            kw = dict(count=req.count, gripper=gripper, friction=req.friction,
                      cone_edges=req.cone_edges, seed=req.seed)
            r = synthesize_parallel_jaw(lm.mesh, dflt["center"], dflt["torque_scale"],
                                        metric=req.metric, robust=rob, **kw)
            considered = r.candidates_considered
            poses, quats = r.grasps.poses(), r.grasps.quaternions()
            for i in range(len(r.grasps)):
                grasps.append({
                    "rank": i,
                    "contacts": _contacts(r.contacts.positions[i], r.contacts.normals[i], "soft",
                                          r.friction, r.torsional_friction),
                    "pose": {"matrix": poses[i], "position": poses[i][:3, 3], "quaternion_xyzw": quats[i],
                             "opening": r.grasps.opening[i]},
                    "robust": _robust_stats(r.robust, i)})
        else:
            r = synthesize_point_contacts(lm.mesh, dflt["center"], dflt["torque_scale"], k=g.count,
                                          count=req.count, model=g.model, friction=req.friction,
                                          torsional_friction=g.torsional_friction if g.model == "soft" else 0.0,
                                          robust=rob, cone_edges=req.cone_edges, seed=req.seed,
                                          metric=req.metric)
            for i in range(len(r.positions)):
                grasps.append({"rank": i,
                               "contacts": _contacts(r.positions[i], r.normals[i], r.model, r.friction,
                                                     r.torsional_friction),
                               "robust": _robust_stats(r.robust, i)})
    except ValueError as exc:
        msg = str(exc)
        if "robust" in msg or "gripper" in msg or "point-contact" in msg or "surface" in msg:
            field = "robust" if "robust" in msg else "gripper"
            raise DomainError(field, "invalid", msg) from None
        if "torsional_friction" in msg:  # soft jaw pads with friction 0 have no torsion
            raise DomainError("friction", "invalid", f"{msg} (for a parallel jaw, gamma = 2 mu a / 3 "
                              "needs friction > 0)") from None
        raise
    if grasps:
        with timer(t, "quality"):
            _fill_quality(grasps, dflt, req.cone_edges, set(req.quality_metrics), computed_quality(r))
    t["total"] = (time.perf_counter() - t0) * 1e3
    return _plain({"grasps": grasps, "metric": req.metric, "center": dflt["center"],
                   "torque_scale": dflt["torque_scale"], "candidates_considered": considered,
                   "timings_ms": t})


def _rotation(pose: S.RankPose, i: int) -> np.ndarray:
    if pose.quaternion_xyzw is not None:
        x, y, z, w = pose.quaternion_xyzw
        n = np.sqrt(x * x + y * y + z * z + w * w)
        if abs(n - 1.0) > 1e-6:
            raise DomainError(f"grasps[{i}].quaternion_xyzw", "not_unit", f"has length {n:.6g}; must be 1")
        x, y, z, w = np.array([x, y, z, w]) / n
        return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    rows = pose.matrix
    if len(rows) not in (3, 4) or any(len(r) != len(rows) for r in rows):
        raise DomainError(f"grasps[{i}].matrix", "shape", "must be 3x3 or 4x4")
    M = np.array(rows, float)
    if M.shape not in ((3, 3), (4, 4)):
        raise DomainError(f"grasps[{i}].matrix", "shape", "must be 3x3 or 4x4")
    R = M[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise DomainError(f"grasps[{i}].matrix", "not_rotation", "rotation part is not a proper rotation")
    return R


def rank(req: S.RankRequest, store: MeshStore) -> dict:
    t: dict = {}
    t0 = time.perf_counter()
    lm = store.get(req.mesh_id)
    dflt = lm.grasp_defaults()
    kinds = {type(g) for g in req.grasps}
    if len(kinds) != 1:
        raise DomainError("grasps", "mixed", "give either contact sets or poses, not both")
    if kinds == {S.RankContacts}:
        k = len(req.grasps[0].contacts)
        for i, g in enumerate(req.grasps):
            if len(g.contacts) != k:
                raise DomainError(f"grasps[{i}].contacts", "count", f"every contact set needs {k} contacts")
            for j, c in enumerate(g.contacts):
                if len(c.position) != 3 or len(c.normal) != 3:
                    raise DomainError(f"grasps[{i}].contacts[{j}]", "dimension", "needs 3-D position and normal")
        P = np.array([[c.position for c in g.contacts] for g in req.grasps], float)
        N = np.array([[c.normal for c in g.contacts] for g in req.grasps], float)
        candidates = (P, N / np.linalg.norm(N, axis=-1, keepdims=True))
    else:
        Rs = np.array([_rotation(g, i) for i, g in enumerate(req.grasps)])
        candidates = JawGrasps(np.array([g.position for g in req.grasps], float), Rs[:, :, 0].copy(),
                               np.array([g.opening for g in req.grasps], float), Rs[:, :, 2].copy())
    if needs_robust(req.metric) and req.robust is None:
        raise DomainError("robust", "required", f"metric {req.metric} needs robust")
    kw = {} if req.robust is None else {"robust": _perturbation(req.robust)}
    try:
        r = rank_grasps(lm.mesh, candidates, req.metric, dflt["center"], dflt["torque_scale"],
                        friction=req.friction, model=req.contact_model,
                        torsional_friction=req.torsional_friction, cone_edges=req.cone_edges,
                        seed=req.seed, **kw)
    except ValueError as exc:
        raise DomainError("grasps", "invalid", str(exc)) from None
    results = [{"index": int(i), "value": v if np.isfinite(v) else None, "valid": bool(ok)}
               for i, v, ok in zip(r.order, r.value.tolist(), r.valid)]
    t["total"] = (time.perf_counter() - t0) * 1e3
    return _plain({"metric": req.metric, "results": results, "timings_ms": t})
