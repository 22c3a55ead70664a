"""HTTP overhead of POST /v1/quality: latency p50/p99 and throughput at concurrency 1 and 8.

Starts ``graspq serve`` on a free loopback port with a temporary data directory, drives it
for ``--duration`` seconds per concurrency level from two load generators in turn (keep-alive
httpx clients, in Python, whose own cost is part of what they measure and which share the
server's two cores; and wrk, in C, when installed: ``apt-get install wrk``), and times the
same computation in-process (``service.domain.quality`` on the same validated requests), so
the ratio shows what HTTP, JSON and validation add. It also reads the server's own
compute time from each answer (``timings_ms.total``) and times the direct call
(``make_grasp`` and the measures, no request model): the planner's path is HTTP p50
over that compute (wrk, concurrency 1; target 1.3x; the compute read from the very
answers whose latency is timed) and that compute over the direct call (target 1.1x;
request and direct call alternating, so both are taken in the same seconds: this
machine's speed drifts by a fifth over minutes). Prints JSON and writes
bench/results/http.json.

Two workloads of 4 hard contacts (mu = 0.5, m = 8), each request asking for force closure
and epsilon_l1:
- ``mesh``: 64 force-closed grasps of random surface points of the YCB mustard bottle
  (seeded; inward normals; c = centre of mass, rho = its characteristic length), sent in
  turn: what a planner's candidate stream looks like (only closed ones, the costly case);
- ``cube``: one symmetric grasp on the faces of a 10 cm cube, whose many tied facets make
  it the slowest 4-contact case for the hull.

    .venv/bin/python bench/http_service.py [--duration 20] [--workers 2] [--workload mesh,cube] [--client httpx,wrk]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np

import _server
from _server import wrk_report
from core import python_loop_s
from graspq.api import domain
from graspq.api import schemas as S

ROOT = Path(__file__).resolve().parents[1]

MESH = ROOT.parent / "shared" / "meshes" / "ycb_mustard_bottle.obj"
CUBE_CONTACTS = [{"position": [0.05, 0, 0], "normal": [-1, 0, 0]},
                 {"position": [-0.05, 0, 0], "normal": [1, 0, 0]},
                 {"position": [0, 0.05, 0.01], "normal": [0, -1, 0]},
                 {"position": [0, -0.05, -0.01], "normal": [0, 1, 0]}]


def stats(latencies_s: list[float], elapsed: float, errors: int) -> dict:
    a = np.array(latencies_s) * 1e3
    return {"requests": int(a.size), "errors": errors, "seconds": round(elapsed, 3),
            "throughput_rps": round(a.size / elapsed, 1),
            "p50_ms": round(float(np.percentile(a, 50)), 3), "p99_ms": round(float(np.percentile(a, 99)), 3),
            "mean_ms": round(float(a.mean()), 3)}


def mesh_bodies(count: int = 64, seed: int = 0) -> list[dict]:
    """``count`` force-closed 4-contact grasps on the mustard bottle (random surface points)."""
    import trimesh

    from graspq.meshes import load_mesh
    from graspq.solvers import force_closure_linear, make_grasp

    lm = load_mesh(MESH)
    d = lm.grasp_defaults()
    rng = np.random.default_rng(seed)
    bodies: list[dict] = []
    while len(bodies) < count:
        p, face = trimesh.sample.sample_surface(lm.mesh, 4, seed=int(rng.integers(2**31)))
        n = -lm.mesh.face_normals[face]
        if force_closure_linear(make_grasp(p, n, 0.5, **d), 8).closed:
            bodies.append({"contacts": [{"position": a.tolist(), "normal": b.tolist()} for a, b in zip(p, n)],
                           "center": d["center"].tolist(), "torque_scale": d["torque_scale"]})
    return bodies


async def drive(url: str, bodies: list[dict], concurrency: int, duration: float) -> dict:
    limits = httpx.Limits(max_connections=concurrency, max_keepalive_connections=concurrency)
    latencies: list[float] = []
    totals: list[float] = []  # the server's compute of each answer, ms
    errors = 0
    async with httpx.AsyncClient(base_url=url, limits=limits, timeout=30) as client:
        for body in bodies[:20]:  # warm up
            await client.post("/v1/quality", json=body)
        stop = time.perf_counter() + duration
        sent = 0

        async def worker():
            nonlocal errors, sent
            while time.perf_counter() < stop:
                body = bodies[sent % len(bodies)]
                sent += 1
                t0 = time.perf_counter()
                try:
                    r = await client.post("/v1/quality", json=body)
                    ok = r.status_code == 200
                except httpx.HTTPError:
                    ok = False
                latencies.append(time.perf_counter() - t0)
                errors += not ok
                if ok:
                    totals.append(r.json()["timings_ms"]["total"])

        t0 = time.perf_counter()
        await asyncio.gather(*(worker() for _ in range(concurrency)))
        elapsed = time.perf_counter() - t0
    return {**stats(latencies, elapsed, errors), **compute_of(totals)}


def compute_of(totals_ms: list[float]) -> dict:
    """The server's own compute (``timings_ms.total``) of the answers a load run received."""
    return {"server_compute_p50_ms": round(float(np.median(totals_ms)), 3) if totals_ms else None,
            "server_compute_answers": len(totals_ms)}


