"""Service settings: command-line flags and GRASPQ_* environment variables (pydantic-settings)."""

from __future__ import annotations

import os
from pathlib import Path

from pydantic import Field, SecretStr
from pydantic_settings import BaseSettings, SettingsConfigDict

from graspq.limits import DEFAULTS, MESH_LIMITS


def _default_threads() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


class Settings(BaseSettings):
    """Every setting can be given as ``GRASPQ_<NAME>`` (e.g. ``GRASPQ_DATA_DIR``)."""

    model_config = SettingsConfigDict(env_prefix="GRASPQ_", extra="ignore")

    host: str = "127.0.0.1"
    port: int = Field(8000, ge=0, le=65535)
    workers: int = Field(1, ge=1, le=64)
    data_dir: Path = Path("graspq-data")
    max_body_bytes: int = Field(64 * 1024 * 1024, ge=1024, description="largest request body")
    max_contacts: int = Field(64, ge=1, description="contacts per grasp")
    max_wrenches: int = Field(1000, ge=1, description="external wrenches per /v1/forces request")
    max_batch: int = Field(10_000, ge=1, description="grasps per /v1/grasps/rank request")
    max_synthesis: int = Field(500, ge=1, description="grasps per /v1/grasps/synthesize request")
    max_simulate: int = Field(200, ge=1, description="grasps per /v1/grasps/simulate request")
    max_robust_samples: int = Field(200, ge=1, description="robust samples per synthesis")
    max_faces: int = Field(MESH_LIMITS.faces, ge=1, description="triangles per uploaded mesh")
    max_vertices: int = Field(MESH_LIMITS.vertices, ge=1, description="vertices per uploaded mesh")
    max_mesh_bytes: int = Field(MESH_LIMITS.bytes, ge=1, description="bytes per uploaded mesh (after inflating)")
    parse_workers: int = Field(default_factory=lambda: max(1, _default_threads() // 2), ge=1, description=(
        "processes that parse uploaded meshes (default: half the CPUs); the analysis threads never parse uploads"))
    time_limit_s: float = Field(60.0, gt=0, description="per-request limit on the computation")
    threads: int = Field(default_factory=_default_threads, ge=1,
                         description="threads for CPU-bound work (default: the CPUs available)")
    mesh_cache: int = Field(8, ge=1, description="parsed meshes kept in memory (LRU)")
    log_level: str = "info"
    # reliability and security (README, Operations)
    max_inflight: int = Field(16, ge=1, description="requests processed at once per worker; more wait in the queue")
    max_queue: int = Field(64, ge=0, description="requests waiting for a slot per worker; beyond: 503 + Retry-After")
    queue_timeout_s: float = Field(10.0, gt=0, description="longest wait in the queue before a 503")
    retry_after_s: int = Field(1, ge=1, description="Retry-After seconds sent with a 503")
    solver_time_limit_s: float = Field(DEFAULTS.solver_time_limit_s, gt=0, description=(
        "time limit of each solver call; beyond it a result has status time_limit"))
    api_keys: SecretStr | None = Field(None, description="comma-separated API keys; when set, every "
                                       "route but /healthz and /readyz needs one (never logged)")
    cors_origins: str = Field("", description="comma-separated origins allowed by CORS (default: CORS off)")
