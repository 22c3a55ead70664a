"""Optional API keys and CORS, for every route.

- **API keys** (``GRASPQ_API_KEYS=key1,key2``): when set, every request but ``/healthz``,
  ``/readyz``, the docs page (``/docs``, ``/openapi.json`` and its assets, so that a
  browser can open it and use its Authorize button) and the viewer page and its assets
  (``/viewer``; its API calls send the key typed into its "API key" box) must carry one, as ``Authorization: Bearer <key>`` or ``X-API-Key:
  <key>``; otherwise ``401`` problem+json with ``WWW-Authenticate: Bearer``. Keys are
  compared in constant time (``hmac.compare_digest`` on SHA-256 digests, against every
  configured key, so neither the key nor its length leaks through timing). They are held
  as SHA-256 digests only and never logged (the access log records method, path,
  status and time, no headers).
- **CORS** is off unless ``GRASPQ_CORS_ORIGINS`` lists origins: without it, browsers on
  other origins cannot read any answer.
"""

from __future__ import annotations

import hashlib
import hmac

from .errors import field_error, send_problem

OPEN_PATHS = frozenset({"/healthz", "/readyz", "/docs", "/openapi.json", "/viewer"})
# the docs page's and the viewer's static assets (the viewer's API calls send the key)
OPEN_PREFIXES = ("/static/swagger-ui/", "/static/viewer/")
SECURITY_SCHEMES = {"bearer": {"type": "http", "scheme": "bearer", "description": "Authorization: Bearer <key>"},
                    "apiKey": {"type": "apiKey", "in": "header", "name": "X-API-Key"}}


def split_list(text: str | None) -> list[str]:
    """``"a, b,,c"`` -> ``["a", "b", "c"]``.

    >>> split_list(" a, b,,c ")
    ['a', 'b', 'c']
    """
    return [x.strip() for x in (text or "").split(",") if x.strip()]


def _digest(key: str | bytes) -> bytes:
    return hashlib.sha256(key.encode("utf-8", "surrogateescape") if isinstance(key, str) else key).digest()


def key_matches(presented: bytes, digests: list[bytes]) -> bool:
    """Whether ``presented`` is one of the keys, comparing against all of them in
    constant time.

    >>> key_matches(b"s3cret", [_digest("other"), _digest("s3cret")])
    True
    >>> key_matches(b"s3cre", [_digest("s3cret")])
    False
    """
    d = _digest(presented)
    ok = False
    for ref in digests:
        ok |= hmac.compare_digest(d, ref)
    return ok


def presented_key(headers: list[tuple[bytes, bytes]]) -> bytes | None:
    """The key from ``Authorization: Bearer <key>`` or ``X-API-Key: <key>``."""
    for name, value in headers:
        if name == b"x-api-key" and value.strip():
            return value.strip()
        if name == b"authorization":
            scheme, _, token = value.strip().partition(b" ")
            if scheme.lower() == b"bearer" and token.strip():
                return token.strip()
    return None


class APIKeyMiddleware:
    """401 for any request without a valid key, except on ``OPEN_PATHS`` and CORS preflights."""

    def __init__(self, app, keys: list[str], on_reject=None):
        if not keys:
            raise ValueError("APIKeyMiddleware needs at least one key")
        self.app = app
        self._digests = [_digest(k) for k in keys]
        self.on_reject = on_reject

    async def __call__(self, scope, receive, send):
        path = scope["path"] if scope["type"] == "http" else ""
        if scope["type"] != "http" or path in OPEN_PATHS or path.startswith(OPEN_PREFIXES):
            return await self.app(scope, receive, send)
        key = presented_key(scope.get("headers", []))
        if key is not None and key_matches(key, self._digests):
            return await self.app(scope, receive, send)
        reason = "missing" if key is None else "invalid"
        if self.on_reject is not None:
            self.on_reject(scope, 401, reason)
        await send_problem(
            send, 401, "unauthorized", "Unauthorized",
            "a valid API key is required: send `Authorization: Bearer <key>` or `X-API-Key: <key>`"
            if key is None else "the API key is not valid",
            [field_error("authorization", reason, f"API key {reason}", "header")],
            headers=[(b"www-authenticate", b'Bearer realm="graspq"')])


def add_security(app, settings, on_reject=None) -> None:
    """Install CORS (only when origins are configured) and API keys (only when set).
    ``on_reject(scope, status, reason)`` is called for each 401."""
    keys = split_list(settings.api_keys.get_secret_value()) if settings.api_keys else []
    if keys:
        app.add_middleware(APIKeyMiddleware, keys=keys, on_reject=on_reject)
        document = app.openapi

        def openapi() -> dict:  # the docs page offers both ways of sending a key
            spec = document()
            spec.setdefault("components", {})["securitySchemes"] = SECURITY_SCHEMES
            spec["security"] = [{"bearer": []}, {"apiKey": []}]
            for path in OPEN_PATHS & set(spec.get("paths", {})):
                for op in spec["paths"][path].values():
                    op["security"] = []
            return spec

        app.openapi = openapi
    origins = split_list(settings.cors_origins)
    if origins:
        from starlette.middleware.cors import CORSMiddleware

        # outermost, so that preflights and 401/503 answers carry the CORS headers too
        app.add_middleware(CORSMiddleware, allow_origins=origins, allow_credentials=False,
                           allow_methods=["GET", "POST", "DELETE"],
                           allow_headers=["authorization", "x-api-key", "content-type",
                                          "content-encoding", "accept", "x-request-id"],
                           expose_headers=["x-request-id", "retry-after", "location"], max_age=600)