# The bodies in turn; every answer's timings_ms.total is kept (per wrk thread) and printed
# at the end, so the latency and the server's compute come from the same requests.
WRK_SCRIPT = """
local bodies, i = {}, 0
for line in io.lines(os.getenv("GRASPQ_BODIES")) do bodies[#bodies + 1] = line end
local threads = {}
function setup(thread) table.insert(threads, thread) end
totals = {}
request = function()
  i = i % #bodies + 1
  return wrk.format("POST", "/v1/quality", {["Content-Type"] = "application/json"}, bodies[i])
end
response = function(status, headers, body)
  local t = body:match('"total":%s*([%d%.eE%+%-]+)')
  if t then totals[#totals + 1] = tonumber(t) end
end
done = function(summary, latency, requests)
  for _, th in ipairs(threads) do
    for _, v in ipairs(th:get("totals") or {}) do io.write("TOTAL ", v, "\\n") end
  end
end
"""


def drive_wrk(url: str, bodies: list[dict], concurrency: int, duration: float) -> dict:
    """The same load from wrk (C, one thread per connection up to 2): the client's own
    cost stays out of the latency, and it takes little of the CPU the server needs."""
    with tempfile.TemporaryDirectory() as tmp:
        script, data = Path(tmp) / "quality.lua", Path(tmp) / "bodies.jsonl"
        script.write_text(WRK_SCRIPT)
        data.write_text("".join(json.dumps(b) + "\n" for b in bodies))
        env = {**os.environ, "GRASPQ_BODIES": str(data)}
        subprocess.run(["wrk", "-t1", "-c1", "-d2s", "-s", str(script), url], env=env, check=True,
                       capture_output=True)  # warm up
        out = subprocess.run(["wrk", f"-t{min(concurrency, 2)}", f"-c{concurrency}", f"-d{duration:g}s",
                              "--latency", "-s", str(script), url],
                             env=env, check=True, capture_output=True, text=True).stdout
    w = wrk_report(out)
    totals = [float(line.split()[1]) for line in out.splitlines() if line.startswith("TOTAL ")]
    return {"requests": w["requests"], "errors": w["non_2xx"] + w["transport_errors"], "seconds": duration,
            "throughput_rps": w["throughput_rps"], "p50_ms": round(w["p50_ms"], 3),
            "p99_ms": round(w["p99_ms"], 3), "mean_ms": round(w["mean_ms"], 3), **compute_of(totals)}


def timed_loop(call, bodies: list[dict], duration: float) -> dict:
    """``call(body)`` on the bodies in turn for ``duration`` seconds (after 20 to warm up),
    as a latency summary."""
    for body in bodies[:20]:
        call(body)
    latencies = []
    t_end = time.perf_counter() + duration
    t0 = time.perf_counter()
    while time.perf_counter() < t_end:
        body = bodies[len(latencies) % len(bodies)]
        t = time.perf_counter()
        call(body)
        latencies.append(time.perf_counter() - t)
    return stats(latencies, time.perf_counter() - t0, 0)


def in_process(bodies: list[dict], duration: float) -> dict:
    return timed_loop(lambda body: domain.quality(S.QualityRequest(**body), None), bodies, duration)


def server_totals(client: httpx.Client, bodies: list[dict], requests: int) -> list[float]:
    """The server's own compute time, s (``timings_ms.total`` of each answer: input
    pipeline and measures), of ``requests`` sequential requests, the bodies in turn."""
    out = []
    for i in range(requests):
        r = client.post("/v1/quality", json=bodies[i % len(bodies)])
        r.raise_for_status()
        out.append(r.json()["timings_ms"]["total"] / 1e3)
    return out


def compute_and_direct(url: str, bodies: list[dict], requests: int = 400) -> tuple[dict, dict]:
    """The server's compute and the direct call (:func:`direct_call`), side by side: for
    each body one request, then the same computation called here, so that both are taken
    in the same seconds (this machine's speed drifts by a fifth over minutes)."""
    call = direct_call()
    totals, calls = [], []
    with httpx.Client(base_url=url, timeout=30) as client:
        server_totals(client, bodies, 20)  # warm up
        for body in bodies[:20]:
            call(body)
        for i in range(requests):
            body = bodies[i % len(bodies)]
            totals += server_totals(client, [body], 1)
            t = time.perf_counter()
            call(body)
            calls.append(time.perf_counter() - t)
    return stats(totals, sum(totals), 0), stats(calls, sum(calls), 0)


