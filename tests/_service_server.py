"""A real GraspQ server for the service tests: ``graspq serve`` in a subprocess on a free
loopback port with a temporary data directory (small limits so that the limit tests are cheap)."""

from __future__ import annotations

import os
import re
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

REPO = Path(__file__).resolve().parents[1]
MESHES = REPO.parent / "shared" / "meshes"

LIMITS = {"GRASPQ_MAX_BODY_BYTES": str(4 * 1024 * 1024), "GRASPQ_MAX_CONTACTS": "16",
          "GRASPQ_MAX_BATCH": "200", "GRASPQ_TIME_LIMIT_S": "60"}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    def __init__(self, data_dir: Path, extra_env: dict | None = None):
        self.data_dir = data_dir
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        env = {**os.environ, **LIMITS, **(extra_env or {}), "GRASPQ_LOG_LEVEL": "warning"}
        env.pop("GRASPQ_HOST", None)
        self.log = open(data_dir.parent / f"server-{self.port}.log", "wb")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "graspq.cli", "serve", "--port", str(self.port),
             "--data-dir", str(data_dir)], cwd=REPO, env=env, stdout=self.log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"server exited with {self.proc.returncode}: "
                                   + Path(self.log.name).read_text()[-2000:])
            try:
                if httpx.get(self.url + "/readyz", timeout=1).status_code == 200:
                    break
            except httpx.HTTPError:
                time.sleep(0.1)
        else:
            self.stop()
            raise RuntimeError("server did not become ready")
        self.client = httpx.Client(base_url=self.url, timeout=60)

    def unhandled(self) -> float:
        text = self.client.get("/metrics").text
        m = re.search(r"^graspq_unhandled_exceptions_total (\S+)$", text, re.M)
        return float(m.group(1))

    def stop(self) -> None:
        if getattr(self, "client", None):
            self.client.close()
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.log.close()


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    root = tmp_path_factory.mktemp("graspq")
    s = Server(root / "data")
    yield s
    try:
        assert s.unhandled() == 0, "an input reached the catch-all 500 handler"
    finally:
        s.stop()


@pytest.fixture(scope="module")
def http(server) -> httpx.Client:
    return server.client


def upload(http: httpx.Client, name: str, fmt: str | None = None, units: str = "m") -> httpx.Response:
    data = (MESHES / name).read_bytes()
    fmt = fmt or name.rsplit(".", 1)[1].lower()
    return http.post("/v1/meshes", params={"format": fmt, "units": units}, content=data,
                     headers={"content-type": "application/octet-stream"})


CUBE = [{"position": [0.05, 0, 0], "normal": [-1, 0, 0]},
        {"position": [-0.05, 0, 0], "normal": [1, 0, 0]},
        {"position": [0, 0.05, 0.01], "normal": [0, -1, 0]},
        {"position": [0, -0.05, -0.01], "normal": [0, 1, 0]}]


def assert_problem(r: httpx.Response, status: int, field: str | None = None) -> dict:
    assert r.status_code == status, r.text
    assert r.headers["content-type"].startswith("application/problem+json"), r.headers
    body = r.json()
    for key in ("type", "title", "status", "detail", "errors"):
        assert key in body, body
    assert body["status"] == status
    if field is not None:
        fields = [e["field"] for e in body["errors"]]
        assert field in fields, (field, body)
    return body
