"""Batch output: one Parquet file per finished object, a consolidated table, a summary.

Layout of ``DIR``::

    objects/<id-slug>-<hash>.parquet   one per finished object, rows best first
    grasps.parquet                     every finished object of the manifest, in manifest order
    summary.json                       counts, failures, timings of the last run

Every file is written atomically (a temporary file in the same directory, fsync,
``os.replace``, fsync of the directory), so a killed run leaves whole files or none.
An object file carries its spec's fingerprint in the Parquet metadata; a rerun skips an
object only when its file exists and carries the same fingerprint.

Columns (one row per grasp; units SI, quality in the service's scaled units):
``object`` id, ``line`` in the manifest, ``kind`` (synthesize | rank), ``grasp_index``
(synthesis: the rank; ranking: the index in the line's ``grasps``), ``rank`` (0 = best),
``metric`` and its ``value`` (null when invalid), ``valid`` (false when jaws touch
nothing), ``positions``/``normals`` (k x 3, m; normals into the object), ``contact_model``,
``friction``, ``pose_matrix`` (4 x 4 pose-to-object, m, in the line's ``pose_frame``), ``pose_quaternion_xyzw``,
``opening`` (m), one column per metric (null when not asked), the robust statistics,
``quality`` (synthesis: every measure of the service's ``quality`` object for the grasp,
a struct, :mod:`graspq.batch.quality_column`; null fields were not asked) and ``seed``
(the seed the grasp's chunk used); ``mesh`` (the file's absolute path), ``units`` and
``scale`` (as the mesh was read), ``center`` (c, m) and ``torque_scale`` (rho, m), the
torque reference and scale the measures used, and ``cone_edges`` (m). Every file's
schema metadata carries ``graspq.version``, ``graspq.conventions`` (JSON: the frame,
units and scaling conventions) and ``graspq.columns`` (JSON: each column's unit or
meaning); an object file also its spec, fingerprint and run info. Synthesis rows always fill ``epsilon_l1`` (the
synthesis ranking's own measure), even when ``quality_metrics`` leaves it out of
``quality``; their ``force_closure_margin`` is the exact-closure margin of
``quality.force_closure`` when it is closed, 0 when not, null when not asked.
With ``simulate`` (jaw grasps only), the MuJoCo simulation's result per grasp
(docs/simulation.md): ``sim_success``, ``sim_reason``, ``sim_slip_distance`` (m),
``sim_slip_rotation`` (rad), ``sim_lost_at``, ``sim_contact_points`` and
``sim_approach_collision``; null without ``simulate``.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import tempfile
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .manifest import ObjectSpec
from .quality_column import QUALITY, from_json_text

_F = pa.float64()
_MAT = pa.list_(pa.list_(_F))
SCHEMA = pa.schema([
    ("object", pa.string()), ("line", pa.int32()), ("kind", pa.string()),
    ("grasp_index", pa.int32()), ("rank", pa.int32()), ("metric", pa.string()),
    ("value", _F), ("valid", pa.bool_()),
    ("positions", _MAT), ("normals", _MAT), ("contact_model", pa.string()), ("friction", _F),
    ("pose_matrix", _MAT), ("pose_quaternion_xyzw", pa.list_(_F)), ("opening", _F),
    ("epsilon_l1", _F), ("signed_epsilon_l1", _F), ("delta_l1", _F), ("force_closure_margin", _F),
    ("robust_epsilon", _F), ("robust_lower", _F), ("robust_std_epsilon", _F),
    ("force_closure_probability", _F), ("robust_samples", pa.int32()),
    ("quality", QUALITY), ("seed", pa.int64()),
    ("sim_success", pa.bool_()), ("sim_reason", pa.string()), ("sim_slip_distance", _F),
    ("sim_slip_rotation", _F), ("sim_lost_at", pa.string()), ("sim_contact_points", pa.int32()),
    ("sim_approach_collision", pa.bool_()),
    ("mesh", pa.string()), ("units", pa.string()), ("scale", _F),
    ("center", pa.list_(_F)), ("torque_scale", _F), ("cone_edges", pa.int32()),
])
#: the conventions every number of the files follows (README, Conventions)
CONVENTIONS = {
    "units": "SI: m, N, N m, rad, s; meshes converted to metres from their `units` and `scale`",
    "frame": "the object (mesh) frame; poses map the pose frame (pose_frame) to it",
    "wrench": "[force; torque]",
    "normals": "unit, pointing into the object",
    "torque": "about `center` (c: the mesh's centre of mass) divided by `torque_scale` (rho: its characteristic length)",
    "friction_cones": "inscribed pyramids of `cone_edges` edges with unit normal component; `friction` is mu",
    "epsilon": "0 when the grasp is not force closed",
}
#: what each column holds, with its unit
COLUMNS = {
    "object": "manifest id", "line": "manifest line (1-based)", "kind": "synthesize | rank",
    "grasp_index": "synthesis: the rank; ranking: the index in the line's grasps", "rank": "0 = best",
    "metric": "the ranking metric", "value": "the ranking metric's value (null: invalid)",
    "valid": "false when the jaws touch nothing", "positions": "k x 3 contact positions, m",
    "normals": "k x 3 unit contact normals, into the object", "contact_model": "hard | soft",
    "friction": "mu", "pose_matrix": "4 x 4 pose-to-object transform, m", "pose_quaternion_xyzw": "unit quaternion",
    "opening": "jaw opening, m", "epsilon_l1": "scaled wrench units (torque / rho)",
    "signed_epsilon_l1": "scaled wrench units", "delta_l1": "scaled wrench units",
    "force_closure_margin": "SOCP closure margin when closed, else 0", "robust_epsilon": "mean epsilon_l1",
    "robust_lower": "lower-tail epsilon_l1", "robust_std_epsilon": "std of epsilon_l1",
    "force_closure_probability": "0 to 1", "robust_samples": "Monte Carlo samples",
    "quality": "the service's quality object (struct; null fields not asked)", "seed": "the chunk's seed",
    "sim_success": "simulated hold", "sim_reason": "why not", "sim_slip_distance": "m", "sim_slip_rotation": "rad",
    "sim_lost_at": "phase contact was lost", "sim_contact_points": "count", "sim_approach_collision": "bool",
    "mesh": "mesh file, absolute path", "units": "the mesh file's unit (m, cm, mm, in)",
    "scale": "further scale factor", "center": "c, m (torque reference)", "torque_scale": "rho, m",
    "cone_edges": "pyramid edges m",
}
try:  # as graspq.__version__ (the root package is above this layer)
    VERSION = version("graspq")
except PackageNotFoundError:  # a source tree that was never installed
    VERSION = "0+unknown"
FILE_METADATA = {b"graspq.version": VERSION.encode(), b"graspq.conventions": json.dumps(CONVENTIONS).encode(),
                 b"graspq.columns": json.dumps(COLUMNS).encode()}
OBJECTS = "objects"
GRASPS = "grasps.parquet"
SUMMARY = "summary.json"
FINGERPRINT_KEY = b"graspq.fingerprint"


def object_path(out: Path, object_id: str) -> Path:
    """File of one object: a readable slug of the id and a hash that keeps ids apart.

    >>> object_path(Path("/o"), "ycb/mug.obj").name
    'ycb_mug.obj-6891ba24b6c3.parquet'
    """
    slug = re.sub(r"[^A-Za-z0-9._-]+", "_", object_id).strip("._")[:80] or "object"
    return out / OBJECTS / f"{slug}-{hashlib.sha1(object_id.encode()).hexdigest()[:12]}.parquet"


def object_table(spec: ObjectSpec, chunks: list[dict]) -> pa.Table:
    """The rows of all of an object's chunks as one table, best first.

    Ranking objects are ordered like the service orders them: by value, descending,
    invalid (null) last, ties by input index; synthesis rows keep their rank."""
    rows, seeds = [], []
    for c in chunks:
        rows += c["rows"]
        seeds += [c["seed"]] * len(c["rows"])
    cols = {name: [r.get(name) for r in rows] for name in SCHEMA.names}
    cols["seed"] = seeds
    n = len(rows)
    cols["object"], cols["line"], cols["kind"] = [spec.id] * n, [spec.line] * n, [spec.kind] * n
    cols["metric"] = [spec.metrics[0]] * n
    cols["mesh"], cols["units"], cols["scale"] = [spec.mesh] * n, [spec.units] * n, [float(spec.scale)] * n
    if spec.kind == "rank" and n:
        v = np.array([-np.inf if x is None else x for x in cols["value"]], float)
        order = np.lexsort((np.array(cols["grasp_index"]), -v))
        cols = {k: [col[i] for i in order] for k, col in cols.items()}
        cols["rank"] = list(range(n))
    return pa.Table.from_pydict(cols, schema=SCHEMA)


def _fsync_dir(d: Path) -> None:
    fd = os.open(d, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _atomic(path: Path, write) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".part")
    os.close(fd)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; results are ordinary files
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    _fsync_dir(path.parent)


def write_object(out: Path, spec: ObjectSpec, table: pa.Table, info: dict) -> Path:
    """Write one finished object atomically, marked with its fingerprint."""
    meta = {**FILE_METADATA, FINGERPRINT_KEY: spec.fingerprint.encode(), b"graspq.object": spec.id.encode(),
            b"graspq.spec": json.dumps({"mesh": spec.mesh, "units": spec.units, "scale": spec.scale,
                                        "kind": spec.kind, "metrics": spec.metrics}).encode(),
            b"graspq.info": json.dumps(info).encode()}
    path = object_path(out, spec.id)
    _atomic(path, lambda tmp: pq.write_table(table.replace_schema_metadata(meta), tmp))
    return path


def is_complete(out: Path, spec: ObjectSpec) -> bool:
    """Whether the object's file exists, is readable and belongs to the same spec."""
    path = object_path(out, spec.id)
    try:
        meta = pq.read_schema(path).metadata or {}
    except (OSError, pa.ArrowException):
        return False
    return meta.get(FINGERPRINT_KEY) == spec.fingerprint.encode()


