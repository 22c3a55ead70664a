"""Parsing uploaded meshes off the event loop and off the analysis threads.

An upload is parsed in a small pool of worker processes (``GRASPQ_PARSE_WORKERS``, one by
default), never in the threads that answer analysis requests: a parser holds the GIL for
seconds on a large text mesh, and two of them in the analysis threads stalled every other
request. Uploads beyond the pool's size wait for a worker without holding a thread, and
uploads of the same content at the same time share one parse.

The workers are forked from a ``forkserver`` that has imported the loader once, so a
worker starts in milliseconds and no worker is forked from the threaded server itself.
"""

from __future__ import annotations

import asyncio
import multiprocessing
import os
import select
import threading
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from functools import partial

from graspq.meshes.loading import LoadedMesh, load_mesh

from .errors import ProblemError, field_error

_CONTEXT = multiprocessing.get_context("forkserver")
_CONTEXT.set_forkserver_preload(["graspq.meshes.loading"])


def _exit_with(server_pid: int) -> None:
    """A worker's initializer: the worker exits when the server process does. After a
    SIGKILL of the server nothing tells its idle workers (they wait on their queue, whose
    pipe they hold both ends of), and a worker alive keeps the forkserver alive too (it
    holds the forkserver's liveness pipe): both stayed behind, about 115 MB each, after
    every crash. A pidfd becomes readable when the process has exited (Linux 5.3 on;
    elsewhere the worker lives as before)."""
    try:
        fd = os.pidfd_open(server_pid)
    except ProcessLookupError:  # the server has gone already
        os._exit(0)
    except (AttributeError, OSError):  # no pidfd here
        return

    def watch() -> None:
        select.select([fd], [], [])
        os._exit(0)

    threading.Thread(target=watch, name="graspq-server-watch", daemon=True).start()


class MeshParser:
    """``await parser.load(key, data, **load_mesh_options)``: a :class:`LoadedMesh`
    parsed in one of ``workers`` processes (started on first use)."""

    def __init__(self, workers: int):
        self.workers = workers
        self._pool: ProcessPoolExecutor | None = None
        self._running: dict[str, asyncio.Future] = {}

    def _executor(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=_CONTEXT,
                                             initializer=_exit_with, initargs=(os.getpid(),))
        return self._pool

    async def load(self, key: str, data: bytes, time_limit: float | None = None, **options) -> LoadedMesh:
        """Parse ``data`` with ``load_mesh(data, **options)`` in a worker process; a call
        with the ``key`` of a parse in progress waits for that one. ``time_limit`` counts
        from the moment a worker has the job (not the pool's start-up); past it
        ``asyncio.TimeoutError``. Raises what the loader raises (MeshError)."""
        entry = self._running.get(key)
        if entry is None:
            pool = self._executor()  # made here, in the loop's thread: one pool
            # from a thread: the first submit waits for the forkserver to import the loader
            # (a second or two), which must not block the event loop
            submitted = asyncio.ensure_future(asyncio.to_thread(pool.submit, partial(load_mesh, data, **options)))
            result = asyncio.ensure_future(self._result(pool, submitted))
            self._running[key] = entry = (submitted, result)
            result.add_done_callback(lambda _: self._running.pop(key, None))
        submitted, result = entry
        try:
            await asyncio.shield(submitted)
        except BrokenProcessPool:
            pass  # the result says so
        return await asyncio.wait_for(asyncio.shield(result), time_limit)

    async def _result(self, pool: ProcessPoolExecutor, submitted: asyncio.Future) -> LoadedMesh:
        try:
            return await asyncio.wrap_future(await submitted)
        except BrokenProcessPool:  # a worker died (killed, out of memory): the next upload gets new ones
            if self._pool is pool:
                self._pool = None
            raise ProblemError(503, "parser-unavailable", "the mesh parser process died; retry",
                               [field_error("data", "parser_died", "retry the upload", "server")],
                               headers={"Retry-After": "1"}) from None

    def shutdown(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
