"""The FastAPI application: ``create_app(settings)``; ``graspq serve`` runs it under uvicorn."""

from __future__ import annotations

import json
import logging
import sys
import threading
from concurrent.futures import ThreadPoolExecutor
from contextlib import asynccontextmanager
from importlib.resources import files

from fastapi import FastAPI
from fastapi.staticfiles import StaticFiles

from graspq.solvers import warm_up

from .errors import document_problems, install_handlers
from .middleware import AccessLogMiddleware, BodyLimitMiddleware, ContentEncodingMiddleware, LoadShedMiddleware
from .parsing import MeshParser
from .routers import analysis, grasps, hand, meshes, ops, plots, simulate, viewer
from .runtime import Metrics, Runtime
from .security import add_security
from .settings import Settings
from .store import MeshStore

DESCRIPTION = """\
Grasp analysis over REST: grasp maps, closure, epsilon/delta quality, optimal contact
forces, grasp synthesis and ranking on uploaded meshes, and physics simulation of
parallel-jaw grasps (MuJoCo).

**Conventions.** SI units (metres, newtons, newton-metres). Contact normals point
**into** the object. A wrench is `[force; torque]`: `[fx, fy, fz, tx, ty, tz]` in 3-D,
`[fx, fy, tz]` in the plane. Torques are taken about `center` (c) and divided by
`torque_scale` (rho, metres) for every quality measure; contact forces and residuals are
in SI. Without a mesh c = origin and rho = 1; with `mesh_id`, c = centre of mass and rho
= the largest centre-of-mass-to-vertex distance. Every answer echoes the c and rho used.

**Errors** are `application/problem+json` (RFC 9457) with an `errors` list naming each
failing field. Solver trouble is a result `status`, never a 500.
"""


class JSONFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        out = {"ts": round(record.created, 6), "level": record.levelname.lower(), "logger": record.name,
               "msg": record.getMessage()}
        out.update(getattr(record, "fields", {}))
        if record.exc_info:
            out["exc"] = self.formatException(record.exc_info)
        return json.dumps(out, default=str)


def _logging(level: str) -> logging.Logger:
    log = logging.getLogger("graspq")
    if not any(getattr(h, "_graspq", False) for h in log.handlers):
        h = logging.StreamHandler(sys.stderr)
        h.setFormatter(JSONFormatter())
        h._graspq = True  # type: ignore[attr-defined]
        log.addHandler(h)
        log.propagate = False
    log.setLevel(level.upper())
    return log


def _warm_up(log: logging.Logger) -> None:
    try:
        warm_up()
    except Exception:  # a request then compiles them itself; the server keeps serving
        log.warning("warm-up failed", exc_info=True)


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or Settings()
    log = _logging(settings.log_level)
    access = logging.getLogger("graspq.access")
    metrics = Metrics()

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        store = MeshStore(settings.data_dir, settings.max_faces, settings.mesh_cache,
                          max_vertices=settings.max_vertices, max_bytes=settings.max_mesh_bytes)
        pool = ThreadPoolExecutor(max_workers=settings.threads, thread_name_prefix="graspq")
        parser = MeshParser(settings.parse_workers)
        app.state.runtime = Runtime(settings, store, pool, metrics, parser)
        # compiled kernels of the single-grasp force path: made (or loaded) off the request path
        threading.Thread(target=_warm_up, args=(log,), name="graspq-warm-up", daemon=True).start()
        log.info("started", extra={"fields": {"data_dir": str(store.root), "threads": settings.threads,
                                              "removed_partial_files": store.removed_partial,
                                              "api_keys": bool(settings.api_keys), "cors": settings.cors_origins,
                                              "max_inflight": settings.max_inflight, "max_queue": settings.max_queue}})
        try:
            yield
        finally:
            pool.shutdown(wait=False, cancel_futures=True)
            parser.shutdown()
            store.close()

    app = FastAPI(title="GraspQ", version="1.0.0", description=DESCRIPTION, lifespan=lifespan,
                  docs_url=None, redoc_url=None, openapi_url="/openapi.json")
    base_openapi = app.openapi

    def openapi() -> dict:  # every operation documents its problem+json errors
        if app.openapi_schema is None:
            document_problems(base_openapi())
        return app.openapi_schema

    app.openapi = openapi
    install_handlers(app, on_unhandled=metrics.unhandled.inc,
                     on_store_error=lambda kind: metrics.store_errors.labels(kind).inc())
    for r in (meshes.router, analysis.router, grasps.router, simulate.router, ops.router, plots.router,
              viewer.router, hand.router):
        app.include_router(r)
    app.mount("/static/swagger-ui", StaticFiles(directory=str(files("fastapi_offline") / "static")),
              name="swagger-ui")
    app.mount("/static/viewer", StaticFiles(directory=str(files("graspq.service") / "static" / "viewer")),
              name="viewer")

    def rejected(scope: dict, status: int, reason: str) -> None:
        """Requests refused before the application (401 no key, 503 shed): counted and logged."""
        if status == 401:
            metrics.unauthorized.inc()
        else:
            metrics.shed.labels(reason).inc()
        metrics.requests.labels(scope["method"], "rejected", str(status)).inc()
        client = scope.get("client")
        access.info("request", extra={"fields": {
            "method": scope["method"], "path": scope["path"], "route": "rejected", "status": status,
            "reason": reason, "client": client[0] if client else None}})

    # inside the body limit: gzip/deflate bodies are inflated, at most to the same limit
    app.add_middleware(ContentEncodingMiddleware, limit=settings.max_body_bytes)
    # the body limit runs before anything reads or parses the body
    app.add_middleware(BodyLimitMiddleware, limit=settings.max_body_bytes)
    # outside the body middlewares: logs and counts every answer, also their refusals (413, 415, 400)
    app.add_middleware(AccessLogMiddleware, metrics=metrics, log=access)
    # before any body is read: at most max_inflight requests at once, max_queue waiting, else 503
    app.add_middleware(LoadShedMiddleware, max_inflight=settings.max_inflight,
                       max_queue=settings.max_queue, queue_timeout_s=settings.queue_timeout_s,
                       retry_after_s=settings.retry_after_s, on_shed=rejected)
    # outermost: CORS (only if configured), then API keys (only if set)
    add_security(app, settings, on_reject=rejected)
    return app
