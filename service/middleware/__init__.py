"""The service's plain ASGI middlewares (no per-request task or body streaming wrapper,
unlike Starlette's ``BaseHTTPMiddleware``), outermost first as the app stacks them:
load shedding, the access log, the body limit, compressed bodies."""

from .access_log import AccessLogMiddleware
from .body_limit import BodyLimitMiddleware
from .content_encoding import ContentEncodingMiddleware
from .load_shed import LoadShedMiddleware

__all__ = ["AccessLogMiddleware", "BodyLimitMiddleware", "ContentEncodingMiddleware", "LoadShedMiddleware"]
