"""The work of one executor task: one object (synthesis) or one grasp chunk (ranking).

A task is a small picklable dict; :func:`run_task` loads the mesh (cached per worker
process), validates the request with the API's models and calls the API's
domain function, so an object gets exactly the answer the HTTP service gives. It never
raises for bad input or solver trouble: it returns ``{"ok": False, field, reason,
message}``, and the run records it.

Seeds: chunk 0 uses the request's seed; chunk c > 0 a seed derived from (seed, c)
(:func:`chunk_seed`), never from scheduling order, so results do not depend on which
worker runs what or when.
"""

from __future__ import annotations

import hashlib
import os
import re
import time
import traceback
from functools import lru_cache

import numpy as np
from pydantic import ValidationError

from graspq.api import domain, domain_simulate
from graspq.api import schemas as S
from graspq.api import schemas_simulate as SS
from graspq.api.fields import schema_error
from graspq.api.pipeline import gripper as jaw_gripper
from graspq.api.pipeline import pose_matrix
from graspq.errors import GraspQError, InvalidInput, NotFound
from graspq.meshes.gripper import quaternion_xyzw
from graspq.meshes.identity import mesh_id_for
from graspq.meshes.loading import DEFAULT_MAX_FACES, LoadedMesh, MeshError, load_mesh
from graspq.meshes.metrics import ROBUST_STATISTICS

from .empty import empty_reason


def chunk_seed(seed: int, chunk: int) -> int:
    """The seed of grasp chunk ``chunk`` of an object whose request seed is ``seed``.

    >>> chunk_seed(7, 0)
    7
    >>> chunk_seed(7, 1) == chunk_seed(7, 1) != chunk_seed(7, 2)
    True
    """
    if chunk == 0:
        return int(seed)
    digest = hashlib.sha256(f"graspq-chunk\0{int(seed)}\0{int(chunk)}".encode()).digest()
    return int.from_bytes(digest[:4], "little")


class LocalMeshes:
    """A :class:`~graspq.api.mesh_source.MeshSource` over one mesh loaded from a file."""

    def __init__(self, mesh_id: str, lm: LoadedMesh):
        self.mesh_id, self.lm = mesh_id, lm

    def get(self, mesh_id: str) -> LoadedMesh:
        if mesh_id != self.mesh_id:  # pragma: no cover - the task builds both
            raise NotFound("mesh_id", "not_found", f"no mesh with id {mesh_id}", mesh_id=mesh_id)
        return self.lm


@lru_cache(maxsize=4)
def _load(path: str, fmt: str, units: str, scale: float, max_faces: int, stamp: tuple) -> tuple[str, LoadedMesh]:
    try:
        with open(path, "rb") as f:
            data = f.read()
    except FileNotFoundError:
        raise MeshError("mesh", "not_found", f"no such file: {path}") from None
    except OSError as exc:
        raise MeshError("mesh", "unreadable", f"cannot read {path}: {exc.strerror or exc}") from None
    return mesh_id_for(data, fmt, units, scale), load_mesh(data, format=fmt, units=units, scale=scale,
                                                           max_faces=max_faces)


def load_object_mesh(task: dict) -> LocalMeshes:
    """The task's mesh as a one-mesh store, with the same id the service would give it."""
    path = task["mesh"]
    try:
        st = os.stat(path)
        stamp = (st.st_size, st.st_mtime_ns)
    except OSError:
        stamp = None
    mesh_id, lm = _load(path, task["format"], task["units"], float(task["scale"]),
                        int(task.get("max_faces", DEFAULT_MAX_FACES)), stamp)
    return LocalMeshes(mesh_id, lm)


# ----------------------------------------------------------------------------- rows

def synthesis_rows(result: dict, metric: str, friction: float, cone_edges: int) -> list[dict]:
    """Rows (one per synthesized grasp, best first) from ``domain.synthesize``'s answer."""
    rows = []
    for g in result["grasps"]:
        rob = g.get("robust") or {}
        eps = g["quality"].get("epsilon_l1", g.get("epsilon_l1"))
        pose = g.get("pose")
        q = g["quality"]
        row = {"grasp_index": g["rank"], "rank": g["rank"], "valid": True,
               "positions": [c["position"] for c in g["contacts"]],
               "normals": [c["normal"] for c in g["contacts"]],
               "contact_model": g["contacts"][0]["model"] if g["contacts"] else None,
               "friction": friction, "epsilon_l1": eps,
               "signed_epsilon_l1": q.get("signed_epsilon_l1"), "delta_l1": q.get("delta_l1"),
               "robust_samples": rob.get("samples"), "quality": q, "center": result["center"],
               "torque_scale": result["torque_scale"], "cone_edges": cone_edges}
        fc = q.get("force_closure")
        if isinstance(fc, dict):  # as the rank metric: the SOCP margin when closed, else 0
            row["force_closure_margin"] = fc["margin"] if fc["closed"] else 0.0
        for col, key in ROBUST_STATISTICS.items():  # robust metric columns, from the registry
            row[col] = rob.get(key)
        if pose is not None:
            row.update(pose_matrix=pose["matrix"], pose_quaternion_xyzw=pose["quaternion_xyzw"],
                       opening=pose.get("opening"))
        # the ranking metric's value: synthesis's own (a task metric), else its column
        row["value"] = g["value"] if g.get("value") is not None else row.get(metric)
        rows.append(row)
    return rows


