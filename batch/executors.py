"""Where the tasks run: a local process pool, or a Dask distributed cluster.

``make_executor(None, workers)`` is a pool of ``workers`` local processes (default: the
CPUs available). ``make_executor("tcp://HOST:8786")`` connects to a running Dask
scheduler; ``make_executor("local:N")`` starts a Dask LocalCluster of N single-threaded
worker processes. All have the same methods: ``submit(fn, arg, key)`` returns a
future, ``wait(futures, timeout)`` returns the finished ones (none when ``timeout``
seconds pass first), ``close()`` waits for the running tasks, ``abort()`` does not (an
interrupted run: queued tasks are cancelled and the workers stopped).
"""

from __future__ import annotations

import concurrent.futures as cf
import logging
import multiprocessing as mp
import os
import sys

SINGLE_THREADED = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def _ready(_=None) -> int:
    """Run on each worker at start-up: imports the job code (so that a worker without
    graspq fails here, clearly, and start-up is not counted as work)."""
    import importlib

    from .trimesh_log import drop_sampling_shortfall

    importlib.import_module("graspq.batch.jobs")
    drop_sampling_shortfall()  # it would garble the progress bar
    return os.getpid()


def _pool_worker(parent: int) -> None:
    """Pool-worker initializer: :func:`_ready`, and exit when the process ``parent`` (the
    ``graspq rank`` that owns the pool) is gone. A pool worker forks from the forkserver,
    not from the run, and waits on a queue whose write end it holds itself, so without
    this a run killed with SIGKILL would leave its workers behind for good."""
    import signal
    import threading

    # Ctrl-C reaches the whole process group: the run decides what to do (and stops us),
    # a worker must not die on it with a traceback of its own
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _ready()

    def watch():
        try:
            fd = os.pidfd_open(parent)  # Linux >= 5.3: readable once the process exits
        except (AttributeError, OSError):
            fd = None
        if fd is not None:
            import select

            select.select([fd], [], [])
        else:  # pragma: no cover - no pidfd: poll
            import time

            while True:
                try:
                    os.kill(parent, 0)
                except ProcessLookupError:
                    break
                except PermissionError:
                    pass
                time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, name="graspq-parent-watch", daemon=True).start()


def available_cpus() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


class LocalPool:
    """A process pool; on Linux its workers fork from a server that has imported the
    job code once, so starting them is cheap."""

    def __init__(self, workers: int | None = None):
        self.workers = workers or available_cpus()
        self.name = f"local pool ({self.workers} processes)"
        if sys.platform.startswith("linux"):
            ctx = mp.get_context("forkserver")
            ctx.set_forkserver_preload(["graspq.batch.jobs"])
        else:  # pragma: no cover
            ctx = mp.get_context("spawn")
        # one BLAS/OpenMP thread per worker, as Dask's nanny sets for its workers: the
        # workers are the parallelism, and the same settings keep results identical
        saved = {k: os.environ.get(k) for k in SINGLE_THREADED}
        os.environ.update(SINGLE_THREADED)
        try:
            self._pool = cf.ProcessPoolExecutor(self.workers, mp_context=ctx, initializer=_pool_worker,
                                                initargs=(os.getpid(),))
            for f in [self._pool.submit(_ready) for _ in range(self.workers)]:
                f.result()  # raises if a worker cannot start
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v

    def submit(self, fn, arg, key: str):
        return self._pool.submit(fn, arg)

    def wait(self, futures, timeout: float | None = None):
        done, _ = cf.wait(futures, timeout=timeout, return_when=cf.FIRST_COMPLETED)
        return done

    def broken(self, exc: BaseException) -> bool:
        """Whether ``exc`` means a worker process died (the pool must be rebuilt)."""
        return isinstance(exc, cf.process.BrokenProcessPool)

    def restart(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)
        self.__init__(self.workers)

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)

    def abort(self) -> None:
        # the executor has no public way to stop running tasks (terminate_workers is 3.14)
        workers = list((getattr(self._pool, "_processes", None) or {}).values())
        self._pool.shutdown(wait=False, cancel_futures=True)
        for p in workers:
            p.terminate()
        for p in workers:
            p.join(10)
        self._pool.shutdown(wait=True)


class DaskExecutor:
    """A Dask distributed client: on an existing cluster (``tcp://host:port``) or on a
    LocalCluster it starts (``local:N``). Workers must have graspq installed and see
    the mesh paths (a shared file system)."""

    def __init__(self, scheduler: str):
        from distributed import Client, LocalCluster

        self.cluster = None
        if scheduler.startswith("local:"):
            n = int(scheduler.split(":", 1)[1])
            if n < 1:
                raise ValueError("local:N needs N >= 1")
            self.cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                        dashboard_address=None, silence_logs=logging.ERROR)
            self.client = Client(self.cluster)
            self.name = f"dask LocalCluster ({n} workers)"
        else:
            self.client = Client(scheduler, timeout="30s")
            self.name = f"dask cluster at {scheduler}"
        self.client.run(_ready)
        info = self.client.scheduler_info()
        self.workers = max(1, sum(w.get("nthreads", 1) for w in info.get("workers", {}).values()))

    def submit(self, fn, arg, key: str):
        return self.client.submit(fn, arg, key=key, pure=False)

    def wait(self, futures, timeout: float | None = None):
        from distributed import wait

        try:
            return wait(list(futures), timeout=timeout, return_when="FIRST_COMPLETED").done
        except TimeoutError:
            return set()

    def broken(self, exc: BaseException) -> bool:
        return False

    def restart(self) -> None:  # pragma: no cover - Dask replaces dead workers itself
        pass

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()

    def abort(self) -> None:
        self.close()  # a closed client releases its futures: the scheduler drops their tasks


def make_executor(scheduler: str | None, workers: int | None = None):
    """The executor for ``--scheduler`` (None: the local pool of ``workers``)."""
    if scheduler is None or scheduler in ("", "pool"):
        return LocalPool(workers)
    if scheduler.startswith(("tcp://", "tls://", "ws://", "wss://", "inproc://", "local:")):
        return DaskExecutor(scheduler)
    raise ValueError(f"scheduler {scheduler!r}: expected tcp://HOST:PORT or local:N")
