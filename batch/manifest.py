"""Read a batch manifest into validated object specs.

A manifest is a JSONL file, one object a line::

    {"id": "mug", "mesh": "ycb_mug.obj", "units": "m",
     "synthesize": {"gripper": {"type": "parallel_jaw"}, "count": 50, "seed": 3}}
    {"id": "cube", "mesh": "cube.stl", "units": "cm",
     "grasps": [{"contacts": [...]}, ...], "metric": "epsilon_l1", "metrics": ["delta_l1"]}

``synthesize`` holds the body of ``POST /v1/grasps/synthesize`` less ``mesh_id``; a
line with ``grasps`` holds the body of ``POST /v1/grasps/rank`` less ``mesh_id`` at its
top level, plus an optional ``metrics`` list of further metrics to report per grasp.
Both are validated with the service's own models (:mod:`graspq.api.schemas`). Or the
manifest is a directory: every mesh file under it becomes one synthesis object with
the same request.

A line may also ask for the physics simulation of its parallel-jaw grasps:
``"simulate": {"mass": 0.6, "protocol": {...}}``, the body of ``POST
/v1/grasps/simulate`` less ``mesh_id`` and ``grasps`` (exactly one of ``mass`` or
``density``; ``friction`` and ``gripper`` default to the line's own).

The gripper is the request's ``gripper`` (``{"type": "parallel_jaw", "preset":
"robotiq_2f85"}``, ...; default the Franka Emika Hand), for synthesis and for ranking
jaw poses alike; ``pose_frame`` (``grasp_center``, the default, or ``hand``) is the frame
of the poses a rank line gives and of the poses written out, and the simulation reads
the poses in that frame too. ``graspq rank
--simulate JSON`` gives it to every line that has none. Only jaw poses can be
simulated: a line of contact sets (or a point-contact synthesis) with ``simulate`` is
a failure naming ``simulate``.

A bad line is not an exception: it becomes a failure naming the line and the field.
Each valid object gets a fingerprint (SHA-256 of its normalised spec), which marks its
output file so that a rerun knows whether that file belongs to the same object.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from graspq.api.schemas_json import strict_json_numbers
from graspq.meshes.loading import FORMATS
from graspq.meshes.ranking import ROBUST

from graspq.api import schemas as S
from graspq.api import schemas_simulate as SS
from graspq.api.fields import schema_error

#: A syntactically valid mesh id used only to validate a line (the real one is the hash
#: of the mesh file, computed where the mesh is loaded).
PLACEHOLDER_MESH_ID = "0" * 64
FINGERPRINT_VERSION = "graspq-batch-v1"
#: Grasps per chunk: the service's default ``max_batch``, so that an object the service
#: would take in one request is one chunk and gets exactly the service's answer.
DEFAULT_CHUNK = 10_000


class LineHeader(BaseModel):
    """The object fields of a manifest line (the request fields are validated apart)."""

    model_config = ConfigDict(extra="ignore", allow_inf_nan=False)

    @classmethod
    def __get_pydantic_core_schema__(cls, source, handler):
        return strict_json_numbers(handler(source))  # JSON's types, as every request model

    id: str | None = Field(None, min_length=1, max_length=512, description=(
        "Object id, unique in the manifest. Default: the mesh path as written."))
    mesh: str = Field(min_length=1, description=(
        "Mesh file: a path relative to the manifest's directory, or absolute."))
    units: Literal["m", "cm", "mm", "in"] = Field("m", description="Unit of the mesh file's coordinates.")
    scale: float = Field(1.0, gt=0, le=1e6, description="Further factor: metres = file * units * scale.")
    format: Literal[FORMATS] | None = Field(None, description=(  # type: ignore[valid-type]
        "Mesh format; default: from the file extension."))
    metrics: list[S.RankMetric] = Field(default_factory=list, description=(
        "Rank lines only: further metrics to report for every grasp (the order uses `metric`)."))
    simulate: dict | None = Field(None, description=(
        "Simulate every grasp (POST /v1/grasps/simulate's settings: mass or density, friction, gripper, "
        "protocol, decomposition); adds the sim_* columns."))


_HEADER = set(LineHeader.model_fields)


@dataclass
class ObjectSpec:
    """One object of the manifest, validated. ``request`` is the JSON body without
    ``mesh_id``; ``metrics`` the metrics computed per grasp (rank objects: the ranking
    metric first); ``n_grasps`` the grasps expected (synthesis: at most ``count``)."""

    line: int
    id: str
    mesh: str
    format: str
    units: str
    scale: float
    kind: Literal["synthesize", "rank"]
    request: dict
    metrics: list[str]
    n_grasps: int
    chunk_size: int
    fingerprint: str = ""
    chunks: list[tuple[int, int]] = field(default_factory=list)
    simulate: dict | None = None  # the simulation's settings (SimulateSettings as JSON), or None


@dataclass
class LineFailure:
    """A manifest line that cannot be run: its line number (1-based), the object id when
    known, the field at fault (dotted, as in the service's problem documents) and why."""

    line: int
    id: str | None
    field: str
    reason: str
    message: str

    def record(self) -> dict:
        return {"line": self.line, "id": self.id, "phase": "manifest", "field": self.field,
                "reason": self.reason, "message": self.message}


def fingerprint(spec: ObjectSpec) -> str:
    """SHA-256 of the normalised spec. Chunking enters only where it changes results
    (robust metrics draw their samples per chunk).

    >>> s = ObjectSpec(1, "a", "/m.stl", "stl", "m", 1.0, "rank", {"seed": 0}, ["epsilon_l1"], 5, 100)
    >>> t = ObjectSpec(9, "a", "/m.stl", "stl", "m", 1.0, "rank", {"seed": 0}, ["epsilon_l1"], 5, 7)
    >>> fingerprint(s) == fingerprint(t)    # line number and chunk size do not matter here
    True
    """
    robust = spec.kind == "rank" and any(m in ROBUST for m in spec.metrics)
    key = {"v": FINGERPRINT_VERSION, "id": spec.id, "mesh": spec.mesh, "format": spec.format,
           "units": spec.units, "scale": spec.scale, "kind": spec.kind, "request": spec.request,
           "metrics": spec.metrics, "chunk_size": spec.chunk_size if robust else None}
    if spec.simulate is not None:  # a changed mass or protocol is another object's result
        key["simulate"] = spec.simulate
    return hashlib.sha256(json.dumps(key, sort_keys=True, allow_nan=False).encode()).hexdigest()


def chunk_ranges(n: int, size: int) -> list[tuple[int, int]]:
    """[start, stop) grasp ranges of at most ``size``.

    >>> chunk_ranges(5, 2)
    [(0, 2), (2, 4), (4, 5)]
    """
    return [(a, min(a + size, n)) for a in range(0, n, size)] or [(0, 0)]


def _pydantic_failure(line: int, oid: str | None, exc: ValidationError, prefix: str) -> LineFailure:
    # an untagged union (contact sets or poses) reports errors for each member: take the
    # member that comes closest (fewest errors), its own complaint before "field required",
    # and drop the member names from the field
    errors = exc.errors()
    member = lambda x: next((p for p in x.get("loc", ()) if isinstance(p, str) and p[:1].isupper()), "")
    count = {m: sum(member(x) == m for x in errors) for m in map(member, errors)}
    e = min(errors, key=lambda x: (count[member(x)], x.get("type") == "missing"))
    loc = tuple(p for p in e.get("loc", ()) if not (isinstance(p, str) and p[:1].isupper()))
    f = schema_error({**e, "loc": ("body",) + loc})
    fld = prefix + ("" if f.field == "body" else ("." if prefix else "") + f.field)
    return LineFailure(line, oid, fld or "line", f.reason, f.message)


def _simulation(settings: dict, req, kind: str, line: int, oid: str) -> dict | LineFailure:
    """A line's ``simulate`` settings, validated, with the line's friction and gripper
    where it gives none; or the failure naming ``simulate``."""
    if not isinstance(settings, dict):
        return LineFailure(line, oid, "simulate", "dict_type", "must be an object")
    if kind == "rank" and not isinstance(req.grasps[0], S.RankPose):
        return LineFailure(line, oid, "simulate", "needs_poses", "only parallel-jaw poses can be simulated; "
                           "this line's grasps are contact sets")
    if kind == "synthesize" and not isinstance(req.gripper, S.ParallelJawSpec):
        return LineFailure(line, oid, "simulate", "needs_poses", "only parallel-jaw grasps can be simulated; "
                           "this line synthesises point contacts (synthesize.gripper)")
    own = {"friction": req.friction}
    if req.gripper is not None:
        own["gripper"] = req.gripper.model_dump(mode="json", exclude_none=True)
    try:
        sim = SS.SimulateSettings.model_validate({**own, **settings})
    except ValidationError as exc:
        return _pydantic_failure(line, oid, exc, "simulate")
    return sim.model_dump(mode="json", exclude_none=True)


def parse_line(obj, line: int, base: Path, chunk_size: int = DEFAULT_CHUNK,
               simulate: dict | None = None) -> ObjectSpec | LineFailure:
    """One manifest line (already parsed JSON) -> an :class:`ObjectSpec` or a failure.

    >>> r = parse_line({"mesh": "x.stl", "synthesize": {"gripper": {"type": "parallel_jaw"}, "count": 0}},
    ...                3, Path("/data"))
    >>> (r.line, r.field, r.reason)
    (3, 'synthesize.count', 'greater_than_equal')

    ``simulate``: the simulation settings for a line that gives none (``--simulate``).
    """
    if not isinstance(obj, dict):
        return LineFailure(line, None, "line", "not_an_object", "each line must be a JSON object")
    oid = obj.get("id") if isinstance(obj.get("id"), str) else None
    try:
        head = LineHeader.model_validate(obj)
    except ValidationError as exc:
        return _pydantic_failure(line, oid, exc, "")
    oid = head.id or head.mesh
    path = Path(os.path.expanduser(head.mesh))
    path = (path if path.is_absolute() else base / path).resolve()
    fmt = head.format or path.suffix.lower().lstrip(".")
    if fmt not in FORMATS:
        return LineFailure(line, oid, "format", "unknown_format",
                           f"cannot tell the format from {path.name!r}; give `format` (one of {', '.join(FORMATS)})")
    rest = {k: v for k, v in obj.items() if k not in _HEADER}
    if "mesh_id" in rest or "mesh_id" in (rest.get("synthesize") or {}):
        return LineFailure(line, oid, "mesh_id", "not_allowed", "the mesh comes from `mesh`; drop `mesh_id`")
    if "synthesize" in rest:
        extra = sorted(set(rest) - {"synthesize"})
        if extra:
            return LineFailure(line, oid, extra[0], "extra_forbidden",
                               "a synthesis line takes its options inside `synthesize`")
        if head.metrics:
            return LineFailure(line, oid, "metrics", "not_allowed", "`metrics` is for lines with `grasps`")
        if not isinstance(rest["synthesize"], dict):
            return LineFailure(line, oid, "synthesize", "dict_type", "must be an object")
        try:
            req = S.SynthesizeRequest.model_validate({**rest["synthesize"], "mesh_id": PLACEHOLDER_MESH_ID})
        except ValidationError as exc:
            return _pydantic_failure(line, oid, exc, "synthesize")
        kind, metrics, n = "synthesize", [req.ranking_metric], req.count
    elif "grasps" in rest:
        try:
            req = S.RankRequest.model_validate({**rest, "mesh_id": PLACEHOLDER_MESH_ID})
        except ValidationError as exc:
            return _pydantic_failure(line, oid, exc, "")
        metrics = list(dict.fromkeys([req.metric, *head.metrics]))
        if req.robust is not None:
            metrics = list(dict.fromkeys(metrics + list(ROBUST)))
        elif any(m in ROBUST for m in metrics):
            bad = next(m for m in metrics if m in ROBUST)
            return LineFailure(line, oid, "robust", "required", f"metric {bad} needs `robust`")
        kind, n = "rank", len(req.grasps)
    else:
        return LineFailure(line, oid, "synthesize", "missing",
                           "a line needs `synthesize` (options) or `grasps` (grasps to rank)")
    sim = head.simulate if head.simulate is not None else simulate
    if sim is not None:
        sim = _simulation(sim, req, kind, line, oid)
        if isinstance(sim, LineFailure):
            return sim
    body = req.model_dump(mode="json", exclude={"mesh_id"}, exclude_none=True)
    spec = ObjectSpec(line, oid, str(path), fmt, head.units, head.scale, kind, body, metrics, n,
                      chunk_size, simulate=sim)
    spec.fingerprint = fingerprint(spec)
    spec.chunks = chunk_ranges(n, chunk_size) if kind == "rank" else [(0, n)]
    return spec


def read_manifest(path: str | os.PathLike, chunk_size: int = DEFAULT_CHUNK,
                  directory_request: dict | None = None, units: str = "m", simulate: dict | None = None
                  ) -> tuple[list[ObjectSpec], list[LineFailure]]:
    """All objects of a manifest file or directory, in order, and the lines that failed
    (``simulate``: the simulation settings of every line that gives none). Raises
    ``FileNotFoundError`` when ``path`` does not exist."""
    p = Path(path)
    if p.is_dir():
        return _read_directory(p, chunk_size, directory_request or {}, units, simulate)
    if not p.exists():
        raise FileNotFoundError(str(p))
    specs, failures, seen = [], [], {}
    with open(p, encoding="utf-8") as f:
        for no, text in enumerate(f, 1):
            text = text.strip()
            if not text or text.startswith("#"):
                continue
            try:
                obj = json.loads(text, parse_constant=_reject_constant)
            except (json.JSONDecodeError, ValueError) as exc:
                failures.append(LineFailure(no, None, "line", "malformed_json", f"not valid JSON: {exc}"))
                continue
            r = parse_line(obj, no, p.parent.resolve(), chunk_size, simulate)
            if isinstance(r, ObjectSpec) and r.id in seen:
                r = LineFailure(no, r.id, "id", "duplicate", f"id {r.id!r} is already used on line {seen[r.id]}")
            if isinstance(r, LineFailure):
                failures.append(r)
            else:
                seen[r.id] = no
                specs.append(r)
    return specs, failures


def _reject_constant(name: str):
    raise ValueError(f"{name} is not allowed (JSON has no NaN or infinity)")


def _read_directory(root: Path, chunk_size: int, request: dict, units: str, simulate: dict | None):
    files = sorted(q for q in root.rglob("*") if q.is_file() and q.suffix.lower().lstrip(".") in FORMATS)
    specs, failures = [], []
    for no, q in enumerate(files, 1):
        rel = q.relative_to(root).as_posix()
        r = parse_line({"id": rel, "mesh": rel, "units": units, "synthesize": request}, no, root.resolve(),
                       chunk_size, simulate)
        (failures if isinstance(r, LineFailure) else specs).append(r)
    return specs, failures
