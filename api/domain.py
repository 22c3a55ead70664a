"""Domain functions behind the routes: plain data in, plain data out, no HTTP.

Each takes a validated request model and a mesh source, builds its inputs with
:mod:`graspq.api.pipeline` and raises :class:`~graspq.errors.GraspQError` (a field
and a reason) for inputs only the math can reject. Solver trouble is reported as a
result status, never raised.
"""

from __future__ import annotations

import time

import numpy as np

from graspq import solvers
from graspq.errors import InvalidInput
from graspq.limits import DEFAULTS
from graspq.meshes.metrics import needs_robust, needs_task
from graspq.meshes.ranking import rank_grasps
from graspq.meshes.synthesis import computed_quality, synthesize_parallel_jaw, synthesize_point_contacts
from graspq.solvers.constraints import allowed_motions, constraint_jacobian
from graspq.solvers.dynamics import acceleration_wrench_rate, dynamic_external_wrench
from graspq.solvers.load_limit import max_load
from graspq.solvers.rotations import quaternion_from_matrix

from . import pipeline as P
from . import schemas as S
from .measures import quality_measures, timer
from .mesh_source import MeshSource
from .output import frame, plain


def grasp_map(req: S.GraspMapRequest, meshes: MeshSource) -> dict:
    t: dict = {}
    with timer(t, "total"):
        g = P.grasp_input(req, meshes)
        grasp = g.grasp
        G = solvers.grasp_map(grasp)
        out = {"grasp_map": G, "rank": int(solvers.grasp_rank(grasp)), "wrench_dim": grasp.wrench_dim,
               "force_coordinates": [int(solvers.wrench_basis(mo, grasp.dim).shape[1])
                                     for mo in grasp.models],
               **frame(grasp), "contacts": g.snapped}
        if req.primitive_wrenches:
            out["primitive_wrenches"] = np.asarray(solvers.primitive_wrenches(grasp, g.cone_edges)).T
    out["timings_ms"] = t
    return plain(out)


def quality(req: S.QualityRequest, meshes: MeshSource, time_limit: float = DEFAULTS.solver_time_limit_s) -> dict:
    """The /v1/quality measures; each closure solver call stops after ``time_limit`` s."""
    t: dict = {}
    t0 = time.perf_counter()
    g = P.grasp_input(req, meshes)
    m = g.cone_edges
    out: dict = {"wrench_dim": g.grasp.wrench_dim, "cone_edges": m, **frame(g.grasp), "contacts": g.snapped}
    out.update(quality_measures(g.grasp, m, set(req.metrics or S.DEFAULT_QUALITY_METRICS), t, time_limit)[0])
    t["total"] = (time.perf_counter() - t0) * 1e3
    out["timings_ms"] = t
    return plain(out)


def _max_acceleration(req, grasp, body, states, environment, time_limit, torque_kw=None) -> list[dict]:
    spec = req.max_acceleration
    f_max = spec.max_normal_force if spec.max_normal_force is not None else req.max_normal_force
    c = grasp.center[0]
    with P.request_fields("max_acceleration", {"direction": "max_acceleration.direction"}):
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
    J, _, _ = P.hand_jacobian(req.hand, grasp)
    if len(req.joint_torque_limits) != J.shape[1]:
        raise InvalidInput("joint_torque_limits", "wrong_length",
                           f"must have one limit per joint of the hand ({J.shape[1]}), got {len(req.joint_torque_limits)}")
    return {"hand_jacobian": J, "torque_limits": np.array(req.joint_torque_limits, float)}


def _torque_report(rep) -> dict | None:
    if rep is None:
        return None
    return {"cause": rep.cause, "required_scaling": rep.required_scaling, "torques": rep.torques,
            "utilisation": rep.utilisation, "binding": rep.binding}


#: optimal_forces' arguments -> the forces request's fields
FORCE_FIELDS = {"objective": "objective", "max_normal_force": "max_normal_force",
                "wrenches": "external_wrenches", "external_wrenches": "external_wrenches",
                "environment": "environment", "hand_jacobian": "hand", "torque_limits": "joint_torque_limits"}


