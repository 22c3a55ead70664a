"""One ``graspq rank`` run: read the manifest, skip what is complete, run the rest,
stream results back, write each finished object, then the consolidated table and the
summary.

Tasks go to the executor in manifest order, at most a few per worker in flight, so that
memory stays bounded and results stream back as they finish. An object is written as
soon as its last chunk arrives; one that fails (a broken mesh, a solver error, a dead
worker) is recorded and the run goes on. A synthesis that finds no grasp is complete
but warned about, with the reason (:mod:`graspq.batch.empty`). When ``stop`` is raised
(Ctrl-C or SIGTERM, :mod:`graspq.batch.interrupt`) the run stops submitting, stops the
workers and writes what finished and the summary, marked ``interrupted``; killing it
with SIGKILL loses only the objects in flight.

Exit status (``summary["exit_status"]``): 0 when every object of the manifest is
complete with grasps; 1 when anything failed; 3 when all are complete but some
synthesis found no grasp (0 with ``allow_empty``); 128 + the signal number (130 for
SIGINT, 143 for SIGTERM) when interrupted. Only one run may use a DIR at a time (an
``flock`` on ``DIR/.lock``).
"""

from __future__ import annotations

import fcntl
import os
import socket
import time
from datetime import UTC, datetime
from pathlib import Path

from . import output
from .executors import make_executor
from .interrupt import Stop
from .jobs import run_task
from .manifest import DEFAULT_CHUNK, ObjectSpec, read_manifest

SIM_CACHE = "sim-cache"  # under the output directory


class RunError(Exception):
    """The run could not start (no manifest, the output is locked, no scheduler)."""


def _tasks(spec: ObjectSpec, max_faces: int, out: Path):
    for c, (a, b) in enumerate(spec.chunks):
        request = spec.request if spec.kind == "synthesize" else {**spec.request, "grasps": spec.request["grasps"][a:b]}
        yield {"kind": spec.kind, "mesh": spec.mesh, "format": spec.format, "units": spec.units,
               "scale": spec.scale, "request": request, "metrics": spec.metrics,
               "chunk": c, "start": a, "max_faces": max_faces, "simulate": spec.simulate,
               # the convex decompositions, shared by every object and run (on Dask: a shared path)
               "sim_cache": str((out / SIM_CACHE).resolve())}


def _lock(out: Path):
    f = open(out / ".lock", "w")
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        f.close()
        raise RunError(f"{out} is in use by another graspq rank run") from None
    return f


def run(manifest: str | os.PathLike, out: str | os.PathLike, *, scheduler: str | None = None,
        workers: int | None = None, chunk_size: int = DEFAULT_CHUNK, progress=None,
        directory_request: dict | None = None, units: str = "m", max_faces: int | None = None,
        simulate: dict | None = None, stop: Stop | None = None, allow_empty: bool = False) -> dict:
    """Run the manifest into ``out``; returns the summary (also written to
    ``out/summary.json``), whose ``exit_status`` is the command's. ``simulate``: the
    simulation settings of every object that gives none (``graspq rank --simulate``).
    ``stop``: raised to end the run early (cleanly); ``allow_empty``: objects without
    grasps do not change the exit status."""
    from graspq.meshes.loading import DEFAULT_MAX_FACES

    from .progress import QuietProgress

    progress = progress or QuietProgress()
    stop = stop or Stop()
    max_faces = max_faces or DEFAULT_MAX_FACES
    t_start = time.perf_counter()
    started = datetime.now(UTC).isoformat(timespec="seconds")
    out = Path(out)
    try:
        specs, line_failures = read_manifest(manifest, chunk_size, directory_request, units, simulate)
    except FileNotFoundError:
        raise RunError(f"no such manifest: {manifest}") from None
    t_manifest = time.perf_counter() - t_start
    try:
        out.mkdir(parents=True, exist_ok=True)
        lock = _lock(out)
    except (FileExistsError, NotADirectoryError, PermissionError) as exc:
        raise RunError(f"cannot use {out} as the output directory: {exc.strerror or exc}") from None
    try:
        output.clean_temporaries(out)
        todo = [s for s in specs if not output.is_complete(out, s)]
        skipped = len(specs) - len(todo)
        t0 = time.perf_counter()
        try:
            ex = make_executor(scheduler, workers)
        except Exception as exc:  # no scheduler there, or workers without graspq
            raise RunError(f"cannot start the executor ({scheduler or 'local pool'}): "
                           f"{type(exc).__name__}: {exc}") from None
        t_startup = time.perf_counter() - t0
        progress.start(len(todo), sum(s.n_grasps for s in todo), skipped)
        t0 = time.perf_counter()
        try:
            done_objects, failures, unfinished = _drive(ex, todo, out, progress, max_faces, stop)
        finally:
            ex.abort() if stop.is_set() else ex.close()
        t_compute = time.perf_counter() - t0
        t0 = time.perf_counter()
        rows = output.consolidate(out, specs)
        t_consolidate = time.perf_counter() - t0
        complete = sum(output.is_complete(out, s) for s in specs)
        all_failures = sorted([f.record() for f in line_failures] + failures, key=lambda f: f["line"])
        ran = [d for d in done_objects if d["status"] == "done"]
        warnings = [{"line": s.line, "id": s.id, "mesh": s.mesh, "units": s.units, **w} for s in specs
                    if (w := output.object_warning(out, s)) is not None]
        summary = {
            "manifest": str(Path(manifest).resolve()), "out": str(out.resolve()),
            "started": started, "host": socket.gethostname(), "executor": ex.name,
            "workers": ex.workers, "chunk_size": chunk_size,
            "objects": {"in_manifest": len(specs) + len(line_failures), "valid": len(specs),
                        "complete": complete, "skipped_already_complete": skipped,
                        "done_this_run": len(ran), "failed": len(all_failures)},
            "grasps": {"rows_in_output": rows, "done_this_run": sum(d["grasps"] for d in ran)},
            "failures": all_failures,
            "warnings": warnings,
            "interrupted": None if not stop.is_set() else {
                "signal": stop.name, "objects_unfinished": len(todo) - len(done_objects),
                "in_flight": unfinished[:100], "resume": "rerun the same command: complete objects are skipped"},
            "timings_s": {"manifest": t_manifest, "executor_startup": t_startup, "compute": t_compute,
                          "consolidate": t_consolidate, "total": time.perf_counter() - t_start,
                          "object_compute_sum": sum(d["seconds"] for d in ran)},
            "rate_grasps_per_s": (sum(d["grasps"] for d in ran) / t_compute) if t_compute > 0 else None,
            "objects_this_run": done_objects,
        }
        summary["exit_status"] = (stop.exit_status if stop.is_set()
                                  else 1 if all_failures or complete < len(specs)
                                  else 3 if warnings and not allow_empty else 0)
        output.write_summary(out, summary)
        progress.finish(summary)
        return summary
    finally:
        lock.close()


