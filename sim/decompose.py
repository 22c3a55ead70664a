"""Collision geometry of an object: an approximate convex decomposition, cached by content.

MuJoCo collides convex shapes only (a mesh geom is replaced by its convex hull), so a
concave object is given as several convex hulls: CoACD's approximate convex
decomposition (Wei et al. 2022, the ``coacd`` package) with fixed parameters and seed.
When CoACD is not installed, fails, or returns nothing, the object's single convex hull
is used instead, and the result says so (``method == "convex_hull"``, with the reason).

The decomposition is computed once per mesh: it is stored in ``cache_dir`` under a key
made of the mesh's content (the bytes of its vertices and faces) and the parameters,
so the same geometry with the same parameters never decomposes twice, whichever name
it was uploaded under. Files are written atomically (a temporary file, then a rename).
While one caller computes a key, others asking for the same key wait for it (an
``flock`` on ``decomposition-<key>.lock``, which holds across threads and processes)
and then read its file: concurrent first requests for one mesh run CoACD once. A
caller that must not wait (a web request holding one of few threads) passes
``wait=False`` and gets :class:`graspq.errors.Pending` instead.

>>> import trimesh, tempfile
>>> box = trimesh.creation.box(extents=(0.04, 0.05, 0.06))
>>> d = convex_parts(box, cache_dir=tempfile.mkdtemp(), params=DecompositionParams(method="convex_hull"))
>>> (d.method, len(d.parts), d.cached)
('convex_hull', 1, False)
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import tempfile
import time
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import trimesh

from graspq.errors import InvalidInput, Pending

CACHE_VERSION = "graspq-sim-decomposition-v1"


@dataclass(frozen=True)
class DecompositionParams:
    """CoACD's parameters (its names); ``method`` "coacd" or "convex_hull"."""

    method: str = "coacd"
    threshold: float = 0.05  # concavity tolerance, relative to the object's size
    max_convex_hull: int = 16  # at most this many parts (merged down by CoACD)
    preprocess_resolution: int = 50
    resolution: int = 1000  # surface samples of the concavity measure
    mcts_nodes: int = 10  # the cutting-plane search (Monte Carlo tree search)
    mcts_iterations: int = 60
    mcts_max_depth: int = 3
    max_ch_vertex: int = 64  # vertices per part: fewer make MuJoCo's collisions faster
    seed: int = 0

    def __post_init__(self):
        if self.method not in ("coacd", "convex_hull"):
            raise InvalidInput("decomposition.method", "invalid_choice",
                               "must be 'coacd' or 'convex_hull'", allowed=["coacd", "convex_hull"])
        if not (np.isfinite(self.threshold) and 0 < self.threshold <= 1):
            raise InvalidInput("decomposition.threshold", "out_of_range", "must be in (0, 1]")


@dataclass(frozen=True)
class Decomposition:
    """Convex parts (vertices (V_i, 3) in the object frame, metres) and how they came."""

    parts: tuple[np.ndarray, ...]
    method: str  # "coacd" or "convex_hull" (the fallback)
    fallback_reason: str | None
    seconds: float  # time the decomposition took when it was computed
    cached: bool  # True when read from the cache
    key: str

    def summary(self) -> dict:
        return {"method": self.method, "parts": len(self.parts), "fallback_reason": self.fallback_reason,
                "seconds": round(self.seconds, 4), "cached": self.cached, "key": self.key}


def cache_key(mesh: trimesh.Trimesh, params: DecompositionParams) -> str:
    """sha-256 of the versioned parameters and the mesh's vertex and face bytes."""
    h = hashlib.sha256()
    h.update(f"{CACHE_VERSION}\0{json.dumps(asdict(params), sort_keys=True)}\0".encode())
    h.update(np.ascontiguousarray(mesh.vertices, dtype="<f8").tobytes())
    h.update(np.ascontiguousarray(mesh.faces, dtype="<i8").tobytes())
    return h.hexdigest()


def _hull(mesh: trimesh.Trimesh) -> list[np.ndarray]:
    return [np.asarray(mesh.convex_hull.vertices, float)]