def forces(req: S.ForcesRequest, meshes: MeshSource, time_limit: float = DEFAULTS.solver_time_limit_s) -> dict:
    """Optimal contact forces; each solver call stops after ``time_limit`` s (status time_limit)."""
    t: dict = {}
    t0 = time.perf_counter()
    g = P.grasp_input(req, meshes)
    grasp = g.grasp
    extra: dict = {}
    body = states = None
    if req.external_wrenches is not None:
        W = P.external_wrenches(req, grasp)
    else:
        if grasp.dim != 3:
            raise InvalidInput("motion" if req.motion is not None else "trajectory", "needs_3d",
                               "motion states need 3-D contacts")
        body, approximate = P.rigid_body(req, meshes)
        states, where = P.motion_states(req)
        with np.errstate(over="ignore", invalid="ignore"):
            W = dynamic_external_wrench(body, states, grasp.center[0])
        if not np.isfinite(W).all():
            raise InvalidInput(where, "out_of_range", "the Newton-Euler wrench of this motion and body "
                               "overflows; check the accelerations, angular velocity, gravity and body")
        extra["body"] = {"mass": body.mass, "center_of_mass": body.center_of_mass,
                         "inertia": body.inertia, "approximate": approximate}
    environment = P.environment_contacts(req, grasp)
    torque_kw = _torque_limits(req, grasp)
    with P.request_fields("objective", FORCE_FIELDS):
        results = solvers.optimal_forces(grasp, W,
                                         objective=req.objective, max_normal_force=req.max_normal_force,
                                         time_limit=time_limit, environment=environment, **torque_kw)
    limits = [None] * len(results)
    if req.max_acceleration is not None:
        limits = _max_acceleration(req, grasp, body, states, environment, time_limit, torque_kw)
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
    return plain({"results": out, "objective": req.objective, **frame(grasp),
                  "contacts": g.snapped, "timings_ms": t, **extra})


# ------------------------------------------------------------------------ grasps

def _robust_stats(rq, i: int):
    if rq is None:
        return None
    return {"mean_epsilon": rq.mean_epsilon[i], "lower_epsilon": rq.lower_epsilon[i],
            "std_epsilon": rq.std_epsilon[i],
            "force_closure_probability": rq.force_closure_probability[i], "samples": rq.samples}


def _patches(patches, i: int) -> list[dict]:
    """The two jaws' patches of grasp ``i`` (:class:`meshes.patches.JawPatches`)."""
    out = []
    for j in range(2):
        inside = patches.in_patch[i, j]
        c = patches.centroid[i, j]
        out.append({"area": float(patches.area[i, j]), "centroid": c if np.all(np.isfinite(c)) else None,
                    "points": patches.points[i, j][inside]})
    return out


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


#: the synthesis functions' arguments -> the request's fields (the rest: ``gripper``)
SYNTHESIS_FIELDS = {"friction": "friction", "count": "count", "cone_edges": "cone_edges", "seed": "seed",
                    "metric": "metric", "robust": "robust", "k": "gripper.count", "model": "gripper.model",
                    "mesh": "mesh_id"}