def _drive(ex, todo: list[ObjectSpec], out: Path, progress, max_faces: int, stop: Stop):
    """Submit ``todo``'s tasks with a bounded window; write objects as they complete.
    Returns the objects done, the failures and, when ``stop`` ended it early, the ids of
    the objects started but not finished."""
    window = max(2, 2 * ex.workers)
    queue = ((s, t) for s in todo for t in _tasks(s, max_faces, out))
    pending: dict = {}                       # future -> (spec, chunk index)
    parts: dict[int, dict] = {}              # spec.line -> {chunk: result}
    failed: set[int] = set()
    done_objects, failures = [], []
    exhausted = False

    def fail(spec: ObjectSpec, rec: dict):
        if spec.line in failed:
            return
        failed.add(spec.line)
        parts.pop(spec.line, None)
        failures.append({"line": spec.line, "id": spec.id, "mesh": spec.mesh, **rec})
        done_objects.append({"id": spec.id, "line": spec.line, "status": "failed", "grasps": 0,
                             "seconds": 0.0})
        progress.object_done(spec.id, 0, spec.n_grasps, True)

    while not stop.is_set():
        while not exhausted and len(pending) < window:
            try:
                spec, task = next(queue)
            except StopIteration:
                exhausted = True
                break
            if spec.line in failed:
                continue
            key = f"graspq-{spec.fingerprint[:20]}-{task['chunk']}"
            try:
                fut = ex.submit(run_task, task, key)
            except Exception as exc:  # the pool broke between two results: rebuild it once
                if not ex.broken(exc):
                    raise
                ex.restart()
                fut = ex.submit(run_task, task, key)
            pending[fut] = (spec, task["chunk"])
        if not pending:
            break
        for fut in ex.wait(pending.keys(), timeout=0.25):  # short: a stop is noticed soon
            spec, chunk = pending.pop(fut)
            try:
                res = fut.result()
            except BaseException as exc:  # the worker died or the scheduler lost the task
                if ex.broken(exc):
                    lost = [pending.pop(f) for f in list(pending)] + [(spec, chunk)]
                    ex.restart()
                    for s, _ in lost:
                        fail(s, {"phase": "worker", "field": "object", "reason": "worker_died",
                                 "message": "a worker process died while this object was in flight"})
                    break
                fail(spec, {"phase": "worker", "field": "object", "reason": type(exc).__name__,
                            "message": str(exc)})
                continue
            if spec.line in failed:
                continue
            if not res["ok"]:
                fail(spec, {k: res[k] for k in ("phase", "field", "reason", "message")})
                continue
            got = parts.setdefault(spec.line, {})
            got[chunk] = res
            if len(got) == len(spec.chunks):
                chunks = [got[c] for c in range(len(spec.chunks))]
                table = output.object_table(spec, chunks)
                seconds = sum(c["seconds"] for c in chunks)
                info = {"seconds": seconds, "chunks": len(chunks)}
                if spec.simulate is not None:
                    info["decomposition"] = next((c["decomposition"] for c in chunks if c["decomposition"]), None)
                warning = next((c["warning"] for c in chunks if c.get("warning")), None)
                if warning is not None:
                    info["warning"] = warning
                output.write_object(out, spec, table, info)
                parts.pop(spec.line)
                done_objects.append({"id": spec.id, "line": spec.line, "status": "done",
                                     "grasps": table.num_rows, "seconds": seconds})
                progress.object_done(spec.id, table.num_rows, spec.n_grasps, False,
                                     warning and warning["message"])
    unfinished = list(dict.fromkeys(s.id for s, _ in pending.values())) if stop.is_set() else []
    return done_objects, failures, unfinished