def _coacd(mesh: trimesh.Trimesh, p: DecompositionParams) -> list[np.ndarray]:
    import coacd

    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(np.asarray(mesh.vertices, float), np.asarray(mesh.faces, int)),
                            threshold=p.threshold, max_convex_hull=p.max_convex_hull,
                            preprocess_mode="auto", preprocess_resolution=p.preprocess_resolution,
                            resolution=p.resolution, mcts_nodes=p.mcts_nodes,
                            mcts_iterations=p.mcts_iterations, mcts_max_depth=p.mcts_max_depth,
                            merge=True, max_ch_vertex=p.max_ch_vertex, seed=p.seed)
    return [np.asarray(v, float) for v, _ in parts if len(v) >= 4]


def compute_parts(mesh: trimesh.Trimesh, params: DecompositionParams) -> tuple[list[np.ndarray], str, str | None]:
    """The convex parts, the method used and why it fell back (or None)."""
    if params.method == "convex_hull":
        return _hull(mesh), "convex_hull", "requested"
    try:
        parts = _coacd(mesh, params)
    except ImportError:
        return _hull(mesh), "convex_hull", "coacd_unavailable"
    except Exception as exc:  # CoACD is native code; any failure falls back to the hull
        return _hull(mesh), "convex_hull", f"coacd_failed: {type(exc).__name__}"
    if not parts:
        return _hull(mesh), "convex_hull", "coacd_empty"
    return parts, "coacd", None


def _read(path: Path):
    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(str(z["meta"]))
        parts = tuple(np.asarray(z[f"part{i}"], float) for i in range(meta["parts"]))
    return parts, meta


def _write(path: Path, parts, meta: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".decomp-", suffix=".npz")
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, meta=np.array(json.dumps(meta)), **{f"part{i}": v for i, v in enumerate(parts)})
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


@contextmanager
def _exclusive(lock: Path, wait: bool = True):
    """Hold an exclusive ``flock`` on ``lock`` (each call opens its own descriptor, so
    threads of one process exclude each other as processes do). ``wait=False``: raise
    :class:`Pending` when another holds it."""
    lock.parent.mkdir(parents=True, exist_ok=True)
    with open(lock, "a") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except BlockingIOError:
            raise Pending("mesh_id", "decomposition_in_progress",
                          "this mesh's convex decomposition is being computed by another request; "
                          "retry in a while (the first decomposition of a large scan can take minutes)") from None
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def _cached(path: Path, key: str) -> Decomposition | None:
    if not path.exists():
        return None
    try:
        parts, meta = _read(path)
    except (OSError, ValueError, KeyError):
        return None
    return Decomposition(parts, meta["method"], meta["fallback_reason"], meta["seconds"], True, key)


def convex_parts(mesh: trimesh.Trimesh, cache_dir: str | os.PathLike | None = None,
                 params: DecompositionParams = DecompositionParams(), wait: bool = True) -> Decomposition:
    """The object's convex parts, from ``cache_dir`` when computed before.

    ``cache_dir``: a directory (created when missing) holding one
    ``decomposition-<key>.npz`` per mesh and parameter set; ``None`` caches nothing.
    An unreadable cache file is recomputed and replaced; a cache directory that cannot
    be written is not used. One key is computed by one caller at a time; the others
    wait and read its result (``wait=False``: they raise :class:`graspq.errors.Pending`
    instead of waiting).
    """
    key = cache_key(mesh, params)
    if cache_dir is None:
        return _compute(mesh, params, None, key)
    path = Path(cache_dir) / f"decomposition-{key}.npz"
    found = _cached(path, key)
    if found is not None:
        return found
    try:
        with _exclusive(path.with_suffix(".lock"), wait):
            return _cached(path, key) or _compute(mesh, params, path, key)
    except OSError:  # no lock in a directory that cannot be written: compute without the cache
        return _compute(mesh, params, None, key)


def _compute(mesh: trimesh.Trimesh, params: DecompositionParams, path: Path | None, key: str) -> Decomposition:
    t0 = time.perf_counter()
    parts, method, reason = compute_parts(mesh, params)
    seconds = time.perf_counter() - t0
    if path is not None:
        try:
            _write(path, parts, {"parts": len(parts), "method": method, "fallback_reason": reason,
                                 "seconds": seconds, "params": asdict(params)})
        except OSError:  # a full or read-only cache costs recomputing next time, not this answer
            pass
    return Decomposition(tuple(parts), method, reason, seconds, False, key)
