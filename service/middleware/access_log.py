"""The access log and request metrics, as a plain ASGI middleware (no per-request task or
body streaming wrapper, unlike Starlette's ``BaseHTTPMiddleware``).

Each HTTP request gets an ``x-request-id`` (the client's, or a new one) echoed in the
answer, one structured log line (method, path, route, status, milliseconds, client; never
headers, so API keys are not logged) and the ``graspq_http_*`` metrics. It runs outside the
body middlewares, so their refusals (413 body too large or a gzip bomb, 415 encoding, 400
corrupt stream) are logged and counted too, with route ``rejected`` and their ``reason``
(:func:`refuse` marks them).
"""

from __future__ import annotations

import logging
import time
import uuid

from ..runtime import Metrics


def refuse(scope: dict, reason: str) -> None:
    """Mark a request as refused by a middleware before any route saw it."""
    scope.setdefault("state", {})["refused"] = reason


class AccessLogMiddleware:
    def __init__(self, app, metrics: Metrics, log: logging.Logger):
        self.app, self.metrics, self.log = app, metrics, log

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        t0 = time.perf_counter()
        rid = next((v.decode("latin-1") for k, v in scope.get("headers", ()) if k == b"x-request-id"),
                   None) or uuid.uuid4().hex[:16]
        status = 500

        async def send_with_id(message):
            nonlocal status
            if message["type"] == "http.response.start":
                status = message["status"]
                message = {**message, "headers": [*message.get("headers", ()),
                                                  (b"x-request-id", rid.encode("latin-1"))]}
            await send(message)

        try:
            await self.app(scope, receive, send_with_id)
        finally:
            dt = time.perf_counter() - t0
            refused = (scope.get("state") or {}).get("refused")
            route = "rejected" if refused else getattr(scope.get("route"), "path", "unmatched")
            self.metrics.requests.labels(scope["method"], route, str(status)).inc()
            self.metrics.latency.labels(route).observe(dt)
            client = scope.get("client")
            fields = {"request_id": rid, "method": scope["method"], "path": scope["path"], "route": route,
                      "status": status, "ms": round(dt * 1e3, 3), "client": client[0] if client else None}
            if refused:
                fields["reason"] = refused
            self.log.info("request", extra={"fields": fields})
