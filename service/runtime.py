"""Per-application runtime: settings, store, thread pool, mesh parser processes, metrics; running CPU
work off the loop."""

from __future__ import annotations

import asyncio
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any, Callable

from fastapi import Request
from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram

from graspq.meshes.loading import LoadedMesh

from .errors import ProblemError, field_error
from .parsing import MeshParser
from .settings import Settings
from .store import MeshStore


@dataclass
class Metrics:
    registry: CollectorRegistry = field(default_factory=CollectorRegistry)

    def __post_init__(self):
        r = self.registry
        self.requests = Counter("graspq_http_requests", "HTTP requests", ["method", "route", "status"], registry=r)
        self.latency = Histogram("graspq_http_request_seconds", "HTTP request latency", ["route"], registry=r,
                                 buckets=(.001, .0025, .005, .01, .025, .05, .1, .25, .5, 1, 2.5, 5, 10, 30, 60))
        self.unhandled = Counter("graspq_unhandled_exceptions", "Exceptions that reached the catch-all handler", registry=r)
        self.timeouts = Counter("graspq_time_limit_exceeded", "Requests stopped by the time limit", registry=r)
        # multiprocess_mode: summed over the live workers when several share /metrics
        self.in_flight = Gauge("graspq_compute_in_flight", "CPU-bound tasks running or queued", registry=r,
                               multiprocess_mode="livesum")
        self.abandoned = Gauge("graspq_compute_abandoned", "Computations past the time limit still "
                               "occupying a thread (Python threads cannot be stopped)", registry=r,
                               multiprocess_mode="livesum")
        self.shed = Counter("graspq_shed", "Requests refused with 503 by the concurrency limit", ["reason"], registry=r)
        self.unauthorized = Counter("graspq_unauthorized", "Requests refused with 401 (no valid API key)", registry=r)
        self.store_errors = Counter("graspq_store_errors", "Store writes or reads that failed (503/507)", ["kind"], registry=r)


@dataclass
class Runtime:
    settings: Settings
    store: MeshStore
    pool: ThreadPoolExecutor
    metrics: Metrics
    parser: MeshParser = field(default_factory=lambda: MeshParser(1))
    started: float = field(default_factory=time.time)

    def _time_limit(self) -> ProblemError:
        self.metrics.timeouts.inc()
        return ProblemError(503, "time-limit", f"the computation took longer than the "
                            f"{self.settings.time_limit_s:g} s time limit",
                            [field_error("body", "time_limit", "reduce the request's size")],
                            headers={"Retry-After": str(self.settings.retry_after_s)})

    async def run(self, fn: Callable[..., Any], *args: Any) -> Any:
        """Run fn(*args) in the thread pool under the time limit (503 past it). What fn
        raises propagates: errors.py answers GraspQErrors as problem documents.

        The worker hands its result to the loop with one ``call_soon_threadsafe``: measured
        about 50 us a request less than ``wait_for(wrap_future(...))``, whose chain of
        future callbacks and waiter task costs two more turns of the loop."""
        loop = asyncio.get_running_loop()
        done = loop.create_future()

        def job() -> None:
            try:
                result, error = fn(*args), None
            except BaseException as exc:  # handed to the awaiting request, as wrap_future would
                result, error = None, exc
            try:
                loop.call_soon_threadsafe(_settle, done, result, error)
            except RuntimeError:  # the loop has closed (shutdown): nobody waits any more
                pass

        def dropped(task) -> None:  # cancelled before it ran (a pool shut down): no answer will come
            if task.cancelled():
                try:
                    loop.call_soon_threadsafe(done.cancel)
                except RuntimeError:
                    pass

        def give_up() -> None:
            if not task.cancel():  # already running: a thread cannot be stopped, so count it until it ends
                self.metrics.abandoned.inc()
                task.add_done_callback(lambda _: self.metrics.abandoned.dec())

        self.metrics.in_flight.inc()
        task = self.pool.submit(job)
        task.add_done_callback(dropped)
        limit = asyncio.timeout(self.settings.time_limit_s)
        try:
            async with limit:
                return await done
        except TimeoutError:
            if not limit.expired():  # fn's own TimeoutError: its error, not the time limit
                raise
            give_up()
            raise self._time_limit() from None
        except asyncio.CancelledError:  # the request went away (a disconnect, a shutdown): so does its job
            give_up()
            raise
        finally:
            self.metrics.in_flight.dec()

    async def parse(self, key: str, data: bytes, fmt: str, units: str, scale: float) -> LoadedMesh:
        """Parse an upload within the store's budget in the parser processes (parsing.py),
        under the time limit from when a worker has it (503 past it)."""
        self.metrics.in_flight.inc()
        try:
            return await self.parser.load(key, data, self.settings.time_limit_s, format=fmt, units=units,
                                          scale=scale, **self.store.budget())
        except asyncio.TimeoutError:
            raise self._time_limit() from None
        finally:
            self.metrics.in_flight.dec()


def _settle(done: asyncio.Future, result: Any, error: BaseException | None) -> None:
    """On the loop: hand a worker's result or exception to the request awaiting it (unless
    that request has gone: timed out or cancelled)."""
    if done.cancelled():
        return
    if error is not None:
        done.set_exception(error)
    else:
        done.set_result(result)


async def runtime(request: Request) -> Runtime:
    return request.app.state.runtime