def empty_warning(lm: LoadedMesh, req: S.SynthesizeRequest, result: dict) -> dict | None:
    """Why synthesis found nothing (:func:`~graspq.batch.empty.empty_reason`), or None
    when it returned grasps."""
    if result["grasps"]:
        return None
    jaw = isinstance(req.gripper, S.ParallelJawSpec)
    return empty_reason(lm.extents, lm.units, lm.scale, jaw_gripper(req.gripper).max_opening if jaw else None,
                        result.get("candidates_considered"))


def _synthesize_with_epsilon(req: S.SynthesizeRequest, store: LocalMeshes) -> dict:
    """``domain.synthesize``'s answer, with synthesis's own epsilon_l1 even when the
    request's ``quality_metrics`` leave it out (it fills the ``epsilon_l1`` column, and
    ``value`` when it is the ranking metric); each grasp's ``quality`` keeps only the
    measures asked."""
    asked = list(req.quality_metrics)
    if "epsilon_l1" in asked:
        return domain.synthesize(req, store)
    result = domain.synthesize(req.model_copy(update={"quality_metrics": [*asked, "epsilon_l1"]}), store)
    for g in result["grasps"]:
        g["epsilon_l1"] = g["quality"].pop("epsilon_l1", None)
    return result


def _grasp_geometry(g: S.RankContacts | S.RankPose, i: int) -> dict:
    if isinstance(g, S.RankContacts):
        return {"positions": [c.position for c in g.contacts], "normals": [c.normal for c in g.contacts]}
    T = pose_matrix(g, f"grasps[{i}]")
    q = g.quaternion_xyzw if g.quaternion_xyzw is not None else np.reshape(quaternion_xyzw(T[:3, :3]), 4).tolist()
    return {"pose_matrix": T.tolist(), "pose_quaternion_xyzw": list(q), "opening": g.opening}


def rank_rows(req: S.RankRequest, store: LocalMeshes, metrics: list[str], start: int) -> list[dict]:
    """Rows (one per grasp, in input order; ``rank`` is set later over all chunks) with
    every metric in ``metrics``, each from one ``domain.rank`` call on the chunk."""
    n = len(req.grasps)
    values = {}
    for m in metrics:
        r = domain.rank(req.model_copy(update={"metric": m}), store)
        v, ok = [None] * n, [False] * n
        for x in r["results"]:
            v[x["index"]], ok[x["index"]] = x["value"], x["valid"]
        values[m] = (v, ok)
    main_v, main_ok = values[metrics[0]]
    model = "soft" if isinstance(req.grasps[0], S.RankPose) else req.contact_model
    frame = store.lm.grasp_defaults()  # the c and rho domain.rank measures with
    rows = []
    for i, g in enumerate(req.grasps):
        row = {"grasp_index": start + i, "rank": None, "value": main_v[i], "valid": main_ok[i],
               "contact_model": model, "friction": req.friction, "cone_edges": req.cone_edges,
               "center": list(map(float, frame["center"])), "torque_scale": float(frame["torque_scale"]),
               "robust_samples": req.robust.samples if req.robust is not None else None,
               **_grasp_geometry(g, start + i)}
        for m, (v, _) in values.items():
            row[m] = v[i]
        rows.append(row)
    return rows


#: the simulation's columns -> the fields of its per-grasp result
SIM_COLUMNS = {"sim_success": "success", "sim_reason": "reason", "sim_slip_distance": "slip_distance",
               "sim_slip_rotation": "slip_rotation", "sim_lost_at": "lost_at",
               "sim_contact_points": "contact_points", "sim_approach_collision": "approach_collision"}


def simulate_rows(rows: list[dict], grasps: list[dict], settings: dict, store: LocalMeshes,
                  cache_dir: str | None, pose_frame: str = "grasp_center") -> dict:
    """Add the simulation's columns to ``rows`` (one per grasp of ``grasps``, the jaw
    poses as POST /v1/grasps/simulate takes them, in ``pose_frame``), from
    ``domain_simulate.simulate``'s answer; returns its decomposition summary. Errors name
    ``simulate.<field>``, or ``grasps[i]...`` for a pose."""
    if not rows:
        return {}
    body = {**settings, "mesh_id": store.mesh_id, "grasps": grasps, "pose_frame": pose_frame}
    try:
        req = SS.SimulateRequest.model_validate(body)
        result = domain_simulate.simulate(req, store, cache_dir)
    except GraspQError as exc:
        raise exc if exc.field.startswith("grasps") else exc.at("simulate") from None
    except ValidationError as exc:
        e = schema_error(exc.errors()[0])
        raise InvalidInput(e.field if e.field.startswith("grasps") else f"simulate.{e.field}", e.reason,
                          e.message) from None
    for row, r in zip(rows, result["results"]):
        row.update({col: r[key] for col, key in SIM_COLUMNS.items()})
    return result["decomposition"]


