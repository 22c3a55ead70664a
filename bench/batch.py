"""Batch ranking throughput: grasps per second for `graspq rank` on 10 YCB meshes.

About 20,000 grasps (2,000 contact sets of 3 hard contacts sampled on each of 10 YCB
scans, ranked by epsilon_l1, m = 8) through:

1. the local process pool with 1 worker,
2. the local process pool with 2 workers (scaling efficiency = rate_2 / (2 rate_1)),
3. a Dask LocalCluster of 2 workers (the scheduler's overhead against 2.).

Each configuration starts from an empty output directory. Rates are grasps per second
of the compute phase (submit to last object written) and of the whole run (manifest,
executor start-up, compute, consolidation). The three runs must give identical Parquet.

Prints JSON and writes bench/results/batch.json (``--quick``: 3 meshes x 500 grasps,
bench/results/batch-quick.json).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import pyarrow.parquet as pq
import trimesh

from graspq.batch.manifest import DEFAULT_CHUNK

REPO = Path(__file__).resolve().parents[1]

MESHES = REPO.parent / "shared" / "meshes"
YCB = ["ycb_banana.obj", "ycb_bleach_cleanser.obj", "ycb_cracker_box.obj", "ycb_hammer.obj",
       "ycb_mug.obj", "ycb_mustard_bottle.obj", "ycb_power_drill.obj", "ycb_scissors.obj",
       "ycb_sugar_box.obj", "ycb_tomato_soup_can.obj"]


def _spin(_=None) -> float:
    t0 = time.perf_counter()
    s = 0
    for i in range(5_000_000):
        s += i * i
    return time.perf_counter() - t0


def cpu_probe() -> dict:
    """The same pure-Python loop in 1 and in 2 processes at once: on a machine with 2 free
    cores both take the same time; a ratio near 2 means the cores are not really there
    (shared or oversubscribed), and no executor can scale."""
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(2) as ex:
        list(ex.map(_spin, range(2)))  # start both processes
        one = ex.submit(_spin).result()
        two = max(ex.map(_spin, range(2)))
    return {"loop_s_1_process": round(one, 3), "loop_s_2_processes": round(two, 3),
            "slowdown_2_vs_1": round(two / one, 2)}


def contact_sets(name: str, n: int, k: int, seed: int) -> list[dict]:
    """n sets of k contacts sampled uniformly on the surface, normals into the object."""
    mesh = trimesh.load(MESHES / name, force="mesh")
    p, face = trimesh.sample.sample_surface(mesh, n * k, seed=seed)
    nrm = -mesh.face_normals[face]
    return [{"contacts": [{"position": p[k * i + j].tolist(), "normal": nrm[k * i + j].tolist()}
                          for j in range(k)]} for i in range(n)]


def write_manifest(path: Path, meshes: list[str], per_object: int) -> int:
    with open(path, "w") as f:
        for i, name in enumerate(meshes):
            f.write(json.dumps({"id": name, "mesh": str(MESHES / name), "units": "m",
                                "grasps": contact_sets(name, per_object, 3, i), "metric": "epsilon_l1",
                                "contact_model": "hard", "friction": 0.5, "cone_edges": 8}) + "\n")
    return len(meshes) * per_object


def one(manifest: Path, out: Path, scheduler: str | None, workers: int | None, chunk: int) -> dict:
    from graspq.batch.pipeline import run

    t0 = time.perf_counter()
    s = run(manifest, out, scheduler=scheduler, workers=workers, chunk_size=chunk)
    wall = time.perf_counter() - t0
    assert s["exit_status"] == 0, s["failures"]
    n = s["grasps"]["rows_in_output"]
    t = s["timings_s"]
    return {"executor": s["executor"], "workers": s["workers"], "grasps": n, "wall_s": round(wall, 3),
            "executor_startup_s": round(t["executor_startup"], 3), "compute_s": round(t["compute"], 3),
            "worker_busy_s": round(t["object_compute_sum"], 3),
            "grasps_per_s_compute": round(n / t["compute"], 1), "grasps_per_s_wall": round(n / wall, 1)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="3 meshes x 500 grasps")
    ap.add_argument("--chunk-size", type=int, default=DEFAULT_CHUNK,
                    help=f"grasps per task (default {DEFAULT_CHUNK}, the command's: one task per object here)")
    args = ap.parse_args()
    meshes, per = (YCB[:3], 500) if args.quick else (YCB, 2000)
    probe = cpu_probe()
    print(f"cpu probe: {probe}", file=sys.stderr)
    with tempfile.TemporaryDirectory(prefix="graspq-bench-batch-") as tmp:
        tmp = Path(tmp)
        manifest = tmp / "manifest.jsonl"
        total = write_manifest(manifest, meshes, per)
        runs = {}
        for name, sched, w in [("pool_1", None, 1), ("pool_2", None, 2), ("dask_local_2", "local:2", None)]:
            runs[name] = one(manifest, tmp / name, sched, w, args.chunk_size)
            print(f"{name}: {runs[name]}", file=sys.stderr)
        tables = {k: pq.read_table(tmp / k / "grasps.parquet") for k in runs}
        identical = all(t.equals(tables["pool_1"]) for t in tables.values())
    r1, r2, rd = (runs[k]["grasps_per_s_compute"] for k in ("pool_1", "pool_2", "dask_local_2"))
    result = {
        "benchmark": "batch", "run": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "machine": {"cpus": os.cpu_count(), "processor": platform.processor() or platform.machine(),
                    "load_average_1m_at_end": round(os.getloadavg()[0], 2), "cpu_probe": probe},
        "workload": {"objects": len(meshes), "grasps": total, "grasps_per_object": per,
                     "contacts_per_grasp": 3, "metric": "epsilon_l1", "cone_edges": 8,
                     "chunk_size": args.chunk_size},
        "runs": runs,
        "scaling_efficiency_2_workers": round(r2 / (2 * r1), 3),
        "dask_vs_pool_2_workers_rate": round(rd / r2, 3),
        "identical_results": identical,
    }
    text = json.dumps(result, indent=2)
    print(text)
    out = REPO / "bench" / "results" / ("batch-quick.json" if args.quick else "batch.json")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text + "\n")
    return 0 if identical else 1


if __name__ == "__main__":
    sys.exit(main())
