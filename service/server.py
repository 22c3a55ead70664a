"""Run the service under uvicorn (``graspq serve``)."""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile

from .settings import Settings


def _metrics_dir() -> None:
    """Prometheus multiprocess mode: the workers write their samples to files in a fresh
    temporary directory that /metrics (in whichever worker answers) adds up."""
    if os.environ.get("PROMETHEUS_MULTIPROC_DIR"):
        return
    d = tempfile.mkdtemp(prefix="graspq-prometheus-")
    atexit.register(shutil.rmtree, d, ignore_errors=True)
    os.environ["PROMETHEUS_MULTIPROC_DIR"] = d


def serve(host: str | None = None, port: int | None = None, workers: int | None = None,
          data_dir: str | None = None) -> int:
    import uvicorn

    # flags win over GRASPQ_* variables; the workers read their settings from the environment
    for name, value in (("HOST", host), ("PORT", port), ("WORKERS", workers), ("DATA_DIR", data_dir)):
        if value is not None:
            os.environ[f"GRASPQ_{name}"] = str(value)
    s = Settings()
    s.data_dir.mkdir(parents=True, exist_ok=True)
    if s.workers > 1:
        # each worker process gets an equal share of the CPUs for its thread pool
        os.environ.setdefault("GRASPQ_THREADS", str(max(1, s.threads // s.workers)))
        _metrics_dir()
    uvicorn.run("graspq.service.app:create_app", factory=True, host=s.host, port=s.port, workers=s.workers,
                access_log=False, log_level=s.log_level, timeout_graceful_shutdown=5)
    return 0