def direct_call():
    """The computation of a request called directly in-process: ``make_grasp`` on the
    request's arrays and the measures (no request model, no input pipeline, no JSON)."""
    from graspq.api.measures import quality_measures
    from graspq.limits import DEFAULTS
    from graspq.solvers import make_grasp

    def call(body):
        P = np.array([c["position"] for c in body["contacts"]], float)
        N = np.array([c["normal"] for c in body["contacts"]], float)
        g = make_grasp(P, N, center=body["center"], torque_scale=body["torque_scale"])
        return quality_measures(g, DEFAULTS.cone_edges, set(body.get("metrics") or S.DEFAULT_QUALITY_METRICS))

    return call


def workload(name: str, metrics: list[str] | None) -> list[dict]:
    if name == "cube":
        bodies = [{"contacts": CUBE_CONTACTS, "torque_scale": 0.0866, "center": [0, 0, 0]}]
    elif name == "mesh":
        bodies = mesh_bodies()
    else:
        raise SystemExit(f"unknown workload {name!r}; expected mesh or cube")
    for b in bodies:
        if metrics:
            b["metrics"] = metrics
    return bodies


def summary(http: dict, local: dict) -> dict:
    c1, c8 = http["concurrency_1"], http["concurrency_8"]
    return {
        "http": http,
        "ratio_p50_http_c1_over_server_compute": round(c1["p50_ms"] / c1["server_compute_p50_ms"], 2),
        "ratio_p50_http_c1_over_in_process": round(c1["p50_ms"] / local["p50_ms"], 2),
        "ratio_throughput_in_process_over_http_c1": round(local["throughput_rps"] / c1["throughput_rps"], 2),
        "ratio_throughput_http_c8_over_in_process": round(c8["throughput_rps"] / local["throughput_rps"], 2),
        "targets": {"p50_c1_le_5ms": c1["p50_ms"] <= 5.0,
                    "c8_ge_300_rps_zero_errors": c8["throughput_rps"] >= 300 and c8["errors"] == 0},
    }


def _with_local(by_client: dict, local: dict, compute: dict, call: dict) -> dict:
    """The HTTP figures against the in-process ones; the targets of the planner's path:
    p50 over HTTP (wrk, concurrency 1) <= 1.3x the server's own compute of the same
    answers, and the compute <= 1.1x the direct call taken side by side with it."""
    clients = {c: summary(h, local) for c, h in by_client.items()}
    ratio = round(compute["p50_ms"] / call["p50_ms"], 2)
    out = {"in_process": local, "server_compute": compute, "direct_call": call,
           "ratio_p50_server_compute_over_direct_call": ratio,
           "targets": {"server_compute_le_1_1x_direct_call": ratio <= 1.1}, "clients": clients}
    if "wrk" in clients:
        out["targets"]["wrk_c1_p50_le_1_3x_server_compute"] = clients["wrk"]["ratio_p50_http_c1_over_server_compute"] <= 1.3
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0, help="seconds per concurrency level (>= 20 for the record)")
    ap.add_argument("--metrics", default="force_closure,epsilon_l1",
                    help="comma-separated /v1/quality metrics, or 'all'")
    ap.add_argument("--workers", type=int, default=1, help="server worker processes")
    ap.add_argument("--workload", default="mesh,cube", help="comma-separated: mesh, cube")
    ap.add_argument("--client", default="httpx,wrk",
                    help="load generators, comma-separated: httpx (Python, keep-alive) and wrk (C; "
                         "skipped with a note when not installed)")
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "http.json"))
    args = ap.parse_args()

    metrics = None if args.metrics == "all" else args.metrics.split(",")
    loads = {name: workload(name, metrics) for name in args.workload.split(",")}

    http: dict = {}
    clients = args.client.split(",")
    if "wrk" in clients and shutil.which("wrk") is None:
        print("wrk is not installed (apt-get install wrk): httpx only", file=sys.stderr)
        clients.remove("wrk")
    compute: dict = {}
    calls: dict = {}
    loop_start = python_loop_s()
    with _server.running_server(args.workers) as (url, _):
        for name, bodies in loads.items():
            compute[name], calls[name] = compute_and_direct(url, bodies)
            for client in clients:
                run = (lambda c: asyncio.run(drive(url, bodies, c, args.duration))) if client == "httpx" \
                    else (lambda c: drive_wrk(url, bodies, c, args.duration))
                http.setdefault(name, {})[client] = {f"concurrency_{c}": run(c) for c in (1, 8)}
    result = {
        "benchmark": "POST /v1/quality, 4 hard contacts (mu 0.5, m 8)",
        "metrics": metrics or "all",
        "run": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "cpus": os.cpu_count(),
        "cpu": platform.processor() or platform.machine(), "server_workers": args.workers,
        "duration_s": args.duration,
        # how fast this shared machine ran at the start and end (core.py: python_loop_s)
        "python_loop_s": {"start": loop_start, "end": python_loop_s()},
        "workloads": {name: {"grasps": len(bodies),
                             **_with_local(http[name], in_process(bodies, args.duration), compute[name],
                                           calls[name])}
                      for name, bodies in loads.items()},
    }
    text = json.dumps(result, indent=2)
    print(text)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
