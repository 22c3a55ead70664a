"""Benchmark: simulated parallel-jaw grasps per second on one core, on 16k-face YCB meshes.

For each mesh (16,384 faces) it measures, in one process:
- the convex decomposition (CoACD at graspq.sim's default parameters) into an empty
  cache directory, then the same call again, read from the cache;
- building and compiling the MuJoCo model;
- ``graspq.sim.simulate_grasps`` on ``--grasps`` antipodal candidate poses
  (``meshes.parallel_jaw.sample_antipodal``, the first ones in the sampler's order)
  with the default protocol: wall and CPU time per grasp, grasps per second, and the
  simulated time per grasp. The decomposition and the model are timed apart.

Prints JSON and writes bench/results/simulate.json. Usage:
``python bench/simulate.py [--grasps 40] [--objects ycb_mustard_bottle ...]``.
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

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from graspq.meshes.gripper import ParallelJawGripper  # noqa: E402
from graspq.meshes.loading import load_mesh  # noqa: E402
from graspq.meshes.parallel_jaw import sample_antipodal  # noqa: E402
from graspq.sim import Protocol, convex_parts, simulate_grasps  # noqa: E402

SHARED = ROOT.parent / "shared" / "meshes"
OBJECTS = ["ycb_mustard_bottle", "ycb_power_drill"]
FRICTION = 0.5


def bench_object(name: str, grasps: int, masses: dict) -> dict:
    lm = load_mesh(SHARED / f"{name}.obj")
    mass = masses[name.removeprefix("ycb_")]
    with tempfile.TemporaryDirectory() as cache:
        t = time.perf_counter()
        cold = convex_parts(lm.mesh, cache)
        cold_s = time.perf_counter() - t
        t = time.perf_counter()
        warm = convex_parts(lm.mesh, cache)
        warm_s = time.perf_counter() - t
        candidates = sample_antipodal(lm.mesh, ParallelJawGripper(), FRICTION, samples=400, seed=0)
        take = candidates.take(np.arange(min(grasps, len(candidates))))
        poses, openings = take.poses(), take.opening
        simulate_grasps(lm, poses[:1], openings[:1], mass=mass, friction=FRICTION, cache_dir=cache)  # warm-up
        wall, cpu = time.perf_counter(), time.process_time()
        s = simulate_grasps(lm, poses, openings, mass=mass, friction=FRICTION, cache_dir=cache)
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    per = np.array([o.wall_ms for o in s.outcomes])
    simulated = [o for o in s.outcomes if o.reason != "approach_collision"]
    reasons: dict[str, int] = {}
    for o in s.outcomes:
        reasons[str(o.reason)] = reasons.get(str(o.reason), 0) + 1
    return {
        "object": name, "faces": lm.num_faces, "mass_kg": mass, "grasps": len(per),
        "decomposition": {"method": cold.method, "parts": len(cold.parts),
                          "vertices": [int(len(p)) for p in cold.parts],
                          "cold_s": round(cold_s, 3), "cached_s": round(warm_s, 4),
                          "cached": warm.cached},
        "model_ms": round(s.model_ms, 2),
        "wall_s": round(wall, 3), "cpu_s": round(cpu, 3),
        "grasps_per_s": round(len(per) / wall, 2), "grasps_per_cpu_s": round(len(per) / cpu, 2),
        "ms_per_grasp": {"mean": round(float(per.mean()), 2), "median": round(float(np.median(per)), 2),
                         "p95": round(float(np.percentile(per, 95)), 2)},
        "sim_time_s_per_grasp": round(float(np.mean([o.sim_time_s for o in simulated])), 3) if simulated else None,
        "steps_per_grasp": round(float(np.mean([o.sim_time_s for o in simulated])) / Protocol().timestep)
        if simulated else None,
        "outcomes": reasons,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grasps", type=int, default=40)
    ap.add_argument("--objects", nargs="+", default=OBJECTS)
    args = ap.parse_args(argv)
    masses = json.loads((SHARED / "ycb_mass.json").read_text())
    rows = [bench_object(name, args.grasps, masses) for name in args.objects]
    total = sum(r["grasps"] for r in rows)
    wall = sum(r["wall_s"] for r in rows)
    out = {
        "benchmark": "simulated parallel-jaw grasps per second, one process",
        "protocol": {k: v for k, v in vars(Protocol()).items()},
        "friction": FRICTION, "grip_force_n": Protocol().grip_force,
        "objects": rows,
        "overall": {"grasps": total, "grasps_per_s": round(total / wall, 2),
                    "ms_per_grasp": round(1000 * wall / total, 2),
                    "target": ">= 20 grasps/s per core (<= 50 ms per grasp)"},
        "machine": {"python": platform.python_version(), "nproc": os.cpu_count(),
                    "platform": platform.platform(), "load_average": list(os.getloadavg())},
    }
    import mujoco

    out["machine"]["mujoco"] = mujoco.__version__
    text = json.dumps(out, indent=2)
    print(text)
    results = ROOT / "bench" / "results"
    results.mkdir(exist_ok=True)
    (results / "simulate.json").write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
