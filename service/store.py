"""The embedded mesh store: SQLite (WAL) for metadata, content-addressed files on disk.

A mesh's id is the SHA-256 of its bytes and its load options, so the same upload gets
the same id. Files are written atomically (temporary file, fsync, ``os.replace``, then
fsync of the directory) and only then recorded in SQLite, so a crash never leaves a
half-written mesh visible. The SQLite insert decides who created a mesh: of concurrent
uploads of the same content (threads or worker processes) exactly one is told
``created`` (201), the others find the row already there (200). Ids are validated as 64 lowercase hex digits before any
path is built from them, so no request can reach outside the data directory.

While a file is written its temporary file holds an exclusive ``flock``; on start-up,
temporary files whose lock can be taken (their writer died, e.g. by SIGKILL) are
removed. A data directory that cannot be written raises :class:`~graspq.errors.Unavailable`
(:func:`store_error`): ``full``
(ENOSPC, EDQUOT, EFBIG, SQLite "disk is full": 507) or not (read-only, permissions, a
broken directory: 503).
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import re
import sqlite3
import tempfile
import threading
import time
from collections import OrderedDict
from pathlib import Path

from graspq.errors import NotFound, Unavailable
from graspq.limits import MESH_LIMITS
from graspq.meshes.identity import MESH_ID_PATTERN, mesh_id_for
from graspq.meshes.loading import LoadedMesh, load_mesh

_MESH_ID = re.compile(MESH_ID_PATTERN)


class UnknownMesh(NotFound):
    """No mesh with this id in the store (404)."""

    def __init__(self, mesh_id: str):
        super().__init__("mesh_id", "not_found", f"no mesh with id {mesh_id}", mesh_id=mesh_id)
        self.mesh_id = mesh_id


def store_error(op: str, cause: BaseException) -> Unavailable:
    """The data directory failed while doing ``op``: ``full`` (no space or quota: 507),
    ``read_only`` or ``unavailable`` (503)."""
    no = getattr(cause, "errno", None)
    sqlite_code = (getattr(cause, "sqlite_errorcode", None) or 0) & 0xFF  # primary code of an extended one
    full = no in _FULL_ERRNOS or sqlite_code == sqlite3.SQLITE_FULL
    read_only = no in (errno.EROFS, errno.EACCES, errno.EPERM) or sqlite_code == sqlite3.SQLITE_READONLY
    reason = "full" if full else "read_only" if read_only else "unavailable"
    return Unavailable("data_dir", reason, f"{op}: {os.strerror(no) if no else cause}", op=op)


_FULL_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG}


def valid_mesh_id(mesh_id: str) -> bool:
    return isinstance(mesh_id, str) and _MESH_ID.fullmatch(mesh_id) is not None


class MeshStore:
    def __init__(self, data_dir: Path, max_faces: int, cache_size: int = 8,
                 max_vertices: int = MESH_LIMITS.vertices, max_bytes: int = MESH_LIMITS.bytes):
        self.root = Path(data_dir).resolve()
        self.files = self.root / "meshes"
        self.files.mkdir(parents=True, exist_ok=True)
        # the simulation's convex decompositions, one file per geometry (graspq.sim.decompose)
        self.sim_cache = self.root / "sim-cache"
        try:
            self.sim_cache.mkdir(exist_ok=True)
        except OSError:  # a read-only directory still serves its meshes; the simulation then caches nothing
            pass
        self.removed_partial = self._remove_stale_partials()
        self.max_faces, self.max_vertices, self.max_bytes = max_faces, max_vertices, max_bytes
        self._lock = threading.Lock()
        self._db = sqlite3.connect(self.root / "graspq.sqlite3", check_same_thread=False,
                                   isolation_level=None, timeout=30)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=NORMAL")
        self._db.execute("""CREATE TABLE IF NOT EXISTS meshes (
            mesh_id TEXT PRIMARY KEY, created REAL NOT NULL, filename TEXT,
            format TEXT NOT NULL, units TEXT NOT NULL, scale REAL NOT NULL,
            size_bytes INTEGER NOT NULL, summary TEXT NOT NULL)""")
        self._cache: OrderedDict[str, LoadedMesh] = OrderedDict()
        self._cache_size = cache_size

    # ------------------------------------------------------------------ files
    def _path(self, mesh_id: str, fmt: str) -> Path:
        if not valid_mesh_id(mesh_id) or not fmt.isalnum():
            raise UnknownMesh(mesh_id)
        return self.files / mesh_id[:2] / f"{mesh_id}.{fmt}"

    def _remove_stale_partials(self) -> int:
        """Remove temporary files left by a writer that died (their flock is free)."""
        removed = 0
        for tmp in self.files.glob("*/.tmp-*.part"):
            try:
                fd = os.open(tmp, os.O_RDONLY)
            except FileNotFoundError:
                continue
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                continue  # another worker is writing it right now
            else:
                tmp.unlink(missing_ok=True)
                removed += 1
            finally:
                os.close(fd)
        return removed

    def _write_atomic(self, path: Path, data: bytes) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".part")
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
            with os.fdopen(fd, "wb") as f:
                f.write(data)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, path)
        except BaseException:
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass
            raise
        dfd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)

    # ------------------------------------------------------------------ cache
    def _cache_put(self, mesh_id: str, lm: LoadedMesh) -> None:
        with self._lock:
            self._cache[mesh_id] = lm
            self._cache.move_to_end(mesh_id)
            while len(self._cache) > self._cache_size:
                self._cache.popitem(last=False)

    # ------------------------------------------------------------------ API
    def budget(self) -> dict:
        """The keyword arguments of ``load_mesh`` that bound a new upload."""
        return {"max_faces": self.max_faces, "max_vertices": self.max_vertices,
                "max_bytes": self.max_bytes}

    def _stored_budget(self, rec: dict) -> dict:
        """A budget that a mesh accepted before still fits (when the limits were lowered
        since): its faces, three vertices each, its bytes."""
        faces = max(self.max_faces, rec["faces"])
        return {"max_faces": faces, "max_vertices": max(self.max_vertices, 3 * faces),
                "max_bytes": max(self.max_bytes, rec["size_bytes"])}

    def put(self, data: bytes, fmt: str, units: str, scale: float = 1.0,
            filename: str | None = None) -> tuple[dict, bool]:
        """Store a mesh, parsing it in this thread (raises MeshError). Returns
        (record, created). The service parses in its own processes, then :meth:`insert`."""
        mesh_id = mesh_id_for(data, fmt, units, scale)
        existing = self.record(mesh_id)
        if existing is not None:
            return existing, False
        lm = load_mesh(data, format=fmt, units=units, scale=scale, **self.budget())
        return self.insert(mesh_id, data, lm, filename)

    def insert(self, mesh_id: str, data: bytes, lm: LoadedMesh,
               filename: str | None = None) -> tuple[dict, bool]:
        """Record a parsed mesh under ``mesh_id`` (``mesh_id_for`` of its bytes and
        options). Returns (record, created): ``created`` is True for exactly one of any
        number of concurrent inserts of the same id, the one whose row SQLite inserted."""
        try:
            self._write_atomic(self._path(mesh_id, lm.source_format), data)
            with self._lock:
                cursor = self._db.execute(
                    "INSERT OR IGNORE INTO meshes VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                    (mesh_id, time.time(), filename, lm.source_format, lm.units, float(lm.scale),
                     len(data), json.dumps(lm.summary())))
                created = cursor.rowcount == 1
        except (OSError, sqlite3.Error) as exc:
            raise store_error("writing the mesh", exc) from None
        if created:
            self._cache_put(mesh_id, lm)
        return self.record(mesh_id), created

    def _row(self, row) -> dict:
        mesh_id, created, filename, fmt, units, scale, size, summary = row
        return {"mesh_id": mesh_id, "created": created, "filename": filename, "format": fmt,
                "units": units, "scale": scale, "size_bytes": size, **json.loads(summary)}

    def record(self, mesh_id: str) -> dict | None:
        if not valid_mesh_id(mesh_id):
            return None
        try:
            with self._lock:
                row = self._db.execute("SELECT * FROM meshes WHERE mesh_id = ?", (mesh_id,)).fetchone()
        except sqlite3.Error as exc:
            raise store_error("reading the mesh index", exc) from None
        return None if row is None else self._row(row)

    def list(self, offset: int = 0, limit: int = 50) -> tuple[list[dict], int]:
        offset, limit = min(offset, 2**62), min(limit, 2**62)  # SQLite integers are 64-bit
        try:
            with self._lock:
                total = self._db.execute("SELECT COUNT(*) FROM meshes").fetchone()[0]
                rows = self._db.execute("SELECT * FROM meshes ORDER BY created, mesh_id LIMIT ? OFFSET ?",
                                        (limit, offset)).fetchall()
        except sqlite3.Error as exc:
            raise store_error("reading the mesh index", exc) from None
        return [self._row(r) for r in rows], total

    def get(self, mesh_id: str) -> LoadedMesh:
        """The parsed mesh (from the LRU cache, or parsed again from its file)."""
        with self._lock:
            lm = self._cache.get(mesh_id)
            if lm is not None:
                self._cache.move_to_end(mesh_id)
                return lm
        rec = self.record(mesh_id)
        if rec is None:
            raise UnknownMesh(mesh_id)
        try:
            data = self._path(mesh_id, rec["format"]).read_bytes()
        except OSError as exc:
            raise store_error("reading the mesh file", exc) from None
        lm = load_mesh(data, format=rec["format"], units=rec["units"], scale=rec["scale"],
                       **self._stored_budget(rec))
        self._cache_put(mesh_id, lm)
        return lm

    def delete(self, mesh_id: str) -> bool:
        rec = self.record(mesh_id)
        if rec is None:
            return False
        try:
            with self._lock:
                self._db.execute("DELETE FROM meshes WHERE mesh_id = ?", (mesh_id,))
                self._cache.pop(mesh_id, None)
            self._path(mesh_id, rec["format"]).unlink(missing_ok=True)
        except (OSError, sqlite3.Error) as exc:
            raise store_error("deleting the mesh", exc) from None
        return True

    def ready(self) -> bool:
        with self._lock:
            self._db.execute("SELECT 1").fetchone()
        return self.files.is_dir() and os.access(self.files, os.W_OK)

    def close(self) -> None:
        with self._lock:
            self._db.close()