def object_warning(out: Path, spec: ObjectSpec) -> dict | None:
    """The warning a complete object's file records (a synthesis without grasps), or None."""
    try:
        meta = pq.read_schema(object_path(out, spec.id)).metadata or {}
    except (OSError, pa.ArrowException):
        return None
    if meta.get(FINGERPRINT_KEY) != spec.fingerprint.encode():
        return None
    return json.loads(meta.get(b"graspq.info", b"{}")).get("warning")


def read_object(out: Path, spec: ObjectSpec) -> pa.Table:
    """An object's file as a table of :data:`SCHEMA`. Files of earlier versions (JSON-text
    ``quality``, fewer columns) are read too: a missing column is null, or the spec's
    value for ``mesh``, ``units`` and ``scale``."""
    t = pq.read_table(object_path(out, spec.id))
    n, cols = t.num_rows, []
    for f in SCHEMA:
        if f.name in t.column_names:
            col = t[f.name]
            if f.name == "quality" and pa.types.is_string(col.type):
                col = from_json_text(col)
            cols.append(col.cast(f.type))
        else:
            fill = {"mesh": spec.mesh, "units": spec.units, "scale": float(spec.scale)}.get(f.name)
            cols.append(pa.array([fill] * n, type=f.type))
    return pa.Table.from_arrays(cols, schema=SCHEMA)


def clean_temporaries(out: Path) -> int:
    """Remove temporary files a killed run left behind; returns how many."""
    n = 0
    for d in (out, out / OBJECTS):
        for p in d.glob(".tmp-*.part") if d.is_dir() else ():
            p.unlink(missing_ok=True)
            n += 1
    return n


def consolidate(out: Path, specs: list[ObjectSpec]) -> int:
    """Write ``grasps.parquet``: the files of the manifest's complete objects, in
    manifest order (streamed, one object at a time). Returns the rows written."""
    rows = 0

    def write(tmp):
        nonlocal rows
        with pq.ParquetWriter(tmp, SCHEMA.with_metadata(FILE_METADATA)) as w:
            for s in specs:
                if is_complete(out, s):
                    t = read_object(out, s).replace_schema_metadata(FILE_METADATA)
                    w.write_table(t)
                    rows += t.num_rows

    _atomic(out / GRASPS, write)
    return rows


def write_summary(out: Path, summary: dict) -> None:
    _atomic(out / SUMMARY, lambda tmp: Path(tmp).write_text(json.dumps(summary, indent=2, allow_nan=False)))