def synthesize(req: S.SynthesizeRequest, meshes: MeshSource) -> dict:
    t: dict = {}
    t0 = time.perf_counter()
    lm = meshes.get(req.mesh_id)
    dflt = lm.grasp_defaults()
    rob = P.perturbation(req.robust)
    grasps = []
    considered = None
    g = req.gripper
    jaw = isinstance(g, S.ParallelJawSpec)
    gripper = P.gripper(g) if jaw else None
    metric = req.ranking_metric
    if not jaw and needs_task(metric):
        raise InvalidInput("metric", "invalid_choice", f"{metric} is a parallel-jaw metric: point-contact "
                           "synthesis ranks by epsilon_l1 or a robust metric")
    with P.request_fields("gripper", SYNTHESIS_FIELDS):
        if jaw:
            kw = dict(count=req.count, gripper=gripper, friction=req.friction,
                      cone_edges=req.cone_edges, seed=req.seed, separation=P.separation(req.separation))
            r = synthesize_parallel_jaw(lm.mesh, dflt["center"], dflt["torque_scale"],
                                        metric=metric, robust=rob, task=P.task(req, lm), **kw)
            ranked = r.task_values.get(metric)
            considered = r.candidates_considered
            poses = P.framed_poses(r.grasps.poses(), gripper, req.pose_frame)
            quats = quaternion_from_matrix(poses[:, :3, :3]) if len(poses) else np.zeros((0, 4))
            for i in range(len(r.grasps)):
                grasps.append({
                    "rank": i,
                    "contacts": _contacts(r.contacts.positions[i], r.contacts.normals[i], r.model,
                                          r.friction, 0.0),
                    "pose": {"matrix": poses[i], "position": poses[i][:3, 3], "quaternion_xyzw": quats[i],
                             "opening": r.grasps.opening[i]},
                    "value": None if ranked is None else ranked[i],
                    "patches": _patches(r.patches, i),
                    "robust": _robust_stats(r.robust, i)})
        else:
            r = synthesize_point_contacts(lm.mesh, dflt["center"], dflt["torque_scale"], k=g.count,
                                          count=req.count, model=g.model, friction=req.friction,
                                          torsional_friction=g.torsional_friction if g.model == "soft" else 0.0,
                                          robust=rob, cone_edges=req.cone_edges, seed=req.seed,
                                          metric=metric, separation=P.separation(req.separation))
            for i in range(len(r.positions)):
                grasps.append({"rank": i,
                               "contacts": _contacts(r.positions[i], r.normals[i], r.model, r.friction,
                                                     r.torsional_friction),
                               "robust": _robust_stats(r.robust, i)})
    if grasps:
        with timer(t, "quality"):
            _fill_quality(grasps, dflt, req.cone_edges, set(req.quality_metrics), computed_quality(r))
    t["total"] = (time.perf_counter() - t0) * 1e3
    return plain({"grasps": grasps, "metric": metric, "pose_frame": req.pose_frame, "center": dflt["center"],
                  "torque_scale": dflt["torque_scale"], "cone_edges": req.cone_edges,
                  "separation": req.separation.model_dump(), "candidates_considered": considered,
                  "timings_ms": t})


def _finite(v) -> float | None:
    return float(v) if v is not None and np.isfinite(v) else None


def rank(req: S.RankRequest, meshes: MeshSource) -> dict:
    t: dict = {}
    t0 = time.perf_counter()
    lm = meshes.get(req.mesh_id)
    dflt = lm.grasp_defaults()
    gripper = P.gripper(req.gripper)
    candidates = P.rank_candidates(req, gripper)
    robust_needed = next((m for m in [req.metric, *req.metrics] if needs_robust(m)), None)
    if robust_needed is not None and req.robust is None:  # as the batch manifest says it
        raise InvalidInput("robust", "required", f"metric {robust_needed} needs `robust`")
    kw = {} if req.robust is None else {"robust": P.perturbation(req.robust)}
    with P.request_fields("grasps", {"friction": "friction", "torsional_friction": "torsional_friction",
                                     "model": "contact_model", "cone_edges": "cone_edges"}):
        r = rank_grasps(lm.mesh, candidates, req.metric, dflt["center"], dflt["torque_scale"],
                        friction=req.friction, model=req.contact_model,
                        torsional_friction=req.torsional_friction, cone_edges=req.cone_edges,
                        seed=req.seed, gripper=gripper, task=P.task(req, lm), also=req.metrics, **kw)
    results = [{"index": int(i), "value": v if np.isfinite(v) else None, "valid": bool(ok)}
               for i, v, ok in zip(r.order, r.value.tolist(), r.valid)]
    for k, res in enumerate(results if req.metrics else ()):
        res["metrics"] = {name: _finite(r.also[name][k]) for name in req.metrics}
    if r.patches is not None:
        for k, res in enumerate(results):
            res["reason"] = r.reason[k]
            res["patches"] = _patches(r.patches, k)
    t["total"] = (time.perf_counter() - t0) * 1e3
    return plain({"metric": req.metric, "pose_frame": req.pose_frame, "results": results, "timings_ms": t})
