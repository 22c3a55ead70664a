"""Load shedding, as plain ASGI middleware: at most ``max_inflight`` requests are
processed at once and at most ``max_queue`` wait for a slot (each for at most
``queue_timeout_s``). Beyond that the server answers ``503`` with ``Retry-After`` at once
instead of queueing without bound. The health routes are never shed, so a load balancer
still sees the process alive."""

from __future__ import annotations

import asyncio
import time
from typing import Callable

from ..errors import field_error, send_problem

UNSHED = frozenset({"/healthz", "/readyz", "/metrics"})


class LoadShedMiddleware:
    """Admit at most ``max_inflight`` concurrent requests; queue at most ``max_queue``.

    A request that finds every slot taken and the queue full, or that waits longer than
    ``queue_timeout_s``, gets ``503`` with ``Retry-After: retry_after_s``. Per process:
    with N workers the server holds N times these numbers.
    """

    def __init__(self, app, max_inflight: int, max_queue: int, queue_timeout_s: float,
                 retry_after_s: int, on_shed: Callable[[dict, int, str], None] | None = None):
        self.app = app
        self.max_inflight, self.max_queue = max_inflight, max_queue
        self.queue_timeout_s, self.retry_after_s = queue_timeout_s, retry_after_s
        self.on_shed = on_shed
        self.active = 0
        self.waiting = 0
        self._slots: asyncio.Semaphore | None = None

    async def _shed(self, scope, send, why: str) -> None:
        if self.on_shed is not None:
            self.on_shed(scope, 503, why)
        detail = ("the server is at capacity" if why == "queue_full"
                  else f"no slot became free within {self.queue_timeout_s:g} s")
        await send_problem(
            send, 503, "overloaded", "Service unavailable",
            f"{detail} ({self.max_inflight} requests in progress, {self.max_queue} queued); "
            f"retry after {self.retry_after_s} s",
            [field_error("request", why, "the server is shedding load; retry later", "header")],
            headers=[(b"retry-after", str(self.retry_after_s).encode())],
            retry_after_s=self.retry_after_s)

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or scope["path"] in UNSHED:
            return await self.app(scope, receive, send)
        if self._slots is None:
            self._slots = asyncio.Semaphore(self.max_inflight)
        # locked(): no free slot, or waiters ahead (also while a released slot is being handed
        # to one, when ``active`` has already dropped)
        if self._slots.locked() and self.waiting >= self.max_queue:
            return await self._shed(scope, send, "queue_full")
        t0 = time.monotonic()
        if self._slots.locked():  # wait for a slot, at most queue_timeout_s
            self.waiting += 1
            try:
                await asyncio.wait_for(self._slots.acquire(), self.queue_timeout_s)
            except asyncio.TimeoutError:
                return await self._shed(scope, send, "queue_timeout")
            finally:
                self.waiting -= 1
        else:  # a free slot: taken at once, without the task wait_for would start
            await self._slots.acquire()
        self.active += 1
        scope.setdefault("state", {})["queued_ms"] = (time.monotonic() - t0) * 1e3
        try:
            await self.app(scope, receive, send)
        finally:
            self.active -= 1
            self._slots.release()
