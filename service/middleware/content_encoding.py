"""Compressed request bodies, as plain ASGI middleware: a body sent with
``Content-Encoding: gzip`` or ``deflate`` is inflated, incrementally, and refused with
``413`` as soon as it would grow past the body limit (a 40 kB "zip bomb" never becomes
4 GB in memory). Stacked or unknown encodings answer ``415``, a corrupt stream ``400``.
It runs inside the body limit, which has already bounded the compressed bytes."""

from __future__ import annotations

import zlib

from ..errors import field_error, send_problem
from .access_log import refuse
from .replay import replay_body

ENCODINGS = {"gzip": 16 + zlib.MAX_WBITS, "x-gzip": 16 + zlib.MAX_WBITS, "deflate": zlib.MAX_WBITS}


def inflate(data: bytes, encoding: str, limit: int) -> bytes:
    """Decompress ``data`` (gzip or zlib-wrapped deflate, or raw deflate) to at most
    ``limit`` bytes. Raises ``OverflowError`` past the limit, ``ValueError`` when corrupt.

    >>> inflate(zlib.compress(b"x" * 100), "deflate", 1000) == b"x" * 100
    True
    >>> inflate(zlib.compress(b"x" * 100), "deflate", 99)
    Traceback (most recent call last):
    OverflowError: more than 99 bytes
    """
    wbits = ENCODINGS[encoding]
    if encoding == "deflate" and data[:1] and (data[0] & 0x0F) != 8:
        wbits = -zlib.MAX_WBITS  # raw deflate, as some clients send it
    d = zlib.decompressobj(wbits)
    try:
        out = d.decompress(data, limit + 1)
        if len(out) > limit or d.unconsumed_tail:
            raise OverflowError(f"more than {limit} bytes")
        out += d.flush()
    except zlib.error as exc:
        raise ValueError(str(exc)) from None
    if len(out) > limit:
        raise OverflowError(f"more than {limit} bytes")
    if not d.eof:
        raise ValueError("truncated stream")
    if d.unused_data:
        raise ValueError("data after the end of the compressed stream")
    return out


class ContentEncodingMiddleware:
    """Inflate ``Content-Encoding: gzip | deflate`` bodies under the body limit."""

    def __init__(self, app, limit: int):
        self.app = app
        self.limit = limit

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        headers = scope.get("headers", [])
        codings = [v.decode("latin-1") for k, v in headers if k == b"content-encoding"]
        codings = [c.strip().lower() for v in codings for c in v.split(",") if c.strip()]
        codings = [c for c in codings if c != "identity"]
        if not codings:
            return await self.app(scope, receive, send)
        if len(codings) > 1 or codings[0] not in ENCODINGS:
            refuse(scope, "unsupported_content_encoding")
            return await send_problem(
                send, 415, "unsupported-content-encoding", "Unsupported media type",
                f"Content-Encoding {', '.join(codings)} is not accepted: send identity, gzip or "
                "deflate (one layer)",
                [field_error("content-encoding", "unsupported", "identity, gzip or deflate, one layer",
                             "header")])
        chunks = []
        while True:
            message = await receive()
            if message["type"] == "http.disconnect":
                return
            chunks.append(message.get("body", b""))
            if not message.get("more_body", False):
                break
        try:
            body = inflate(b"".join(chunks), codings[0], self.limit)
        except OverflowError:
            refuse(scope, "inflated_body_too_large")
            return await send_problem(
                send, 413, "body-too-large", "Content too large",
                f"the {codings[0]} body inflates to more than the limit of {self.limit} bytes",
                [field_error("body", "too_large", f"more than {self.limit} bytes once inflated")],
                limit_bytes=self.limit)
        except ValueError as exc:
            refuse(scope, "corrupt_content_encoding")
            return await send_problem(
                send, 400, "corrupt-content-encoding", "Bad request",
                f"the body is not valid {codings[0]} data: {exc}",
                [field_error("body", "corrupt_encoding", f"not valid {codings[0]} data")])
        new_headers = [(k, v) for k, v in headers if k not in (b"content-encoding", b"content-length")]
        new_headers.append((b"content-length", str(len(body)).encode()))
        scope["headers"] = new_headers  # in place: the access log outside reads the route set on it
        return await self.app(scope, replay_body(body, receive), send)
