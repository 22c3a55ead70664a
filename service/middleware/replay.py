"""The one piece of ASGI plumbing the body middlewares share."""

from __future__ import annotations

from typing import Callable


def replay_body(body: bytes, receive: Callable):
    """An ASGI ``receive`` that hands the application ``body`` (already read) in one
    message, then defers to the real ``receive`` (for the disconnect)."""
    sent = False

    async def replay():
        nonlocal sent
        if not sent:
            sent = True
            return {"type": "http.request", "body": body, "more_body": False}
        return await receive()

    return replay
