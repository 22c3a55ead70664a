"""Load and soak of the HTTP service: POST /v1/quality (4 contacts) and POST /v1/forces.

Starts ``graspq serve`` on a free loopback port with a temporary data directory and
drives it with wrk (C, when installed; ``--client httpx``: keep-alive httpx clients): each endpoint at concurrency 1, 8 and 32 for
``--seconds`` each, then a soak at concurrency 8 for ``--soak-seconds`` alternating the
two endpoints. Reports throughput, p50, p99, max, errors (any answer but 200, and any
transport error) and the server's resident memory (VmRSS of the server and its workers,
from /proc) at start and end, sampled during the soak. Prints JSON and writes
bench/results/load.json (``--quick``: 3 s levels and a 20 s soak, to load-quick.json).

Targets: zero errors at every level; p99 <= 50 ms at concurrency 8; memory growth under
10% over the soak. The client runs on the same machine as the server and takes CPU
from it (on 2 cores, noticeably at concurrency 32).

    .venv/bin/python bench/load.py [--seconds 30] [--soak-seconds 300] [--workers 2] [--client wrk] [--quick]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import platform
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import httpx
import numpy as np

from _server import ROOT, running_server, tree_rss_mib, wrk_report

CONTACTS = [{"position": [0.05, 0, 0], "normal": [-1, 0, 0]},
            {"position": [-0.05, 0, 0], "normal": [1, 0, 0]},
            {"position": [0, 0.05, 0.01], "normal": [0, -1, 0]},
            {"position": [0, -0.05, -0.01], "normal": [0, 1, 0]}]
FRAME = {"center": [0, 0, 0], "torque_scale": 0.0866}
REQUESTS = {
    "quality": ("/v1/quality", {"contacts": CONTACTS, **FRAME, "metrics": ["force_closure", "epsilon_l1"]}),
    "forces": ("/v1/forces", {"contacts": CONTACTS, **FRAME, "external_wrenches": [[0, 0, -9.81, 0, 0, 0]],
                              "objective": "min_normal_sum"}),
}


def summarise(latencies_s: list[float], elapsed: float, statuses: Counter) -> dict:
    a = np.array(latencies_s) * 1e3
    ok = statuses.get(200, 0)
    return {"requests": int(a.size), "errors": int(a.size - ok),
            "statuses": {str(k): v for k, v in sorted(statuses.items(), key=str)},
            "seconds": round(elapsed, 2), "throughput_rps": round(a.size / elapsed, 1),
            "p50_ms": round(float(np.percentile(a, 50)), 2), "p99_ms": round(float(np.percentile(a, 99)), 2),
            "max_ms": round(float(a.max()), 2)}


async def drive(url: str, names: list[str], concurrency: int, seconds: float, pid: int | None = None,
                sample_every: float = 10.0) -> dict:
    """``concurrency`` workers, each sending requests back to back (cycling over ``names``)."""
    limits = httpx.Limits(max_connections=concurrency, max_keepalive_connections=concurrency)
    latencies: list[float] = []
    statuses: Counter = Counter()
    samples: list[tuple[float, float]] = []
    async with httpx.AsyncClient(base_url=url, limits=limits, timeout=60) as client:
        for name in names:  # warm-up (connections, caches, solver set-up)
            path, body = REQUESTS[name]
            for _ in range(10):
                await client.post(path, json=body)
        t_start = time.perf_counter()
        stop = t_start + seconds

        async def worker(w: int):
            i = w
            while time.perf_counter() < stop:
                path, body = REQUESTS[names[i % len(names)]]
                i += 1
                t0 = time.perf_counter()
                try:
                    r = await client.post(path, json=body)
                    statuses[r.status_code] += 1
                except httpx.HTTPError as exc:
                    statuses[type(exc).__name__] += 1
                latencies.append(time.perf_counter() - t0)

        async def sampler():
            while time.perf_counter() < stop:
                samples.append((round(time.perf_counter() - t_start, 1), tree_rss_mib(pid)))
                await asyncio.sleep(sample_every)

        tasks = [worker(w) for w in range(concurrency)]
        if pid is not None:
            tasks.append(sampler())
        await asyncio.gather(*tasks)
        elapsed = time.perf_counter() - t_start
    out = summarise(latencies, elapsed, statuses)
    if pid is not None:
        samples.append((round(elapsed, 1), tree_rss_mib(pid)))
        out["rss_mib_samples"] = samples
    return out


WRK_SCRIPT = """
local reqs, i = {}, 0
for line in io.lines(os.getenv("GRASPQ_REQUESTS")) do
  local path, body = line:match("^(%S+) (.*)$")
  reqs[#reqs + 1] = wrk.format("POST", path, {["Content-Type"] = "application/json"}, body)
end
request = function() i = i % #reqs + 1; return reqs[i] end
"""


def drive_wrk(url: str, names: list[str], concurrency: int, seconds: float, pid: int | None = None,
              sample_every: float = 10.0) -> dict:
    """The same load from wrk (C; up to 2 threads), cycling over ``names``; the server's
    memory is sampled while it runs."""
    with tempfile.TemporaryDirectory() as tmp:
        script, reqs = Path(tmp) / "load.lua", Path(tmp) / "requests.txt"
        script.write_text(WRK_SCRIPT)
        reqs.write_text("".join(f"{REQUESTS[n][0]} {json.dumps(REQUESTS[n][1])}\n" for n in names))
        env = {**os.environ, "GRASPQ_REQUESTS": str(reqs)}
        subprocess.run(["wrk", "-t1", "-c1", "-d1s", "-s", str(script), url], env=env, check=True,
                       capture_output=True)  # warm-up
        samples: list[tuple[float, float]] = []
        t_start = time.perf_counter()
        proc = subprocess.Popen(["wrk", f"-t{min(concurrency, 2)}", f"-c{concurrency}", f"-d{seconds:g}s",
                                 "--timeout", "60s", "--latency", "-s", str(script), url],
                                env=env, stdout=subprocess.PIPE, text=True)
        while proc.poll() is None:
            if pid is not None:
                samples.append((round(time.perf_counter() - t_start, 1), tree_rss_mib(pid)))
            try:
                proc.wait(sample_every if pid is not None else None)
            except subprocess.TimeoutExpired:
                pass
        text = proc.stdout.read()
    w = wrk_report(text)
    bad, transport = w["non_2xx"], w["transport_errors"]
    out = {"requests": w["requests"], "errors": bad + transport,
           "statuses": {"200": w["requests"] - bad, **({"non_2xx": bad} if bad else {}),
                        **({"transport": transport} if transport else {})},
           "seconds": seconds, "throughput_rps": w["throughput_rps"],
           "p50_ms": round(w["p50_ms"], 2), "p99_ms": round(w["p99_ms"], 2), "max_ms": round(w["max_ms"], 2)}
    if pid is not None:
        samples.append((round(time.perf_counter() - t_start, 1), tree_rss_mib(pid)))
        out["rss_mib_samples"] = samples
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0, help="seconds per endpoint and concurrency (>= 30 for the record)")
    ap.add_argument("--soak-seconds", type=float, default=300.0, help="soak length at concurrency 8")
    ap.add_argument("--levels", default="1,8,32", help="concurrency levels")
    ap.add_argument("--workers", type=int, default=1, help="server worker processes")
    ap.add_argument("--quick", action="store_true", help="3 s levels and a 20 s soak (a check run)")
    ap.add_argument("--client", default="wrk", choices=["wrk", "httpx"],
                    help="load generator: wrk (C, apt-get install wrk) or httpx (Python, whose own CPU "
                         "use shares the server's cores)")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # stop the server on a kill too
    if args.quick:
        args.seconds, args.soak_seconds = 3.0, 20.0
    out = args.out or str(ROOT / "bench" / "results" / ("load-quick.json" if args.quick else "load.json"))
    levels = [int(x) for x in args.levels.split(",")]

    if args.client == "wrk" and shutil.which("wrk") is None:
        raise SystemExit("wrk is not installed (apt-get install wrk); or use --client httpx")
    with running_server(args.workers) as (url, proc):
        def run(names, c, seconds, **kw):
            if args.client == "wrk":
                return drive_wrk(url, names, c, seconds, **kw)
            return asyncio.run(drive(url, names, c, seconds, **kw))

        rss_start = tree_rss_mib(proc.pid)
        runs = {}
        for name in REQUESTS:
            for c in levels:
                runs[f"{name}_c{c}"] = run([name], c, args.seconds)
                print(f"{name} c{c}: {runs[f'{name}_c{c}']}", file=sys.stderr)
        rss_before_soak = tree_rss_mib(proc.pid)
        soak = run(list(REQUESTS), 8, args.soak_seconds, pid=proc.pid,
                   sample_every=max(1.0, args.soak_seconds / 30))
        rss_end = tree_rss_mib(proc.pid)
        metrics = httpx.get(url + "/metrics").text
    shed = sum(float(line.rsplit(" ", 1)[1]) for line in metrics.splitlines()
               if line.startswith("graspq_shed_total"))
    growth = (rss_end - rss_before_soak) / rss_before_soak * 100
    errors = sum(r["errors"] for r in runs.values()) + soak["errors"]
    c8 = [runs[f"{n}_c8"]["p99_ms"] for n in REQUESTS if f"{n}_c8" in runs]
    result = {
        "benchmark": "load and soak: POST /v1/quality (4 hard contacts, force_closure + epsilon_l1) "
                     "and POST /v1/forces (4 contacts, one wrench, min_normal_sum)",
        "run": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "cpus": os.cpu_count(),
        "cpu": platform.processor() or platform.machine(), "load_average_at_end": os.getloadavg(),
        "server_workers": args.workers, "client": args.client, "seconds_per_level": args.seconds,
        "soak_seconds": args.soak_seconds,
        "levels": runs, "soak_c8": soak,
        "memory_mib": {"start": rss_start, "before_soak": rss_before_soak, "end": rss_end,
                       "soak_growth_percent": round(growth, 2)},
        "shed_503_total": shed,
        "targets": {"zero_errors": errors == 0,
                    "p99_c8_le_50ms": bool(c8) and max(c8) <= 50.0,
                    "soak_memory_growth_lt_10_percent": growth < 10.0},
    }
    text = json.dumps(result, indent=2)
    print(text)
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    Path(out).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
