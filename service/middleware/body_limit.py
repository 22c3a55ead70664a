"""The body limit, as plain ASGI middleware: a declared Content-Length above the limit,
or more bytes than the limit, answers ``413`` before anything reads or parses the body."""

from __future__ import annotations

from ..errors import field_error, send_problem
from .access_log import refuse
from .replay import replay_body


class BodyLimitMiddleware:
    """Reads the body up to ``limit`` bytes before the application sees it: a declared
    Content-Length above the limit, or more bytes than the limit, answers 413 without
    reading further or parsing anything."""

    def __init__(self, app, limit: int):
        self.app = app
        self.limit = limit

    async def _reject(self, scope, send) -> None:
        refuse(scope, "body_too_large")
        await send_problem(send, 413, "body-too-large", "Content too large",
                           f"the request body is larger than the limit of {self.limit} bytes",
                           [field_error("body", "too_large", f"more than {self.limit} bytes")],
                           headers=[(b"connection", b"close")], limit_bytes=self.limit)

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or scope["method"] in ("GET", "HEAD", "DELETE", "OPTIONS"):
            return await self.app(scope, receive, send)
        for name, value in scope.get("headers", []):
            if name == b"content-length":
                try:
                    declared = int(value)
                except ValueError:
                    declared = 0
                if declared > self.limit:
                    return await self._reject(scope, send)
        chunks, total = [], 0
        while True:
            message = await receive()
            if message["type"] == "http.disconnect":
                return
            chunk = message.get("body", b"")
            total += len(chunk)
            if total > self.limit:
                return await self._reject(scope, send)
            chunks.append(chunk)
            if not message.get("more_body", False):
                break
        body = b"".join(chunks)
        scope.setdefault("state", {})["body_bytes"] = total
        return await self.app(scope, replay_body(body, receive), send)