def _synthesized_poses(rows: list[dict]) -> list[dict]:
    return [{"position": [r[3] for r in row["pose_matrix"][:3]], "matrix": row["pose_matrix"],
             "quaternion_xyzw": row["pose_quaternion_xyzw"], "opening": row["opening"]} for row in rows]


# ----------------------------------------------------------------------------- tasks

def _global_index(field: str, start: int) -> str:
    """A chunk's ``grasps[i]...`` field as the line's index.

    >>> _global_index("grasps[3].matrix", 200)
    'grasps[203].matrix'
    """
    m = re.match(r"grasps\[(\d+)\]", field)
    return field if m is None or not start else f"grasps[{int(m.group(1)) + start}]" + field[m.end():]


def _failure(field: str, reason: str, message: str, **extra) -> dict:
    return {"ok": False, "field": field, "reason": reason, "message": message, **extra}


def run_task(task: dict) -> dict:
    """Run one task; returns ``{"ok": True, "rows": [...], "seconds": s, "seed": seed,
    "warning": why a synthesis found nothing or None}``
    or a failure ``{"ok": False, "field", "reason", "message", "phase"}``."""
    t0 = time.perf_counter()
    try:
        store = load_object_mesh(task)
    except MeshError as exc:
        return _failure("mesh" if exc.field in ("path", "data", "mesh") else f"mesh.{exc.field}", exc.reason,
                        exc.message, phase="load")
    t_load = time.perf_counter() - t0
    body = {**task["request"], "mesh_id": store.mesh_id}
    decomposition = None
    try:
        if task["kind"] == "synthesize":
            req = S.SynthesizeRequest.model_validate(body)
            result = _synthesize_with_epsilon(req, store)
            rows = synthesis_rows(result, result["metric"], req.friction, req.cone_edges)
            warning = empty_warning(store.lm, req, result)
            seed = req.seed
        else:
            warning = None
            seed = chunk_seed(body.get("seed", 0), task["chunk"])
            req = S.RankRequest.model_validate({**body, "seed": seed})  # body: this chunk's grasps
            rows = rank_rows(req, store, task["metrics"], task["start"])
        if task.get("simulate") is not None:
            grasps = body["grasps"] if task["kind"] == "rank" else _synthesized_poses(rows)
            decomposition = simulate_rows(rows, grasps, task["simulate"], store, task.get("sim_cache"),
                                          req.pose_frame)
    except GraspQError as exc:
        return _failure(_global_index(exc.field, task.get("start", 0)), exc.reason, exc.message,
                        phase="compute")
    except ValidationError as exc:  # pragma: no cover - the manifest validated the same body
        e = schema_error(exc.errors()[0])
        return _failure(e.field, e.reason, e.message, phase="compute")
    except Exception as exc:  # a solver or geometry error: recorded, the run goes on
        tb = traceback.format_exception_only(type(exc), exc)[-1].strip()
        return _failure("object", type(exc).__name__, tb, phase="compute")
    return {"ok": True, "rows": rows, "seed": seed, "load_s": t_load, "decomposition": decomposition,
            "warning": warning, "seconds": time.perf_counter() - t0}


def run_synthesis(spec) -> tuple[bool, dict, dict | None]:
    """``graspq synthesize``: ``(True, answer, warning)`` with the answer of ``POST
    /v1/grasps/synthesize`` for one :class:`~graspq.batch.manifest.ObjectSpec` (with the
    mesh id the service would give the file) and :func:`empty_warning`, or
    ``(False, failure, None)``."""
    task = {"mesh": spec.mesh, "format": spec.format, "units": spec.units, "scale": spec.scale}
    try:
        store = load_object_mesh(task)
    except MeshError as exc:
        return False, _failure("mesh" if exc.field in ("path", "data", "mesh") else f"mesh.{exc.field}",
                               exc.reason, exc.message, phase="load"), None
    req = S.SynthesizeRequest.model_validate({**spec.request, "mesh_id": store.mesh_id})
    try:
        result = domain.synthesize(req, store)
    except GraspQError as exc:
        return False, _failure(exc.field, exc.reason, exc.message, phase="compute"), None
    return True, {"mesh_id": store.mesh_id, **result}, empty_warning(store.lm, req, result)
