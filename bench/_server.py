"""A `graspq serve` subprocess for the benchmarks: free loopback port, temporary data
directory, readiness wait, the resident memory of the server and its workers, and the
parsing of wrk's report."""

from __future__ import annotations

import os
import re
import socket
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _children(pid: int) -> list[int]:
    out = []
    try:
        tasks = os.listdir(f"/proc/{pid}/task")
    except FileNotFoundError:
        return out
    for tid in tasks:
        try:
            text = Path(f"/proc/{pid}/task/{tid}/children").read_text()
        except (FileNotFoundError, PermissionError):
            continue
        out += [int(x) for x in text.split()]
    return out


def process_tree(pid: int) -> list[int]:
    """pid and all its descendants (uvicorn workers and their spawn helpers)."""
    seen, todo = [], [pid]
    while todo:
        p = todo.pop()
        if p not in seen:
            seen.append(p)
            todo += _children(p)
    return seen


def rss_kib(pid: int) -> int:
    """VmRSS of one process, KiB (0 when it has gone)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except FileNotFoundError:
        pass
    return 0


def tree_rss_mib(pid: int) -> float:
    """Resident memory of the server and its workers together, MiB."""
    return round(sum(rss_kib(p) for p in process_tree(pid)) / 1024, 2)


@contextmanager
def running_server(workers: int = 1, env: dict | None = None, log=subprocess.DEVNULL):
    """Yield (url, Popen) of a fresh server; stops it and removes its data directory."""
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    with tempfile.TemporaryDirectory() as data:
        full_env = {**os.environ, "GRASPQ_LOG_LEVEL": "warning", **(env or {})}
        proc = subprocess.Popen([sys.executable, "-m", "graspq.cli", "serve", "--port", str(port),
                                 "--data-dir", data, "--workers", str(workers)],
                                cwd=ROOT, env=full_env, stdout=log, stderr=log)
        try:
            deadline = time.monotonic() + 60
            while True:
                if proc.poll() is not None:
                    raise RuntimeError(f"server exited with {proc.returncode}")
                try:
                    if httpx.get(url + "/readyz", timeout=1).status_code == 200:
                        break
                except httpx.HTTPError:
                    pass
                if time.monotonic() > deadline:
                    raise RuntimeError("server did not start")
                time.sleep(0.1)
            yield url, proc
        finally:
            proc.terminate()
            try:
                proc.wait(15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def _wrk_ms(text: str) -> float:
    value, unit = re.fullmatch(r"([\d.]+)(us|ms|s)", text).groups()
    return float(value) * {"us": 1e-3, "ms": 1.0, "s": 1e3}[unit]


def wrk_report(text: str) -> dict:
    """The figures of one ``wrk --latency`` report: requests, answers other than 2xx/3xx,
    transport errors (connect, read, write, timeout), requests/s and latencies in ms."""
    pct = dict(re.findall(r"^\s+(50|99)%\s+(\S+)$", text, re.M))
    non2xx = re.search(r"Non-2xx or 3xx responses: (\d+)", text)
    sock = re.search(r"Socket errors: connect (\d+), read (\d+), write (\d+), timeout (\d+)", text)
    mean, _, worst = re.search(r"Latency\s+(\S+)\s+(\S+)\s+(\S+)", text).groups()
    return {"requests": int(re.search(r"(\d+) requests in", text).group(1)),
            "non_2xx": int(non2xx.group(1)) if non2xx else 0,
            "transport_errors": sum(map(int, sock.groups())) if sock else 0,
            "throughput_rps": float(re.search(r"Requests/sec:\s+([\d.]+)", text).group(1)),
            "p50_ms": _wrk_ms(pct["50"]), "p99_ms": _wrk_ms(pct["99"]),
            "mean_ms": _wrk_ms(mean), "max_ms": _wrk_ms(worst)}
